"""Hierarchical z-regions on the GPU: GPU-sliced frames with bricks against flat.

Per dataset and plane count, one OpenGL renderer slices in its geometry shader
(``slicing="gpu"``, :mod:`slicer.renderers.gpu_slicing`) the registered view
flat (``bricks=0``), with the default bricks (256 tets) as exact pairs (the CPU
ranks only the touched bricks' tets), with brick ranges (``draw_ranges``: no
per-tet work on the CPU, whole runs of touched bricks drawn against each plane)
and as ``auto`` chooses; alternated in one process, the fastest of ``--repeat``
frames each (plan, draw and read-back). Every bricked image is checked equal to
the flat one bit for bit (column *equal*); bricks touched, tets examined and the
tet-plane pairs drawn are recorded. Writes ``experiments/results/hierarchy_gpu.json``
and ``.csv`` (no docs section).

    python -m experiments.hierarchy_gpu --allow-loaded           # bluntfin and big
    python -m experiments.hierarchy_gpu --quick                  # the embedded mesh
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

RESULTS = ROOT / "experiments" / "results"
PLANES = (1, 4, 16, 32, 128)
#: (label, bricks, draw_ranges)
RUNS = (("flat", 0, False), ("exact", 256, False), ("ranges", 256, True),
        ("auto", "auto", False))


def run_case(name, planes, repeat, size):
    from slicer.pipeline.frame import resolve
    from slicer.renderers.gl import Renderer
    mesh = slicer.load_mesh(name)
    if name == "default":
        frame = resolve(mesh)
    else:
        frame = resolve(slicer.datasets.load_scene(name), mesh=mesh)
    view, tf = frame.view, frame.tf
    t = time.perf_counter()
    bricks = mesh.bricks()
    build_s = time.perf_counter() - t
    r = Renderer(size)
    gpu = r.gpu_slicer()
    r.render(mesh, view, tf, 4, slicing="gpu", bricks=0)      # upload and compile, untimed
    rows = []
    for k in planes:
        regions = slicer.planes.spacing.make_regions(mesh, view, regions=k)
        load = os.getloadavg()[0]
        best, out = {}, {}
        for _ in range(repeat):                 # alternated: the same load for each
            for label, b, ranges in RUNS:
                gpu.draw_ranges = ranges
                gc.collect()
                t = time.perf_counter()
                res = r.render(mesh, view, tf, regions, slicing="gpu", bricks=b)
                s = time.perf_counter() - t
                if s < best.get(label, float("inf")):
                    best[label], out[label] = s, res
        gpu.draw_ranges = False
        flat = out["flat"]
        info = out["exact"].meta["bricks"]
        row = {"dataset": name, "tets": mesh.n_tets, "bricks": bricks.count,
               "build_s": build_s, "planes": k, "size": list(size)}
        for label, _, _ in RUNS:
            row[f"{label}_s"] = best[label]
            row[f"{label}_plan_s"] = out[label].seconds["slice"]
            row[f"{label}_pairs"] = int(out[label].meta["n_pairs"])
        row.update(exact_ratio=best["exact"] / best["flat"],
                   ranges_ratio=best["ranges"] / best["flat"],
                   auto_ratio=best["auto"] / best["flat"],
                   touched=info["touched"], examined_frac=info["tets_examined"] / mesh.n_tets,
                   auto_bricked=out["auto"].meta["bricks"]["tets_examined"] < mesh.n_tets,
                   equal=all(np.array_equal(flat.rgba, out[x].rgba)
                             for x in ("exact", "ranges", "auto")),
                   triangles=int(flat.n_triangles), loadavg=[load, os.getloadavg()[0]])
        rows.append(row)
        print(row, file=sys.stderr)
    r.release()
    return rows


def run(args):
    load0 = os.getloadavg()
    rows = []
    for name in args.datasets:
        rows += run_case(name, args.planes, args.repeat, args.size)
    from slicer.renderers.gl import context_info
    return {"rows": rows, "repeat": args.repeat, "load": list(load0),
            "loadavg": [load0[0], os.getloadavg()[0]], "machine": machine_info(),
            "gl": context_info()}


def markdown(res, command) -> str:
    m = res["machine"]
    L = ["## Hierarchical z-regions on the GPU", "",
         f"Command: `{command}`. GPU slicing (geometry shader, {res['gl']['GL_RENDERER']}), "
         f"the registered view; the fastest of {res['repeat']} frames (plan + draw + "
         f"read-back), alternated. Machine: {machine_summary(m)}; load average "
         f"{res['loadavg'][0]:.1f} at the start, {res['loadavg'][1]:.1f} at the end.", "",
         "| dataset | tets | planes | flat s | exact s (ratio) | ranges s (ratio) | "
         "auto s (ratio) | plan s flat / exact / ranges | pairs flat / ranges | "
         "tets examined | equal |", "|" + "---|" * 11]
    for r in res["rows"]:
        L.append(f"| {r['dataset']} | {r['tets']:,} | {r['planes']:,} | {r['flat_s']:.3f} | "
                 f"{r['exact_s']:.3f} ({r['exact_ratio']:.2f}) | "
                 f"{r['ranges_s']:.3f} ({r['ranges_ratio']:.2f}) | "
                 f"{r['auto_s']:.3f} ({r['auto_ratio']:.2f}) | "
                 f"{r['flat_plan_s']:.3f} / {r['exact_plan_s']:.3f} / {r['ranges_plan_s']:.3f} | "
                 f"{r['flat_pairs']:,} / {r['ranges_pairs']:,} | "
                 f"{100 * r['examined_frac']:.0f} % | {'yes' if r['equal'] else 'NO'} |")
    L.append("")
    return "\n".join(L)


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.hierarchy_gpu",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the embedded mesh, 1 and 16 planes")
    p.add_argument("--datasets", default="bluntfin,big")
    p.add_argument("--planes", default=",".join(map(str, PLANES)))
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--size", default="512x512")
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--from-json", action="store_true",
                   help="only print the Markdown from the saved JSON")
    p.add_argument("--allow-loaded", action="store_true",
                   help="run on a loaded machine (the load is recorded)")
    args = p.parse_args(argv)
    args.update_docs = False        # no docs section: the table is printed
    if args.quick:
        args.datasets, args.planes, args.repeat, args.size = "default", "1,16", 1, "96x96"
    args.datasets = args.datasets.split(",")
    args.planes = [int(k) for k in args.planes.split(",")]
    args.size = tuple(int(x) for x in args.size.lower().split("x"))
    return args


def main(argv=None):
    args = parse_args(argv)
    return report(args, argv, "hierarchy_gpu", run, markdown, "rows", None, None)


if __name__ == "__main__":
    sys.exit(main())
