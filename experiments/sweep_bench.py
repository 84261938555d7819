"""Sweeps on Dask: the speed-up of a 24-combination sweep with 1 and 2 workers,
and the cost of a task against a bare render of the same scene.

One run, side by side: the bare renders (``slicer.render`` of each
combination's scene in this process, one GL renderer, after a warm-up); the
sweep in this process (``workers=0``); then for each worker count a fresh
LocalCluster (its start-up timed), a first sweep on it (cold: each worker
imports, makes its GL context, loads the mesh) and a second one into a new
folder (warm). Rounds are interleaved and the fastest of ``--repeat`` is kept.
Speed-up = warm time with 1 worker / warm time with N; efficiency = speed-up / N.
Writes ``experiments/results/sweep_bench.{json,csv}``; ``--update-docs`` replaces
the generated part of the sweep section of ``docs/performance.md``.

    python -m experiments.sweep_bench                # 24 combinations at 256x256, minutes
    python -m experiments.sweep_bench --quick        # 6 combinations at 48x48 (the test)
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from experiments._util import ROOT, machine_info, machine_summary, report

RESULTS = ROOT / "experiments" / "results"
DOC = ROOT / "docs" / "performance.md"
SECTION = "sweep"
FULL = ["view.azimuth=0:330:30", "slicing.regions=64,128"]        # 12 x 2 = 24
QUICK = ["view.azimuth=0,120,240", "slicing.regions=8,16"]        # 3 x 2 = 6


def bare_seconds(spec):
    """Seconds of ``slicer.render`` of every combination's scene in this process
    (one GL renderer, after one warm-up render): the work a task wraps."""
    import slicer
    from slicer.pipeline.scene import Scene
    from slicer.sweep.tasks import thread_renderer
    scenes = [Scene.from_dict(c.scene) for c in spec.combinations]
    slicer.render(scenes[0], renderer=thread_renderer(scenes[0].image_size))
    total = 0.0
    for s in scenes:
        t = time.perf_counter()
        slicer.render(s, renderer=thread_renderer(s.image_size))
        total += time.perf_counter() - t
    return total


def _forgotten(client, timeout=30.0):
    """Wait until the scheduler holds no task of an earlier sweep (the same keys
    would otherwise be answered from its memory)."""
    end = time.monotonic() + timeout
    while client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)):
        if time.monotonic() > end:
            raise SystemExit("sweep_bench: the scheduler still holds the last sweep's tasks")
        time.sleep(0.05)


def timed_sweep(spec, root, **kw):
    from slicer.sweep.sweep import run_sweep
    if kw.get("client") is not None:
        _forgotten(kw["client"])
    out = Path(tempfile.mkdtemp(prefix="sweep-", dir=root))
    res = run_sweep(spec, out, progress=False, **kw)
    dt = res["seconds"]["tasks"]    # the table and the contact sheet are timed apart
    if res["done"] != len(spec.combinations):
        raise SystemExit(f"sweep_bench: {res['failed']} tasks failed: "
                         f"{next(r['error'] for r in res['rows'] if r['error'])}")
    tasks = sorted(r["seconds_task"] for r in res["rows"])
    return dt, tasks[len(tasks) // 2], res["seconds"]["table"] + res["seconds"]["contact_sheet"]


def run(args):
    from slicer.sweep.runner import connect
    from slicer.sweep.spec import build_sweep
    spec = build_sweep(args.dataset, args.vary + [f"image.size={args.size}"])
    n = len(spec.combinations)
    root = Path(tempfile.mkdtemp(prefix="sweep-bench-"))
    load0 = os.getloadavg()[0]
    rounds = []
    try:
        timed_sweep(spec, root, workers=0)      # warm-up: imports, GL context, mesh
        for r in range(args.repeat):
            row = {"round": r, "loadavg": os.getloadavg()[0], "bare_s": bare_seconds(spec)}
            row["in_process_s"], row["in_process_task_s"], row["outputs_s"] = timed_sweep(
                spec, root, workers=0)
            for w in args.workers:
                t = time.perf_counter()
                with connect("local", w, n) as client:
                    row[f"start_{w}_s"] = time.perf_counter() - t
                    row[f"cold_{w}_s"] = timed_sweep(spec, root, client=client)[0]
                    row[f"warm_{w}_s"], row[f"warm_{w}_task_s"], _ = timed_sweep(
                        spec, root, client=client)
            rounds.append(row)
            print(f"sweep_bench: round {r}: " + ", ".join(
                f"{k} {v:.2f}" for k, v in row.items() if k != "round"), file=sys.stderr)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    med = {k: statistics.median(r[k] for r in rounds) for k in rounds[0] if k != "round"}
    w0 = args.workers[0]
    per = []
    for w in args.workers:
        # ratios within a round (the same load), then their median over the rounds
        speed = sorted(r[f"warm_{w0}_s"] * w0 / r[f"warm_{w}_s"] for r in rounds)
        per.append({"workers": w, "start_s": med[f"start_{w}_s"], "cold_s": med[f"cold_{w}_s"],
                    "warm_s": med[f"warm_{w}_s"], "speedup": statistics.median(speed),
                    "speedup_min": speed[0], "speedup_max": speed[-1],
                    "efficiency": statistics.median(speed) / w,
                    "task_median_s": med[f"warm_{w}_task_s"],
                    "per_task_s": med[f"warm_{w}_s"] * w / n})
    over = sorted(r["in_process_s"] / n - r["bare_s"] / n for r in rounds)
    return {"combinations": n, "vary": args.vary, "size": args.size, "dataset": args.dataset,
            "repeat": args.repeat, "rounds": rounds, "median": med, "per_workers": per,
            "bare_per_task_s": med["bare_s"] / n,
            "in_process_per_task_s": med["in_process_s"] / n,
            "in_process_overhead_s": statistics.median(over),
            "loadavg": [load0, os.getloadavg()[0]], "machine": machine_info()}


def markdown(res, command) -> str:
    n = res["combinations"]
    m = res["machine"]
    med = res["median"]
    bare = res["bare_per_task_s"]
    loads = ", ".join(f"{r['loadavg']:.1f}" for r in res["rounds"])
    L = [f"Command: `{command}`. {n} combinations of `{res['dataset']}` "
         f"({', '.join(f'`{v}`' for v in res['vary'])}) at {res['size']}; medians of "
         f"{res['repeat']} interleaved rounds, speed-ups taken within a round. Machine: "
         f"{machine_summary(m)}, shared with other jobs: load average at the start of each "
         f"round {loads}, {res['loadavg'][1]:.1f} at the end.", "",
         "| run | start-up s | sweep s (cold) | sweep s (warm) | speed-up (range) | "
         "efficiency | per task s | median task s |",
         "|---|---|---|---|---|---|---|---|",
         f"| bare `slicer.render`, this process | – | – | {med['bare_s']:.2f} | – | – "
         f"| {bare:.3f} | – |",
         f"| sweep, `--workers 0` | – | – | {med['in_process_s']:.2f} | – | – | "
         f"{res['in_process_per_task_s']:.3f} | {med['in_process_task_s']:.3f} |"]
    for p in res["per_workers"]:
        L.append(f"| sweep, LocalCluster, {p['workers']} worker(s) | {p['start_s']:.2f} | "
                 f"{p['cold_s']:.2f} | {p['warm_s']:.2f} | {p['speedup']:.2f} "
                 f"({p['speedup_min']:.2f}–{p['speedup_max']:.2f}) | {p['efficiency']:.2f} | "
                 f"{p['per_task_s']:.3f} | {p['task_median_s']:.3f} |")
    one = next((p for p in res["per_workers"] if p["workers"] == 1), None)
    L += ["", "Sweep times are the time to run the tasks (a cluster's start-up is its own "
          f"column); the table and contact sheet take {med['outputs_s']:.2f} s more per "
          "sweep. Per task (sweep time × workers / combinations) against the bare render: "
          f"{res['in_process_overhead_s']:+.3f} s in this process (PNG encoding, writing "
          "the PNG, scene and record)"
          + (f", {one['per_task_s'] - bare:+.3f} s on one Dask worker (the same, plus "
             "scheduling and sending the PNG back)" if one else "") + ".", ""]
    return "\n".join(L)


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.sweep_bench",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="6 combinations at 48x48, 1 worker")
    p.add_argument("--dataset", default="default")
    p.add_argument("--size", default=None, help="image size (default 256x256)")
    p.add_argument("--workers", default=None, help="comma-separated counts (default 1,2)")
    p.add_argument("--repeat", type=int, default=None, help="rounds (default 2)")
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true",
                   help="write the table into docs/performance.md (the sweep section)")
    p.add_argument("--from-json", action="store_true",
                   help="only write the Markdown (and --update-docs) from the saved JSON")
    args = p.parse_args(argv)
    args.vary = QUICK if args.quick else FULL
    args.size = args.size or ("48x48" if args.quick else "256x256")
    args.workers = [int(w) for w in (args.workers or ("1" if args.quick else "1,2")).split(",")]
    args.repeat = args.repeat or (1 if args.quick else 2)
    return args


def main(argv=None):
    args = parse_args(argv)
    return report(args, argv, "sweep_bench", run, markdown, "per_workers", DOC, SECTION)


if __name__ == "__main__":
    sys.exit(main())
