"""``slicer info``: counts, ranges, bounds, e_min and the Nyquist count of a mesh."""

from __future__ import annotations

from ._common import add_common, add_mesh, load


def register(sub):
    p = sub.add_parser("info", help="describe a mesh (counts, fields, e_min, Nyquist count)",
                       description="Describe a tetrahedral mesh. JSON keys: n_points, n_tets, "
                                   "n_degenerate, fields, bounds, e_min, volume, "
                                   "nyquist_regions; for a time series also n_steps and "
                                   "times (the mesh and fields are step 0's); for a mesh "
                                   "file also blocks (name, cell_types, n_tets), "
                                   "cell_types ({type: {cells, tets}}), bookkeeping "
                                   "(arrays that are ids or tags, never fields) and "
                                   "fields_from (points, cells or none), higher_order "
                                   "(subdivided, corners or empty).")
    add_mesh(p)
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    from ..planes.spacing import nyquist_count
    from ..model.view import View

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
    from ..io import read_report
    report = read_report(mesh)
    if report is not None:
        for key in ("blocks", "cell_types", "bookkeeping", "fields_from", "higher_order"):
            info[key] = report.get(key, "")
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
        if report is not None:
            print(_cells_text(report))
    return info


def _cells_text(report) -> str:
    """The blocks and element types a file held, and the tets they became."""
    lines = [f"  fields from: {report['fields_from']}"]
    if report["bookkeeping"]:
        lines.append("  bookkeeping (not fields): " + ", ".join(report["bookkeeping"]))
    for name, c in report["cell_types"].items():
        lines.append(f"  {name}: {c['cells']:,} cells -> {c['tets']:,} tets")
    rule = report.get("higher_order")
    if rule:
        lines.append("  higher-order cells: " + ("subdivided through all their nodes"
                     if rule == "subdivided" else "split by their corner nodes"))
    if len(report["blocks"]) > 1 or report["blocks"][0]["name"]:
        for b in report["blocks"]:
            kinds = ", ".join(f"{n:,} {t}" for t, n in b["cell_types"].items())
            lines.append(f"  block {b['name']!r}: {kinds} -> {b['n_tets']:,} tets")
    return "\n".join(lines)


def _steps_text(times, per_line=6):
    """The steps and their times, ``per_line`` to a line."""
    lines = [f"  {len(times)} time steps (fields above are step 0's); step: time"]
    for i in range(0, len(times), per_line):
        lines.append("    " + "  ".join(f"{k:>4}: {t:<10.6g}" for k, t in
                                         enumerate(times[i:i + per_line], start=i)).rstrip())
    return "\n".join(lines)
