"""Options shared by several subcommands, and how to turn them into objects.

Numbers are checked as argparse parses them: ``type=number("--azimuth")``,
``type=number("--regions", integer=True, lo=1)``, ``type=positive("--spacing")``
(text that is no number is a usage error, exit 2; a number out of range is
an :class:`~slicer.errors.OptionError` naming the option, exit 1); lists:
``type=number_list("--azimuths")``; LoD levels: ``type=lod_level("--lod")``. Any
other check: ``type=checked("--background", parse_background)``.
"""

from __future__ import annotations

import argparse
import re

from .. import validate
from ..errors import OptionError

# ASCII digits only: no "1_0", no Arabic-Indic digits (Python's int() and float() take both)
_NUMBER = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
                     r"|[-+]?(?:nan|inf|infinity)", re.IGNORECASE)
_INTEGER = re.compile(r"[-+]?[0-9]+")


def number(option, *, integer=False, **limits):
    """An argparse ``type``: the text as a finite number (an int when ``integer``)
    within ``limits`` (``lo``, ``hi``, ``lo_open``, ``hi_open``: :func:`slicer.validate.number`).

    Examples: ``p.add_argument("--view-angle", type=number("--view-angle", lo=0, hi=180,
    lo_open=True, hi_open=True))``; ``type=number("--port", integer=True, lo=1, hi=65535)``.
    """
    def parse(text):
        s = text.strip()
        if not (_INTEGER if integer else _NUMBER).fullmatch(s):
            raise argparse.ArgumentTypeError(
                f"{'an integer' if integer else 'a number'} expected, got {text!r}")
        value = int(s) if integer else float(s)
        return validate.number(value, option, integer=integer, error=OptionError, shown=s,
                               **limits)
    parse.__name__ = "integer" if integer else "number"
    return parse


def number_list(option, *, integer=False, **limits):
    """An argparse ``type``: comma-separated numbers (``--azimuths 0,30,60``), each checked
    as :func:`number` checks one; an empty list is an error. Returns a list."""
    one = number(option, integer=integer, **limits)

    def parse(text):
        items = [x for x in text.split(",")]
        if not text.strip() or any(not x.strip() for x in items):
            raise argparse.ArgumentTypeError(f"comma-separated numbers expected, got {text!r}")
        return [one(x) for x in items]
    parse.__name__ = "numbers"
    return parse


def positive(option, *, integer=False):
    """An argparse ``type``: a finite number > 0 (an integer >= 1 when ``integer``)."""
    return number(option, integer=integer, lo=0, lo_open=True)


def checked(option, parse):
    """An argparse ``type`` calling ``parse(text)``; its :class:`~slicer.errors.SlicerError`
    becomes an :class:`~slicer.errors.OptionError` naming the option (exit 1)."""
    from ..errors import SlicerError

    def run(text):
        try:
            return parse(text)
        except OptionError:
            raise
        except SlicerError as exc:
            msg = str(exc)
            raise OptionError(msg if msg.startswith(option) else f"{option}: {msg}") from None
    run.__name__ = getattr(parse, "__name__", "value")
    return run


class OrderedPair(argparse.Action):
    """``nargs=2`` numbers with the first at most the second (``--clip NEAR FAR``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        a, b = values
        if a > b:
            raise OptionError(f"{option_string} must be NEAR FAR with NEAR <= FAR, "
                              f"got {a:g} {b:g}")
        setattr(namespace, self.dest, list(values))


def add_clip(p, help):
    p.add_argument("--clip", nargs=2, type=number("--clip"), action=OrderedPair,
                   metavar=("NEAR", "FAR"), help=help)


def lod_level(option, many=False):
    """An argparse ``type``: a LoD level, a reduction in [0, 1) or a name
    (``LOD_NAMED_LEVELS``); with ``many``, a comma-separated list of them. The text stays."""
    from ..constants import LOD_NAMED_LEVELS

    def ok(item):
        s = item.strip().lower()
        if s in LOD_NAMED_LEVELS:
            return True
        return bool(_NUMBER.fullmatch(s)) and 0.0 <= float(s) < 1.0  # NaN fails too

    def parse(text):
        items = text.split(",") if many else [text]
        bad = [x for x in items if not ok(x)] if any(x.strip() for x in items) else [text]
        if bad:
            hint = validate.suggest(bad[0].strip().lower(), LOD_NAMED_LEVELS)
            what = "reductions in [0, 1) or names" if many else "a reduction in [0, 1) or one"
            raise OptionError(f"{option} must be {what} of {', '.join(LOD_NAMED_LEVELS)}, "
                              f"got {bad[0]!r}" + (f";{hint}" if hint else ""))
        return text
    parse.__name__ = "level"
    return parse


def add_common(p, json_flag=True):
    if json_flag:
        p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--debug", action="store_true",
                   help="show tracebacks on errors (and where warnings come from)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print no warnings and no progress bars (progress bars are shown on "
                        "stderr for steps over ~2 s)")
    p.add_argument("--strict", action="store_true",
                   help="treat warnings (e.g. unknown scene keys) as errors (exit 1)")
    p.add_argument("--data-dir", metavar="DIR",
                   help="dataset directory (default: $SLICER_DATA)")


def add_mesh(p):
    p.add_argument("mesh", metavar="MESH",
                   help="a mesh file, 'default' (the embedded mesh) or a dataset name")
    p.add_argument("--field", "-f", metavar="F", help="scalar point field (default: the first)")
    p.add_argument("--cell-to-point", action="store_true",
                   help="convert cell data to point data when loading")
    p.add_argument("--stride", type=number("--stride", integer=True, lo=1), metavar="K",
                   help="structured grids (.vti, .vtr, .vts, PLOT3D, huge): keep every K-th "
                        "point along each axis, a quick look at a huge grid")


def add_view(p):
    p.add_argument("--azimuth", type=number("--azimuth"), default=None, metavar="A",
                   help="degrees about view-up (VTK Camera.Azimuth)")
    p.add_argument("--elevation", type=number("--elevation"), default=None, metavar="E",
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
    p.add_argument("--view-angle", type=number("--view-angle", lo=0, hi=180, lo_open=True,
                                               hi_open=True), default=None, metavar="A",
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
    from ..planes.regions import MAX_REGIONS
    g = p.add_mutually_exclusive_group()
    g.add_argument("--regions", "-n", type=number("--regions", integer=True, lo=1,
                                                  hi=MAX_REGIONS),
                   metavar="N", help="number of z-regions (planes)")
    g.add_argument("--nyquist", action="store_true",
                   help="spacing strictly below the shortest edge (the paper's 3.3)")
    g.add_argument("--spacing", type=positive("--spacing"), metavar="DS",
                   help="plane spacing in world units (regions = ceil(extent / DS))")


def add_size(p, default=None, help="image size (default 512x512)"):
    p.add_argument("--size", type=checked("--size", _parse_size), default=default,
                   metavar="WxH", help=help)


def add_scene(p, *, planes=(add_spacing,), projection=True, size=False):
    """The options of a scene's parts, in this order: the mesh (:func:`add_mesh`), the
    planes (each of ``planes``: :func:`add_spacing` unless told), the camera
    (:func:`add_view`, with ``projection`` :func:`add_projection`) and, with ``size``,
    the image (:func:`add_size`)."""
    add_mesh(p)
    for add in planes:
        add(p)
    add_view(p)
    if projection:
        add_projection(p)
    if size:
        add_size(p)


def _parse_size(text):
    """Checks ``--size`` as it is parsed; the text stays (``parse_size`` reads it)."""
    from ..images import check_size
    from ..pipeline.scene import parse_size
    check_size(parse_size(text, "--size"), OptionError, "--size")
    return text


def add_repeat(p, help, default=3):
    p.add_argument("--repeat", type=number("--repeat", integer=True, lo=1), default=default,
                   metavar="K", help=help)


def load(args):
    """Load the mesh named on the command line (its warnings are the CLI's: one line each)."""
    from ..io import load_mesh
    return load_mesh(args.mesh, field=getattr(args, "field", None),
                     cell_to_point=getattr(args, "cell_to_point", False),
                     data_dir=getattr(args, "data_dir", None),
                     stride=getattr(args, "stride", None) or 1)


def view_for(mesh, args, base=None):
    from ..model.view import View
    kw = {}
    if getattr(args, "azimuth", None):
        kw["azimuth"] = args.azimuth
    if getattr(args, "elevation", None):
        kw["elevation"] = args.elevation
    return View.default(mesh, **kw) if base is None else base


def regions_for(mesh, view, args):
    from ..planes.spacing import make_regions
    return make_regions(mesh, view, regions=getattr(args, "regions", None),
                        nyquist=getattr(args, "nyquist", False),
                        spacing=getattr(args, "spacing", None))


def load_image_arg(path, what="IMAGE"):
    """An image named on the command line (``compare``), or an :class:`ImageError`
    saying why not: missing, a directory, not an image Pillow reads."""
    from ..errors import ImageError
    from ..files import input_problem
    from ..colour.metrics import load_image
    problem = input_problem(path, "an image file")
    if problem:
        raise ImageError(f"{what} {path}: {problem}")
    try:
        return load_image(path)
    except Exception:  # noqa: BLE001 - Pillow raises OSError, SyntaxError, DecompressionBomb...
        raise ImageError(f"{what} {path}: not an image (PNG or another format Pillow "
                         "reads)") from None


def timed(fn, repeat=3, warmup=1):
    """Median wall time of ``repeat`` calls after ``warmup`` calls; returns (median, result)."""
    from ..timing import timed as _timed
    t = _timed(fn, repeat, warmup=warmup)
    return t.median, t.result


def parse_background(text):
    """The colour of a ``--background`` option (None when not given)."""
    if text is None:
        return None
    from ..errors import TransferFunctionError
    from ..colour.transfer import parse_color
    s = text.strip()
    if "," in s:
        parts = [x.strip() for x in s.split(",")]
        if not all(_NUMBER.fullmatch(x) for x in parts):
            raise TransferFunctionError(f"a colour 'r,g,b' needs three numbers in [0, 1], "
                                        f"got {text!r}")
        return parse_color([float(x) for x in parts])
    return parse_color(s)


def background_arg(option="--background"):
    """An argparse ``type`` checking a colour as it is parsed (the text stays)."""
    def check(text):
        parse_background(text)
        return text
    return checked(option, check)
