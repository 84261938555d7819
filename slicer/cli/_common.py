"""Options shared by several subcommands, and how to turn them into objects."""

from __future__ import annotations

import sys
import warnings


def add_common(p, json_flag=True):
    if json_flag:
        p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bars (they are shown on stderr for steps over ~2 s)")
    p.add_argument("--data-dir", metavar="DIR",
                   help="dataset directory (default: $SLICER_DATA)")


def add_mesh(p):
    p.add_argument("mesh", metavar="MESH",
                   help="a mesh file, 'default' (the embedded mesh) or a dataset name")
    p.add_argument("--field", "-f", metavar="F", help="scalar point field (default: the first)")
    p.add_argument("--cell-to-point", action="store_true",
                   help="convert cell data to point data when loading")
    p.add_argument("--stride", type=int, metavar="K",
                   help="structured grids (.vti, .vtr, .vts, PLOT3D, huge): keep every K-th "
                        "point along each axis, a quick look at a huge grid")


def add_view(p):
    p.add_argument("--azimuth", type=float, default=None, metavar="A",
                   help="degrees about view-up (VTK Camera.Azimuth)")
    p.add_argument("--elevation", type=float, default=None, metavar="E",
                   help="degrees, applied after azimuth (VTK Camera.Elevation)")


def add_projection(p):
    """``--perspective`` / ``--parallel`` and ``--view-angle`` (the scene's ``[view]``
    projection and view_angle)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--perspective", action="store_const", const="perspective",
                   dest="projection", default=None,
                   help="perspective projection (VTK ParallelProjectionOff); the camera "
                        "distance is the scene's, else VTK's ResetCamera distance")
    g.add_argument("--parallel", action="store_const", const="parallel", dest="projection",
                   help="parallel projection (the default; overrides a scene file's)")
    p.add_argument("--view-angle", type=float, default=None, metavar="A",
                   help="vertical view angle in degrees, in (0, 180) (default 30, VTK "
                        "Camera.ViewAngle); implies --perspective")


def projection_of(args):
    """(projection, view_angle) the options ask for (None where not given)."""
    from ..errors import ViewError
    projection, angle = getattr(args, "projection", None), getattr(args, "view_angle", None)
    if angle is not None:
        if projection == "parallel":
            raise ViewError("--view-angle applies to perspective views, not --parallel")
        projection = "perspective"
    return projection, angle


def add_spacing(p):
    g = p.add_mutually_exclusive_group()
    g.add_argument("--regions", "-n", type=int, metavar="N", help="number of z-regions (planes)")
    g.add_argument("--nyquist", action="store_true",
                   help="spacing strictly below the shortest edge (the paper's 3.3)")
    g.add_argument("--spacing", type=float, metavar="DS",
                   help="plane spacing in world units (regions = ceil(extent / DS))")


def load(args):
    """Load the mesh named on the command line, quietly (warnings go to stderr once)."""
    from ..io import load_mesh
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = load_mesh(args.mesh, field=getattr(args, "field", None),
                         cell_to_point=getattr(args, "cell_to_point", False),
                         data_dir=getattr(args, "data_dir", None),
                         stride=getattr(args, "stride", None) or 1)
    for w in caught:
        if not getattr(args, "json", False):
            print(f"slicer: note: {w.message}", file=sys.stderr)
    return mesh


def view_for(mesh, args, base=None):
    from ..view import View
    kw = {}
    if getattr(args, "azimuth", None):
        kw["azimuth"] = args.azimuth
    if getattr(args, "elevation", None):
        kw["elevation"] = args.elevation
    return View.default(mesh, **kw) if base is None else base


def regions_for(mesh, view, args):
    from ..spacing import make_regions
    return make_regions(mesh, view, regions=getattr(args, "regions", None),
                        nyquist=getattr(args, "nyquist", False),
                        spacing=getattr(args, "spacing", None))


def timed(fn, repeat=3, warmup=1):
    """Median wall time of ``repeat`` calls after ``warmup`` calls; returns (median, result)."""
    from ..timing import timed as _timed
    t = _timed(fn, repeat, warmup=warmup)
    return t.median, t.result


def parse_background(text):
    """The colour of a ``--background`` option (None when not given)."""
    if text is None:
        return None
    from ..transfer import parse_color
    s = text.strip()
    if "," in s:
        return parse_color([float(x) for x in s.split(",")])
    return parse_color(s)
