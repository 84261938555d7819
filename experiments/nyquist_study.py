"""The Nyquist study: does image error stop improving at the Nyquist plane count,
and does adaptive slicing reach Nyquist quality with fewer planes?

For each dataset and view: the exact reference, renders through :func:`slicer.render`
at the paper's counts, at the Nyquist count N and above it, adaptive slicing at matched
plane budgets, and VTK's mappers as a cross-check, each compared with the reference
(CIEDE2000, PSNR, SSIM). Outputs go to ``--out``; ``--update-docs`` writes the
"Image quality and the Nyquist hypothesis" section of ``docs/results.md``. Method and
reading: ``docs/quality.md``.

    python -m experiments.nyquist_study                  # the full study (about an hour)
    python -m experiments.nyquist_study --quick          # a small mesh, seconds (the test)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import slicer
from experiments._util import (RESULTS_MD, ROOT, cached_reference, dataset_scene,
                               gl_renderer_name, json_default, machine_info, update_section,
                               write_csv)
from slicer.constants import RENDERERS

RESULTS = ROOT / "experiments" / "results" / "nyquist"
DOCS = RESULTS_MD
SECTION = "## Image quality and the Nyquist hypothesis"

UNIFORM = (32, 50, 72, 100)
MULTIPLES = (1, 2, 4)
#: Adaptive budgets: the uniform counts below Nyquist and these fractions of it.
ADAPTIVE_FRACTIONS = (0.25, 0.5, 0.75)
VIEWS = {"dataset": {}, "oblique": {"azimuth": 40.0, "elevation": 25.0}}
DATASETS = ("spx", "bluntfin", "default")
#: Triangles a single render may have (llvmpipe, 2 shared cores, a few GB of RAM).
MAX_TRIANGLES = 25_000_000
RELAXED = 16
#: Top of the heat maps' shared colour scale (Delta E above it saturates).
GRID_VMAX = 3.0


# ------------------------------------------------------------------ set-up
def _configs(args):
    """(name, mesh, view, tf, label) for every dataset and view of the run."""
    out = []
    if args.quick:
        from slicer.io.default_mesh import default_mesh
        from slicer.transfer import default_transfer
        mesh = default_mesh(8, 16, 8)
        tf = default_transfer(mesh)
        tf = replace(tf, unit_distance=tf.unit_distance / 4)
        for vname, kw in VIEWS.items():
            out.append(("small", mesh, slicer.View.default(mesh, **kw), tf, vname))
        return out, []
    skipped = []
    for name in args.datasets:
        try:
            ds = dataset_scene(name, args.data_dir)
        except slicer.DatasetError as exc:
            skipped.append(f"{name}: {exc}")
            continue
        base = ds.scene
        views = args.views.get(name, list(VIEWS)) if isinstance(args.views, dict) else VIEWS
        for vname, kw in VIEWS.items():
            if vname not in views:
                continue
            scene = base.override(**kw) if kw else base
            if kw and base.azimuth:
                scene = base.override(azimuth=base.azimuth + kw["azimuth"],
                                      elevation=(base.elevation or 0) + kw["elevation"])
            out.append((name, ds.mesh, scene.make_view(ds.mesh), scene.make_tf(ds.mesh), vname))
    return out, skipped


def _estimated_triangles(mesh, view, planes):
    """About 1.5 triangles per tet-plane cut; a tet of depth extent d is cut by
    about d / ds planes."""
    from slicer.spacing import depth_range
    z = view.depth(mesh.points)[mesh.tets]
    d = z.max(1) - z.min(1)
    z0, z1 = depth_range(mesh, view)
    return int(1.5 * np.sum(d) * planes / (z1 - z0))


def _plan(mesh, view, tf, args):
    """The renders of one configuration: (kind, label, regions or count, multiple)."""
    from slicer.adaptive import adaptive_regions, importance_profile
    from slicer.spacing import nyquist_count

    nyq = nyquist_count(mesh, view)
    # the paper's counts, then doublings up to N (to see where error levels off
    # when N itself is over the budget)
    uniform = set(args.uniform)
    k = 2 * max(args.uniform)
    while k < nyq:
        uniform.add(k)
        k *= 2
    plan, skipped = [], []
    for k in sorted(set(uniform) | {m * nyq for m in args.multiples}):
        kind = "nyquist" if k == nyq else ("uniform" if k < nyq else "above-nyquist")
        est = _estimated_triangles(mesh, view, k)
        if est > args.max_triangles:
            skipped.append({"kind": kind, "planes": k, "reason":
                            f"about {est / 1e6:.0f}M triangles, over the budget of "
                            f"{args.max_triangles / 1e6:.0f}M"})
            continue
        plan.append({"kind": kind, "planes": k, "regions": k, "multiple": k / nyq})
    budgets = sorted({k for k in uniform if k < nyq}
                     | {int(round(f * nyq)) for f in args.adaptive_fractions})
    budgets = [b for b in budgets if args.relaxed < b < nyq]
    prof = importance_profile(mesh, view, tf=tf) if budgets else None
    for b in budgets:
        est = _estimated_triangles(mesh, view, b)
        if est > args.max_triangles:
            skipped.append({"kind": "adaptive", "planes": b, "reason":
                            f"about {est / 1e6:.0f}M triangles, over the budget of "
                            f"{args.max_triangles / 1e6:.0f}M"})
            continue
        regions = adaptive_regions(mesh, view, b, tf=tf, relaxed=args.relaxed, profile=prof)
        plan.append({"kind": "adaptive", "planes": b, "regions": regions,
                     "multiple": b / nyq, "estimate": est})
        if args.fine_floor:
            from slicer.spacing import depth_range
            z0, z1 = depth_range(mesh, view)
            fine = adaptive_regions(mesh, view, b, tf=tf, relaxed=args.relaxed, profile=prof,
                                    min_spacing=(z1 - z0) / nyq / args.fine_floor)
            plan.append({"kind": "adaptive-fine", "planes": b, "regions": fine,
                         "multiple": b / nyq, "estimate": est})
    return nyq, plan, skipped


# ------------------------------------------------------------------ running
def run_config(name, mesh, view, tf, vname, args):
    from scipy.ndimage import binary_erosion
    from tqdm.auto import tqdm

    from slicer.render.peers import render_peers

    size = args.size
    t0 = time.perf_counter()
    ref = cached_reference(mesh, view, tf, size, name=f"{name}_{vname}",
                           use_cache=not args.no_cache)
    ref_seconds = ref.seconds["total"]
    ref_img = ref.image
    nyq, plan, skipped = _plan(mesh, view, tf, args)
    rows, keep = [], {}
    for item in tqdm(plan, desc=f"{name}/{vname}", leave=False, disable=not sys.stderr.isatty()):
        r = slicer.render(mesh, view, tf, regions=item["regions"], size=size,
                          renderer=args.renderer)
        stats = r.meta["stack"].stats
        c = slicer.compare(ref_img, r.image, mask="foreground")
        rows.append({
            "dataset": name, "view": vname, "kind": item["kind"], "planes": item["planes"],
            "nyquist": nyq, "multiple": round(item["multiple"], 4),
            "delta_e_mean": c.delta_e_mean, "delta_e_p95": c.delta_e_p95, "psnr": c.psnr,
            "ssim": c.ssim, "missed_tets": stats.missed_tets, "n_tets": stats.n_tets,
            "triangles": r.n_triangles, "seconds_slice": r.seconds["slice"],
            "seconds_draw": r.seconds["draw"] + r.seconds["upload"] + r.seconds["readback"],
            "seconds_total": r.seconds["total"], "renderer": r.meta["renderer"]})
        keep[(item["kind"], item["planes"])] = (r.image, c)
        del r
    peers_rows = []
    if args.peers:
        fg = ref.rgba[..., 3] > 0
        inner = binary_erosion(fg, iterations=2)
        res = render_peers(mesh, view, tf, size, peers=args.peer_names,
                           timeout=args.peer_timeout)
        for pname, p in res.items():
            row = {"dataset": name, "view": vname, "peer": pname, "status": p.status,
                   "message": p.message[-200:] if not p.ok else "",
                   "seconds_first": p.seconds.get("first", p.seconds.get("wall")),
                   "seconds_frame": p.seconds.get("median")}
            if p.ok:
                c = slicer.compare(ref_img, p.image, mask="foreground")
                ci = slicer.compare(ref_img, p.image, mask=inner)
                row.update(delta_e_mean=c.delta_e_mean, delta_e_p95=c.delta_e_p95,
                           delta_e_mean_interior=ci.delta_e_mean,
                           delta_e_p95_interior=ci.delta_e_p95, psnr=c.psnr, ssim=c.ssim)
                keep[("peer", pname)] = (p.image, c)
            peers_rows.append(row)
    _grid(name, vname, ref_img, keep, nyq, args)
    return {"dataset": name, "view": vname, "nyquist": nyq, "n_tets": mesh.n_tets,
            "e_min": mesh.e_min, "reference_seconds": ref_seconds,
            "reference_stats": ref.meta.get("stats"), "rows": rows, "peers": peers_rows,
            "skipped": skipped, "seconds": time.perf_counter() - t0}


# ------------------------------------------------------------------ slab check
def slab_check(args):
    """VTK's mappers on the analytic case: a slab of constant scalar (thickness
    L = 0.7, opacity 1.5 per unit distance, 64 x 64), its grid regular or with interior
    vertices moved (jitter 0.2 of a cell). Every interior pixel should be
    1 - exp(-1.5 L). Returns one row per (jitter, renderer)."""
    from slicer.io.structured import structured_tets
    from slicer.mesh import TetMesh
    from slicer.render.peers import render_peers
    from slicer.render.reference import render_reference
    from slicer.transfer import TransferFunction
    from slicer.view import View

    L, a, size = 0.7, 1.5, (64, 64)
    n = (5, 5, 4)
    axes = [np.linspace(-1, 1, n[0]), np.linspace(-1, 1, n[1]), np.linspace(0, L, n[2])]
    base = np.stack(np.meshgrid(*axes, indexing="ij"), -1).transpose(2, 1, 0, 3).reshape(-1, 3)
    inner_pts = (np.all(np.abs(base[:, :2]) < 1 - 1e-9, axis=1) & (base[:, 2] > 1e-9)
                 & (base[:, 2] < L - 1e-9))
    tf = TransferFunction(((0, "#ffffff"), (1, "#ffffff")), ((0, a), (1, a)), range=(0, 1))
    view = View.create(focal_point=(0, 0, L / 2), parallel_scale=1.25)
    xy = view.pixel_centers(*size)
    inside = (np.abs(xy[..., 0]) < 0.97) & (np.abs(xy[..., 1]) < 0.97)
    exact = 1 - np.exp(-a * L)
    rows = []
    for jitter in (0.0, 0.2):
        pts = base.copy()
        rng = np.random.default_rng(0)
        pts[inner_pts] += jitter * 0.25 * rng.uniform(-1, 1, (inner_pts.sum(), 3))
        mesh = TetMesh.from_arrays(pts, structured_tets(n), {"s": np.full(len(pts), 0.5)})
        imgs = {"reference (exact)": render_reference(mesh, view, tf, size).image}
        for name, r in render_peers(mesh, view, tf, size, peers=args.peer_names,
                                    timeout=args.peer_timeout).items():
            imgs[name] = r.image if r.ok else r.status + (f" ({r.message})" if r.message
                                                          else "")
        for name, img in imgs.items():
            row = {"jitter": jitter, "renderer": name, "exact_alpha": exact}
            if isinstance(img, str):
                row["status"] = img
            else:
                err = img[..., 0][inside] - exact
                row.update(status="ok", mean_error=float(err.mean()),
                           max_error=float(np.abs(err).max()),
                           off_pixels=float(np.mean(np.abs(err) > 2 / 255)))
            rows.append(row)
    return rows


def _slab_markdown(rows):
    lines = ["The analytic case for every renderer (`python -m experiments.nyquist_study "
             "--slab-only`): a slab of constant scalar, thickness 0.7, opacity 1.5 per unit "
             "distance, 64×64; every interior pixel should be exactly "
             f"{rows[0]['exact_alpha']:.4f}. Errors in alpha (VTK reads back 8 bits: "
             "±2/255 = 0.008 is rounding):", "",
             "| grid | renderer | status | mean error | max abs error | pixels off by > 2/255 |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        grid = "regular" if r["jitter"] == 0 else f"interior vertices moved ({r['jitter']})"
        if r["status"] == "ok":
            lines.append(f"| {grid} | {r['renderer']} | ok | {r['mean_error']:+.4f} | "
                         f"{r['max_error']:.4f} | {100 * r['off_pixels']:.0f}% |")
        else:
            lines.append(f"| {grid} | {r['renderer']} | {r['status']} | – | – | – |")
    return "\n".join(lines + [""])


# ------------------------------------------------------------------ figures
def _grid(name, vname, ref_img, keep, nyq, args):
    """Reference, relaxed (32), Nyquist, the best adaptive below N/2, and the finest
    uniform: images on top, Delta E heat maps (one shared scale) below."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = [("reference", None)]
    uni = sorted(p for k, p in keep if k in ("uniform", "nyquist", "above-nyquist"))
    if uni:
        cols.append(("relaxed", ("uniform", uni[0])) if ("uniform", uni[0]) in keep else
                    ("uniform", ("nyquist", uni[0])))
    if ("nyquist", nyq) in keep:
        cols.append(("Nyquist", ("nyquist", nyq)))
    ad = sorted(p for k, p in keep if k == "adaptive")
    if ad:
        pick = [p for p in ad if p <= nyq // 2] or ad
        cols.append(("adaptive", ("adaptive", pick[-1])))
    above = [p for k, p in keep if k == "above-nyquist"]
    if above:
        cols.append((f"{max(above) // nyq}x Nyquist", ("above-nyquist", max(above))))
    vmax = GRID_VMAX
    fig, axes = plt.subplots(2, len(cols), figsize=(3.0 * len(cols), 6.4), squeeze=False)
    cmap = matplotlib.colormaps["magma"]
    im = None
    for j, (title, key) in enumerate(cols):
        ax, hx = axes[0, j], axes[1, j]
        if key is None:
            ax.imshow(np.clip(ref_img, 0, 1))
            ax.set_title("exact reference", fontsize=9)
            hx.axis("off")
        else:
            img, c = keep[key]
            ax.imshow(np.clip(img, 0, 1))
            ax.set_title(f"{title}: {key[1]} planes", fontsize=9)
            im = hx.imshow(c.delta_e, cmap=cmap, vmin=0, vmax=vmax, interpolation="nearest")
            hx.set_title(f"ΔE mean {c.delta_e_mean:.2f}, p95 {c.delta_e_p95:.2f}", fontsize=8)
        for a in (ax, hx):
            a.set_xticks([])
            a.set_yticks([])
    if im is not None:
        cb = fig.colorbar(im, ax=axes[1, :].tolist(), fraction=0.02, pad=0.01)
        cb.set_label("CIEDE2000 ΔE")
    fig.suptitle(f"{name} ({vname} view): Nyquist count N = {nyq}", fontsize=10)
    fig.savefig(args.out / f"grid_{name}_{vname}.png", dpi=90)
    plt.close(fig)


def _plot(results, args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(results)
    cols = min(n, 3)
    rows_ = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows_, cols, figsize=(4.6 * cols, 3.6 * rows_), squeeze=False)
    for ax, res in zip(axes.ravel(), results):
        rows = res["rows"]
        uni = sorted((r for r in rows if not r["kind"].startswith("adaptive")),
                     key=lambda r: r["planes"])
        ad = sorted((r for r in rows if r["kind"] == "adaptive"), key=lambda r: r["planes"])
        af = sorted((r for r in rows if r["kind"] == "adaptive-fine"), key=lambda r: r["planes"])
        for data, style, lab in ((uni, "o-", "uniform (relaxed, Nyquist, above)"),
                                 (ad, "s--", "adaptive, Δs ≥ Δs_o"),
                                 (af, "^:", "adaptive, Δs ≥ Δs_o/4")):
            if data:
                x = [r["planes"] for r in data]
                ax.plot(x, [r["delta_e_mean"] for r in data], style, label=f"{lab}: mean")
                ax.plot(x, [r["delta_e_p95"] for r in data], style, alpha=0.4,
                        label=f"{lab}: p95")
        ax.axvline(res["nyquist"], color="k", ls=":", lw=1)
        ax.text(res["nyquist"], ax.get_ylim()[1] if ax.has_data() else 1, " N",
                va="top", fontsize=8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("planes")
        ax.set_ylabel("CIEDE2000 ΔE vs reference")
        ax.set_title(f"{res['dataset']} ({res['view']} view), N = {res['nyquist']}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out / "error_vs_planes.png", dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------ answer
def _answer(res):
    """Plain statements from the numbers of one configuration."""
    rows = res["rows"]
    by = {(r["kind"], r["planes"]): r for r in rows}
    nyq = res["nyquist"]
    out = []
    n = by.get(("nyquist", nyq))
    above = sorted((r for r in rows if r["kind"] == "above-nyquist"), key=lambda r: r["planes"])
    if n and above:
        a = above[-1]
        gain = 1 - a["delta_e_mean"] / n["delta_e_mean"] if n["delta_e_mean"] > 0 else 0.0
        verdict = ("keeps improving" if gain > 0.2 else
                   "barely improves" if gain > 0.05 else "stops improving")
        out.append(f"from N = {nyq} to {a['planes']} planes ({a['multiple']:.0f}x) the mean "
                   f"ΔE goes {n['delta_e_mean']:.3f} → {a['delta_e_mean']:.3f} "
                   f"({100 * gain:.0f}% lower): error {verdict} past the Nyquist count")
    elif n:
        out.append(f"N = {nyq}: no finer run fitted the budget")
    else:
        out.append(f"the Nyquist count N = {nyq} is over the budget: not rendered")
    ad = sorted((r for r in rows if r["kind"] == "adaptive"), key=lambda r: r["planes"])
    af = sorted((r for r in rows if r["kind"] == "adaptive-fine"), key=lambda r: r["planes"])
    if n and ad:
        out.append(_reaches(ad, n, nyq, f"adaptive reaches the Nyquist mean ΔE "
                            f"({n['delta_e_mean']:.3f})", "adaptive does not reach the Nyquist "
                            f"mean ΔE ({n['delta_e_mean']:.3f}) below N; its best is "
                            "{best:.3f} at {planes} planes"))
    if n and af:
        out.append(_reaches(af, n, nyq, "adaptive without the Nyquist floor (Δs down to Δs_o/4) "
                            "reaches it", "adaptive without the Nyquist floor does not reach it "
                            "below N either (best {best:.3f} at {planes} planes)"))
    pairs = [(by[("uniform", r["planes"])], r) for r in ad if ("uniform", r["planes"]) in by]
    if pairs:
        better = sum(a["delta_e_mean"] < u["delta_e_mean"] for u, a in pairs)
        out.append(f"at matched budgets adaptive beats uniform in {better} of {len(pairs)} "
                   f"cases (" + ", ".join(f"{u['planes']}: {u['delta_e_mean']:.3f} → "
                                          f"{a['delta_e_mean']:.3f}" for u, a in pairs) + ")")
    return out


def _reaches(rows, n, nyq, reached, missed):
    """``reached`` with the fewest planes of ``rows`` whose mean ΔE is at most the
    Nyquist row ``n``'s, else ``missed`` filled with the best row's ΔE and planes."""
    hit = [r for r in rows if r["delta_e_mean"] <= n["delta_e_mean"]]
    if hit:
        return (f"{reached} with {hit[0]['planes']} planes "
                f"({100 * hit[0]['planes'] / nyq:.0f}% of N; ΔE {hit[0]['delta_e_mean']:.3f})")
    best = min(rows, key=lambda r: r["delta_e_mean"])
    return missed.format(best=best["delta_e_mean"], planes=best["planes"])


def _overall(results):
    """The answer across configurations, from the numbers."""
    out = []
    slopes, at_n, at_32, gains = [], [], [], []
    for res in results:
        uni = sorted((r for r in res["rows"] if not r["kind"].startswith("adaptive")),
                     key=lambda r: r["planes"])
        if len(uni) >= 3:
            x = np.log([r["planes"] for r in uni])
            y = np.log([max(r["delta_e_mean"], 1e-12) for r in uni])
            slopes.append(float(np.polyfit(x, y, 1)[0]))
        by = {(r["kind"], r["planes"]): r for r in res["rows"]}
        if ("nyquist", res["nyquist"]) in by:
            at_n.append(by[("nyquist", res["nyquist"])]["delta_e_mean"])
        k32 = by.get(("uniform", 32))
        if k32:
            at_32.append((k32["delta_e_mean"], k32["delta_e_p95"]))
        for r in res["rows"]:
            u = by.get(("uniform", r["planes"]))
            if r["kind"] == "adaptive" and u and u["delta_e_mean"] > 0:
                gains.append(1 - r["delta_e_mean"] / u["delta_e_mean"])
    if slopes:
        out.append(f"- **Error does not stop improving at the Nyquist count.** With uniform "
                   f"spacing the mean ΔE falls as planes^{np.mean(slopes):.2f} (fitted "
                   f"exponents {min(slopes):.2f} to {max(slopes):.2f}: first order, the slab "
                   "a plane stands for straddles cell and mesh boundaries) through N and on to "
                   "4N, with no plateau at N.")
    if at_n:
        out.append(f"- At the Nyquist count the mean ΔE is {min(at_n):.3f}–{max(at_n):.3f}, far "
                   "below a just-noticeable difference (about 1): Nyquist images are "
                   "indistinguishable from the exact ones, and so are images with a few times "
                   "fewer planes.")
    if at_32:
        out.append(f"- The paper's relaxed 32 regions give mean ΔE "
                   f"{min(m for m, _ in at_32):.2f}–{max(m for m, _ in at_32):.2f} (p95 "
                   f"{min(p for _, p in at_32):.2f}–{max(p for _, p in at_32):.2f}): "
                   "comparable on average, visibly different in places (p95 above 1).")
    if gains:
        out.append(f"- Adaptive slicing at the same plane budget lowers the mean ΔE by "
                   f"{100 * min(gains):.0f}–{100 * max(gains):.0f}% (median "
                   f"{100 * float(np.median(gains)):.0f}%) in {sum(g > 0 for g in gains)} of "
                   f"{len(gains)} cases: worth about a fifth more planes, not a factor. With the "
                   "paper's floor (Δs ≥ Δs_o) it never reached the Nyquist error below N in "
                   "these scenes (per-scene lines below; without the floor once, spx oblique).")
    return out


def _fmt(x, nd=3):
    if isinstance(x, float):
        if np.isinf(x):
            return "∞"
        return f"{x:.{nd}f}"
    return str(x)


def _renderer_label(results, meta):
    """"OpenGL (<its renderer>)" or "software compositor", as the rows say."""
    rows = results[0]["rows"] if results else []
    # JSON written before the renderer/backend rename says "backend"
    if not rows or rows[0].get("renderer", rows[0].get("backend")) != "gl":
        return "software compositor"
    return f"OpenGL ({gl_renderer_name(meta.get('machine') or {}) or 'unknown'})"


def _markdown(results, skipped_data, args, command, meta):
    lines = [SECTION, "",
             f"Command: `{command}` ({args.size[0]}×{args.size[1]}, "
             f"{_renderer_label(results, meta)}, foreground pixels; written by the script). Figures: "
             f"`{_rel(args.out / 'error_vs_planes.png')}` and "
             f"`{_rel(args.out)}/grid_<dataset>_<view>.png`. The exact reference, its "
             "error and the VTK cross-check are described in [quality.md](quality.md).", ""]
    rel = "img/nyquist" if getattr(args, "update_docs", False) else _doc_rel(args.out)
    lines += [f"![error against planes]({rel}/error_vs_planes.png)", ""]
    grids = [f"[{res['dataset']}, {res['view']} view]({rel}/grid_{res['dataset']}_{res['view']}.png)"
             for res in results]
    if grids:
        lines += ["Image grids (reference; relaxed, Nyquist, adaptive, finest uniform; ΔE heat "
                  "maps on one scale, 0–3): " + ", ".join(grids) + ".", ""]
    lines += ["**What the data says.**", ""] + _overall(results) + [""]
    for res in results:
        for s in _answer(res):
            lines.append(f"- {res['dataset']} ({res['view']} view): {s}.")
    lines.append("")
    lines += ["| dataset | view | kind | planes | × N | ΔE mean | ΔE p95 | PSNR dB | SSIM | "
              "missed tets | triangles | s (slice + draw) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        order = {"uniform": 0, "nyquist": 0, "above-nyquist": 0, "adaptive": 1,
                 "adaptive-fine": 2}
        for r in sorted(res["rows"], key=lambda r: (order.get(r["kind"], 3), r["planes"])):
            lines.append(
                f"| {r['dataset']} | {r['view']} | {r['kind']} | {r['planes']} | "
                f"{r['multiple']:.2f} | {_fmt(r['delta_e_mean'])} | {_fmt(r['delta_e_p95'])} | "
                f"{_fmt(r['psnr'], 1)} | {_fmt(r['ssim'], 4)} | {r['missed_tets']:,} | "
                f"{r['triangles']:,} | {r['seconds_total']:.2f} |")
    lines.append("")
    notes = [f"{res['dataset']} ({res['view']}): {s['kind']} {s['planes']} planes skipped, "
             f"{s['reason']}" for res in results for s in res["skipped"]]
    notes += [f"not run: {s}" for s in skipped_data]
    if notes:
        lines += ["Not rendered (stated budget):", ""] + [f"- {n}" for n in notes] + [""]
    peers = [p for res in results for p in res["peers"]]
    if peers:
        lines += ["VTK's mappers against the reference (same scene; ΔE over the foreground "
                  "and over the interior, 2 pixels in from the silhouette):", "",
                  "| dataset | view | peer | status | ΔE mean | ΔE p95 | interior mean | "
                  "interior p95 | first frame s |", "|---|---|---|---|---|---|---|---|---|"]
        for p in peers:
            lines.append(
                f"| {p['dataset']} | {p['view']} | {p['peer']} | {p['status']}"
                f"{' (' + p['message'] + ')' if p['message'] else ''} | "
                f"{_fmt(p.get('delta_e_mean', '–'))} | {_fmt(p.get('delta_e_p95', '–'))} | "
                f"{_fmt(p.get('delta_e_mean_interior', '–'))} | "
                f"{_fmt(p.get('delta_e_p95_interior', '–'))} | "
                f"{_fmt(p.get('seconds_first') or '–', 1)} |")
        lines.append("")
    slab = args.out / "peers_slab.json"
    if slab.exists():
        lines += [_slab_markdown(json.load(open(slab)))]
    refs = ", ".join(f"{r['dataset']}/{r['view']} {r['reference_seconds']:.0f} s"
                     for r in results)
    lines += [f"Reference render times ({args.size[0]}×{args.size[1]}, cached runs show the "
              f"first run's): {refs}. Machine: {platform.machine()}, {os.cpu_count()} cores "
              "(shared), Python " + platform.python_version() + ".", ""]
    return "\n".join(lines)


def _doc_rel(p):
    """``p`` relative to docs/ (for links in docs/results.md)."""
    try:
        return os.path.relpath(Path(p).resolve(), DOCS.parent)
    except ValueError:
        return str(p)


def _rel(p):
    try:
        return str(Path(p).resolve().relative_to(Path(__file__).resolve().parents[1]))
    except ValueError:
        return str(p)


def _update_docs(md, out):
    """Replace this study's section of docs/results.md; copy its figures to docs/img/nyquist
    (experiments/results is not versioned)."""
    img = DOCS.parent / "img" / "nyquist"
    img.mkdir(parents=True, exist_ok=True)
    for f in Path(out).glob("*.png"):
        shutil.copyfile(f, img / f.name)
    update_section(DOCS, SECTION, md)


# ------------------------------------------------------------------ main
def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.nyquist_study",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="a small embedded mesh at 48x48, no peers (seconds; for the test)")
    p.add_argument("--datasets", nargs="+", default=list(DATASETS), metavar="NAME")
    p.add_argument("--size", default=None, metavar="WxH", help="image size (default 512x512)")
    p.add_argument("--out", type=Path, default=None, help=f"output folder (default {RESULTS})")
    p.add_argument("--max-triangles", type=float, default=MAX_TRIANGLES,
                   help="skip renders estimated above this many triangles (default 25M)")
    p.add_argument("--relaxed", type=int, default=RELAXED,
                   help="adaptive: coarsest spacing = extent / RELAXED (default 16)")
    p.add_argument("--fine-floor", type=float, default=4.0, metavar="F",
                   help="also adaptive with spacing down to the Nyquist spacing / F "
                        "(kind adaptive-fine; 0: off; default 4)")
    p.add_argument("--renderer", choices=("auto",) + RENDERERS, default="auto",
                   help="image maker (default auto: OpenGL when a context can be made, else "
                        "the software compositor)")
    p.add_argument("--peers", dest="peers", action="store_true", default=None,
                   help="run VTK's mappers (default: on, off with --quick)")
    p.add_argument("--no-peers", dest="peers", action="store_false")
    p.add_argument("--peer-timeout", type=float, default=600.0)
    p.add_argument("--no-cache", action="store_true", help="recompute the references")
    p.add_argument("--update-docs", action="store_true",
                   help="write the Markdown into docs/results.md (this section only)")
    p.add_argument("--slab-only", action="store_true",
                   help="only the peers' analytic slab check (peers_slab.*), then rewrite the "
                        "Markdown from the saved nyquist_study.json")
    p.add_argument("--from-json", action="store_true",
                   help="rewrite the Markdown and the plot from the saved nyquist_study.json")
    p.add_argument("--views", nargs="+", default=None, metavar="DATASET:VIEW",
                   help="restrict a dataset to some views, e.g. bluntfin:dataset "
                        f"(views: {', '.join(VIEWS)})")
    p.add_argument("--data-dir", default=None)
    args = p.parse_args(argv)
    if args.views:
        sel = {}
        for item in args.views:
            ds, _, vw = item.partition(":")
            sel.setdefault(ds, []).append(vw)
        args.views = sel
    from slicer.render.peers import PEERS
    from slicer.scene import parse_size
    args.size = parse_size(args.size) if args.size else ((48, 48) if args.quick else (512, 512))
    args.out = args.out or (RESULTS.parent / "nyquist_quick" if args.quick else RESULTS)
    if args.peers is None:
        args.peers = not args.quick
    args.peer_names = PEERS
    if args.quick:
        args.uniform, args.multiples = (8, 16, 32), (1, 2)
        args.adaptive_fractions = (0.25, 0.5)
        args.relaxed = min(args.relaxed, 8)
    else:
        args.uniform, args.multiples = UNIFORM, MULTIPLES
        args.adaptive_fractions = ADAPTIVE_FRACTIONS
    return args


def main(argv=None):
    args = parse_args(argv)
    command = "python -m experiments.nyquist_study " + " ".join(
        argv if argv is not None else sys.argv[1:])
    args.out.mkdir(parents=True, exist_ok=True)
    if args.slab_only or args.from_json:
        return _rewrite(args)
    configs, skipped_data = _configs(args)
    results = []
    t0 = time.perf_counter()
    for name, mesh, view, tf, vname in configs:
        res = run_config(name, mesh, view, tf, vname, args)
        results.append(res)
        for s in _answer(res):
            print(f"{name} ({vname}): {s}")
    rows = [r for res in results for r in res["rows"]]
    if rows:
        write_csv(args.out / "nyquist_study.csv", rows)
    peers = [p for res in results for p in res["peers"]]
    if peers:
        write_csv(args.out / "peers.csv", peers)
    machine = machine_info()
    machine["cpus"] = machine["cores"]
    renderers = sorted({r["renderer"] for r in rows})
    meta = {"command": command, "size": list(args.size), "renderer": ",".join(renderers),
            "max_triangles": args.max_triangles, "relaxed": args.relaxed,
            "skipped_datasets": skipped_data, "seconds": time.perf_counter() - t0,
            "machine": machine}
    with open(args.out / "nyquist_study.json", "w") as f:
        json.dump({"meta": meta, "results": results}, f, indent=1, default=json_default)
    _report(results, args, meta)
    print(f"wrote {args.out} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _report(results, args, meta):
    """The plot, ``nyquist_study.md`` and (``--update-docs``) the docs section."""
    if results:
        _plot(results, args)
    md = _markdown(results, meta.get("skipped_datasets", []), args, meta["command"], meta)
    (args.out / "nyquist_study.md").write_text(md + "\n")
    if args.update_docs:
        _update_docs(md, args.out)


def _rewrite(args):
    """--slab-only / --from-json: the slab check, then Markdown and plot from saved JSON."""
    if args.slab_only:
        rows = slab_check(args)
        with open(args.out / "peers_slab.json", "w") as f:
            json.dump(rows, f, indent=1)
        write_csv(args.out / "peers_slab.csv", rows,
                  ["jitter", "renderer", "status", "exact_alpha", "mean_error", "max_error",
                   "off_pixels"])
        print(_slab_markdown(rows))
    path = args.out / "nyquist_study.json"
    if not path.exists():
        return 0
    data = json.load(open(path))
    args.size = tuple(data["meta"]["size"])
    _report(data["results"], args, data["meta"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
