"""Hierarchical z-regions: slicing time with bricks against flat, side by side.

Per dataset and plane count: the z-region kernel (NumPy) flat (``bricks=0``), with
the default bricks forced (``bricks=256``) and as ``auto`` chooses, alternated in
one process, the fastest of ``--repeat`` runs each; bricks touched and tets
examined; and (``--yagel``) Yagel's sweep at 32 planes against both. Every bricked
stack is checked equal to the flat one (arrays and statistics). Then (``--stream``,
default on) a streamed Nyquist frame sliced window by window, and one slab of a
distributed frame of 4 as its worker makes it, flat against bricked (planning and
slicing seconds; the windows' slices and the slab's image checked equal). The
method and the goals: ``docs/performance.md`` (Hierarchical z-regions); the
tables: ``docs/results.md``.

    python -m experiments.hierarchy                  # bluntfin and big, 1 .. 1000 planes
    python -m experiments.hierarchy --quick          # the embedded mesh (the test)
    python -m experiments.hierarchy --update-docs    # ... and its section of results.md
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
from pathlib import Path

import numpy as np

import slicer
from experiments._util import ROOT, machine_info, machine_summary, report
from slicer.slicing import slice_mesh

RESULTS = ROOT / "experiments" / "results"
DOC = ROOT / "docs" / "results.md"
SECTION = "## Hierarchical z-regions"
PLANES = (1, 4, 16, 32, 128, 1000)
RUNS = (("flat", 0), ("bricks", 256), ("auto", "auto"))
_ARRAYS = ("vertices", "scalars", "edge_ids", "weights", "triangles", "vertex_offsets",
           "triangle_offsets")


def _same(a, b):
    return a.stats == b.stats and all(np.array_equal(getattr(a, f), getattr(b, f))
                                      for f in _ARRAYS)


def _best(fn, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        out = None
        gc.collect()
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def run_case(name, planes, repeat, yagel):
    mesh = slicer.load_mesh(name)
    scene = slicer.datasets.load_scene(name) if name != "default" else None
    view = scene.make_view(mesh) if scene is not None else slicer.View.default(mesh)
    t = time.perf_counter()
    bricks = mesh.bricks()
    build_s = time.perf_counter() - t
    mesh.edge_table
    slice_mesh(mesh, view, 4, bricks=0)          # kernel mesh and caches, untimed
    rows = []
    for k in planes:
        regions = slicer.planes.spacing.make_regions(mesh, view, regions=k)
        load = os.getloadavg()[0]
        sec, stacks = {}, {}
        for _ in range(repeat):                  # alternated: the same load for each
            for label, b in RUNS:
                s, st = _best(lambda: slice_mesh(mesh, view, regions, bricks=b), 1)
                sec[label] = min(sec.get(label, s), s)
                stacks[label] = st
        info = stacks["bricks"].meta["bricks"]
        row = {"dataset": name, "tets": mesh.n_tets, "bricks": bricks.count,
               "tets_per_brick": bricks.tets_per_brick, "build_s": build_s, "planes": k,
               "flat_s": sec["flat"], "bricked_s": sec["bricks"], "auto_s": sec["auto"],
               "ratio": sec["bricks"] / sec["flat"], "auto_ratio": sec["auto"] / sec["flat"],
               "touched": info["touched"], "touched_frac": info["touched"] / bricks.count,
               "tets_examined": info["tets_examined"],
               "examined_frac": info["tets_examined"] / mesh.n_tets,
               "cut_frac": 1 - stacks["flat"].stats.missed_tets / mesh.n_tets,
               "equal": all(_same(stacks["flat"], stacks[x]) for x in ("bricks", "auto")),
               "loadavg": [load, os.getloadavg()[0]]}
        if yagel and k == 32:
            row["yagel_s"], _ = _best(lambda: slice_mesh(mesh, view, regions, method="yagel"),
                                      1)
        rows.append(row)
        print(row, file=sys.stderr)
    return rows


def _stream_once(mesh, view, regions, w, bricks):
    """Plan and slice every window of a streamed frame (no drawing): seconds, the
    whole stack's stats and a digest of the windows' slices."""
    from slicer.renderers import stream
    from slicer.slicing import bricks_setting
    gc.collect()
    t0 = time.perf_counter()
    with bricks_setting(bricks):
        plan = stream.plan_stream(mesh, view, regions, window_planes=w)
    t1 = time.perf_counter()
    tally = stream._Tally(plan) if plan.bricks is not None else None
    cut = examined = 0
    digest = []
    for k0, k1, _, st in stream.windows(plan, tally):
        cut += st.stats.cut_pairs
        examined += st.stats.examined_pairs
        digest.append((k0, int(st.n_triangles), float(np.sum(st.vertices[:, :2])),
                       int(np.sum(st.edge_ids, dtype=np.int64))))
    if tally is not None:
        tally.finish()
    t2 = time.perf_counter()
    stats = stream.stack_stats(plan, cut, examined, tally)
    return {"plan_s": t1 - t0, "slice_s": t2 - t1, "windows": plan.n_windows,
            "stats": stats, "digest": digest, "bricked": plan.bricks is not None}


def _slab_once(mesh, view, tf, regions, bricks):
    """One slab (the second of 4) of a distributed frame, as its worker renders it
    (the software compositor at 16 x 16: the drawing is not what is compared)."""
    from slicer.distributed.slabs import plane_costs, split_slabs
    from slicer.distributed.tasks import slab_task
    slabs = split_slabs(plane_costs(mesh, view, regions, 0, regions.num_regions), 4)
    spec = {"slab": slabs[1], "index": 1, "view": view, "tf": tf, "regions": regions,
            "field": None, "clip": None, "method": "zregion", "backend": "numpy",
            "budget": None, "renderer": "software", "size": (16, 16),
            "opacity_model": "exponential", "corrected_lut": False, "bricks": bricks}
    gc.collect()
    t = time.perf_counter()
    out = slab_task(spec, mesh)
    return time.perf_counter() - t, out["slabs"][0], out["rgba"], slabs[1]


def run_stream(name, repeat, planes):
    """A streamed frame and one distributed slab, flat against bricked."""
    mesh = slicer.load_mesh(name)
    scene = slicer.datasets.load_scene(name)
    _, mesh, view, tf, _ = slicer.pipeline.front.resolve_parts(mesh, view=scene.make_view(mesh))
    regions = slicer.planes.spacing.make_regions(mesh, view, regions=planes)
    n = regions.num_regions
    w = max(1, -(-n // 76))                 # about the 76 windows of a budgeted frame
    rows = []
    res = {}
    for _ in range(repeat):
        for label, b in (("flat", 0), ("bricked", 256)):
            r = _stream_once(mesh, view, regions, w, b)
            old = res.get(label)
            if old is None or r["plan_s"] + r["slice_s"] < old["plan_s"] + old["slice_s"]:
                res[label] = r
    f, b = res["flat"], res["bricked"]
    rows.append({"dataset": name, "case": "streamed", "tets": mesh.n_tets, "planes": n,
                 "windows": f["windows"], "flat_plan_s": f["plan_s"],
                 "flat_slice_s": f["slice_s"], "bricked_plan_s": b["plan_s"],
                 "bricked_slice_s": b["slice_s"],
                 "ratio": (b["plan_s"] + b["slice_s"]) / (f["plan_s"] + f["slice_s"]),
                 "equal": b["bricked"] and f["stats"] == b["stats"]
                 and f["digest"] == b["digest"], "loadavg": os.getloadavg()[0]})
    print(rows[-1], file=sys.stderr)
    slab = {}
    for _ in range(repeat):
        for label, bb in (("flat", 0), ("bricked", 256)):
            sec, info, rgba, planes = _slab_once(mesh, view, tf, regions, bb)
            if label not in slab or info["slice"] < slab[label][1]["slice"]:
                slab[label] = (sec, info, rgba, planes)
    (fs, fi, fr, planes), (bs, bi, br, _) = slab["flat"], slab["bricked"]
    rows.append({"dataset": name, "case": "slab", "tets": mesh.n_tets, "planes": n,
                 "slab": list(planes), "flat_slice_s": fi["slice"], "flat_s": fs,
                 "bricked_slice_s": bi["slice"], "bricked_s": bs,
                 "ratio": bi["slice"] / fi["slice"],
                 "equal": bool(np.array_equal(fr, br)), "loadavg": os.getloadavg()[0]})
    print(rows[-1], file=sys.stderr)
    return rows


def run(args):
    load0 = os.getloadavg()
    rows = []
    for name in args.datasets:
        rows += run_case(name, args.planes, args.repeat, args.yagel)
    streamed = []
    if args.stream:
        for name in args.stream_datasets:
            streamed += run_stream(name, args.stream_repeat, args.stream_planes)
    return {"rows": rows, "streamed": streamed, "repeat": args.repeat,
            "loadavg": [load0[0], os.getloadavg()[0]], "load": list(load0),
            "machine": machine_info(), "skipped": args.skipped}


def markdown(res, command) -> str:
    m = res["machine"]
    L = [SECTION, "",
         f"Command: `{command}`. The z-region kernel (NumPy), the registered view; the "
         f"fastest of {res['repeat']} runs, flat / bricks of 256 / auto alternated. Machine: "
         f"{machine_summary(m)}, shared with other developers: load average "
         f"{res['loadavg'][0]:.1f} at the start, {res['loadavg'][1]:.1f} at the end (on 2 "
         "cores: absolute times are inflated, the ratios were measured side by side). "
         "Every bricked stack equals the flat one (arrays and statistics): column *equal*.",
         "", "| dataset | tets | planes | flat s | bricks s | ratio | auto s | auto ratio | "
         "bricks touched | tets examined | tets cut | Yagel s (32) | equal | load |",
         "|" + "---|" * 14]
    for r in res["rows"]:
        y = f"{r['yagel_s']:.2f}" if "yagel_s" in r else "–"
        L.append(f"| {r['dataset']} | {r['tets']:,} | {r['planes']:,} | {r['flat_s']:.3f} | "
                 f"{r['bricked_s']:.3f} | {r['ratio']:.2f} | {r['auto_s']:.3f} | "
                 f"{r['auto_ratio']:.2f} | {r['touched']:,} / {r['bricks']:,} "
                 f"({100 * r['touched_frac']:.0f} %) | {100 * r['examined_frac']:.0f} % | "
                 f"{100 * r['cut_frac']:.0f} % | {y} | {'yes' if r['equal'] else 'NO'} | "
                 f"{r['loadavg'][0]:.1f} |")
    L += ["", "tets examined: the tets of the opened bricks (ranked one by one); tets cut: "
          "those some plane cuts (the floor for any culling).", ""]
    if res.get("streamed"):
        L += ["Streamed and distributed (the registered view, uniform planes): a streamed "
              "frame planned and sliced window by window (no drawing; the same windows, "
              "about 76, flat and bricked), and the second slab of 4 as its worker plans "
              "and slices it (its drawing, by the software compositor at 16 x 16, not "
              "counted). *equal*: the windows' slices and the whole stack's statistics, or "
              "the slab's image, bit for bit. One run each.", "",
              "| dataset | case | planes | windows / slab | flat plan s | flat s | "
              "bricked plan s | bricked s | ratio | equal |", "|" + "---|" * 10]
        for r in res["streamed"]:
            if r["case"] == "streamed":
                ft, bt = r["flat_plan_s"] + r["flat_slice_s"], \
                    r["bricked_plan_s"] + r["bricked_slice_s"]
                fp, bp = f"{r['flat_plan_s']:.3f}", f"{r['bricked_plan_s']:.3f}"
                what = f"{r['windows']} windows"
            else:
                ft, bt = r["flat_slice_s"], r["bricked_slice_s"]
                fp = bp = "–"
                what = f"planes {r['slab'][0]}–{r['slab'][1]}"
            L.append(f"| {r['dataset']} | {r['case']} | {r['planes']:,} | {what} | "
                     f"{fp} | {ft:.3f} | {bp} | {bt:.3f} | {r['ratio']:.2f} | "
                     f"{'yes' if r['equal'] else 'NO'} |")
        L.append("")
    return "\n".join(L)


def goals(res) -> list:
    """``(goal, measured, met)`` rows of the targets set for the hierarchy on this
    machine (None: not measured by this run)."""
    rows = res["rows"]
    big = [r for r in rows if r["tets"] >= 1_000_000]
    out = []
    at4 = [r for r in big if r["planes"] == 4]
    if at4:
        worst = max(at4, key=lambda r: r["ratio"])
        out.append(("4 planes, >= 1M tets: <= 0.35x flat, <= 35 % of tets examined",
                    f"{worst['dataset']}: {worst['ratio']:.2f}x (auto {worst['auto_ratio']:.2f}x), "
                    f"{100 * worst['examined_frac']:.0f} % examined",
                    worst["ratio"] <= 0.35 and worst["examined_frac"] <= 0.35))
    else:
        out.append(("4 planes, >= 1M tets: <= 0.35x flat, <= 35 % of tets examined",
                    "not measured", None))
    many = [r for r in rows if r["planes"] >= 32]
    if many:
        wa = max(many, key=lambda r: r["auto_ratio"])
        wb = max(many, key=lambda r: r["ratio"])
        out.append((">= 32 planes: never more than 10 % slower than flat",
                    f"auto at worst {wa['auto_ratio']:.2f}x ({wa['dataset']}, "
                    f"{wa['planes']} planes); bricks forced at worst {wb['ratio']:.2f}x "
                    f"({wb['dataset']}, {wb['planes']} planes)", wa["auto_ratio"] <= 1.10))
    y = [r for r in big if "yagel_s" in r]
    if y:
        r = y[0]
        best = min(r["bricked_s"], r["auto_s"], r["flat_s"])
        out.append(("Yagel / z-region at 32 planes >= 4x on big",
                    f"{r['yagel_s'] / best:.2f}x ({r['dataset']}; flat "
                    f"{r['yagel_s'] / r['flat_s']:.2f}x)", r["yagel_s"] / best >= 4))
    else:
        out.append(("Yagel / z-region at 32 planes >= 4x on big", "not measured", None))
    for name in ("huge at 32 regions: <= 5 s slicing", "viewer: big >= 10 fps with >= 8 "
                 "planes, Blunt fin >= 15 fps with >= 16 planes, huge >= 2 fps"):
        out.append((name, "not measured in this run", None))
    return out


def performance_md(res, command) -> str:
    """The section of ``docs/performance.md``: the method and the goals."""
    L = [SECTION, "",
         "The paper's \"hierarchical z-region paradigm\" as two levels "
         "(`slicer.model.bricks`, `slicer.slicing.bricked`). Once per mesh, tets are ordered "
         "by the Morton code of their centroids and cut into bricks of 256 tets, each "
         "with its world box; the mesh itself is not reordered. Per view, each brick's "
         "box gives its depth range in O(bricks); only the bricks whose range (widened "
         "by the plane-snap tolerance) meets a plane are opened, and their tets alone "
         "are projected, ranked and sliced by the flat kernel. The stack is the flat "
         "one bit for bit; `auto` (the default) slices flat below 50,000 tets or when "
         "the opened bricks hold more than a quarter of the tets.", "",
         "The same bricks serve every walk of the mesh: a streamed frame is planned from "
         "the bricks' depth ranges (an upper bound of each plane's cut pairs, so windows "
         "stay within the memory budget) and each window opens only the bricks whose "
         "z-regions meet it, with no pass over every tet; a distributed slab's worker "
         "opens only the bricks that meet its slab; quality pilots and time steps slice "
         "through the same setting (the steps of one geometry share the bricks); the "
         "exact reference, in a parallel view, leaves closed the bricks whose box misses "
         "the image's rays or the clip range.", "",
         f"Measured with `{command}` (tables: [results.md](results.md#hierarchical-z-regions)).",
         "", "| goal (2-core machine, llvmpipe) | measured | met |", "|---|---|---|"]
    for g, m, ok in goals(res):
        L.append(f"| {g} | {m} | {'–' if ok is None else ('yes' if ok else 'no')} |")
    L += ["", "Where the few-plane goal is missed: the opened bricks' tets are gathered "
          "from a mesh kept in its own order (random access: `np.take` is half of a "
          "4-plane bricked frame's profile on big), and every point is still projected, "
          "while the flat kernel at a few planes is one sequential pass over arrays it "
          "already holds; a mesh laid out in brick order (the bricked store, "
          "`docs/store.md`) makes the opened bricks contiguous ranges instead. At many "
          "planes `auto` slices flat (its touched bricks hold more than a quarter of the "
          "tets, decided from the bricks' sizes before any tet is gathered), so its "
          "ratio there is 1 up to an O(bricks) test: differences beyond that are the "
          "load's noise on this shared machine (the alternated runs of one row moved by "
          "tens of percent). Streamed frames and distributed slabs plan from the bricks "
          "in a fraction of the flat plan's time, but their seconds are the kernel's "
          "slicing, the same either way."]
    if res.get("skipped"):
        L += ["", f"Not in this run: {res['skipped']}."]
    L.append("")
    return "\n".join(L)


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.hierarchy",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the embedded mesh, 1 and 16 planes")
    p.add_argument("--datasets", default="bluntfin,big")
    p.add_argument("--planes", default=",".join(map(str, PLANES)))
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--yagel", action="store_true", help="Yagel's sweep at 32 planes too")
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--update-docs", action="store_true",
                   help="write the table into docs/results.md")
    p.add_argument("--from-json", action="store_true",
                   help="only write the Markdown (and --update-docs) from the saved JSON")
    p.add_argument("--no-stream", dest="stream", action="store_false",
                   help="skip the streamed frame and the distributed slab")
    p.add_argument("--stream-datasets", default="bluntfin,big")
    p.add_argument("--stream-planes", type=int, default=1000)
    p.add_argument("--stream-repeat", type=int, default=1)
    p.add_argument("--skipped", default="",
                   help="what the run leaves out, said in the docs (e.g. huge: too slow here)")
    p.add_argument("--allow-loaded", action="store_true",
                   help="write the docs even on a loaded machine (marked as such)")
    args = p.parse_args(argv)
    if args.quick:
        args.datasets, args.planes, args.repeat = "default", "1,16", 1
        args.stream = False
    args.datasets = args.datasets.split(",")
    args.stream_datasets = args.stream_datasets.split(",")
    args.planes = [int(k) for k in args.planes.split(",")]
    return args


PERF_DOC = ROOT / "docs" / "performance.md"


def main(argv=None):
    args = parse_args(argv)
    code = report(args, argv, "hierarchy", run, markdown, "rows", DOC, SECTION)
    if args.update_docs and not args.quick:
        import json
        from experiments._util import update_section
        res = json.loads((args.out / "hierarchy.json").read_text())
        update_section(PERF_DOC, SECTION, performance_md(res, res["command"]),
                       load=res.get("load"))
    return code


if __name__ == "__main__":
    sys.exit(main())
