"""ParaView colormap JSON: read (validated), evaluate, write.

The file ParaView's colormap editor exports and its presets use: a top-level
array of objects with ``Name``, ``ColorSpace``, ``RGBPoints`` (flat x, r, g, b),
optional ``HSVWrap``, ``Points`` (flat x, alpha, midpoint, sharpness) and
``NanColor``. Colours in ``RGB`` and ``Lab`` are kept as control points
(``srgb`` and ``cielab`` transfer functions, Lab through colour-science); the
other spaces (``HSV``, ``Diverging``, ``Lab/CIEDE2000``, ``Step``) and opacity
points with a midpoint or sharpness are evaluated by VTK's own
``vtkColorTransferFunction`` / ``vtkPiecewiseFunction`` (ParaView's) at the
lookup table's nodes. x is rescaled to [0, 1] over each function's own range, as
ParaView does when it applies a preset. A few ParaView presets ship with the
package (``paraview_presets.json``). Conventions and sources: ``docs/pyvista.md``.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import LUT_SIZE
from ..errors import TransferFunctionError
from ..files import atomic_write

__all__ = ["Colormap", "read_colormaps", "read_colormap", "builtin", "BUILTIN_NAMES",
           "split_spec", "is_spec", "resolve_colormap", "tf_arguments", "tf_entry",
           "write_colormaps", "colormap_entry", "PARAVIEW_SPACES"]

#: ParaView's ColorSpace names -> our colour space, or None (evaluated by VTK).
PARAVIEW_SPACES = {"RGB": "srgb", "HSV": None, "Lab": "cielab", "Diverging": None,
                   "Lab/CIEDE2000": None, "Step": None, "CIELAB": "cielab"}
#: The colour space of an entry without one: ParaView's lookup-table default.
DEFAULT_PARAVIEW_SPACE = "Diverging"
#: VTK's setter for each space evaluated by VTK.
_VTK_SPACE = {"HSV": "HSV", "Diverging": "Diverging", "Lab/CIEDE2000": "LabCIEDE2000",
              "Step": "Step"}
#: Our colour space -> ParaView's, for export (others are written as sampled RGB).
_EXPORT_SPACE = {"srgb": "RGB", "cielab": "Lab"}

_PRESETS_FILE = Path(__file__).with_name("paraview_presets.json")
#: ParaView 6 dropped "(matplotlib)" from these names: both spellings resolve.
_ALIASES = {"Viridis": "Viridis (matplotlib)", "Inferno": "Inferno (matplotlib)"}


@dataclass(frozen=True, eq=False)
class Colormap:
    """One validated entry of a ParaView colormap file.

    Attributes
    ----------
    name : str
    color_space : str
        ParaView's name (a key of :data:`PARAVIEW_SPACES`).
    hsv_wrap : bool
    x : (k,) float64
        Colour point positions, data units, non-decreasing (of points at the
        same x the last counts, as in VTK).
    rgb : (k, 3) float64
        Colours in [0, 1].
    opacity : (m, 4) float64 or None
        ``Points``: x, alpha, midpoint, sharpness.
    nan_color : (float, float, float) or None
    source : str
        The file it came from (or ``"builtin"``).
    """

    name: str
    color_space: str
    hsv_wrap: bool
    x: np.ndarray
    rgb: np.ndarray
    opacity: np.ndarray | None
    nan_color: tuple | None
    source: str

    @property
    def x_range(self) -> tuple[float, float]:
        """(first, last) colour position: the range ParaView rescales from."""
        return float(self.x[0]), float(self.x[-1])

    def colors(self, n=LUT_SIZE):
        """Colour control points on [0, 1] (the colour range rescaled).

        Returns
        -------
        positions : (k,) float64
        rgb : (k, 3) float64
        space : str
            Our colour space: the file's points themselves for RGB and Lab; for
            the other spaces VTK's ``vtkColorTransferFunction`` sampled at ``n``
            nodes ``j / (n - 1)`` (``srgb``).
        """
        t = _normalised(self.x)
        space = PARAVIEW_SPACES[self.color_space]
        if space is not None or len(self.x) == 1:
            keep = _last_at_each_x(self.x)
            return t[keep], self.rgb[keep], space or "srgb"
        import vtk
        ctf = vtk.vtkColorTransferFunction()
        getattr(ctf, f"SetColorSpaceTo{_VTK_SPACE[self.color_space]}")()
        ctf.SetHSVWrap(int(self.hsv_wrap))
        for x, c in zip(t, self.rgb):
            ctf.AddRGBPoint(float(x), *map(float, c))
        rgb = np.zeros(3 * int(n))
        ctf.GetTable(0.0, 1.0, int(n), rgb)  # at j / (n - 1); far faster than GetColor
        rgb = np.clip(rgb.reshape(-1, 3), 0.0, 1.0)  # VTK's HSV may give 1 + 4e-16
        return np.linspace(0.0, 1.0, int(n)), rgb, "srgb"

    def opacity_points(self, n=LUT_SIZE, over=None):
        """Opacity control points on [0, 1], or None without ``Points``.

        ``over`` (lo, hi): the data range the positions refer to; default the
        Points' own range (ParaView rescales them to the data range on their
        own). Linear points (midpoint 0.5, sharpness 0) inside that range are
        kept; otherwise VTK's ``vtkPiecewiseFunction`` is sampled at ``n`` nodes.

        Returns
        -------
        positions : (k,) float64
        alpha : (k,) float64
        """
        if self.opacity is None:
            return None
        x, a, mid, sharp = self.opacity.T
        lo, hi = (float(x[0]), float(x[-1])) if over is None else over
        linear = np.all(mid == 0.5) and np.all(sharp == 0.0)
        if len(x) == 1:
            return np.array([0.0]), a.copy()
        if linear and x[0] >= lo and x[-1] <= hi:
            keep = _last_at_each_x(x)
            return _normalised(x, lo, hi)[keep], a[keep]
        import vtk
        pwf = vtk.vtkPiecewiseFunction()
        for row in self.opacity:
            pwf.AddPoint(*map(float, row))
        nodes = np.linspace(0.0, 1.0, int(n))
        xs = lo + nodes * (hi - lo) if hi > lo else np.full(len(nodes), lo)
        return nodes, np.array([pwf.GetValue(float(v)) for v in xs])


def _last_at_each_x(x):
    """(k,) bool: the last of the points at each x (VTK's ``AddRGBPoint`` / ``AddPoint``
    replace a point at the same x, so ParaView keeps the last)."""
    keep = np.ones(len(x), bool)
    keep[:-1] = np.diff(x) != 0
    return keep


def _normalised(x, lo=None, hi=None):
    lo = float(x[0]) if lo is None else lo
    hi = float(x[-1]) if hi is None else hi
    if hi <= lo:
        return np.zeros(len(x)) if len(x) == 1 else np.linspace(0.0, 1.0, len(x))
    return np.clip((np.asarray(x, np.float64) - lo) / (hi - lo), 0.0, 1.0)


# ----------------------------------------------------------------- reading
def _load_json(path):
    text = Path(path).read_text(encoding="utf-8")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        try:  # ParaView's reader (jsoncpp) accepts trailing commas, and its files have them
            return json.loads(re.sub(r",(\s*[\]}])", r"\1", text))
        except json.JSONDecodeError:
            raise TransferFunctionError(f"{path}: not valid JSON: {exc.msg} (line {exc.lineno}, "
                                        f"column {exc.colno})") from None


def _objects(path):
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise TransferFunctionError(f"no such ParaView colormap file: {path}")
    data = _load_json(path)
    if isinstance(data, dict):  # a single object: accepted as a one-entry file
        data = [data]
    if not isinstance(data, list) or not data:
        raise TransferFunctionError(f"{path}: a ParaView colormap file is a non-empty JSON "
                                    "array of objects")
    return path, data


def read_colormaps(path, *, skip_categorical=False) -> list:
    """Every entry of a ParaView colormap file, validated (:class:`Colormap` list);
    ``skip_categorical`` leaves out ``IndexedColors`` maps instead of refusing them.

    Raises
    ------
    TransferFunctionError
        One line naming the file, the entry and the key: not JSON, not an array
        of objects, ``RGBPoints`` / ``Points`` missing or not a multiple of 4
        numbers, x not sorted, values out of range, unknown ``ColorSpace``.
    """
    path, data = _objects(path)
    return [_entry(e, i, path) for i, e in enumerate(data)
            if not (skip_categorical and isinstance(e, dict) and "RGBPoints" not in e
                    and "IndexedColors" in e)]


def read_colormap(path, name=None) -> Colormap:
    """The entry called ``name`` (default: the first) of a ParaView colormap file
    (only that entry is validated: a preset file may hold maps we do not take)."""
    path, data = _objects(path)
    if name is None:
        return _entry(data[0], 0, path)
    for i, e in enumerate(data):
        if isinstance(e, dict) and e.get("Name") == name:
            return _entry(e, i, path)
    names = [e.get("Name") for e in data if isinstance(e, dict)]
    shown = ", ".join(repr(n) for n in names[:12]) + (", ..." if len(names) > 12 else "")
    raise TransferFunctionError(f"{path}: no colormap named {name!r}; the file has {shown}"
                                f"{_suggest(name, [n for n in names if isinstance(n, str)])}")


def _suggest(word, choices):
    import difflib
    close = difflib.get_close_matches(str(word), choices, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _numbers(value, key, where, width):
    if not isinstance(value, list) or not value:
        raise TransferFunctionError(f"{where}: {key} must be a non-empty array of numbers")
    bad = [i for i, v in enumerate(value)
           if isinstance(v, bool) or not isinstance(v, (int, float))]
    if bad:
        raise TransferFunctionError(f"{where}: {key}[{bad[0]}] is {value[bad[0]]!r}, "
                                    "not a number")
    a = np.asarray(value, np.float64)
    if not np.all(np.isfinite(a)):
        raise TransferFunctionError(f"{where}: {key}[{int(np.flatnonzero(~np.isfinite(a))[0])}]"
                                    " is not finite")
    if len(a) % width:
        what = "x, r, g, b" if key == "RGBPoints" else "x, alpha, midpoint, sharpness"
        raise TransferFunctionError(f"{where}: {key} has {len(a)} numbers, not a multiple of "
                                    f"{width} ({what} per point)")
    a = a.reshape(-1, width)
    dx = np.diff(a[:, 0])
    if np.any(dx < 0):
        i = int(np.flatnonzero(dx < 0)[0]) + 1
        raise TransferFunctionError(f"{where}: {key} x values must be sorted: point {i} has "
                                    f"x = {a[i, 0]:g} after x = {a[i - 1, 0]:g}")
    return a


def _entry(e, i, path) -> Colormap:
    if not isinstance(e, dict):
        raise TransferFunctionError(f"{path}: entry {i} is a {type(e).__name__}, not an object")
    name = e.get("Name", f"entry {i}")
    where = f"{path}: entry {i} ({name!r})"
    if not isinstance(name, str):
        raise TransferFunctionError(f"{path}: entry {i}: Name must be a string, got {name!r}")
    if "RGBPoints" not in e:
        if "IndexedColors" in e:
            raise TransferFunctionError(f"{where}: a categorical map (IndexedColors); only "
                                        "maps with RGBPoints are supported")
        raise TransferFunctionError(f"{where}: RGBPoints is missing")
    pts = _numbers(e["RGBPoints"], "RGBPoints", where, 4)
    if np.any(pts[:, 1:] < 0) or np.any(pts[:, 1:] > 1):
        k = int(np.flatnonzero(((pts[:, 1:] < 0) | (pts[:, 1:] > 1)).any(axis=1))[0])
        raise TransferFunctionError(f"{where}: RGBPoints point {k} has colour "
                                    f"{pts[k, 1:].tolist()}, outside [0, 1]")
    if len(pts) > 1 and pts[-1, 0] == pts[0, 0]:
        raise TransferFunctionError(f"{where}: RGBPoints x values span no range "
                                    f"(all {pts[0, 0]:g})")
    space = e.get("ColorSpace", DEFAULT_PARAVIEW_SPACE)
    if space not in PARAVIEW_SPACES:
        raise TransferFunctionError(f"{where}: ColorSpace {space!r} is not one of "
                                    f"{', '.join(k for k in PARAVIEW_SPACES if k != 'CIELAB')}")
    wrap = e.get("HSVWrap", 0)
    if wrap not in (0, 1, True, False):
        raise TransferFunctionError(f"{where}: HSVWrap must be 0 or 1, got {wrap!r}")
    opacity = None
    if "Points" in e:
        opacity = _numbers(e["Points"], "Points", where, 4)
        for col, key, lo, hi in ((1, "alpha", 0.0, np.inf), (2, "midpoint", 0.0, 1.0),
                                 (3, "sharpness", 0.0, 1.0)):
            bad = np.flatnonzero((opacity[:, col] < lo) | (opacity[:, col] > hi))
            if bad.size:
                rng = ">= 0" if hi == np.inf else f"in [{lo:g}, {hi:g}]"
                raise TransferFunctionError(f"{where}: Points point {int(bad[0])} has {key} "
                                            f"{opacity[bad[0], col]:g}; it must be {rng}")
    nan = e.get("NanColor")
    if nan is not None:
        ok = (isinstance(nan, list) and len(nan) in (3, 4)
              and all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v <= 1
                      for v in nan))
        if not ok:
            raise TransferFunctionError(f"{where}: NanColor must be 3 numbers in [0, 1], "
                                        f"got {nan!r}")
        nan = tuple(float(v) for v in nan[:3])
    return Colormap(name, space, bool(wrap), pts[:, 0].copy(), pts[:, 1:].copy(), opacity, nan,
                    str(path))


# ----------------------------------------------------------------- presets
BUILTIN_NAMES = ("Cool to Warm", "Viridis (matplotlib)", "Inferno (matplotlib)",
                 "Black-Body Radiation", "X Ray", "Rainbow Uniform", "Jet")


def builtin(name) -> Colormap | None:
    """The shipped ParaView preset called ``name`` (exactly, as ParaView looks
    presets up; ParaView 6's "Viridis" and "Inferno" too), or None."""
    key = str(name).strip()
    key = _ALIASES.get(key, key)
    return _builtins()[key] if key in BUILTIN_NAMES else None


_CACHE = {}


def _builtins():
    if not _CACHE:
        for m in read_colormaps(_PRESETS_FILE):
            _CACHE[m.name] = m
    return _CACHE


# ------------------------------------------------------ transfer functions
#: The opacity of a colormap without ``Points``: the presets' linear ramp.
_RAMP = ((0.0, 0.0), (1.0, 1.0))


def split_spec(spec):
    """``"FILE.json:NAME"`` -> ``("FILE.json", "NAME")``; ``"FILE.json"`` or a preset
    name -> ``(spec, None)``."""
    s = os.fspath(spec)
    head, sep, tail = s.rpartition(":")
    if sep and head.lower().endswith(".json"):
        return head, tail
    return s, None


def is_spec(spec) -> bool:
    """Whether ``spec`` names a ParaView colormap: a ``.json`` file (``:NAME``
    optional) or a shipped preset."""
    path, _ = split_spec(spec)
    return path.lower().endswith(".json") or builtin(path) is not None


def resolve_colormap(path, name=None):
    """``(Colormap, where)``: entry ``name`` of the file ``path`` (``"FILE.json:NAME"``
    too), or the shipped preset called ``path`` (then ``where`` is its name, else
    the path)."""
    p = os.fspath(path)
    if name is None:
        p, name = split_spec(p)
    if not os.path.exists(p):
        cm = builtin(p)
        if cm is not None and name in (None, cm.name):
            return cm, cm.name
    return read_colormap(p, name), p


def tf_arguments(cm, rescale=True, unit_distance=1.0, where=None) -> dict:
    """:class:`~slicer.colour.transfer.TransferFunction` arguments of a colormap (see
    ``TransferFunction.from_paraview``); ``recipe`` names the file and entry."""
    t, rgb, space = cm.colors()
    lo, hi = cm.x_range
    op = cm.opacity_points(over=None if rescale else (lo, hi))
    recipe = {"paraview": where or cm.source, "name": cm.name, "paraview_opacity": op is not None}
    if cm.nan_color is not None:
        recipe["nan_color"] = cm.nan_color
    return dict(colors=tuple(zip(t.tolist(), map(tuple, rgb.tolist()))),
                opacity=_RAMP if op is None else tuple(zip(op[0].tolist(), op[1].tolist())),
                range=None if rescale or hi <= lo else (lo, hi), color_space=space,
                unit_distance=unit_distance, name=cm.name, recipe=tuple(recipe.items()))


def _spanning(t, values):
    """Control points with end points at 0 and 1 (the constant extension made
    explicit), so a file rescaled over the points' own range keeps them in place."""
    t, values = np.asarray(t, np.float64), np.asarray(values, np.float64)
    if t[0] > 0:
        t, values = np.r_[0.0, t], np.vstack([values[:1], values])
    if t[-1] < 1:
        t, values = np.r_[t, 1.0], np.vstack([values, values[-1:]])
    return t, values


def tf_entry(tf, name=None) -> dict:
    """A transfer function as one colormap object (``TransferFunction.to_paraview``)."""
    space = tf.color_space
    if space in _EXPORT_SPACE:
        t, rgb = _spanning(tf.color_positions, tf.color_values)
    else:  # sampled at the lookup table's nodes: the same table back
        t = np.linspace(0.0, 1.0, LUT_SIZE)
        rgb, space = tf.evaluate(t)[0], "srgb"
    ot, oa = _spanning(tf.opacity_positions, tf.opacity_values[:, None])
    if tf.range is not None and tf.range[1] > tf.range[0]:
        lo, hi = tf.range
        t, ot = lo * (1 - t) + hi * t, lo * (1 - ot) + hi * ot  # the ends exactly lo, hi
    return colormap_entry(name or tf.name or "slicer", space, t, rgb, ot, oa[:, 0],
                          dict(tf.recipe).get("nan_color"))


# ----------------------------------------------------------------- writing
def colormap_entry(name, color_space, x, rgb, opacity_x=None, opacity=None,
                   nan_color=None) -> dict:
    """One ParaView colormap object.

    Parameters
    ----------
    name : str
    color_space : str
        Our colour space (``srgb`` -> ``RGB``, ``cielab`` -> ``Lab``).
    x : (k,) float
        Colour positions, data units.
    rgb : (k, 3) float
    opacity_x, opacity : (m,) float, optional
        Opacity points (written with midpoint 0.5 and sharpness 0: linear).
    nan_color : (3,) float, optional
    """
    if color_space not in _EXPORT_SPACE:
        raise TransferFunctionError(f"ParaView has no {color_space!r} colour space: sample the "
                                    "transfer function into RGB points first")
    out = {"Name": str(name), "Creator": "slicer", "ColorSpace": _EXPORT_SPACE[color_space],
           "RGBPoints": [float(v) for row in zip(x, *np.asarray(rgb, np.float64).T)
                         for v in row]}
    if opacity is not None:
        out["Points"] = [float(v) for xi, ai in zip(opacity_x, opacity)
                         for v in (xi, ai, 0.5, 0.0)]
    if nan_color is not None:
        out["NanColor"] = [float(v) for v in nan_color]
    return out


def write_colormaps(path, entries) -> str:
    """Write colormap objects (:func:`colormap_entry`) as a ParaView JSON file
    (atomically), one control point per line as ParaView's own files."""
    with atomic_write(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(_dumps(entries))
    return os.fspath(path)


def _dumps(entries) -> str:
    objects = []
    for e in entries:
        items = []
        for k, v in e.items():
            if k in ("RGBPoints", "Points"):
                rows = (", ".join(json.dumps(float(x)) for x in v[i:i + 4])
                        for i in range(0, len(v), 4))
                items.append(f"    {json.dumps(k)}: [\n      " + ",\n      ".join(rows)
                             + "\n    ]")
            else:
                items.append(f"    {json.dumps(k)}: {json.dumps(v)}")
        objects.append("  {\n" + ",\n".join(items) + "\n  }")
    return "[\n" + ",\n".join(objects) + "\n]\n"
