"""The LoD quality study: what decimating the slices buys and what it costs.

For each dataset, at a relaxed and at the Nyquist spacing, the slice stack is cut
into levels (:func:`lod.build_levels`); per level: triangles, decimation and
render time (:func:`slicer.render` on one GL renderer, frames interleaved across
levels), the scalar error at the original slice vertices, and the CIEDE2000
image error against full resolution and against the exact reference. Also: one
run's collapse records against decimating each level afresh, and the lifting
weight. Method: ``docs/lod.md``.

Writes under ``--out``: ``lod_study.csv`` and ``.json`` (one row per dataset,
spacing and level; the replay and weight studies in the JSON), ``lod_study.md``,
plots and image strips; ``--update-docs`` replaces the generated part of the
"Levels of detail" section of ``docs/results.md``.

    python -m experiments.lod_study                 # everything (tens of minutes)
    python -m experiments.lod_study --quick         # seconds (used by the tests)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import time

import numpy as np

import slicer
from experiments import _runner
from experiments._util import (RESULTS_MD, ROOT, cached_reference, dataset_scene,
                               json_default, machine_info, machine_summary, update_section,
                               write_csv)

DATASETS = ("default", "spx", "bluntfin")
SECTION = "## Levels of detail"
#: The hand-written reading after this line of the section is kept by --update-docs.
NOTES_MARKER = "<!-- lod:notes (kept by --update-docs) -->"


# ------------------------------------------------------------------ inputs
def spacings(mesh, view, relaxed, max_planes):
    """[(label, regions, note)]: the relaxed count and Nyquist (capped)."""
    nyq = int(slicer.nyquist_count(mesh, view))
    out = [(f"relaxed {relaxed}", relaxed, "")]
    if nyq <= max_planes:
        out.append((f"nyquist {nyq}", nyq, ""))
    else:
        out.append((f"capped {max_planes}", max_planes,
                    f"Nyquist would be {nyq} planes; capped at --max-planes {max_planes}"))
    return out


# ----------------------------------------------------------------- metrics
def image_error(reference, image):
    """(mean, p95) CIEDE2000 over the pixels either image covers."""
    d = slicer.compare(reference, image, mask="foreground")
    return d.delta_e_mean, d.delta_e_p95


def render_levels(renderer, stacks, view, tf, rounds):
    """Images and timings of every level, frames interleaved across levels.

    One warm-up frame per level, then ``rounds`` rounds of one frame per level,
    so that every level sees the same load on a shared machine. Per level:
    the minimum (the least disturbed frame) and the median of each stage.

    Returns
    -------
    images : list of (h, w, 4) float32
    timings : list of dict
        ``draw_min``, ``draw_median``, ``upload_min``, ``total_min``, ``total_median``.
    """
    def frame(st):
        return slicer.render(st, view, tf, renderer=renderer, size=renderer.size)

    for st in stacks:
        frame(st)
    samples = [[] for _ in stacks]
    images = [None] * len(stacks)
    for _ in range(max(1, rounds)):
        for i, st in enumerate(stacks):
            res = frame(st)
            samples[i].append(res.seconds)
            images[i] = res.rgba
    timings = []
    for s in samples:
        d = [x["draw"] for x in s]
        t = [x["total"] for x in s]
        timings.append({"draw_min": min(d), "draw_median": statistics.median(d),
                        "upload_min": min(x["upload"] for x in s), "total_min": min(t),
                        "total_median": statistics.median(t)})
    return images, timings


def get_renderer(size):
    """(GL renderer, None), or (None, why) when no OpenGL context can be made."""
    from slicer.render.gl import Renderer
    try:
        return Renderer((size, size)), None
    except slicer.RenderError as exc:
        return None, f"no OpenGL context ({exc}): render columns left empty"


# ------------------------------------------------------------------- runs
def study_one(dataset, label, regions, note, mesh, view, tf, levels, renderer, repeat,
              reference, out, progress):
    """Rows (one per level) for one dataset and spacing; writes the strip."""
    import lod

    t = time.perf_counter()
    stack = slicer.slice_mesh(mesh, view, regions)
    slice_s = time.perf_counter() - t
    ls = lod.build_levels(stack, levels, progress=progress)
    rows = []
    for i, lv in enumerate(ls):
        e = ls.errors(i)
        rows.append({
            "dataset": dataset, "spacing": label, "note": note, "n_planes": stack.n_planes,
            "reduction": lv.reduction, "n_triangles": lv.n_triangles,
            "achieved_reduction": 1.0 - lv.n_triangles / max(stack.n_triangles, 1),
            "slice_s": slice_s, "decimation_s": ls.decimation.seconds, "cut_s": lv.seconds,
            "undone": lv.undone, "max_error_rel": e["max_error_rel"],
            "rms_error_rel": e["rms_error_rel"], "area_change": e["area_change"],
            "unlocated": e["unlocated"],
        })
    images, stacks = [], [lv.stack for lv in ls]
    if renderer is not None:
        images, timings = render_levels(renderer, stacks, view, tf, repeat)
        full_draw = timings[0]["draw_min"]
        for row, rgba, t in zip(rows, images, timings):
            row.update({"draw_ms": 1e3 * t["draw_min"], "draw_ms_median": 1e3 * t["draw_median"],
                        "upload_ms": 1e3 * t["upload_min"], "render_ms": 1e3 * t["total_min"],
                        "render_ms_median": 1e3 * t["total_median"]})
            row["draw_speedup"] = full_draw / t["draw_min"] if t["draw_min"] > 0 else float("nan")
            row["delta_e_mean_full"], row["delta_e_p95_full"] = image_error(images[0], rgba)
            if reference is not None:
                row["delta_e_mean_ref"], row["delta_e_p95_ref"] = image_error(reference, rgba)
    if images:
        write_strip(os.path.join(out, f"strip_{dataset}_{label.split()[0]}.png"), images, rows,
                    stacks, f"{dataset}, {label} planes")
    return rows


def replay_timing(stack, levels):
    """Seconds to get every level three ways (same levels, same stack)."""
    import fast_simplification

    import lod
    from lod.lift import lift

    out = {"n_triangles": stack.n_triangles, "levels": list(levels)}
    t = time.perf_counter()
    records = lod.build_levels(stack, levels)
    out["records_s"] = time.perf_counter() - t
    out["records_decimation_s"] = records.decimation.seconds
    out["records_cut_s"] = [lv.seconds for lv in records]
    t = time.perf_counter()
    direct = [lod.build_levels(stack, (r,))[0] for r in levels]
    out["direct_s"] = time.perf_counter() - t
    out["same_triangle_counts"] = [a.n_triangles == b.n_triangles
                                   for a, b in zip(records, direct)]
    # fast-simplification's own replay of a prefix of one single-pass run
    dec = lod.simplify_stack(stack, max(levels), max_passes=1)
    pts = lift(stack.vertices[:, :2], stack.scalars)
    tri = stack.triangles.astype(np.int32)
    t = time.perf_counter()
    for r in levels:
        m = dec.prefix_for(int(np.ceil((1 - r) * stack.n_triangles)))
        if m:
            fast_simplification.replay_simplification(pts, tri, dec.collapses[:m])
    out["fs_replay_s"] = time.perf_counter() - t
    t = time.perf_counter()
    for r in levels:
        if r > 0:
            fast_simplification.simplify(pts, tri, target_reduction=r, preserve_border=True)
    out["fs_direct_s"] = time.perf_counter() - t
    return out


def weight_sweep(stack, weights, reductions):
    """Scalar error at equal triangle counts for several lifting weights."""
    import lod
    rows = []
    for w in weights:
        ls = lod.build_levels(stack, list(reductions) + [0.95], weight=w)
        dec = ls.decimation
        reach = 1.0 - dec.triangles_after(dec.n_collapses) / max(stack.n_triangles, 1)
        for i, lv in enumerate(ls):
            if lv.reduction not in reductions:
                continue
            e = ls.errors(i)
            rows.append({"weight": w, "reduction": lv.reduction, "n_triangles": lv.n_triangles,
                         "rms_error_rel": e["rms_error_rel"], "max_error_rel": e["max_error_rel"],
                         "max_reach": reach, "decimation_s": dec.seconds})
    return rows


def fs_check(stack, reduction=0.9, weight=None):
    """What fast-simplification itself does to a lifted slice stack (one call).

    Returns counts of surviving vertices it moved, how far (in units of the
    stack's xy extent), how many of its own output triangles are folded over
    in the slice plane, and how many are folded when its connectivity is kept
    but every cluster is put back at an original vertex (before our repair).
    """
    import fast_simplification

    import lod
    from lod.collapse import clustered
    from lod.lift import lift
    from lod.topology import signed_areas

    w = {} if weight is None else {"weight": weight}
    pts = lift(stack.vertices[:, :2], stack.scalars, **w)
    tri = stack.triangles.astype(np.int32)
    out_pts, out_tri, col = fast_simplification.simplify(
        pts, tri, target_reduction=reduction, preserve_border=True, return_collapses=True)
    dec = lod.simplify_stack(stack, reduction, max_passes=1, **w)
    _, _, mapped, _, areas = clustered(stack.vertices[:, :2], dec.lifted, stack.triangles,
                                       dec.collapses, np.ones(dec.n_collapses, bool),
                                       dec.quadrics)
    survivors = np.unique(mapped)            # its output keeps these, in index order
    moved = np.linalg.norm(out_pts[:, :2] - pts[survivors, :2], axis=1)
    folded_fs = int(np.count_nonzero(signed_areas(out_pts[:, :2], out_tri) < 0))
    return {"n_triangles": stack.n_triangles, "reduction": reduction,
            "output_triangles": len(out_tri), "survivors": len(survivors),
            "moved": int(np.count_nonzero(moved > 1e-9)), "max_move": float(moved.max()),
            "folded_fs": folded_fs, "folded_snapped": int(np.count_nonzero(areas < -dec.tol))}


def study_task(name, label, regions, note, levels, size, repeat, reference, out, data_dir):
    """:func:`study_one` on a sweep worker: the mesh loaded there, its GL renderer."""
    from slicer.sweep.tasks import thread_renderer
    ds = dataset_scene(name, data_dir)
    try:
        renderer = thread_renderer((size, size))
    except slicer.RenderError:
        renderer = None
    return study_one(name, label, regions, note, ds.mesh, ds.view, ds.tf, levels, renderer,
                     repeat, reference, out, progress=False)


def study_on_workers(tasks, levels, args, notes):
    """Every (dataset, spacing) study through the sweep runner (references cached here)."""
    from experiments.lod_study import study_task as fn  # by its module's name
    from slicer.sweep.runner import Task, run_tasks
    refs = {}
    for name, mesh, view, tf, *_ in tasks:
        if not args.no_reference and name not in refs:
            refs[name] = cached_reference(mesh, view, tf, (args.size, args.size), name=name).rgba
    done = run_tasks([Task(f"lod-{name}-{label}", fn, (name, label, regions, note, levels,
                                                       args.size, args.repeat, refs.get(name),
                                                       args.out, args.data_dir))
                      for name, _, _, _, label, regions, note in tasks], **_runner.options(args))
    notes.append("levels studied on Dask workers (--workers/--scheduler): their times share "
                 "the cores and are not comparable with a serial run")
    rows = []
    for k, o in done.items():
        if not o.ok:
            raise SystemExit(f"lod_study: {k}: {o.error}")
        rows += o.value
    return rows


# ------------------------------------------------------------------ output
def write_strip(path, images, rows, stacks, title):
    """The rendered levels side by side, and under each the triangles of the middle plane."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation
    n = len(images)
    fig, axes = plt.subplots(2, n, figsize=(2.6 * n, 5.4), squeeze=False)
    k = stacks[0].n_planes // 2
    full = stacks[0].plane(k)
    lo, hi = (float(full.scalars.min()), float(full.scalars.max())) if full.n_triangles else (0, 1)
    for j, (img, row, st) in enumerate(zip(images, rows, stacks)):
        ax = axes[0, j]
        ax.imshow(np.clip(img[..., :3], 0, 1), interpolation="nearest")  # premultiplied, black
        ax.set_axis_off()
        de = row.get("delta_e_mean_full", float("nan"))
        ax.set_title(f"r={row['reduction']:g}: {row['n_triangles']:,} tris\n"
                     f"draw {row.get('draw_ms', float('nan')):.0f} ms, dE {de:.2f}", fontsize=8)
        ax = axes[1, j]
        p = st.plane(k)
        if p.n_triangles:
            tri = Triangulation(p.vertices[:, 0], p.vertices[:, 1], p.triangles)
            ax.tripcolor(tri, p.scalars, shading="gouraud", cmap="viridis", vmin=lo, vmax=hi)
            ax.triplot(tri, color="k", lw=0.1, alpha=0.35)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"plane {k}: {p.n_triangles:,} triangles", fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_plots(out, rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    groups = {}
    for r in rows:
        groups.setdefault((r["dataset"], r["spacing"]), []).append(r)
    specs = [("delta_e_mean_full", "mean dE2000 vs full resolution", "lod_error_vs_triangles.png"),
             ("draw_ms", "draw time (ms, fastest frame)", "lod_time_vs_triangles.png")]
    written = []
    for key, ylabel, name in specs:
        if not any(key in r for r in rows):
            continue
        fig, ax = plt.subplots(figsize=(6, 4))
        for (ds, sp), g in groups.items():
            g = [r for r in g if key in r]
            ax.plot([r["n_triangles"] for r in g], [r[key] for r in g], "o-", label=f"{ds}, {sp}")
        if key == "delta_e_mean_full" and any("delta_e_mean_ref" in r for r in rows):
            for (ds, sp), g in groups.items():
                g = [r for r in g if "delta_e_mean_ref" in r]
                if g:
                    ax.plot([r["n_triangles"] for r in g], [r["delta_e_mean_ref"] for r in g],
                            "x--", alpha=0.6, label=f"{ds}, {sp} (vs exact reference)")
        ax.set_xscale("log")
        ax.set_xlabel("triangles in the stack")
        ax.set_ylabel(ylabel)
        ax.set_title(ylabel + " vs triangles", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out, name), dpi=110)
        plt.close(fig)
        written.append(name)
    return written


def halving(rows):
    """Per dataset and spacing: the first level whose draw time is at most half."""
    out = []
    groups = {}
    for r in rows:
        groups.setdefault((r["dataset"], r["spacing"]), []).append(r)
    for (ds, sp), g in groups.items():
        if "draw_ms" not in g[0]:
            continue
        hit = next((r for r in g if r["draw_ms"] <= 0.5 * g[0]["draw_ms"]), None)
        out.append({"dataset": ds, "spacing": sp, "full_draw_ms": g[0]["draw_ms"],
                    "reduction": hit["reduction"] if hit else None,
                    "achieved_reduction": hit["achieved_reduction"] if hit else None,
                    "draw_ms": hit["draw_ms"] if hit else None,
                    "delta_e_mean_full": hit.get("delta_e_mean_full") if hit else None,
                    "delta_e_p95_full": hit.get("delta_e_p95_full") if hit else None,
                    "delta_e_mean_ref": hit.get("delta_e_mean_ref") if hit else None,
                    "full_delta_e_mean_ref": g[0].get("delta_e_mean_ref")})
    return out


def _f(x, fmt):
    return "–" if x is None or (isinstance(x, float) and x != x) else format(x, fmt)


def markdown(rows, halves, replay, weights, notes, command, figures, machine):
    L = [SECTION, "", f"Command: `{command}` (writes everything below; "
         f"`--update-docs` pastes this section). Machine: {machine_summary(machine)}, "
         f"load average {machine['loadavg'][0]:.1f} at the start: frames of all levels are "
         "interleaved and a level's draw time is its fastest of `--repeat` frames (medians "
         "in the CSV).", ""]
    for n in notes:
        L.append(f"- {n}")
    if notes:
        L.append("")
    L += ["| dataset | planes | reduction asked | triangles | achieved | decimation s | "
          "cut s | draw ms | speed-up | dE mean / p95 vs full | dE mean vs exact | "
          "scalar RMS / max (of range) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(
            f"| {r['dataset']} | {r['spacing']} | {r['reduction']:g} | {r['n_triangles']:,} | "
            f"{r['achieved_reduction']:.3f} | {r['decimation_s']:.2f} | {r['cut_s']:.2f} | "
            f"{_f(r.get('draw_ms'), '.1f')} | {_f(r.get('draw_speedup'), '.2f')} | "
            f"{_f(r.get('delta_e_mean_full'), '.2f')} / {_f(r.get('delta_e_p95_full'), '.2f')} | "
            f"{_f(r.get('delta_e_mean_ref'), '.2f')} | "
            f"{r['rms_error_rel']:.4f} / {r['max_error_rel']:.3f} |")
    L.append("")
    if halves:
        L += ["**Where LoD buys interactivity** (first level whose draw time is at most half "
              "the full-resolution one):", ""]
        for h in halves:
            if h["reduction"] is None:
                L.append(f"- {h['dataset']}, {h['spacing']}: no level halves the draw time "
                         f"({h['full_draw_ms']:.1f} ms at full resolution).")
            else:
                ref = ""
                if h.get("delta_e_mean_ref") is not None:
                    ref = (f"; against the exact reference {h['delta_e_mean_ref']:.2f} vs "
                           f"{h['full_delta_e_mean_ref']:.2f} at full resolution")
                L.append(f"- {h['dataset']}, {h['spacing']}: reduction {h['reduction']:g} "
                         f"(achieved {h['achieved_reduction']:.2f}) draws in "
                         f"{h['draw_ms']:.1f} ms instead of {h['full_draw_ms']:.1f} ms, at "
                         f"mean dE {h['delta_e_mean_full']:.2f} (p95 "
                         f"{h['delta_e_p95_full']:.2f}) against full resolution{ref}.")
        L.append("")
    if replay:
        L += ["**Collapse records vs decimating each level** "
              f"({replay['dataset']}, {replay['spacing']}, {replay['n_triangles']:,} "
              f"triangles, levels {', '.join(f'{x:g}' for x in replay['levels'])}): all levels "
              f"from one run's records {replay['records_s']:.2f} s "
              f"(run {replay['records_decimation_s']:.2f} s + cuts), each level decimated "
              f"afresh {replay['direct_s']:.2f} s; fast-simplification alone: "
              f"`simplify` per level {replay['fs_direct_s']:.2f} s, its "
              f"`replay_simplification` of the record prefixes {replay['fs_replay_s']:.2f} s.",
              ""]
    if weights:
        L += ["**Lifting weight** (scalar error relative to the range at equal triangle "
              "counts; reach = largest reduction the records get to):", "",
              "| weight | reduction | triangles | scalar RMS | scalar max | reach | decimation s |",
              "|---|---|---|---|---|---|---|"]
        for w in weights:
            L.append(f"| {w['weight']:g} | {w['reduction']:g} | {w['n_triangles']:,} | "
                     f"{w['rms_error_rel']:.4f} | {w['max_error_rel']:.3f} | "
                     f"{w['max_reach']:.3f} | {w['decimation_s']:.2f} |")
        L.append("")
    for f in figures:
        L.append(f"![{f}]({f})")
    L.append("")
    return "\n".join(L)


def update_docs(markdown_text, figures, out):
    """Copy the figures to docs/img (experiments/results is not versioned) and
    replace the generated part of the section of docs/results.md (the reading
    after :data:`NOTES_MARKER` is kept)."""
    img = RESULTS_MD.parent / "img"
    img.mkdir(exist_ok=True)
    for f in figures:
        shutil.copyfile(os.path.join(out, f), img / _doc_figure(f))
    update_section(RESULTS_MD, SECTION, markdown_text)


def _doc_figure(f):
    return f if f.startswith("lod_") else "lod_" + f


# -------------------------------------------------------------------- main
def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.lod_study", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--datasets", default=",".join(DATASETS), help="comma-separated names")
    p.add_argument("--levels", default="0,0.5,0.75,0.9,0.95", help="reductions")
    p.add_argument("--relaxed", type=int, default=32, help="relaxed plane count (default 32)")
    p.add_argument("--max-planes", type=int, default=256,
                   help="cap on the Nyquist plane count (Blunt fin's is 8454)")
    p.add_argument("--size", type=int, default=384, help="image width = height")
    p.add_argument("--repeat", type=int, default=9,
                   help="timed rounds (one frame per level each, interleaved)")
    p.add_argument("--no-reference", action="store_true", help="skip the exact reference")
    p.add_argument("--weights", default="0.1,0.3,1,3",
                   help="lifting weights to compare (on the first dataset, relaxed)")
    p.add_argument("--out", default=str(ROOT / "experiments" / "results" / "lod"))
    p.add_argument("--data-dir", default=None)
    p.add_argument("--quick", action="store_true",
                   help="tiny run: default mesh, 6 and 12 planes, 96 px, 3 levels")
    p.add_argument("--update-docs", action="store_true",
                   help="replace the 'Levels of detail' section of docs/results.md")
    _runner.add_arguments(p)
    p.add_argument("--fs-check", action="store_true",
                   help="only report what fast-simplification does to vertex positions "
                        "(default mesh, relaxed spacing) and exit")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    from tqdm import tqdm
    if args.quick:
        args.datasets, args.levels, args.relaxed, args.max_planes = "default", "0,0.5,0.8", 6, 12
        args.size, args.repeat, args.no_reference, args.weights = 96, 1, True, "0.3,1"
    if args.fs_check:
        ds = dataset_scene("default")
        stack = slicer.slice_mesh(ds.mesh, ds.view, args.relaxed)
        print(json.dumps(fs_check(stack), indent=1))
        return 0
    os.makedirs(args.out, exist_ok=True)
    levels = [float(x) for x in args.levels.split(",")]
    weights = [float(x) for x in args.weights.split(",") if x.strip()]
    names = [d.strip() for d in args.datasets.split(",") if d.strip()]
    notes = []
    machine = machine_info()
    renderer, why = get_renderer(args.size)
    if why:
        notes.append(why)
    rows, replay, wrows = [], None, []
    tasks = []
    for name in names:
        try:
            ds = dataset_scene(name, args.data_dir)
        except slicer.DatasetError as exc:
            notes.append(f"{name}: skipped ({exc})")
            print(f"lod_study: {notes[-1]}", file=sys.stderr)
            continue
        mesh, view, tf = ds.mesh, ds.view, ds.tf
        for label, regions, note in spacings(mesh, view, args.relaxed, args.max_planes):
            if note:
                notes.append(f"{name}: {note}")
            tasks.append((name, mesh, view, tf, label, regions, note))
    references = {}
    if not _runner.in_process(args):  # the (dataset, spacing) studies on workers first
        rows = study_on_workers(tasks, levels, args, notes)
    bar = tqdm(tasks, desc="lod study", unit="run", file=sys.stderr)
    for name, mesh, view, tf, label, regions, note in bar:
        bar.set_postfix_str(f"{name} {label}")
        if not args.no_reference and name not in references:
            ref = cached_reference(mesh, view, tf, (args.size, args.size), name=name)
            references[name] = ref.rgba
            notes.append(f"{name}: exact reference {args.size}x{args.size} in "
                         f"{ref.seconds['total']:.0f} s" + (" (cached)" if ref.meta["cached"]
                                                            else ""))
        if _runner.in_process(args):
            rows += study_one(name, label, regions, note, mesh, view, tf, levels, renderer,
                              args.repeat, references.get(name), args.out, progress=False)
        if replay is None:
            stack = slicer.slice_mesh(mesh, view, regions)
            replay = dict(replay_timing(stack, [x for x in levels if x > 0]), dataset=name,
                          spacing=label)
            if weights:
                wrows = weight_sweep(stack, weights, [x for x in levels if 0 < x <= 0.75])
    if renderer is not None:
        renderer.release()
    halves = halving(rows)
    figures = write_plots(args.out, rows)
    figures += sorted(f for f in os.listdir(args.out) if f.startswith("strip_"))
    with open(os.path.join(args.out, "lod_study.json"), "w") as fh:
        json.dump({"rows": rows, "halving": halves, "replay": replay, "weights": wrows,
                   "notes": notes, "args": vars(args), "machine": machine}, fh, indent=1,
                  default=json_default)
    if rows:
        write_csv(os.path.join(args.out, "lod_study.csv"), rows)
    command = "python -m experiments.lod_study" + (" --quick" if args.quick else "")
    md = markdown(rows, halves, replay, wrows, notes, command, figures, machine)
    with open(os.path.join(args.out, "lod_study.md"), "w") as fh:
        fh.write(md)
    if args.update_docs:
        update_docs(markdown(rows, halves, replay, wrows, notes, command + " --update-docs",
                             [f"img/{_doc_figure(f)}" for f in figures], machine),
                    figures, args.out)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
