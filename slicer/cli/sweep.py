"""``slicer sweep``: render every combination of varied scene keys, on Dask."""

from __future__ import annotations

import json
import sys

from ..constants import RENDERERS
from ..errors import SweepError
from ._common import add_common


def register(sub):
    p = sub.add_parser(
        "sweep", help="render every combination of varied scene keys (Dask)",
        description="The Cartesian product of the varied scene keys (any dotted key of the "
                    "scene layout: view.azimuth, slicing.regions, slicing.spacing, "
                    "transfer.unit_distance, mesh.source, lod.level, ...), one render per "
                    "combination, on a Dask LocalCluster (default), a running scheduler, "
                    "or in this process (--workers 0). Outputs are named by the hash of the "
                    "full scene; a rerun skips the complete ones. Writes DIR/results.csv, "
                    "DIR/results.json and DIR/contact_sheet.png. JSON keys: tasks, done, "
                    "skipped, failed, out, table. Exit status 1 when any combination failed.")
    p.add_argument("scene", metavar="SCENE",
                   help="a dataset name, a mesh file or a .toml scene file")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=VALUES",
                   help="KEY=V1,V2,... or KEY=a:b:step (inclusive); repeat for more keys")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--scheduler", default="local", metavar="local|ADDRESS",
                   help="'local' (default): a LocalCluster of worker processes, one thread "
                        "each; or a running scheduler's address, e.g. tcp://host:8786")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: the cores); 0: in this process, "
                        "one task after the other; with an address: wait for N workers")
    p.add_argument("--reference", action="store_true",
                   help="also the exact reference of each distinct reference scene (cached) "
                        "and the CIEDE2000 / PSNR / SSIM of every image against it")
    p.add_argument("--renderer", choices=RENDERERS, default="gl",
                   help="OpenGL (default) or the NumPy software compositor")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    from ..sweep.spec import build_sweep
    from ..sweep.sweep import run_sweep

    if args.workers is not None and args.workers < 0:
        raise SweepError(f"--workers must be 0 or more, got {args.workers}")
    if args.workers == 0 and args.scheduler != "local":
        raise SweepError("--workers 0 runs in this process; it cannot be combined with "
                         f"--scheduler {args.scheduler}")
    spec = build_sweep(args.scene, args.vary, renderer=args.renderer, data_dir=args.data_dir)
    res = run_sweep(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                    reference=args.reference, data_dir=args.data_dir,
                    progress=not args.no_progress)
    summary = {k: res[k] for k in ("tasks", "done", "skipped", "failed", "out", "table")}
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
        sys.stdout.flush()
    else:
        print(f"sweep: {summary['tasks']} combinations: {summary['done']} done, "
              f"{summary['skipped']} skipped (complete before), {summary['failed']} failed")
        print(f"  wrote {summary['table']}, results.json and contact_sheet.png in "
              f"{summary['out']}")
    if summary["failed"]:
        first = next(r["error"] for r in res["rows"] if r["status"] == "failed")
        print(f"slicer: error: {summary['failed']} of {summary['tasks']} combinations failed "
              f"(the first: {first}); see {summary['table']}", file=sys.stderr)
        return 1
    return 0
