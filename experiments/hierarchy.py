"""Hierarchical z-regions: slicing time with bricks against flat, side by side.

Per dataset and plane count: the z-region kernel (NumPy) flat (``bricks=0``), with
the default bricks forced (``bricks=256``) and as ``auto`` chooses, alternated in
one process, the fastest of ``--repeat`` runs each; bricks touched and tets
examined; and (``--yagel``) Yagel's sweep at 32 planes against both. Every bricked
stack is checked equal to the flat one (arrays and statistics). The method:
``docs/performance.md`` (Hierarchical z-regions); the table: ``docs/results.md``.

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
        regions = slicer.spacing.make_regions(mesh, view, regions=k)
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


def run(args):
    load0 = os.getloadavg()[0]
    rows = []
    for name in args.datasets:
        rows += run_case(name, args.planes, args.repeat, args.yagel)
    return {"rows": rows, "repeat": args.repeat, "loadavg": [load0, os.getloadavg()[0]],
            "machine": machine_info()}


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
    args = p.parse_args(argv)
    if args.quick:
        args.datasets, args.planes, args.repeat = "default", "1,16", 1
    args.datasets = args.datasets.split(",")
    args.planes = [int(k) for k in args.planes.split(",")]
    return args


def main(argv=None):
    args = parse_args(argv)
    return report(args, argv, "hierarchy", run, markdown, "rows", DOC, SECTION)


if __name__ == "__main__":
    sys.exit(main())
