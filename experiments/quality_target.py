"""The quality-target study: does ``slicer.render(..., quality=DE)`` deliver the
CIEDE2000 it promises, with how many planes, in how much time?

For each dataset and view and each target: the render at the count the pilots
predict (:mod:`slicer.planes.quality`), its predicted and its measured ΔE against the
exact reference (cached), the planes chosen against the Nyquist count, and its
time (pilots included) against a Nyquist render's, or against that render's
prediction (a straight line in planes through measured uniform renders) where the
Nyquist stack does not fit. ``--update-docs`` writes the "Quality targets"
sections of ``docs/results.md`` and ``docs/quality.md``. Method: ``docs/quality.md``.

    python -m experiments.quality_target                 # the study (tens of minutes)
    python -m experiments.quality_target --quick         # a small mesh, seconds (the test)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import slicer
from experiments._util import (RESULTS_MD, ROOT, cached_reference, dataset_scene, json_default,
                               machine_info, machine_line, update_section, write_csv)
from slicer.constants import RENDERERS

RESULTS = ROOT / "experiments" / "results" / "quality_target"
QUALITY_MD = ROOT / "docs" / "quality.md"
IMG = ROOT / "docs" / "img" / "quality"
MARKER = "quality_target"
DATASETS = ("spx", "bluntfin", "default", "post")
TARGETS = (2.0, 1.0, 0.5, 0.25)
P95_TARGETS = (2.0, 1.0, 0.5)
#: Views of the study: name -> overrides of the dataset's registered scene (the
#: perspective one: the registered camera, 30 degrees, VTK's ResetCamera distance).
VIEWS = {"dataset": {}, "perspective": {"projection": "perspective"}}
#: Goals of the study (docs/quality.md): measured mean ΔE at most this times the
#: target, and at least this plane reduction against Nyquist at target 0.5 on Blunt fin.
GOAL_RATIO = 1.5
GOAL_REDUCTION = 10.0
#: Renders whose estimated triangles exceed this are predicted, not run.
MAX_TRIANGLES = 25_000_000


# ------------------------------------------------------------------ set-up
def _configs(args):
    """(name, mesh, view, tf, view name) of every dataset and view of the run."""
    if args.quick:
        from slicer.io.default_mesh import default_mesh
        from slicer.colour.transfer import default_transfer
        mesh = default_mesh(8, 16, 8)
        tf = default_transfer(mesh)
        tf = replace(tf, unit_distance=tf.unit_distance / 4).for_mesh(mesh)
        return [("small", mesh, slicer.View.default(mesh, azimuth=40, elevation=25), tf,
                 "oblique")], []
    out, skipped = [], []
    for name in args.datasets:
        try:
            ds = dataset_scene(name, args.data_dir)
        except slicer.DatasetError as exc:
            skipped.append(f"{name}: {exc}")
            continue
        for vname in args.views:
            scene = ds.scene.override(**VIEWS[vname]) if VIEWS[vname] else ds.scene
            out.append((name, ds.mesh, scene.make_view(ds.mesh), ds.tf, vname))
    return out, skipped


def _estimated_triangles(mesh, view, planes):
    """About 1.5 triangles per tet-plane cut (a tet of depth extent d is cut by
    about d / ds planes)."""
    from slicer.planes.spacing import depth_range
    z = view.depth(mesh.points)[mesh.tets]
    z0, z1 = depth_range(mesh, view)
    return int(1.5 * np.sum(z.max(1) - z.min(1)) * planes / (z1 - z0))


def _warm_up(mesh, view, tf, args):
    """Create the GL context and import colour-science before anything is timed."""
    slicer.render(mesh, view, tf, regions=4, size=args.size, renderer=args.renderer)
    slicer.compare(np.zeros((2, 2, 3)), np.ones((2, 2, 3)))


def _timed(fn, repeat):
    """(median wall seconds, last result) of ``repeat`` calls."""
    times, res = [], None
    for _ in range(max(1, repeat)):
        res = None
        t0 = time.perf_counter()
        res = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), res


# ------------------------------------------------------------------ running
def _nyquist(mesh, view, tf, ref, args):
    """The Nyquist render's time and ΔE, measured, or its time predicted from
    uniform renders (``t = a + b * planes``) when the stack would be too large."""
    from slicer.planes.spacing import nyquist_count
    nyq = nyquist_count(mesh, view)
    est = _estimated_triangles(mesh, view, nyq)
    if est <= args.max_triangles:
        sec, r = _timed(lambda: slicer.render(mesh, view, tf, regions=nyq, size=args.size,
                                              renderer=args.renderer), args.nyquist_repeat)
        c = slicer.compare(ref.image, r.image, mask="foreground")
        return {"nyquist": nyq, "nyquist_seconds": sec, "nyquist_measured": True,
                "nyquist_delta_e": c.delta_e_mean, "nyquist_triangles": r.n_triangles}
    counts = [k for k in args.fit_planes if _estimated_triangles(mesh, view, k)
              <= args.max_triangles] or [min(args.fit_planes)]
    ts = [_timed(lambda k=k: slicer.render(mesh, view, tf, regions=k, size=args.size,
                                           renderer=args.renderer), args.nyquist_repeat)[0]
          for k in counts]
    b, a = np.polyfit(counts, ts, 1) if len(counts) > 1 else (0.0, 0.0)
    if not (b > 0 and a >= 0):  # timing noise: proportional to the largest render instead
        b, a = ts[-1] / counts[-1], 0.0
    return {"nyquist": nyq, "nyquist_seconds": float(a + b * nyq), "nyquist_measured": False,
            "nyquist_delta_e": None, "nyquist_triangles": est, "fit_planes": counts,
            "fit_seconds": ts}


def estimator_check(mesh, view, tf, ref, args):
    """The estimator on its own: nested uniform pilots of resolution 8, 16, ...,
    each one's measured ΔE against the reference, and the ratio estimate / truth
    of its ΔE from the pilot a doubling coarser (m = 2), two doublings (m = 4),
    and classical Richardson (the difference itself, m = 2, p = 1)."""
    from slicer.planes.quality import NestedStack, PlaneLattice, _factor, pilot_delta_e
    from slicer.planes.spacing import depth_range
    z0, z1 = depth_range(mesh, view)
    nested = NestedStack(mesh, view, PlaneLattice.uniform(z0, z1), 8)
    renders, rows = [], []
    for level in range(args.check_levels):
        if level:
            nested.refine(2)
        r = slicer.render(nested.stack, view, tf, size=args.size, renderer=args.renderer)
        c = slicer.compare(ref.image, r.image, mask="foreground")
        renders.append(r)
        row = {"planes": nested.stack.n_planes, "true_mean": c.delta_e_mean,
               "true_p95": c.delta_e_p95}
        for m, k in ((2, 1), (4, 2)):
            if level >= k:
                d = pilot_delta_e(renders[level - k], r)
                f = _factor(m, 1.0)
                row[f"m{m}_mean"] = f * float(d.mean()) / c.delta_e_mean
                row[f"m{m}_p95"] = f * float(np.percentile(d, 95)) / c.delta_e_p95
                if m == 2:
                    row["richardson_mean"] = float(d.mean()) / c.delta_e_mean
        rows.append(row)
    return rows


def run_config(name, mesh, view, tf, vname, args):
    t0 = time.perf_counter()
    ref = cached_reference(mesh, view, tf, args.size, name=f"{name}_{vname}",
                           use_cache=not args.no_cache)
    _warm_up(mesh, view, tf, args)
    nyq = _nyquist(mesh, view, tf, ref, args)
    runs = [("mean", t, False) for t in args.targets]
    runs += [("p95", t, False) for t in args.p95_targets]
    if args.adaptive:
        runs += [("mean", t, True) for t in args.targets]
    rows = []
    for stat, target, adaptive in runs:
        kw = {"quality" if stat == "mean" else "quality_p95": target}
        sec, r = _timed(lambda: slicer.render(mesh, view, tf, size=args.size,
                                              renderer=args.renderer, adaptive=adaptive,
                                              max_planes=args.max_planes, **kw), args.repeat)
        q = r.meta["quality"]
        c = slicer.compare(ref.image, r.image, mask="foreground")
        measured = c.delta_e_mean if stat == "mean" else c.delta_e_p95
        predicted = q["predicted_delta_e"] if stat == "mean" else q["predicted_delta_e_p95"]
        rows.append({
            "dataset": name, "view": vname, "statistic": stat,
            "spacing": "adaptive" if adaptive else "uniform", "target": target,
            "planes": r.n_planes, "wanted_planes": q["wanted_planes"],
            "pilot_planes": " ".join(map(str, q["pilot_planes"])), "order": q["order"],
            "order_measured": q["order_measured"], "reached": q["reached"],
            "predicted": predicted, "measured": measured, "ratio": measured / target,
            "measured_mean": c.delta_e_mean, "measured_p95": c.delta_e_p95,
            "predicted_mean": q["predicted_delta_e"], "predicted_p95": q["predicted_delta_e_p95"],
            "triangles": r.n_triangles, "seconds_pilot": r.seconds["pilot"],
            "seconds_final": r.seconds["total"], "seconds_wall": sec,
            "nyquist": nyq["nyquist"], "reduction": nyq["nyquist"] / r.n_planes,
            "nyquist_seconds": nyq["nyquist_seconds"],
            "nyquist_measured": nyq["nyquist_measured"],
            "speedup": nyq["nyquist_seconds"] / sec, "renderer": r.meta["renderer"]})
        print(f"{name}/{vname} {stat} {rows[-1]['spacing']} target {target}: "
              f"{r.n_planes} planes, predicted {predicted:.3f}, measured {measured:.3f} "
              f"({measured / target:.2f}x), {sec:.1f} s", flush=True)
        del r
    check = estimator_check(mesh, view, tf, ref, args) if args.check_levels else []
    return {"dataset": name, "view": vname, "n_tets": mesh.n_tets, "rows": rows,
            "check": check, "reference_seconds": ref.seconds["total"], **nyq,
            "seconds": time.perf_counter() - t0}


# ------------------------------------------------------------------ report
def findings(results):
    """Plain statements of the goals, from the numbers."""
    rows = [r for res in results for r in res["rows"]]
    out = []
    mean = [r for r in rows if r["statistic"] == "mean"]
    for label, sel in (("mean targets, uniform", [r for r in mean if r["spacing"] == "uniform"]),
                       ("mean targets, adaptive", [r for r in mean if r["spacing"] == "adaptive"]),
                       ("p95 targets", [r for r in rows if r["statistic"] == "p95"])):
        if not sel:
            continue
        worst = max(sel, key=lambda r: r["ratio"])
        ok = sum(r["ratio"] <= GOAL_RATIO for r in sel)
        out.append(f"{label}: measured ΔE ≤ {GOAL_RATIO}× the target in {ok} of {len(sel)} "
                   f"cases (worst {worst['ratio']:.2f}×: {worst['dataset']}, target "
                   f"{worst['target']}); measured / predicted "
                   f"{min(r['measured'] / r['predicted'] for r in sel):.2f}–"
                   f"{max(r['measured'] / r['predicted'] for r in sel):.2f}"
                   + ("" if ok == len(sel) else " — **goal missed**") + ".")
    unreached = [r for r in rows if not r["reached"]]
    if unreached:
        out.append("Not reachable within the ceiling: " + ", ".join(
            f"{r['dataset']} {r['statistic']} {r['target']}" for r in unreached) + ".")
    bf = [r for r in mean if r["dataset"] == "bluntfin" and r["target"] == 0.5
          and r["spacing"] == "uniform"]
    for r in bf:
        verdict = "met" if r["reduction"] >= GOAL_REDUCTION else "**missed**"
        out.append(f"Blunt fin at target 0.5 ({r['view']} view): {r['planes']} planes against the Nyquist count "
                   f"{r['nyquist']:,}, {r['reduction']:,.0f}× fewer (goal ≥ "
                   f"{GOAL_REDUCTION:.0f}×: {verdict}), measured ΔE {r['measured']:.3f}.")
    for res in results:
        sel = [r for r in res["rows"] if r["statistic"] == "mean" and r["spacing"] == "uniform"]
        if sel:
            kind = "measured" if res["nyquist_measured"] else "predicted"
            lo, hi = min(r["speedup"] for r in sel), max(r["speedup"] for r in sel)
            slower = " (below 1: slower, the pilots cost more than the planes saved)" \
                if lo < 1 else ""
            out.append(f"{res['dataset']} ({res['view']}): {min(r['planes'] for r in sel)}–"
                       f"{max(r['planes'] for r in sel)} planes for mean targets "
                       f"{max(r['target'] for r in sel)}–{min(r['target'] for r in sel)} "
                       f"(Nyquist {res['nyquist']:,}), {min(r['seconds_wall'] for r in sel):.1f}–"
                       f"{max(r['seconds_wall'] for r in sel):.1f} s against "
                       f"{res['nyquist_seconds']:.1f} s for a Nyquist render ({kind}): "
                       f"speed-up {lo:.1f}–{hi:.1f}×{slower}.")
    return out


def markdown(results, meta, args):
    lines = [f"Command: `{meta['command']}` ({args.size[0]}×{args.size[1]}, "
             f"{meta['renderer']}, ΔE over the foreground against the exact reference, which "
             "is cached; times are wall seconds of the whole `slicer.render(..., quality=...)` "
             "call, pilots included, after a warm-up). Figure: "
             "`docs/img/quality/quality_target.png`. Method: [quality.md](quality.md#quality-targets).",
             "", "![quality targets](img/quality/quality_target.png)", ""]
    lines += [f"- {s}" for s in findings(results)] + [""]
    lines += ["| dataset, view | statistic | spacing | target | planes (wanted) | pilots | order "
              "(measured) | "
              "predicted ΔE | measured ΔE | measured / target | Nyquist N | N / planes | s "
              "(pilot + final) | Nyquist s | speed-up |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        for r in res["rows"]:
            ny = f"{r['nyquist_seconds']:.1f}" + ("" if r["nyquist_measured"] else " (pred.)")
            flag = "" if r["reached"] else " (ceiling)"
            lines.append(
                f"| {r['dataset']}, {r['view']} | {r['statistic']} | {r['spacing']} | {r['target']} | "
                f"{r['planes']} ({r['wanted_planes']}){flag} | {r['pilot_planes']} | "
                f"{r['order']:.2f} ({_fmt(r['order_measured'])}) | {r['predicted']:.3f} | "
                f"{r['measured']:.3f} | "
                f"{r['ratio']:.2f} | {r['nyquist']:,} | {r['reduction']:,.0f} | "
                f"{r['seconds_pilot']:.2f} + {r['seconds_final']:.2f} | {ny} | "
                f"{r['speedup']:.1f} |")
    lines.append("")
    lines += check_markdown(results)
    pred = [res for res in results if not res["nyquist_measured"]]
    for res in pred:
        lines.append(f"{res['dataset']}: the Nyquist render ({res['nyquist']:,} planes, about "
                     f"{res['nyquist_triangles'] / 1e6:.0f}M triangles) is over the "
                     f"{args.max_triangles / 1e6:.0f}M-triangle budget; its time is predicted "
                     f"from renders at {', '.join(map(str, res['fit_planes']))} planes "
                     f"({', '.join(f'{t:.1f}' for t in res['fit_seconds'])} s).")
    refs = ", ".join(f"{res['dataset']} {res['reference_seconds']:.0f} s" for res in results)
    lines += ["", f"Reference render times (first run's, cached since): {refs}.",
              machine_line(meta["machine"], meta["load_start"], meta["load_end"]), ""]
    return "\n".join(lines)


def check_markdown(results):
    """The estimator check's table: estimate / measured ΔE of nested pilots."""
    rows = [(f"{res['dataset']}, {res['view']}", r) for res in results
            for r in res.get("check", [])]
    if not rows:
        return []
    lines = ["The estimator on its own (nested uniform pilots; estimate / measured ΔE of "
             "each pilot, from the pilot a doubling coarser (m = 2) or two (m = 4), "
             "`1 / sqrt(m^2 - 1)` times their ΔE; classical Richardson takes the difference "
             "itself):", "",
             "| dataset, view | planes | measured mean | measured p95 | m = 2: mean, p95 | "
             "m = 4: mean, p95 | Richardson: mean |", "|---|---|---|---|---|---|---|"]

    def pair(r, m):
        return (f"{r[f'm{m}_mean']:.2f}, {r[f'm{m}_p95']:.2f}" if f"m{m}_mean" in r
                else "–")
    for name, r in rows:
        rich = f"{r['richardson_mean']:.2f}" if "richardson_mean" in r else "–"
        lines.append(f"| {name} | {r['planes']} | {r['true_mean']:.3f} | {r['true_p95']:.3f} "
                     f"| {pair(r, 2)} | {pair(r, 4)} | {rich} |")
    return lines + [""]


def _fmt(x):
    return "–" if x is None else f"{x:.2f}"


def summary(results):
    """The short summary of docs/quality.md: the worst ratios, then one line per
    dataset, uniform mean targets."""
    rows = [r for res in results for r in res["rows"]]
    lines = []
    for stat in ("mean", "p95"):
        sel = [r for r in rows if r["statistic"] == stat]
        if sel:
            kinds = " and ".join(sorted({r["spacing"] for r in sel}))
            lines.append(f"- {stat} targets: measured ΔE at most "
                         f"{max(r['ratio'] for r in sel):.2f} times the target in all "
                         f"{len(sel)} runs ({kinds} spacing).")
    for r in rows:
        if r["dataset"] == "bluntfin" and r["target"] == 0.5 and r["statistic"] == "mean" \
                and r["spacing"] == "uniform":
            lines.append(f"- Blunt fin at 0.5, {r['view']} view: {r['planes']} planes (Nyquist "
                         f"count {r['nyquist']:,}).")
    lines += ["", "| dataset, view | target → planes (measured mean ΔE) | Nyquist N |",
              "|---|---|---|"]
    for res in results:
        sel = [r for r in res["rows"] if r["statistic"] == "mean" and r["spacing"] == "uniform"]
        cells = ", ".join(f"{r['target']} → {r['planes']} ({r['measured']:.2f})" for r in sel)
        lines.append(f"| {res['dataset']}, {res['view']} | {cells} | {res['nyquist']:,} |")
    return "\n".join(lines + [""])


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.2))
    colors = matplotlib.colormaps["tab10"]
    for i, res in enumerate(results):
        col = colors(i % 10)
        for stat, spacing, mk in (("mean", "uniform", "o"), ("mean", "adaptive", "s"),
                                  ("p95", "uniform", "^")):
            sel = [r for r in res["rows"] if r["statistic"] == stat and r["spacing"] == spacing]
            if not sel:
                continue
            t = [r["target"] for r in sel]
            scene = f"{res['dataset']} ({res.get('view', 'dataset')})"
            lab = f"{scene} {stat}" + (" adaptive" if spacing == "adaptive" else "")
            a.plot(t, [r["measured"] for r in sel], mk, color=col, label=lab, alpha=0.85)
            a.plot(t, [r["predicted"] for r in sel], mk, color=col, mfc="none", alpha=0.6)
            if stat == "mean" and spacing == "uniform":
                b.plot(t, [r["planes"] for r in sel], "o-", color=col, label=scene)
                b.axhline(res["nyquist"], color=col, ls=":", lw=1)
    ts = sorted({r["target"] for res in results for r in res["rows"]})
    if ts:
        x = np.array([min(ts) / 1.5, max(ts) * 1.5])
        a.plot(x, x, "k-", lw=1, label="= target")
        a.plot(x, GOAL_RATIO * x, "k--", lw=1, label=f"{GOAL_RATIO}× target")
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, ScalarFormatter
    for ax in (a, b):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("target ΔE")
        ax.grid(True, which="both", alpha=0.3)
        if ts:
            ax.xaxis.set_major_locator(FixedLocator(ts))
            ax.xaxis.set_minor_locator(NullLocator())
            ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
    a.set_ylabel("ΔE vs exact (filled: measured, open: predicted)")
    a.set_title("delivered quality", fontsize=10)
    b.set_ylabel("planes (dotted: Nyquist count)")
    b.set_title("planes chosen, mean targets", fontsize=10)
    a.plot([], [], "o", color="0.4", mfc="none", label="predicted (open markers)")
    b.plot([], [], ":", color="0.4", lw=1, label="Nyquist count (dotted)")
    for ax, size, ncol in ((a, 6, 2), (b, 7, 1)):
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles))             # one entry a label
        ax.legend(unique.values(), unique.keys(), fontsize=size, ncol=ncol, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------ main
def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.quality_target",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="a small embedded mesh at 64x64, software renderer (seconds; the test)")
    p.add_argument("--datasets", nargs="+", default=list(DATASETS), metavar="NAME")
    p.add_argument("--views", nargs="+", default=list(VIEWS), choices=list(VIEWS))
    p.add_argument("--targets", nargs="+", type=float, default=list(TARGETS), metavar="DE")
    p.add_argument("--p95-targets", nargs="*", type=float, default=list(P95_TARGETS),
                   metavar="DE")
    p.add_argument("--no-adaptive", dest="adaptive", action="store_false",
                   help="skip the adaptive-spacing runs")
    p.add_argument("--size", default=None, metavar="WxH", help="image size (default 256x256)")
    p.add_argument("--max-planes", type=int, default=None, help="ceiling of every target")
    p.add_argument("--max-triangles", type=float, default=MAX_TRIANGLES,
                   help="predict (do not run) Nyquist renders above this many triangles")
    p.add_argument("--fit-planes", nargs="+", type=int, default=[512, 1024, 2048],
                   metavar="K", help="uniform counts whose times predict a Nyquist render's "
                   "(a least-squares line; proportional to the largest if noise makes its "
                   "slope or intercept negative)")
    p.add_argument("--repeat", type=int, default=1,
                   help="timed runs per quality render (median; default 1)")
    p.add_argument("--nyquist-repeat", type=int, default=3,
                   help="timed runs per Nyquist (or fit) render (median; default 3)")
    p.add_argument("--check-levels", type=int, default=7, metavar="K",
                   help="the estimator check's nested pilots (8 to 8 * 2^(K-1); 0: skip)")
    p.add_argument("--renderer", choices=("auto",) + RENDERERS, default="auto")
    p.add_argument("--out", type=Path, default=None, help=f"output folder (default {RESULTS})")
    p.add_argument("--no-cache", action="store_true", help="recompute the references")
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true",
                   help="write the sections of docs/results.md and docs/quality.md")
    p.add_argument("--from-json", action="store_true",
                   help="rewrite the Markdown and the plot from the saved quality_target.json")
    p.add_argument("--data-dir", default=None)
    args = p.parse_args(argv)
    from slicer.pipeline.scene import parse_size
    args.size = parse_size(args.size) if args.size else ((64, 64) if args.quick else (256, 256))
    args.out = args.out or (RESULTS.parent / "quality_target_quick" if args.quick else RESULTS)
    if args.quick:
        args.targets, args.p95_targets = [1.0, 0.5], [2.0]
        args.fit_planes = [16, 32]
        args.check_levels = min(args.check_levels, 4)
        args.nyquist_repeat = 1
        if args.renderer == "auto":
            args.renderer = "software"
    return args


def main(argv=None):
    args = parse_args(argv)
    command = " ".join(["python -m experiments.quality_target"]
                       + list(argv if argv is not None else sys.argv[1:]))
    args.out.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        data = json.loads(Path(args.out / "quality_target.json").read_text())
        args.size = tuple(data["meta"]["size"])
        _report(data["results"], data["meta"], args)
        return 0
    load_start = os.getloadavg()[0]
    configs, skipped = _configs(args)
    t0 = time.perf_counter()
    results = [run_config(*c, args) for c in configs]
    rows = [r for res in results for r in res["rows"]]
    if rows:
        write_csv(args.out / "quality_target.csv", rows)
    machine = machine_info()
    meta = {"command": command, "size": list(args.size),
            "renderer": ", ".join(sorted({r["renderer"] for r in rows})) or args.renderer,
            "skipped_datasets": skipped, "seconds": time.perf_counter() - t0,
            "machine": machine, "load_start": load_start, "load_end": os.getloadavg()[0]}
    with open(args.out / "quality_target.json", "w") as f:
        json.dump({"meta": meta, "results": results}, f, indent=1, default=json_default)
    _report(results, meta, args)
    for s in findings(results):
        print(s)
    print(f"wrote {args.out} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _report(results, meta, args):
    if results:
        plot(results, args.out / "quality_target.png")
    md = markdown(results, meta, args)
    (args.out / "quality_target.md").write_text(md + "\n")
    if args.update_docs:
        IMG.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.out / "quality_target.png", IMG / "quality_target.png")
        update_section(RESULTS_MD, MARKER, md, raw=sorted(args.out.glob("quality_target*.json"))
                       + sorted(args.out.glob("quality_target*.csv")))
        update_section(QUALITY_MD, MARKER + "_summary", summary(results))


if __name__ == "__main__":
    sys.exit(main())
