"""``slicer datasets``: list the registered datasets; ``slicer datasets fetch NAME``."""

from __future__ import annotations

from ._common import add_common


def register(sub):
    p = sub.add_parser(
        "datasets", help="list the datasets (counts, presence) or fetch one",
        description="List the registered datasets with their counts and whether their files "
                    "are in the data directory (--data-dir, else $SLICER_DATA). JSON: "
                    "{'data_dirs': [...], 'datasets': [{name, title, default_field, counts, "
                    "files, present, path}, ...]}. `slicer datasets fetch NAME` downloads a "
                    "dataset from its upstream repository and checks its sha256.")
    p.set_defaults(func=run)
    add_common(p)
    p.add_argument("--check", action="store_true",
                   help="also verify the sha256 of every present file")
    f = p.add_subparsers(dest="action", metavar="ACTION").add_parser(
        "fetch", help="download a dataset (checks the sha256)", description=_FETCH)
    f.set_defaults(func=run_fetch)
    f.add_argument("name", metavar="NAME", help="dataset name (see `slicer datasets`)")
    f.add_argument("--no-extras", action="store_true",
                   help="skip companion files (e.g. spx.vtk, spx.tf)")
    add_common(f)


_FETCH = ("Download a dataset's files from the upstream repository named in its info into "
          "the data directory (--data-dir, else $SLICER_DATA, else the user data directory), "
          "checking each file's sha256.")


def run(args):
    from ..io import datasets as ds

    rows = ds.describe(args.data_dir)
    if args.check:
        for row in rows:
            row["checksums_ok"] = (_check(ds, row, args.data_dir)
                                   if row["present"] and row["files"] else None)
    dirs = [{"path": str(p), "how": how, "exists": p.is_dir()}
            for p, how in ds.data_dirs(args.data_dir)]
    if not args.json:
        print("data directories searched: " + "; ".join(
            f"{d['path']} ({d['how']}{'' if d['exists'] else ', absent'})" for d in dirs))
        for r in rows:
            c = r["counts"]
            have = "present" if r["present"] else "missing (slicer datasets fetch " + r["name"] + ")"
            if "checksums_ok" in r and r["checksums_ok"] is not None:
                have += ", sha256 ok" if r["checksums_ok"] else ", SHA256 DIFFERS"
            deg = c.get("n_degenerate", 0)
            cells = f"{c.get('n_tets', 0):>10,} tets" + (f" ({deg} zero-volume)" if deg else "")
            print(f"  {r['name']:9s} {c.get('n_points', 0):>9,} points {cells:32s} "
                  f"field {r['default_field']!r:19s} {have}")
    return {"data_dirs": dirs, "datasets": rows}


def _check(ds, row, data_dir):
    info = ds.get_info(row["name"], data_dir)
    paths = ds.find_files(row["name"], data_dir)
    ok = True
    for rel, p in zip(info.files, paths):
        want = info.sha256.get(rel)
        if want is not None and ds.sha256_file(p) != want:
            ok = False
    return ok


def run_fetch(args):
    from ..io import datasets as ds

    paths = ds.fetch(args.name, args.data_dir, extras=not args.no_extras,
                     progress=not args.json)
    if not args.json:
        if paths:
            for p in paths:
                print(p)
        else:
            print(f"{args.name}: nothing to fetch (it is generated)")
    return {"name": args.name, "files": [str(p) for p in paths]}
