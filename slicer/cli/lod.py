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
    p.add_argument("--max-passes", type=number("--max-passes", integer=True, lo=1), metavar="P",
                   help="fast-simplification passes (default 1 with the outline pinned, "
                        "3 with --outline)")
    p.add_argument("--out", metavar="DIR",
                   help="write each level's stack as DIR/lod_<reduction>.npz")
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    from lod.report import measure_levels, save_levels
    from slicer.slicing import slice_mesh

    reductions = _check(args)     # errors before any work
    mesh = load(args)
    view = view_for(mesh, args)
    regions = regions_for(mesh, view, args)
    stack = slice_mesh(mesh, view, regions, field=args.field)
    result, stacks = measure_levels(stack, reductions, budget=args.budget,
                                    max_error=args.max_error, progress=not args.json,
                                    **_decimation_options(args, view))
    result["out"] = args.out
    if args.out:
        save_levels(args.out, result["levels"], stacks)
    if not args.json:
        _print_table(mesh.source, result)
    return result


def _check(args):
    """The reductions of ``--levels``; one clear error for a bad option."""
    import os

    import lod
    from slicer.constants import LOD_LEVELS
    from slicer.files import check_output_path

    levels = LOD_LEVELS if not args.levels else [s for s in args.levels.split(",") if s.strip()]
    reductions = [lod.resolve_level(s) for s in levels]
    if args.out is not None and os.path.exists(args.out) and not os.path.isdir(args.out):
        raise NotADirectoryError(f"--out {args.out}: is a file, not a folder")
    if args.out is not None:
        check_output_path(os.path.join(args.out, "lod_0.npz"), "--out", ".npz")
    if args.outline is not None:
        lod.OutlineBound(args.outline)
    return reductions


def _decimation_options(args, view):
    """``weight``, ``min_triangles``, ``max_passes`` and ``outline`` of
    :func:`lod.build_levels` from the options (None: its default)."""
    from lod.outline import OutlineBound

    outline = None
    if args.outline is not None:
        outline = OutlineBound.for_image(args.outline, view, (args.size, args.size)) \
            if args.outline_unit == "pixel" else OutlineBound(args.outline)
    return dict(weight=args.weight, min_triangles=args.min_triangles,
                max_passes=args.max_passes, outline=outline)


def _print_table(source, result):
    """The text form of ``result`` (a row per level)."""
    table = result["levels"]
    print(f"{source}: {result['n_planes']} planes, {result['n_triangles']:,} triangles; "
          f"decimation {result['decimation_seconds']:.2f} s (weight {result['weight']:g}; "
          "planes kept as they are: "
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
    if result["out"]:
        print(f"  wrote {len(table)} stacks to {result['out']}")
