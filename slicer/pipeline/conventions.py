"""pyvista's volume arguments with pyvista's meaning: the one conversion.

``slicer.render(mesh, cmap="magma", opacity="sigmoid", clim=[0, 1],
camera_position="xz", window_size=(800, 600))`` means what
``pyvista.Plotter.add_volume`` (and the plotter's camera) means by the same
arguments: the colours and opacities pyvista hands VTK (``cmap`` sampled at
``n_colors`` nodes into 8-bit entries, ``opacity`` presets and arrays exactly as
``pyvista.opacity_transfer_function`` builds them, clipped at 0.998 as its
``LookupTable.to_opacity_tf``), its ``clim`` rules and its camera forms
(built on :meth:`View.from_camera`). :func:`pyvista_arguments` is the entry
point the front door (and the viewer) calls. Conventions and their tests:
``docs/pyvista.md``.
"""

from __future__ import annotations

import difflib
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..constants import DEFAULT_VIEW_ANGLE, PYVISTA_MAX_OPACITY, PYVISTA_N_COLORS
from ..errors import SlicerError, SlicerWarning, TransferFunctionError, ViewError
from ..colour.transfer import TransferFunction, parse_color, range_pair
from ..model.view import View, reset_camera_distance

__all__ = ["PYVISTA_ARGS", "OPACITY_PRESETS", "CAMERA_STRINGS", "pyvista_arguments",
           "PyvistaArgs", "opacity_table", "opacity_points", "cmap_colors", "clim_range",
           "parse_camera_position", "camera_view", "transfer_with"]

#: The pyvista-named arguments :func:`slicer.render` accepts (``background`` is
#: one of its own parameters and takes pyvista's colour forms too).
PYVISTA_ARGS = ("scalars", "clim", "cmap", "n_colors", "opacity", "opacity_unit_distance",
                "window_size", "camera_position", "parallel_projection")

_SIGMOID = {f"sigmoid_{k}": float(k) for k in (*range(1, 11), 15, 20)}
#: pyvista's opacity presets (``pyvista.opacity_transfer_function``); only these
#: have a reversed ``_r`` form there.
OPACITY_PRESETS = (("linear", "linear_r", "geom", "geom_r", "sigmoid", "sigmoid_r")
                   + tuple(_SIGMOID) + tuple(f"sigmoid_{k}_r" for k in range(3, 11))
                   + ("foreground",))

#: pyvista's ``camera_position`` strings (``Renderer.CAMERA_STR_ATTR_MAP``);
#: ``"-xy"`` & co. are ``view_xy(negative=True)`` (our spelling).
CAMERA_STRINGS = ("xy", "xz", "yz", "yx", "zx", "zy", "iso")
#: ``pyvista.plotting.helpers.view_vectors``: (camera -> focal point reversed, view-up).
_VIEW_VECTORS = {"xy": ((0, 0, 1), (0, 1, 0)), "yx": ((0, 0, -1), (1, 0, 0)),
                 "xz": ((0, -1, 0), (0, 0, 1)), "zx": ((0, 1, 0), (1, 0, 0)),
                 "yz": ((1, 0, 0), (0, 0, 1)), "zy": ((-1, 0, 0), (0, 1, 0))}
#: The scene's view entries a ``camera_position`` replaces.
CAMERA_REPLACES = ("direction", "view_up", "focal_point", "azimuth", "elevation",
                   "parallel_scale", "distance")
#: pyvista's theme camera: ``position`` (iso view, relative to the focal point) and ``viewup``.
_THEME_POSITION, _THEME_VIEWUP = (1.0, 1.0, 1.0), (0.0, 0.0, 1.0)


def _suggest(word, choices):
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


# ------------------------------------------------------------------ opacity
def _preset_table(name, n):
    """pyvista's uint8 table of opacity preset ``name`` (its own expressions)."""
    base, rev = (name[:-2], True) if name.endswith("_r") and name != "geom_r" else (name, False)
    sigmoid = lambda a: np.array(1 / (1 + np.exp(-np.linspace(-a, a, n))) * 255,  # noqa: E731
                                 dtype=np.uint8)
    if base == "linear":
        t = np.linspace(0, 255, n, dtype=np.uint8)
    elif base == "geom":
        t = np.geomspace(1e-6, 255, n, dtype=np.uint8)
    elif base == "geom_r":
        t = np.geomspace(255, 1e-6, n, dtype=np.uint8)
    elif base == "sigmoid":
        t = sigmoid(10.0)
    elif base in _SIGMOID:
        t = sigmoid(_SIGMOID[base])
    else:  # foreground
        t = np.hstack((0, [255] * (n - 1))).astype(np.uint8)
    return t[::-1] if rev else t


def opacity_table(mapping, n_colors=PYVISTA_N_COLORS, *, kind="quadratic") -> np.ndarray:
    """pyvista's opacity table for ``mapping``: ``n_colors`` values in 0..255.

    Parameters
    ----------
    mapping : str, float or (k,) float
        A preset name (:data:`OPACITY_PRESETS`); one opacity in [0, 1] for every
        entry (``LookupTable.apply_opacity``); or values interpolated over the
        table as ``pyvista.opacity_transfer_function(mapping, n_colors, kind=kind)``
        does (normalised to [0, 1] first when outside it; ``n_colors`` values
        are the table itself, 0..255).
    n_colors : int
    kind : str
        ``scipy.interpolate.interp1d``'s kind. ``add_volume`` goes through
        ``LookupTable.apply_opacity``, whose default is ``"quadratic"`` (the
        function's own default is ``"linear"``); fewer than 3 values fall back
        to linear, as in pyvista.

    Returns
    -------
    (n_colors,) float64
        Whole numbers 0..255 (pyvista's uint8 table).
    """
    n = _n_colors(n_colors)
    if isinstance(mapping, str):
        if mapping not in OPACITY_PRESETS:
            raise TransferFunctionError(f"unknown opacity {mapping!r}: use one of pyvista's "
                                        f"presets ({', '.join(OPACITY_PRESETS[:6])}, "
                                        f"sigmoid_1 .. sigmoid_20, foreground) or a list of "
                                        f"values{_suggest(mapping, OPACITY_PRESETS)}")
        return _preset_table(mapping, n).astype(np.float64)
    if isinstance(mapping, (int, float, np.number)) and not isinstance(mapping, bool):
        if not 0 <= float(mapping) <= 1:
            raise TransferFunctionError(f"a single opacity must be in [0, 1], got {mapping}")
        return np.full(n, np.float64(np.uint8(float(mapping) * 255)))
    try:
        m = np.asarray(mapping, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise TransferFunctionError(f"opacity must be a preset name, a number or a list of "
                                    f"numbers, got {mapping!r}") from None
    if m.size == 0 or not np.all(np.isfinite(m)):
        raise TransferFunctionError("opacity values must be finite numbers (at least one)")
    if m.size > n:
        raise TransferFunctionError(f"opacity has {m.size} values, more than n_colors = {n}")
    if m.size == n:  # pyvista's table as it is (0..255, truncated to uint8)
        if m.min() < 0 or m.max() > 255:
            raise TransferFunctionError(f"an opacity array of n_colors ({n}) values is "
                                        "pyvista's table: values in 0..255")
        if m.max() <= 1 and np.any(m != np.round(m)):
            raise TransferFunctionError(f"an opacity array of n_colors ({n}) values is "
                                        "pyvista's 0..255 table (pyvista truncates fractions "
                                        "to 0): multiply by 255, or pass fewer values")
        return m.astype(np.uint8).astype(np.float64)
    if m.max() > 1.0 or m.min() < 0.0:
        span = m.max() - m.min()
        m = (m - m.min()) / span if span > 0 else np.zeros_like(m)
    xo = np.linspace(0, n, len(m), dtype=np.int_)
    xx = np.linspace(0, n, n, dtype=np.int_)
    try:
        from scipy.interpolate import interp1d
        vals = np.clip(interp1d(xo, m, kind=kind)(xx), 0.0, 1.0)
    except ValueError:  # too few values for the kind: pyvista falls back to np.interp
        return (np.interp(xx, xo, m) * 255).astype(np.uint8).astype(np.float64)
    return (vals * 255.0).astype(np.uint8).astype(np.float64)


def opacity_points(mapping, n_colors=PYVISTA_N_COLORS, *, kind="quadratic") -> tuple:
    """Opacity control points of ``mapping`` as pyvista hands them to VTK: the
    table / 255 at ``t_i = i / (n_colors - 1)``, clipped at 0.998
    (``LookupTable.to_opacity_tf``)."""
    a = np.minimum(opacity_table(mapping, n_colors, kind=kind) / 255.0, PYVISTA_MAX_OPACITY)
    n = len(a)
    if n == 1:
        return ((0.0, float(a[0])),)
    return tuple((i / (n - 1), float(v)) for i, v in enumerate(a))


def _n_colors(n):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise TransferFunctionError(f"n_colors must be a positive integer, got {n!r}")
    return int(n)


# ------------------------------------------------------------------ colours
def cmap_colors(cmap, n_colors=PYVISTA_N_COLORS) -> tuple:
    """Colour control points of ``cmap`` as pyvista builds them: the map sampled at
    ``n_colors`` nodes ``t_i = i / (n - 1)``, each channel truncated to 8 bits
    (``LookupTable.apply_cmap``).

    ``cmap``: a matplotlib colormap name or object, a list of colour names (a
    ``ListedColormap``: piecewise constant, as in pyvista), or one of our presets
    or the shipped ParaView presets by name (``"grayscale"``, ``"Cool to Warm"``).
    """
    n = _n_colors(n_colors)
    import matplotlib
    from matplotlib.colors import Colormap, ListedColormap
    if isinstance(cmap, (list, tuple)):
        try:
            obj = ListedColormap([parse_color(c) for c in cmap])
        except TransferFunctionError as exc:
            raise TransferFunctionError(f"cmap list: {exc}") from None
    elif isinstance(cmap, Colormap):
        obj = cmap
    elif isinstance(cmap, str):
        try:
            obj = matplotlib.colormaps[cmap]
        except KeyError:
            obj = _named_tf_colormap(cmap)
    else:
        raise TransferFunctionError(f"cmap must be a colormap name, a matplotlib colormap or a "
                                    f"list of colours, got {type(cmap).__name__}")
    values = np.asarray(obj(np.linspace(0, 1, n)), np.float64)[:, :3] * 255
    rgb = values.astype(np.uint8) / 255.0
    return tuple((i / (n - 1) if n > 1 else 0.0, tuple(float(x) for x in c))
                 for i, c in enumerate(rgb))


def _named_tf_colormap(name):
    """Our presets and the shipped ParaView presets as a callable t -> RGBA."""
    from ..colour.transfer import PRESETS, preset
    from ..colour.paraview import builtin
    if name.strip().lower() in PRESETS or builtin(name) is not None:
        tf = preset(name)
        return lambda t: np.c_[tf.evaluate(t)[0], np.ones(len(t))]
    import matplotlib
    choices = list(matplotlib.colormaps) + list(PRESETS)
    raise TransferFunctionError(f"unknown cmap {name!r}: not a matplotlib colormap, a slicer "
                                f"preset or a shipped ParaView preset{_suggest(name, choices)}")


def clim_range(clim, data_range) -> tuple[float, float]:
    """pyvista's ``clim``: None -> the data range; one number c -> (-c, c); a pair."""
    if clim is None:
        return tuple(float(x) for x in data_range)
    if isinstance(clim, (int, float, np.number)) and not isinstance(clim, bool):
        clim = (-float(clim), float(clim))
    return range_pair(clim, "clim", "[lo, hi] or one number c (meaning [-c, c])", spec="g")


def transfer_with(tf, *, cmap=None, n_colors=None, opacity=None, clim=None,
                  unit_distance=None, data_range=None, paraview=None) -> TransferFunction:
    """``tf`` with pyvista's arguments applied: ``cmap`` (and ``n_colors``) replace
    the colours (interpolated in sRGB, as VTK's RGB space), ``opacity`` the
    opacity points, ``clim`` the range (None keeps ``tf``'s, else the data range),
    ``unit_distance`` the unit distance. ``n_colors`` is the size of the ``cmap``
    and ``opacity`` tables (alone it is an error). ``paraview``
    (``"FILE.json[:NAME]"`` or a shipped ParaView preset) replaces the colours, and
    the opacity when the file has ``Points``. The TF remembers the names
    (``recipe``), so a saved scene keeps ``cmap = "magma"`` rather than 256 colours."""
    recipe = dict(tf.recipe)
    kw = {}
    n = PYVISTA_N_COLORS if n_colors is None else _n_colors(n_colors)
    if n_colors is not None and cmap is None and opacity is None:
        raise TransferFunctionError("n_colors is the size of the cmap and opacity tables: "
                                    "give cmap or opacity with it")
    if cmap is not None and paraview is not None:
        raise TransferFunctionError("cmap and a ParaView colormap both give the colours; "
                                    "give one")
    if paraview is not None:
        base = TransferFunction.from_paraview(paraview)
        kw.update(colors=base.colors, color_space=base.color_space, name=base.name)
        for k in ("cmap", "n_colors", "nan_color"):
            recipe.pop(k, None)
        recipe.update(base.recipe)
        if recipe["paraview_opacity"] and opacity is None:
            kw["opacity"] = base.opacity
        recipe["paraview_opacity"] = "opacity" in kw
    if cmap is not None:
        kw.update(colors=cmap_colors(cmap, n), color_space="srgb",
                  name=cmap if isinstance(cmap, str) else getattr(cmap, "name", None))
        for k in ("paraview", "nan_color", "paraview_opacity"):
            recipe.pop(k, None)
        if isinstance(cmap, str):
            recipe.update(cmap=cmap, n_colors=n)
    if opacity is not None:
        kw["opacity"] = opacity_points(opacity, n)
        recipe.pop("paraview_opacity", None)
        if isinstance(opacity, str) or np.ndim(opacity) == 0:
            recipe.update(opacity=opacity, opacity_n_colors=n)
        else:
            recipe.update(opacity=tuple(float(x) for x in np.ravel(opacity)), opacity_n_colors=n)
    if clim is not None or data_range is not None and tf.range is None:
        kw["range"] = clim_range(clim, data_range if data_range is not None else tf.range)
    if unit_distance is not None:
        try:
            kw["unit_distance"] = float(unit_distance)
        except (TypeError, ValueError):
            raise TransferFunctionError(f"opacity_unit_distance must be a number, got "
                                        f"{unit_distance!r}") from None
    return replace(tf, recipe=tuple(recipe.items()), **kw) if kw else tf


# ------------------------------------------------------------------- camera
def parse_camera_position(cp):
    """Validate a ``camera_position``: a string (:data:`CAMERA_STRINGS`, or one
    with a leading ``-``), a view vector (3 numbers) or ``[position, focal point,
    view up]``. Returns it as a string, a 3-tuple or a tuple of three 3-tuples."""
    if isinstance(cp, str):
        s = cp.strip().lower()
        if s.lstrip("-") not in CAMERA_STRINGS or s.count("-") > 1 or s == "-iso":
            raise ViewError(f"unknown camera_position {cp!r}: use one of "
                            f"{', '.join(CAMERA_STRINGS)} (or -xy, ... from the other side), a "
                            f"view vector or [position, focal point, view up]"
                            f"{_suggest(s, CAMERA_STRINGS)}")
        return s
    try:
        a = np.asarray(cp, dtype=np.float64)
    except (TypeError, ValueError):
        raise ViewError(f"camera_position must be a string, 3 numbers or 3 triples, "
                        f"got {cp!r}") from None
    if a.shape not in ((3,), (3, 3)) or not np.all(np.isfinite(a)):
        raise ViewError(f"camera_position must be a view vector (3 numbers) or [position, "
                        f"focal point, view up] (3 triples), got shape {a.shape}")
    if a.shape == (3,):
        if not np.any(a):
            raise ViewError("camera_position: the view vector must not be zero")
        return tuple(float(x) for x in a)
    return tuple(tuple(float(x) for x in row) for row in a)


def camera_view(camera_position, bounds, *, projection="parallel",
                view_angle=DEFAULT_VIEW_ANGLE, size=(1, 1), parallel_scale=None) -> View:
    """The :class:`View` pyvista's camera has after ``camera_position`` is set.

    Strings and view vectors point the camera as ``Renderer.view_vector`` does
    (pyvista's theme view-up (0, 0, 1) for vectors and ``"iso"``) and then
    place it as VTK's ``ResetCamera`` (focal point at the bounds' centre, the
    bounding sphere fitted to the view angle, the horizontal one for images
    taller than wide); ``[position, focal point, view up]`` is used as it is. A parallel
    view gets pyvista's ``enable_parallel_projection`` scale,
    ``distance * sin(view_angle / 2)``, unless ``parallel_scale`` is given.
    """
    cp = parse_camera_position(camera_position)
    va = float(view_angle)
    if isinstance(cp, tuple) and len(cp) == 3 and isinstance(cp[0], tuple):
        position, focal, up = (np.asarray(r, np.float64) for r in cp)
    else:
        if isinstance(cp, str):
            neg = cp.startswith("-")
            key = cp.lstrip("-")
            if key == "iso":
                vec, up = np.array(_THEME_POSITION), np.array(_THEME_VIEWUP)
            else:
                vec, up = (np.array(v, np.float64) for v in _VIEW_VECTORS[key])
            vec = -vec if neg else vec
        else:
            vec, up = np.asarray(cp, np.float64), np.array(_THEME_VIEWUP)
        b = np.asarray(bounds, np.float64).reshape(3, 2)
        focal = b.mean(axis=1)
        radius = 0.5 * float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0
        w, h = (float(x) for x in size)
        angle = va
        if w < h:  # VTK ResetCamera: the sphere fits the (narrower) horizontal angle
            angle = float(np.degrees(2 * np.arctan(np.tan(np.radians(va) / 2) * (w / h))))
        vn = vec / np.linalg.norm(vec)
        if abs(np.dot(up / np.linalg.norm(up), vn)) > 0.999:  # VTK's fallback, with its warning
            warnings.warn("camera_position: view-up is parallel to the view direction; "
                          "using VTK's replacement (-up_z, up_x, up_y)", SlicerWarning,
                          stacklevel=3)
            up = np.array([-up[2], up[0], up[1]])
        position = focal + vn * reset_camera_distance(radius, angle)
    distance = float(np.linalg.norm(focal - position))
    if parallel_scale is None:
        parallel_scale = distance * float(np.sin(np.radians(va) / 2))
    view = View.from_camera(position, focal, up, projection="perspective", view_angle=va,
                            parallel_scale=parallel_scale)
    return view if projection == "perspective" else view.with_projection(projection)


# ------------------------------------------------------------- the front door
@dataclass(frozen=True)
class PyvistaArgs:
    """pyvista's arguments, validated (None: not given). :func:`pyvista_arguments`
    builds it; the front door applies it with :meth:`scene`, :meth:`transfer` and
    :meth:`view`."""

    scalars: str | None = None
    clim: object = None
    cmap: object = None
    n_colors: int | None = None
    opacity: object = None
    opacity_unit_distance: float | None = None
    window_size: tuple | None = None
    camera_position: object = None
    parallel_projection: bool | None = None

    def merged(self, name, ours, given):
        """``given`` (a pyvista argument) or ``ours`` (our name for it); both only if equal."""
        if given is None:
            return ours
        if ours is not None and _differs(ours, given):
            raise SlicerError(f"{name} and {_OURS[name]} name the same thing; give one")
        return given

    @property
    def any_transfer(self) -> bool:
        return any(x is not None for x in (self.clim, self.cmap, self.n_colors, self.opacity,
                                           self.opacity_unit_distance))

    def scene(self, scene):
        """``scene`` with the field, image size, camera and projection set."""
        projection = None if self.parallel_projection is None else \
            ("parallel" if self.parallel_projection else "perspective")
        if self.camera_position is not None:  # pyvista's camera: nothing of the old one stays
            scene = replace(scene, **{k: None for k in CAMERA_REPLACES})
        return scene.override(field=self.scalars, size=self.window_size,
                              camera_position=self.camera_position, projection=projection)

    def transfer(self, tf, data_range=None) -> TransferFunction:
        """``tf`` with ``cmap``, ``n_colors``, ``opacity``, ``clim`` and the unit distance."""
        if not self.any_transfer:
            return tf
        return transfer_with(tf, cmap=self.cmap, n_colors=self.n_colors, opacity=self.opacity,
                             clim=self.clim, unit_distance=self.opacity_unit_distance,
                             data_range=data_range)

    def view(self, view) -> View:
        """An explicit ``view`` with ``parallel_projection`` applied (pyvista's toggle)."""
        if self.camera_position is not None:
            raise ViewError("give either view or camera_position, not both")
        if self.parallel_projection is None:
            return view
        if self.parallel_projection:
            return view.with_projection("parallel")
        return view.with_projection("perspective")


_OURS = {"scalars": "field", "window_size": "size"}


def _differs(a, b):
    try:
        return not np.array_equal(np.asarray(a), np.asarray(b))
    except (TypeError, ValueError):
        return a != b


def pyvista_arguments(kwargs) -> PyvistaArgs:
    """Validate pyvista-named keyword arguments (unknown names get a suggestion)."""
    kwargs = dict(kwargs)
    for alias, name in (("rng", "clim"), ("colormap", "cmap")):  # pyvista's aliases
        if alias in kwargs:
            kwargs.setdefault(name, kwargs.pop(alias))
    unknown = [k for k in kwargs if k not in PYVISTA_ARGS]
    if unknown:
        k = unknown[0]
        raise TypeError(f"unexpected argument {k!r}{_suggest(k, PYVISTA_ARGS)} (pyvista's "
                        f"names accepted: {', '.join(PYVISTA_ARGS)})")
    a = PyvistaArgs(**kwargs)
    if a.scalars is not None and not isinstance(a.scalars, str):
        raise SlicerError("scalars must be the name of a point field (arrays: add them to "
                          "the mesh with TetMesh.with_field)")
    if a.window_size is not None:
        from ..images import check_size
        a = replace(a, window_size=check_size(a.window_size, SlicerError, "window_size"))
    if a.camera_position is not None:
        a = replace(a, camera_position=parse_camera_position(a.camera_position))
    if a.parallel_projection is not None and not isinstance(a.parallel_projection,
                                                            (bool, np.bool_)):
        raise ViewError(f"parallel_projection must be True or False, got "
                        f"{a.parallel_projection!r}")
    if a.n_colors is not None:
        _n_colors(a.n_colors)
    if a.opacity is not None:
        opacity_table(a.opacity, a.n_colors or PYVISTA_N_COLORS)  # fails early
    if a.clim is not None:
        clim_range(a.clim, (0.0, 1.0))
    return a


# ---------------------------------------------------------------- scene files
#: ``[transfer]`` keys that name colours or opacity the pyvista / ParaView way.
TRANSFER_KEYS = ("cmap", "n_colors", "paraview")


def _flat_numbers(x):
    return (isinstance(x, list) and bool(x)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x))


def transfer_from_table(d, base_dir=None) -> TransferFunction:
    """A scene's ``[transfer]`` table, with ``cmap = "magma"``, ``n_colors``,
    ``opacity = "sigmoid"`` (or a flat list of numbers, pyvista's array form) and
    ``paraview = "FILE.json"`` (with ``name``, the entry) on top of
    :meth:`TransferFunction.from_dict`'s keys, which override what these supply.
    A relative ``paraview`` path is also looked for in ``base_dir``."""
    import os
    if not isinstance(d, dict):
        return TransferFunction.from_dict(d)
    op = d.get("opacity")
    named_opacity = (isinstance(op, (str, int, float)) and not isinstance(op, bool)
                     or _flat_numbers(op))
    if not named_opacity and not any(k in d for k in TRANSFER_KEYS):
        return TransferFunction.from_dict(d)
    rest = {k: v for k, v in d.items() if k not in TRANSFER_KEYS and k != "opacity"}
    if "cmap" in d and "paraview" in d:
        raise TransferFunctionError("[transfer] takes one of cmap or paraview, not both")
    for k in ("colors", "preset"):
        if k in d and ("cmap" in d or "paraview" in d):
            other = "cmap" if "cmap" in d else "paraview"
            raise TransferFunctionError(f"[transfer] {other} and {k} both give the colours; "
                                        "give one")
    n = d.get("n_colors", PYVISTA_N_COLORS)
    _n_colors(n)
    if "n_colors" in d and "cmap" not in d and not named_opacity:
        raise TransferFunctionError("[transfer] n_colors is the size of the cmap and opacity "
                                    "tables: give cmap or a named opacity with it")
    recipe = {}
    if op is not None and not named_opacity:
        rest["opacity"] = op
    if "paraview" in d:
        path = d["paraview"]
        if not isinstance(path, str):
            raise TransferFunctionError(f"[transfer] paraview must be a file name, got {path!r}")
        if base_dir and not os.path.isabs(path) and not os.path.exists(path) \
                and os.path.exists(os.path.join(base_dir, path)):
            path = os.path.join(base_dir, path)
        base = TransferFunction.from_paraview(path, d.get("name"))
        recipe.update(base.recipe)
        rest.update(colors=base.colors, name=base.name)
        rest.setdefault("color_space", base.color_space)
        if op is None:
            rest["opacity"] = base.opacity
    elif "cmap" in d:
        rest.update(colors=cmap_colors(d["cmap"], n), name=rest.get("name", d["cmap"]))
        recipe.update(cmap=d["cmap"], n_colors=n)
        if op is None:
            op, named_opacity = "linear", True
    if named_opacity:
        rest["opacity"] = opacity_points(op, n)
        recipe.update(opacity=op if isinstance(op, (str, int, float)) else
                      tuple(float(v) for v in op), opacity_n_colors=n)
    elif "opacity" not in rest and "preset" not in rest:
        raise TransferFunctionError("[transfer] needs opacity (points, a pyvista preset "
                                    "or a list of values)")
    return replace(TransferFunction.from_dict(rest), recipe=tuple(recipe.items()))


def transfer_table(tf) -> dict:
    """``tf.to_dict()``, with the names it was made from (``cmap``, ``opacity``
    preset, ``paraview`` file) in place of the points they still give."""
    out = tf.to_dict()
    r = dict(tf.recipe)
    n = PYVISTA_N_COLORS
    if isinstance(r.get("cmap"), str) and tf.colors == cmap_colors(r["cmap"], r["n_colors"]):
        n = r["n_colors"]
        out.pop("colors")
        out.update(cmap=r["cmap"])
        if n != PYVISTA_N_COLORS:
            out["n_colors"] = n
        if out.get("name") == r["cmap"]:
            out.pop("name")
    elif "paraview" in r:
        try:
            base = TransferFunction.from_paraview(r["paraview"], None if r["paraview"] == r["name"]
                                                  else r["name"])
        except TransferFunctionError:  # the file is gone: the points are all there is
            base = None
        if base is not None and base.colors == tf.colors:
            out.pop("colors")
            out.update(paraview=r["paraview"], name=r["name"])
            if r.get("paraview_opacity") and base.opacity == tf.opacity:
                out.pop("opacity")
    if "opacity" in r and "opacity" in out and tf.opacity == opacity_points(
            r["opacity"], r["opacity_n_colors"]):
        if "cmap" not in out and r["opacity_n_colors"] != PYVISTA_N_COLORS:
            out["n_colors"] = n = r["opacity_n_colors"]
        if r["opacity_n_colors"] == n:
            out["opacity"] = r["opacity"] if isinstance(r["opacity"], (str, int, float)) \
                else list(r["opacity"])
    return out
