"""The LoD study: what decimating the slices buys, what it costs, and where it pays.

For each dataset, at a relaxed and at a Nyquist (capped) spacing, the stack is
cut into levels twice, with the outline pinned and with it simplified within
``--outline`` pixels (:func:`lod.build_levels`). Per level: triangles, what it
reached and why it stopped, the cut time next to fast-simplification's own
``replay_simplification`` of the same records, the draw time, the CIEDE2000
image error against full resolution and against the exact reference, the
colour-error proxy of :meth:`lod.LevelSet.for_error`, the scalar error and the
volume estimate. Per stack: the decimation run next to a bare
``fast_simplification.simplify`` of the same lifted input, and the same
triangle counts reached by fewer planes instead (the uniform alternative).
Also: fast-simplification's options, the lifting weight, budgets answered from
the records, and a time series re-interpolated on a decimated stack against
re-slicing. Method: ``docs/lod.md``.

Writes under ``--out``: ``lod_study.csv`` and ``.json``, ``lod_study.md``, plots
and strips; ``--update-docs`` replaces the generated part of the "Levels of
detail" section of ``docs/results.md`` and copies the figures to ``docs/img``.

    python -m experiments.lod_study                 # everything (minutes)
    python -m experiments.lod_study --quick         # seconds (used by the tests)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import slicer
from slicer.constants import LOD_RECORD_MARGIN
from experiments._util import (ROOT, cached_reference, dataset_scene, json_default,
                               machine_info, write_csv)
from experiments.lod_report import (NOTES_MARKER, SECTION, copy_figures,  # noqa: F401
                                    markdown, write_plots, write_strip)
from experiments._util import update_section

DATASETS = ("default", "spx", "bluntfin")
RESULTS_MD = ROOT / "docs" / "results.md"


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


def image_error(reference, image):
    """(mean, p95) CIEDE2000 over the pixels either image covers."""
    d = slicer.compare(reference, image, mask="foreground")
    return d.delta_e_mean, d.delta_e_p95


def get_renderer(size):
    """(GL renderer, None), or (None, why) when no OpenGL context can be made."""
    from slicer.renderers.gl import Renderer
    try:
        return Renderer((size, size)), None
    except slicer.RenderError as exc:
        return None, f"no OpenGL context ({exc}): render columns left empty"


def draw_times(renderer, stacks, view, tf, rounds, timed):
    """Images of every stack, and the fastest and median draw of the first ``timed``
    ones (frames interleaved across them, so they see the same load)."""
    def frame(st):
        return slicer.render(st, view, tf, renderer=renderer, size=renderer.size)
    images = [frame(st).rgba for st in stacks]            # also the warm-up
    samples = [[] for _ in stacks]
    for _ in range(max(0, rounds)):
        for i, st in enumerate(stacks[:timed]):
            samples[i].append(frame(st).seconds["draw"])
    return images, [(min(s), statistics.median(s)) if s else (float("nan"),) * 2
                    for s in samples]


def _best(fn, repeat):
    """(wall seconds, CPU seconds of this process, result): the fastest of ``repeat``
    runs. CPU time is what the other helpers' load on a shared machine disturbs
    least (fast-simplification and NumPy here run on one core)."""
    wall = cpu = float("inf")
    out = None
    for _ in range(max(1, repeat)):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = min(wall, time.perf_counter() - t), min(cpu, time.process_time() - c)
    return wall, cpu, out


# ------------------------------------------------------------------- runs
def study_one(name, label, regions, note, ds, args, renderer, reference, outline, fewer_counts):
    """Rows for one dataset and spacing (both outline modes), and the stack's summary."""
    import fast_simplification

    import lod
    from lod.levels import LevelSet, cut_level

    mesh, view, tf = ds.mesh, ds.view, ds.tf
    levels = [float(x) for x in args.levels.split(",")]
    t0 = time.perf_counter()
    stack = slicer.slice_mesh(mesh, view, regions)
    slice_s = time.perf_counter() - t0
    t = stack.n_triangles
    repeat = args.timing_repeat if t <= 250_000 else 1
    top = min(1.0 - (1.0 - max(levels)) * (1.0 - LOD_RECORD_MARGIN), 0.995)
    # the run, and fast-simplification alone on the same lifted input and target
    run_s, run_cpu, dec = _best(lambda: lod.simplify_stack(stack, top), repeat)
    tri32 = stack.triangles.astype(np.int32)
    keep = int(np.ceil((1.0 - top) * t - 1e-9))
    fs_s, fs_cpu, _ = _best(lambda: fast_simplification.simplify(
        dec.lifted, tri32, target_count=keep, agg=dec.aggressiveness, preserve_border=True,
        return_collapses=True), repeat)
    cuts = [_best(lambda: cut_level(dec, r), repeat) for r in levels]
    pinned = LevelSet(dec, tuple(c[2] for c in cuts))
    run_o, run_o_cpu, dec_o = _best(lambda: lod.simplify_stack(stack, top, outline=outline), 1)
    free = LevelSet(dec_o, tuple(cut_level(dec_o, r) for r in levels))
    summary = {"dataset": name, "spacing": label, "n_planes": stack.n_planes, "n_triangles": t,
               "slice_s": slice_s, "fs_run_s": fs_s, "lod_run_s": run_s,
               "run_ratio": run_s / fs_s, "lod_fs_s": dec.fs_seconds,
               "fs_run_cpu_s": fs_cpu, "lod_run_cpu_s": run_cpu, "run_cpu_ratio": run_cpu / fs_cpu,
               "outline_run_s": run_o, "outline_run_cpu_s": run_o_cpu,
               "outline_fs_s": dec_o.fs_seconds,
               "outline_passes": len(dec_o.passes), "records_stop": dec.stop["reason"],
               "outline_records_stop": dec_o.stop["reason"],
               "records_reach": 1 - dec.stop["triangles"] / max(t, 1),
               "outline_records_reach": 1 - dec_o.stop["triangles"] / max(t, 1)}
    # budgets and error bounds answered from the records
    b = [_best(lambda: cut_level(dec, float("nan"), n_triangles=int(f * t)), 1)
         for f in (0.4, 0.2, 0.1)]
    summary["budget_ms"] = 1e3 * float(np.median([x[0] for x in b]))
    summary["budget_cpu_ms"] = 1e3 * float(np.median([x[1] for x in b]))
    w, c, _ = _best(lambda: [pinned.colour_errors(i, tf) for i in range(len(pinned))], 1)
    summary["errors_s"], summary["errors_cpu_s"] = w, c     # errors measured once ...
    w, c, _ = _best(lambda: pinned.for_error(1.0, measure="delta_e", tf=tf), 1)
    summary["for_error_ms"], summary["for_error_cpu_ms"] = 1e3 * w, 1e3 * c  # ... then used

    rows = []
    volume = stack.volume_estimate
    for mode, ls in (("pinned", pinned), ("outline", free)):
        for i, lv in enumerate(ls):
            e = ls.errors(i)
            ce = ls.colour_errors(i, tf)
            row = {"dataset": name, "spacing": label, "note": note, "n_planes": stack.n_planes,
                   "outline": mode, "reduction": lv.reduction, "n_triangles": lv.n_triangles,
                   "achieved_reduction": 1.0 - lv.n_triangles / max(t, 1), "stop": lv.stop,
                   "outline_error_px": lv.outline_error / outline.pixel_size,
                   "cut_s": lv.seconds, "undone": lv.undone,
                   "max_error_rel": e["max_error_rel"], "rms_error_rel": e["rms_error_rel"],
                   "area_change": e["area_change"], "unlocated": e["unlocated"],
                   "volume_change": (lv.stack.volume_estimate - volume) / volume,
                   "colour_p95": ce["p95"], "colour_mean": ce["mean"]}
            if mode == "pinned":
                w, c, _ = _best(lambda: fast_simplification.replay_simplification(
                    dec.lifted, tri32, dec.collapses[:lv.prefix]), repeat) if lv.prefix else \
                    (0.0, 0.0, None)
                row.update(fs_replay_s=w, fs_replay_cpu_s=c, cut_wall_s=cuts[i][0],
                           cut_cpu_s=cuts[i][1])
                row["cut_ratio"] = cuts[i][0] / w if lv.prefix else float("nan")
                row["cut_cpu_ratio"] = cuts[i][1] / c if lv.prefix else float("nan")
            rows.append(row)
    fewer = fewer_planes(name, label, mesh, view, fewer_counts)
    if renderer is not None:
        stacks = [lv.stack for lv in pinned] + [lv.stack for lv in free] + \
            [f["stack"] for f in fewer]
        images, times = draw_times(renderer, stacks, view, tf, args.repeat, len(pinned))
        for row, img, (dmin, dmed) in zip(rows + fewer, images, times):
            row["draw_ms"], row["draw_ms_median"] = 1e3 * dmin, 1e3 * dmed
            row["delta_e_mean_full"], row["delta_e_p95_full"] = image_error(images[0], img)
            if reference is not None:
                row["delta_e_mean_ref"], row["delta_e_p95_ref"] = image_error(reference, img)
        full_draw = rows[0]["draw_ms"]
        for row in rows[:len(pinned)]:
            row["draw_speedup"] = full_draw / row["draw_ms"] if row["draw_ms"] > 0 else \
                float("nan")
        k = len(pinned)
        write_strip(os.path.join(args.out, f"strip_{name}_{label.split()[0]}.png"),
                    images[:k] + images[2 * k - 1:2 * k], rows[:k] + rows[2 * k - 1:2 * k],
                    [lv.stack for lv in pinned] + [free[-1].stack], f"{name}, {label} planes",
                    tf=tf)
    for f in fewer:
        del f["stack"]
    return rows, fewer, summary


def fewer_planes(name, label, mesh, view, counts):
    """The uniform alternative: full-resolution stacks of fewer planes."""
    out = []
    for k in counts:
        st = slicer.slice_mesh(mesh, view, k)
        out.append({"dataset": name, "spacing": label, "n_planes": k, "outline": "fewer planes",
                    "n_triangles": st.n_triangles, "stack": st})
    return out


def halvings(counts, smallest):
    """Plane counts of the uniform alternative: the largest count halved down to
    ``smallest``, without the counts studied anyway."""
    out, k = [], max(counts) // 2
    while k >= smallest:
        if k not in counts:
            out.append(k)
        k //= 2
    return out


def timeseries(ds, regions, steps, levels, renderer, reslice_steps=10):
    """Frames per second of a time series: re-slicing every step against
    re-interpolating one stack (full or decimated) with one gather a step
    (re-slicing is timed over the first ``reslice_steps`` steps)."""
    import lod
    from lod.reuse import FieldGather

    mesh, view = ds.mesh, ds.view
    p = mesh.points
    span = float(np.ptp(p, axis=0).max())
    ts = np.linspace(0.0, 2 * np.pi, steps, endpoint=False)

    def values(t):
        return np.sin(3.0 * p[:, 0] / span * 2 * np.pi + t) * np.cos(2.0 * p[:, 1] / span * 2
                                                                     * np.pi - t) + p[:, 2] / span
    tf = slicer.colour.transfer.default_transfer(mesh).with_range(-1.5, 1.5)
    draw = (lambda st: slicer.render(st, view, tf, renderer=renderer, size=renderer.size)) \
        if renderer is not None else (lambda st: None)
    out = []
    t0 = time.perf_counter()
    for t in ts[:reslice_steps]:
        m = mesh.with_field("f", values(t))
        draw(slicer.slice_mesh(m, view, regions, field="f"))
    dt = time.perf_counter() - t0
    out.append({"method": "re-slice every step", "n_triangles": None,
                "seconds": dt * steps / min(steps, reslice_steps),
                "timed_steps": min(steps, reslice_steps)})
    stack = slicer.slice_mesh(mesh, view, regions)
    prepared = [("re-interpolate the full stack", stack, 0.0)]
    ls = lod.build_levels(stack, levels)
    prepared += [(f"re-interpolate level {lv.reduction:g}", lv.stack,
                  ls.decimation.seconds + lv.seconds) for lv in ls]
    out[0]["n_triangles"] = stack.n_triangles
    for label, st, cost in prepared:
        g = FieldGather(st, mesh)
        t0 = time.perf_counter()
        for t in ts:
            draw(g.stack_for(values(t)))
        out.append({"method": label, "n_triangles": st.n_triangles,
                    "seconds": time.perf_counter() - t0, "prepare_s": cost})
    for r in out:
        r["fps"] = steps / r["seconds"]
        r["steps"] = steps
        r.setdefault("timed_steps", steps)
        r["regions"] = regions
    return out


def fs_options(stack, aggs, reduction=0.75):
    """fast-simplification's ``agg`` and ``lossless``: reach, time, error (pinned outline)."""
    import fast_simplification

    import lod
    rows = []
    for agg in aggs:
        t0 = time.perf_counter()
        ls = lod.build_levels(stack, (reduction,), aggressiveness=agg, records_to=0.95)
        dec = ls.decimation
        rows.append({"option": f"agg {agg:g}", "seconds": time.perf_counter() - t0,
                     "reach": 1 - dec.stop["triangles"] / stack.n_triangles,
                     "n_triangles": ls[0].n_triangles,
                     "rms_error_rel": ls.errors(0)["rms_error_rel"]})
    t0 = time.perf_counter()
    _, tri = fast_simplification.simplify(
        lod.lift(stack.vertices[:, :2], stack.scalars), stack.triangles.astype(np.int32),
        lossless=True, preserve_border=True)
    rows.append({"option": "lossless", "seconds": time.perf_counter() - t0,
                 "reach": 1 - len(tri) / stack.n_triangles, "n_triangles": None,
                 "rms_error_rel": None})
    return rows


def weight_sweep(stack, weights, reductions):
    """Scalar error at equal triangle counts for several lifting weights."""
    import lod
    rows = []
    for w in weights:
        ls = lod.build_levels(stack, list(reductions), weight=w, records_to=0.95)
        dec = ls.decimation
        for i, lv in enumerate(ls):
            e = ls.errors(i)
            rows.append({"weight": w, "reduction": lv.reduction, "n_triangles": lv.n_triangles,
                         "rms_error_rel": e["rms_error_rel"], "max_error_rel": e["max_error_rel"],
                         "max_reach": 1 - dec.stop["triangles"] / max(stack.n_triangles, 1),
                         "decimation_s": dec.seconds})
    return rows


def fs_check(stack, reduction=0.9, weight=None):
    """What fast-simplification itself does to a lifted slice stack (one call):
    surviving vertices it moved and how far (xy extent units), its own folded
    output triangles, and folds once every cluster is put back at an original
    vertex (before our repair)."""
    import fast_simplification

    import lod
    from lod.repair import Cut
    from lod.topology import signed_areas

    w = {} if weight is None else {"weight": weight}
    pts = lod.lift(stack.vertices[:, :2], stack.scalars, **w)
    out_pts, out_tri, _ = fast_simplification.simplify(
        pts, stack.triangles.astype(np.int32), target_reduction=reduction,
        preserve_border=True, return_collapses=True)
    dec = lod.simplify_stack(stack, reduction, max_passes=1, **w)
    cut = Cut(dec.context, np.ones(dec.n_collapses, bool))
    survivors = np.unique(cut.mapped[cut.alive])
    moved = np.linalg.norm(out_pts[:, :2] - pts[survivors, :2], axis=1)
    return {"n_triangles": stack.n_triangles, "reduction": reduction,
            "output_triangles": len(out_tri), "survivors": len(survivors),
            "moved": int(np.count_nonzero(moved > 1e-9)), "max_move": float(moved.max()),
            "folded_fs": int(np.count_nonzero(signed_areas(out_pts[:, :2], out_tri) < 0)),
            "folded_snapped": int(np.count_nonzero(cut.bad))}


# -------------------------------------------------------------------- main
def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.lod_study", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--datasets", default=",".join(DATASETS), help="comma-separated names")
    p.add_argument("--levels", default="0,0.5,0.75,0.9,0.95", help="reductions")
    p.add_argument("--relaxed", type=int, default=32, help="relaxed plane count (default 32)")
    p.add_argument("--max-planes", type=int, default=128,
                   help="cap on the Nyquist plane count (Blunt fin's is 8454)")
    p.add_argument("--min-planes", type=int, default=4,
                   help="fewest planes of the uniform alternative")
    p.add_argument("--outline", type=float, default=1.0,
                   help="outline bound of the simplified-outline levels, in pixels")
    p.add_argument("--size", type=int, default=256, help="image width = height")
    p.add_argument("--repeat", type=int, default=3,
                   help="timed rounds (one frame per stack each, interleaved)")
    p.add_argument("--timing-repeat", type=int, default=2,
                   help="runs per timing of runs and replays (the fastest counts)")
    p.add_argument("--no-reference", action="store_true", help="skip the exact reference")
    p.add_argument("--weights", default="0.3,1,3",
                   help="lifting weights to compare (on the first dataset, relaxed)")
    p.add_argument("--aggs", default="3,5,7,10", help="fast-simplification agg values")
    p.add_argument("--steps", type=int, default=50, help="time steps of the time series")
    p.add_argument("--out", default=str(ROOT / "experiments" / "results" / "lod"))
    p.add_argument("--data-dir", default=None)
    p.add_argument("--quick", action="store_true",
                   help="tiny run: default mesh, 6 and 12 planes, 96 px, 3 levels")
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true",
                   help="replace the 'Levels of detail' section of docs/results.md")
    p.add_argument("--fs-check", action="store_true",
                   help="only report what fast-simplification does to vertex positions "
                        "(default mesh, relaxed spacing) and exit")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    from tqdm import tqdm

    from lod.outline import OutlineBound
    if args.quick:
        args.datasets, args.levels, args.relaxed, args.max_planes = "default", "0,0.5,0.8", 6, 12
        args.size, args.repeat, args.no_reference, args.weights = 96, 1, True, "0.3,1"
        args.aggs, args.steps, args.min_planes, args.timing_repeat = "7", 3, 3, 1
    if args.fs_check:
        ds = dataset_scene("default")
        print(json.dumps(fs_check(slicer.slice_mesh(ds.mesh, ds.view, args.relaxed)), indent=1))
        return 0
    t_start = time.perf_counter()
    os.makedirs(args.out, exist_ok=True)
    weights = [float(x) for x in args.weights.split(",") if x.strip()]
    aggs = [float(x) for x in args.aggs.split(",") if x.strip()]
    names = [d.strip() for d in args.datasets.split(",") if d.strip()]
    notes, machine = [], machine_info()
    renderer, why = get_renderer(args.size)
    if why:
        notes.append(why)
    tasks = []
    for name in names:
        try:
            ds = dataset_scene(name, args.data_dir)
        except slicer.DatasetError as exc:
            notes.append(f"{name}: skipped ({exc})")
            print(f"lod_study: {notes[-1]}", file=sys.stderr)
            continue
        sp = spacings(ds.mesh, ds.view, args.relaxed, args.max_planes)
        counts = [regions for _, regions, _ in sp]
        for label, regions, note in sp:
            if note:
                notes.append(f"{name}: {note}")
            tasks.append((name, ds, label, regions, note,
                          halvings(counts, args.min_planes) if regions == max(counts) else []))
    rows, fewer, stacks, extra = [], [], [], {}
    references = {}
    bar = tqdm(tasks, desc="lod study", unit="run", file=sys.stderr)
    for name, ds, label, regions, note, fewer_counts in bar:
        bar.set_postfix_str(f"{name} {label}")
        if not args.no_reference and name not in references:
            ref = cached_reference(ds.mesh, ds.view, ds.tf, (args.size, args.size),
                                   name=f"lod-{name}")
            references[name] = ref.rgba
            notes.append(f"{name}: exact reference {args.size}x{args.size} in "
                         f"{ref.seconds['total']:.0f} s" + (" (cached)" if ref.meta["cached"]
                                                            else ""))
        outline = OutlineBound.for_image(args.outline, ds.view, (args.size, args.size))
        r, f, s = study_one(name, label, regions, note, ds, args, renderer,
                            references.get(name), outline, fewer_counts)
        rows += r
        fewer += f
        stacks.append(s)
        if not extra:
            stack = slicer.slice_mesh(ds.mesh, ds.view, regions)
            extra["weights"] = weight_sweep(stack, weights, (0.5, 0.75)) if weights else []
            extra["fs_options"] = fs_options(stack, aggs) if aggs else []
            extra["timeseries"] = timeseries(ds, regions, args.steps, (0.75, 0.9), renderer)
            extra["timeseries_dataset"] = f"{name}, {label} planes"
    if renderer is not None:
        renderer.release()
    figures = write_plots(args.out, rows, fewer)
    figures += sorted(f for f in os.listdir(args.out) if f.startswith("strip_"))
    machine["loadavg_end"] = list(os.getloadavg())
    machine["seconds"] = time.perf_counter() - t_start
    with open(os.path.join(args.out, "lod_study.json"), "w") as fh:
        json.dump({"rows": rows, "fewer_planes": fewer, "stacks": stacks, **extra,
                   "notes": notes, "args": vars(args), "machine": machine}, fh, indent=1,
                  default=json_default)
    if rows:
        write_csv(os.path.join(args.out, "lod_study.csv"), rows)
    command = "python -m experiments.lod_study" + (" --quick" if args.quick else "")
    md = markdown(rows, fewer, stacks, extra, notes, command, figures, machine, args)
    with open(os.path.join(args.out, "lod_study.md"), "w") as fh:
        fh.write(md)
    if args.update_docs:
        update_docs(markdown(rows, fewer, stacks, extra, notes, command + " --update-docs",
                             [f"img/{_doc_figure(f)}" for f in figures], machine, args),
                    figures, args.out)
    print(md)
    return 0


def update_docs(markdown_text, figures, out):
    """Copy the figures to docs/img (experiments/results is not versioned) and
    replace the generated part of the section of docs/results.md (the reading
    after :data:`NOTES_MARKER` is kept)."""
    copy_figures(figures, out, RESULTS_MD.parent / "img", _doc_figure)
    update_section(RESULTS_MD, SECTION, markdown_text,
                   raw=[Path(out) / "lod_study.json", Path(out) / "lod_study.csv"])


def _doc_figure(f):
    return f if f.startswith("lod_") else "lod_" + f


if __name__ == "__main__":
    sys.exit(main())
