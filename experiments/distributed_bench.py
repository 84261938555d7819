"""One frame on Dask workers: the speed-up of slabs with 1 and 2 workers, the
bytes of partial images moved, and the compositing share of the frame.

One run, side by side, per case (a dataset at a plane count): the frame
streamed in this process (``slicer.render(..., stream=True)``, one GL
renderer, after a warm-up); then for each worker count a fresh LocalCluster
(one thread per worker), a first frame (cold: each worker imports, makes its
GL context and loads the mesh by its name) and ``--repeat`` warm frames (the
fastest kept). Speed-up = warm frame with 1 worker / with N, and the
single-process frame / with N. Compositing share = the reduction's seconds
(from the last slab's end to the last ``over``'s) / the frame's.
Writes ``experiments/results/distributed_bench.{json,csv}``; ``--update-docs``
replaces the generated part of the distributed section of ``docs/results.md``.

    python -m experiments.distributed_bench            # bluntfin at 4,000 planes, big at 32
    python -m experiments.distributed_bench --quick    # default at 48 planes, 64x64 (the test)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

from experiments._util import ROOT, machine_info, machine_summary, report

RESULTS = ROOT / "experiments" / "results"
DOC = ROOT / "docs" / "results.md"
SECTION = "distributed"
#: (dataset, planes, image size); ``huge`` (10^8 tets) does not fit two workers in
#: 24 GiB, so ``big`` (1.5M tets) stands in for a large mesh at few planes.
FULL = [("bluntfin", 4000, (256, 256)), ("big", 32, (256, 256))]
QUICK = [("default", 48, (64, 64))]


def _frame(mesh, view, tf, regions, size, **kw):
    import slicer
    return slicer.render(mesh, view, tf, regions=regions, size=size, renderer="gl", **kw)


def run_case(dataset, planes, size, workers, repeat):
    import slicer
    from slicer.distributed import cluster, render_distributed
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts(dataset, regions=planes)
    _frame(mesh, view, tf, regions, size, stream=True)            # warm-up
    here = []
    for _ in range(repeat):
        t = time.perf_counter()
        r = _frame(mesh, view, tf, regions, size, stream=True)
        here.append(time.perf_counter() - t)
    rows = [{"dataset": dataset, "planes": planes, "size": f"{size[0]}x{size[1]}",
             "workers": "here", "slabs": 1, "frame_s": min(here), "cold_s": None,
             "start_s": None, "triangles": int(r.n_triangles), "bytes_moved": 0,
             "bytes_to_client": 0, "composite_s": 0.0, "composite_share": 0.0,
             "load_s": 0.0, "slice_s": r.seconds["slice"], "draw_s": r.seconds["draw"],
             "loadavg": os.getloadavg()[0]}]
    for w in workers:
        t = time.perf_counter()
        with cluster("local", w) as client:
            start = time.perf_counter() - t

            def frame():
                return render_distributed(mesh, view, tf, regions, scheduler=client,
                                          size=size, renderer="gl",
                                          source=_source(mesh, scene))
            t = time.perf_counter()
            cold = frame()
            cold_s = time.perf_counter() - t
            best = None
            for _ in range(repeat):
                t = time.perf_counter()
                res = frame()
                dt = time.perf_counter() - t
                if best is None or dt < best[0]:
                    best = dt, res
        dt, res = best
        s = res.seconds
        rows.append({"dataset": dataset, "planes": planes, "size": f"{size[0]}x{size[1]}",
                     "workers": w, "slabs": len(res.meta["slabs"]), "frame_s": dt,
                     "cold_s": cold_s, "start_s": start, "triangles": int(res.n_triangles),
                     "bytes_moved": res.meta["bytes_moved"],
                     "bytes_to_client": res.meta["bytes_to_client"],
                     "composite_s": s["composite"], "composite_share": s["composite"] / dt,
                     "load_s": cold.seconds["load"], "slice_s": s["slice"],
                     "draw_s": s["draw"], "loadavg": os.getloadavg()[0]})
        print(f"distributed_bench: {dataset} {planes} planes, {w} worker(s): "
              f"{dt:.2f} s", file=sys.stderr)
    one = next((r["frame_s"] for r in rows if r["workers"] == 1), None)
    for r in rows:
        r["speedup_vs_1"] = one / r["frame_s"] if one else None
        r["speedup_vs_here"] = rows[0]["frame_s"] / r["frame_s"]
    return rows


def _source(mesh, scene):
    from slicer.distributed import mesh_source
    return mesh_source(mesh, scene)


def run(args):
    load0 = os.getloadavg()[0]
    rows = []
    for dataset, planes, size in args.cases:
        rows += run_case(dataset, planes, size, args.workers, args.repeat)
    return {"cases": [list(c[:2]) + [f"{c[2][0]}x{c[2][1]}"] for c in args.cases],
            "workers": args.workers, "repeat": args.repeat, "rows": rows,
            "loadavg": [load0, os.getloadavg()[0]], "machine": machine_info()}


def markdown(res, command) -> str:
    m = res["machine"]
    L = [f"Command: `{command}`. GL on every worker; one slab per worker; the fastest of "
         f"{res['repeat']} warm frame(s). Machine: {machine_summary(m)}, shared with other "
         f"jobs: load average {res['loadavg'][0]:.1f} at the start, {res['loadavg'][1]:.1f} "
         "at the end. No machine with more cores was available: 16 workers are not measured.",
         "", "| dataset | planes | image | run | slabs | frame s | speed-up vs 1 worker | "
         "vs this process | cold frame s | load s | slice s | draw s | composite s (share) | "
         "bytes moved | to client |", "|" + "---|" * 15]
    for r in res["rows"]:
        run_name = "this process, streamed" if r["workers"] == "here" else \
            f"{r['workers']} worker(s)"
        sp1 = "–" if r["speedup_vs_1"] is None or r["workers"] == "here" \
            else f"{r['speedup_vs_1']:.2f}"
        cold = "–" if r["cold_s"] is None else f"{r['cold_s']:.2f}"
        L.append(f"| {r['dataset']} | {r['planes']:,} | {r['size']} | {run_name} | {r['slabs']} "
                 f"| {r['frame_s']:.2f} | {sp1} | {r['speedup_vs_here']:.2f} | {cold} | "
                 f"{r['load_s']:.2f} | {r['slice_s']:.2f} | {r['draw_s']:.2f} | "
                 f"{r['composite_s']:.3f} ({100 * r['composite_share']:.1f} %) | "
                 f"{r['bytes_moved']:,} | {r['bytes_to_client']:,} |")
    L += ["", "slice, draw: the slowest slab's (each worker also plans the whole frame: one "
          "pass over every tet, counted in slice); load: the cold frame's (later frames reuse "
          "the worker's mesh); bytes moved: partial images sent between workers for `over`.",
          ""]
    return "\n".join(L)


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.distributed_bench",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="default at 48 planes, 1 worker")
    p.add_argument("--workers", default=None, help="comma-separated counts (default 1,2)")
    p.add_argument("--repeat", type=int, default=None, help="warm frames (default 2)")
    p.add_argument("--only", default=None, help="comma-separated datasets of the full cases")
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true",
                   help="write the table into docs/results.md (the distributed section)")
    p.add_argument("--from-json", action="store_true",
                   help="only write the Markdown (and --update-docs) from the saved JSON")
    args = p.parse_args(argv)
    args.cases = QUICK if args.quick else [c for c in FULL if args.only is None
                                           or c[0] in args.only.split(",")]
    args.workers = [int(w) for w in (args.workers or ("1" if args.quick else "1,2")).split(",")]
    args.repeat = args.repeat or (1 if args.quick else 2)
    return args


def main(argv=None):
    args = parse_args(argv)
    return report(args, argv, "distributed_bench", run, markdown, "rows", DOC, SECTION)


if __name__ == "__main__":
    sys.exit(main())
