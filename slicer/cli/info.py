"""``slicer info``: counts, ranges, bounds, e_min and the Nyquist count of a mesh."""

from __future__ import annotations

from ._common import add_common, add_mesh, load


def register(sub):
    p = sub.add_parser("info", help="describe a mesh (counts, fields, e_min, Nyquist count)",
                       description="Describe a tetrahedral mesh. JSON keys: n_points, n_tets, "
                                   "n_degenerate, fields, bounds, e_min, volume, "
                                   "nyquist_regions; for a time series also n_steps and "
                                   "times (the mesh and fields are step 0's).")
    add_mesh(p)
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    from ..spacing import nyquist_count
    from ..view import View

    from ..io import is_series
    series = None
    if is_series(args.mesh):
        from ..io import load_series
        series = load_series(args.mesh, args.field, cell_to_point=args.cell_to_point,
                             data_dir=args.data_dir)
        mesh = series.mesh
    else:
        mesh = load(args)
    names = [args.field] if args.field else list(mesh.fields)
    info = {
        "source": mesh.source,
        "n_points": mesh.n_points,
        "n_tets": mesh.n_tets,
        "n_degenerate": mesh.n_degenerate,
        "fields": {n: list(mesh.field_range(n)) for n in names},
        "bounds": mesh.bounds.tolist(),
        "e_min": mesh.e_min,
        "volume": mesh.volume,
        "nyquist_regions": nyquist_count(mesh, View.default(mesh)),
    }
    if series is not None:
        info["n_steps"] = series.n_steps
        info["times"] = series.times.tolist()
    if not args.json:
        print(f"{mesh.source}: {info['n_points']:,} points, {info['n_tets']:,} tets "
              f"({info['n_degenerate']} degenerate dropped)")
        for n, (lo, hi) in info["fields"].items():
            print(f"  field {n!r}: [{lo:.6g}, {hi:.6g}]")
        b = info["bounds"]
        print("  bounds: " + " x ".join(f"[{lo:.6g}, {hi:.6g}]" for lo, hi in b))
        print(f"  e_min: {info['e_min']:.6g}   volume: {info['volume']:.6g}   "
              f"Nyquist regions (default view): {info['nyquist_regions']}")
        if series is not None:
            print(_steps_text(series.times))
    return info


def _steps_text(times, per_line=6):
    """The steps and their times, ``per_line`` to a line."""
    lines = [f"  {len(times)} time steps (fields above are step 0's); step: time"]
    for i in range(0, len(times), per_line):
        lines.append("    " + "  ".join(f"{k:>4}: {t:<10.6g}" for k, t in
                                         enumerate(times[i:i + per_line], start=i)).rstrip())
    return "\n".join(lines)
