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
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import slicer
from experiments import _runner, nyquist_report
from experiments._util import (RESULTS_MD, ROOT, cached_reference, dataset_scene,
                               json_default, machine_info, update_section, write_csv)
from slicer.constants import RENDERERS

RESULTS = ROOT / "experiments" / "results" / "nyquist"
DOCS = RESULTS_MD
SECTION = nyquist_report.SECTION

UNIFORM = (32, 50, 72, 100)
MULTIPLES = (1, 2, 4)
#: Adaptive budgets: the uniform counts below Nyquist and these fractions of it.
ADAPTIVE_FRACTIONS = (0.25, 0.5, 0.75)
VIEWS = {"dataset": {}, "oblique": {"azimuth": 40.0, "elevation": 25.0}}
DATASETS = ("spx", "bluntfin", "default")
#: Triangles a single render may have (llvmpipe, 2 shared cores, a few GB of RAM).
MAX_TRIANGLES = 25_000_000
RELAXED = 16


# ------------------------------------------------------------------ set-up
def _configs(args):
    """(name, mesh, view, tf, label) for every dataset and view of the run."""
    out = []
    if args.quick:
        from slicer.io.default_mesh import default_mesh
        from slicer.colour.transfer import default_transfer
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
    from slicer.planes.spacing import depth_range
    z = view.depth(mesh.points)[mesh.tets]
    d = z.max(1) - z.min(1)
    z0, z1 = depth_range(mesh, view)
    return int(1.5 * np.sum(d) * planes / (z1 - z0))


def _plan(mesh, view, tf, args):
    """The renders of one configuration: (kind, label, regions or count, multiple)."""
    from slicer.planes.adaptive import adaptive_regions, importance_profile
    from slicer.planes.spacing import nyquist_count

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
            from slicer.planes.spacing import depth_range
            z0, z1 = depth_range(mesh, view)
            fine = adaptive_regions(mesh, view, b, tf=tf, relaxed=args.relaxed, profile=prof,
                                    min_spacing=(z1 - z0) / nyq / args.fine_floor)
            plan.append({"kind": "adaptive-fine", "planes": b, "regions": fine,
                         "multiple": b / nyq, "estimate": est})
    return nyq, plan, skipped


# ------------------------------------------------------------------ running
def run_config(name, mesh, view, tf, vname, args):
    from scipy.ndimage import binary_erosion

    from slicer.renderers.peers import render_peers

    size = args.size
    t0 = time.perf_counter()
    ref = cached_reference(mesh, view, tf, size, name=f"{name}_{vname}",
                           use_cache=not args.no_cache)
    ref_seconds = ref.seconds["total"]
    ref_img = ref.image
    nyq, plan, skipped = _plan(mesh, view, tf, args)
    rows, keep = [], {}
    # the grid, through the sweep runner (in this process by default; on workers the
    # mesh is loaded there by name)
    from experiments.nyquist_study import render_item  # by its module's name, not __main__
    from slicer.sweep.runner import Dep, Task, run_tasks
    source = mesh if _runner.in_process(args) else name
    tasks = [Task(f"reference-{name}-{vname}", None, (ref_img,))]
    tasks += [Task(f"render-{name}-{vname}-{i}", render_item,
                   (source, view, tf, item, size, args.renderer, Dep(tasks[0].key)),
                   {"data_dir": args.data_dir}) for i, item in enumerate(plan)]
    done = run_tasks(tasks, **_runner.options(args), desc=f"{name}/{vname}",
                     progress=sys.stderr.isatty())
    for i, item in enumerate(plan):
        o = done[f"render-{name}-{vname}-{i}"]
        if not o.ok:
            raise RuntimeError(f"{name}/{vname} {item['kind']} {item['planes']}: {o.error}")
        row, image, c = o.value
        rows.append({"dataset": name, "view": vname, "kind": item["kind"],
                     "planes": item["planes"], "nyquist": nyq,
                     "multiple": round(item["multiple"], 4), **row})
        keep[(item["kind"], item["planes"])] = (image, c)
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
    nyquist_report.grid(name, vname, ref_img, keep, nyq, args)
    return {"dataset": name, "view": vname, "nyquist": nyq, "n_tets": mesh.n_tets,
            "e_min": mesh.e_min, "reference_seconds": ref_seconds,
            "reference_stats": ref.meta.get("stats"), "rows": rows, "peers": peers_rows,
            "skipped": skipped, "seconds": time.perf_counter() - t0}


def render_item(mesh, view, tf, item, size, renderer, ref_img, data_dir=None):
    """One render of the grid and its metrics: (row, image, comparison). ``mesh``
    is a mesh, or on a worker the dataset name (``small``: the quick mesh)."""
    if isinstance(mesh, str):
        from slicer.io.default_mesh import default_mesh
        mesh = default_mesh(8, 16, 8) if mesh == "small" else slicer.load_mesh(
            mesh, data_dir=data_dir)
    r = slicer.render(mesh, view, tf, regions=item["regions"], size=size, renderer=renderer)
    stats = r.meta["stack"].stats
    c = slicer.compare(ref_img, r.image, mask="foreground")
    row = {"delta_e_mean": c.delta_e_mean, "delta_e_p95": c.delta_e_p95, "psnr": c.psnr,
           "ssim": c.ssim, "missed_tets": stats.missed_tets, "n_tets": stats.n_tets,
           "triangles": r.n_triangles, "seconds_slice": r.seconds["slice"],
           "seconds_draw": r.seconds["draw"] + r.seconds["upload"] + r.seconds["readback"],
           "seconds_total": r.seconds["total"], "renderer": r.meta["renderer"]}
    return row, r.image, c


# ------------------------------------------------------------------ slab check
def slab_check(args):
    """VTK's mappers on the analytic case: a slab of constant scalar (thickness
    L = 0.7, opacity 1.5 per unit distance, 64 x 64), its grid regular or with interior
    vertices moved (jitter 0.2 of a cell). Every interior pixel should be
    1 - exp(-1.5 L). Returns one row per (jitter, renderer)."""
    from slicer.io.structured import structured_tets
    from slicer.model.mesh import TetMesh
    from slicer.renderers.peers import render_peers
    from slicer.renderers.reference import render_reference
    from slicer.colour.transfer import TransferFunction
    from slicer.model.view import View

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


def _update_docs(md, out):
    """Replace this study's section of docs/results.md; copy its figures to docs/img/nyquist
    (experiments/results is not versioned)."""
    img = DOCS.parent / "img" / "nyquist"
    img.mkdir(parents=True, exist_ok=True)
    for f in Path(out).glob("*.png"):
        shutil.copyfile(f, img / f.name)
    update_section(DOCS, SECTION, md, raw=sorted(Path(out).glob("*.json")) + sorted(Path(out).glob("*.csv")))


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
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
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
    _runner.add_arguments(p)
    args = p.parse_args(argv)
    if args.views:
        sel = {}
        for item in args.views:
            ds, _, vw = item.partition(":")
            sel.setdefault(ds, []).append(vw)
        args.views = sel
    from slicer.renderers.peers import PEERS
    from slicer.pipeline.scene import parse_size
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
    with _runner.session(args):
        for name, mesh, view, tf, vname in configs:
            res = run_config(name, mesh, view, tf, vname, args)
            results.append(res)
            for s in nyquist_report.answer(res):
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
            "runner": {k: v for k, v in _runner.options(args).items() if k != "client"},
            "machine": machine}
    with open(args.out / "nyquist_study.json", "w") as f:
        json.dump({"meta": meta, "results": results}, f, indent=1, default=json_default)
    _report(results, args, meta)
    print(f"wrote {args.out} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _report(results, args, meta):
    """The plot, ``nyquist_study.md`` and (``--update-docs``) the docs section."""
    if results:
        nyquist_report.plot(results, args)
    md = nyquist_report.markdown(results, meta.get("skipped_datasets", []), args,
                                 meta["command"], meta)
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
        print(nyquist_report.slab_markdown(rows))
    path = args.out / "nyquist_study.json"
    if not path.exists():
        return 0
    data = json.loads(Path(path).read_text())
    args.size = tuple(data["meta"]["size"])
    _report(data["results"], args, data["meta"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
