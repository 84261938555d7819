"""``slicer lod``: levels of detail of a slice stack, and what each costs."""

from __future__ import annotations

from ._common import add_common, add_scene, load, lod_level, number, positive, regions_for, \
    view_for

LEVEL_KEYS = ("reduction", "n_triangles", "achieved_reduction", "max_error", "rms_error",
              "max_error_rel", "rms_error_rel", "area_change", "unlocated", "undone",
              "seconds", "target", "stop", "why", "outline_error", "volume_change")


def register(sub):
    p = sub.add_parser(
        "lod", help="decimate a slice stack into levels of detail and measure them",
        description="Slice a mesh, decimate every slice with fast-simplification (as a "
                    "height field of the scalar, outline kept, remaining vertices exact) "
                    "and print one row per level. JSON keys: n_planes, n_triangles, "
                    "weight, decimation_seconds, fs_seconds, passes, outline, records_stop, "
                    "skipped (small, non_manifold), levels (a list of objects with keys "
                    + ", ".join(LEVEL_KEYS) + ").")
    add_scene(p, projection=False)
    p.add_argument("--levels", metavar="R,R,...", type=lod_level("--levels", many=True),
                   help="reductions or level names (full, high, medium, low, lowest); "
                        "default 0,0.5,0.75,0.9,0.95")
    p.add_argument("--weight", type=positive("--weight"), metavar="W",
                   help="height of the scalar range relative to the slice extent in the "
                        "lifted height field (default from slicer.constants.LOD_WEIGHT)")
    p.add_argument("--min-triangles", type=number("--min-triangles", integer=True, lo=0),
                   metavar="N",
                   help="leave slices with fewer triangles as they are")
    p.add_argument("--budget", type=positive("--budget", integer=True), metavar="T",
                   help="add the finest level within T triangles for the whole stack")
    p.add_argument("--max-error", type=number("--max-error", lo=0), metavar="E",
                   help="add a level that is, plane by plane, the coarsest level whose "
                        "maximum scalar error is at most E (scalar units)")
    p.add_argument("--outline", type=float, metavar="H",
                   help="let the outline move: the Hausdorff distance of a simplified "
                        "outline to the original is at most H plane spacings (or pixels, "
                        "--outline-unit pixel); default: the outline is pinned")
    p.add_argument("--outline-unit", choices=("spacing", "pixel"), default="spacing",
                   help="unit of --outline (pixel: of a --size image of the view)")
    p.add_argument("--size", type=positive("--size", integer=True), default=512, metavar="PX",
                   help="image height in pixels for --outline-unit pixel (default 512)")
    p.add_argument("--max-passes", type=int, metavar="P",
                   help="fast-simplification passes (default 1 with the outline pinned, "
                        "3 with --outline)")
    p.add_argument("--out", metavar="DIR",
                   help="write each level's stack as DIR/lod_<reduction>.npz")
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    import os

    import numpy as np

    import lod
    from slicer.constants import LOD_LEVELS
    from slicer.files import check_output_path
    from slicer.slicing import slice_mesh

    levels = LOD_LEVELS if not args.levels else [s for s in args.levels.split(",") if s.strip()]
    reductions = [lod.resolve_level(s) for s in levels]     # errors before any work
    if args.out is not None and os.path.exists(args.out) and not os.path.isdir(args.out):
        raise NotADirectoryError(f"--out {args.out}: is a file, not a folder")
    if args.out is not None:
        check_output_path(os.path.join(args.out, "lod_0.npz"), "--out", ".npz")
    if args.outline is not None:
        lod.OutlineBound(args.outline)
    if args.max_passes is not None and args.max_passes < 1:
        raise lod.LodError(f"--max-passes must be >= 1, got {args.max_passes}")
    mesh = load(args)
    view = view_for(mesh, args)
    regions = regions_for(mesh, view, args)
    stack = slice_mesh(mesh, view, regions, field=args.field)
    kw = {}
    if args.weight is not None:
        kw["weight"] = args.weight
    if args.min_triangles is not None:
        kw["min_triangles"] = args.min_triangles
    if args.max_passes is not None:
        kw["max_passes"] = args.max_passes
    if args.outline is not None:
        from lod.outline import OutlineBound
        kw["outline"] = OutlineBound.for_image(args.outline, view, (args.size, args.size)) \
            if args.outline_unit == "pixel" else OutlineBound(args.outline)
    deepest = max(reductions) if reductions else 0.0
    if args.budget is not None and stack.n_triangles:
        deepest = max(deepest, min(1.0 - args.budget / stack.n_triangles, 0.95))
    ls = lod.build_levels(stack, reductions, records_to=deepest, progress=not args.json, **kw)
    rows = [(lv, ls.errors(i)) for i, lv in enumerate(ls)]
    extra = []
    if args.budget is not None:
        extra.append(("budget", ls.for_budget(args.budget)))
    if args.max_error is not None:
        extra.append(("max_error", ls.for_error(args.max_error)))
    for name, lv in extra:
        rows.append((lv, lod.scalar_error(stack, lv.stack)))
    t = stack.n_triangles
    volume = stack.volume_estimate
    table = []
    for lv, e in rows:
        table.append({
            "reduction": lv.reduction if lv.reduction == lv.reduction else None,
            "n_triangles": lv.n_triangles,
            "achieved_reduction": 1.0 - lv.n_triangles / t if t else 0.0,
            "max_error": e["max_error"], "rms_error": e["rms_error"],
            "max_error_rel": e["max_error_rel"], "rms_error_rel": e["rms_error_rel"],
            "area_change": e["area_change"], "unlocated": e["unlocated"],
            "undone": lv.undone, "seconds": lv.seconds, "target": lv.target,
            "stop": lv.stop, "why": lv.why, "outline_error": lv.outline_error,
            "volume_change": (lv.stack.volume_estimate - volume) / volume if volume else 0.0,
        })
    for (name, _), row in zip(extra, table[len(ls):]):
        row["selected_by"] = name
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        for (lv, _), row in zip(rows, table):
            tag = row.get("selected_by") or f"{row['reduction']:g}"
            lv.stack.save(os.path.join(args.out, f"lod_{tag}.npz"))
    dec = ls.decimation
    result = {
        "n_planes": stack.n_planes,
        "n_triangles": t,
        "weight": dec.weight,
        "decimation_seconds": dec.seconds,
        "fs_seconds": dec.fs_seconds,
        "passes": [list(p) for p in dec.passes],
        "outline": None if dec.outline is None else {"value": dec.outline.value,
                                                     "unit": dec.outline.unit,
                                                     "pixel_size": dec.outline.pixel_size},
        "records_stop": dec.stop,
        "skipped": {k: int(np.count_nonzero(v)) for k, v in dec.skipped.items()},
        "levels": table,
        "out": args.out,
    }
    if not args.json:
        print(f"{mesh.source}: {stack.n_planes} planes, {t:,} triangles; decimation "
              f"{dec.seconds:.2f} s (weight {dec.weight:g}; planes kept as they are: "
              + ", ".join(f"{k} {v}" for k, v in result["skipped"].items()) + ")")
        print(f"  {'reduction':>9} {'triangles':>10} {'achieved':>8} {'max err':>10} "
              f"{'rms err':>10} {'area chg':>9} {'cut s':>7}  stop")
        for row in table:
            label = row.get("selected_by") or f"{row['reduction']:.3g}"
            print(f"  {label:>9} {row['n_triangles']:>10,} {row['achieved_reduction']:>8.3f} "
                  f"{row['max_error']:>10.3g} {row['rms_error']:>10.3g} "
                  f"{row['area_change']:>9.1e} {row['seconds']:>7.2f}  {row['stop']}")
        if any(row["stop"] != "reached" for row in table):
            for row in table:
                if row["stop"] not in ("reached", "mixed"):
                    print(f"  {row['stop']}: {row['why']}")
                    break
        if args.out:
            print(f"  wrote {len(table)} stacks to {args.out}")
    return result
