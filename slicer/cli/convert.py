"""``slicer convert``: any mesh, dataset or time series to a bricked Zarr store."""

from __future__ import annotations

from ._common import add_common, number


def register(sub):
    p = sub.add_parser(
        "convert", help="convert a mesh, dataset or time series to a bricked Zarr store",
        description="Write SOURCE (a mesh file, a series file, a dataset name) to a Zarr v3 "
                    "store laid out by brick (docs/store.md). A killed convert leaves "
                    "no store that opens as complete; rerunning it resumes. JSON keys: "
                    "location, bytes (on disk), seconds, n_points, n_tets, n_bricks, "
                    "n_steps, fields, array_bytes, mb_per_s, resumed, up_to_date.")
    p.add_argument("source", metavar="SOURCE",
                   help="a mesh or series file, 'default', a dataset name or a store")
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--out", "-o", metavar="X.zarr",
                     help="the store: a directory X.zarr or an fsspec URL")
    out.add_argument("--cache", action="store_true",
                     help="write to $SLICER_CACHE/<SOURCE>.zarr (a generated dataset)")
    p.add_argument("--bricks", type=number("--bricks", integer=True, lo=1), default=None,
                   metavar="N", help="tets per brick (default 256)")
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                   help="dtype of the steps' values (default float64: exact)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a complete store of another source")
    p.add_argument("--cell-to-point", action="store_true",
                   help="convert cell data to point data when reading")
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    from ..constants import BRICK_TETS
    from ..store import convert
    from ..store.cache import cached_store_path
    out = args.out
    if args.cache:
        path = cached_store_path(args.source)
        path.parent.mkdir(parents=True, exist_ok=True)
        out = str(path)
    res = convert(args.source, out, tets_per_brick=args.bricks or BRICK_TETS,
                  dtype=args.dtype, data_dir=args.data_dir, cell_to_point=args.cell_to_point,
                  overwrite=args.overwrite)
    res["mb_per_s"] = res["array_bytes"] / 1e6 / max(res["seconds"], 1e-9)
    if not args.json:
        state = "up to date" if res.get("up_to_date") else "written"
        print(f"{res['location']}: {state}, {res['n_points']:,} points, {res['n_tets']:,} "
              f"tets, {res['n_bricks']:,} bricks, {res['n_steps']} steps, "
              f"{res['bytes'] / 1e6:.1f} MB on disk in {res['seconds']:.1f} s")
    return res
