"""Transfer functions: scalar -> (sRGB colour, opacity per unit distance).

A transfer function (TF) is two piecewise-linear functions of the normalised
scalar ``t = (s - lo) / (hi - lo)`` in ``[0, 1]``:

* **colour**: control points ``(t_i, rgb_i)`` with ``rgb_i`` sRGB-*encoded*
  values in ``[0, 1]``, interpolated linearly in a chosen colour space
  (``srgb``: the encoded values themselves, as VTK's ``vtkColorTransferFunction``
  in RGB mode; ``oklab``, ``cielab``, ``cam16ucs``: through colour-science, then
  back to encoded sRGB, clipped to the gamut);
* **opacity**: control points ``(t_i, a_i)``, ``a_i >= 0`` an opacity *per unit
  distance*, interpolated linearly. The extinction coefficient is
  ``tau(s) = opacity(s) / unit_distance`` (VTK's ``ScalarOpacityUnitDistance``),
  so a slab of thickness ``ds`` has ``alpha = 1 - exp(-opacity * ds / unit_distance)``.

Outside the control points, and for scalars outside ``[lo, hi]``, values are
clamped (constant extension), as VTK does with clamping on.

**The lookup table is the definitive form.** :meth:`TransferFunction.lut`
samples the TF at ``n`` nodes ``t_j = j / (n - 1)`` spanning the range end to
end; every renderer (the GL shader's linearly filtered texture, the NumPy
compositor, the exact reference) classifies a scalar by *linear interpolation
of that table* (:meth:`TransferFunction.sample`). The exact reference
integrates the TF as piecewise linear in the scalar between LUT nodes, so all
renderers see exactly the same function, whatever the colour space.

A zero-width range (``lo == hi``, a constant field) maps every scalar to
``t = 0.5``.
"""

from __future__ import annotations

import difflib
import functools
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field as dc_field, replace
from typing import TYPE_CHECKING, Any, Sequence, cast

import numpy as np

from .colorspace import from_space, to_space
from ..constants import COLOR_SPACES, DEFAULT_UNIT_DISTANCE_FRACTION, LUT_SIZE, OPACITY_MODELS
from ..errors import SlicerWarning, TransferFunctionError
from ..types import RGB, ArrayLike, ColorSpace, PathLike

if TYPE_CHECKING:
    from ..model.mesh import TetMesh

__all__ = ["TransferFunction", "TransferFunctionError", "COLOR_SPACES", "PRESETS", "preset",
           "colormap_points", "parse_color", "slab_alpha", "OPACITY_MODELS", "default_transfer"]

_SPACE_ALIASES = {"rgb": "srgb", "lab": "cielab", "cie-lab": "cielab", "cie_lab": "cielab",
                  "cam16-ucs": "cam16ucs", "cam16_ucs": "cam16ucs"}



def slab_alpha(opacity, ds, unit_distance, model="exponential"):
    """Opacity of a slab of thickness ``ds`` with opacity value ``opacity``.

    Parameters
    ----------
    opacity : (...) float
        Opacity per unit distance (the TF's opacity value).
    ds : (...) float
        Slab thickness, world units (broadcast against ``opacity``).
    unit_distance : float
    model : {"exponential", "vtk-image"}

    Returns
    -------
    (...) float64
        ``1 - exp(-opacity * ds / unit_distance)`` (exponential), or
        ``1 - (1 - min(opacity, 1)) ** (ds / unit_distance)`` (vtk-image).
    """
    a = np.asarray(opacity, np.float64)
    r = np.asarray(ds, np.float64) / float(unit_distance)
    if model == "exponential":
        return -np.expm1(-a * r)
    if model == "vtk-image":
        return 1.0 - np.power(1.0 - np.clip(a, 0.0, 1.0), r)
    raise TransferFunctionError(f"unknown opacity model {model!r}; choose from "
                                f"{', '.join(OPACITY_MODELS)}")


# ------------------------------------------------------------------ colours
_HEX = re.compile(r"#?([0-9a-f]{6}|[0-9a-f]{3})")


def parse_color(c: str | Sequence[float]) -> RGB:
    """An sRGB triple in [0, 1] from ``"#rrggbb"``, ``"#rgb"``, a CSS/X11 colour
    name (``"steelblue"``, ``"Steel Blue"``; through ``matplotlib.colors.to_rgb``)
    or a sequence of three numbers in [0, 1]."""
    if isinstance(c, str):
        s = c.strip().lower()
        m = _HEX.fullmatch(s)
        if m and (s.startswith("#") or len(s) == 6):  # hex needs no matplotlib import
            h = m.group(1)
            h = "".join(ch * 2 for ch in h) if len(h) == 3 else h
            return cast(RGB, tuple(b / 255.0 for b in bytes.fromhex(h)))
        from matplotlib.colors import CSS4_COLORS, to_rgb
        name = s.replace(" ", "")
        if name in CSS4_COLORS:
            return cast(RGB, tuple(float(x) for x in to_rgb(name)))
        raise TransferFunctionError(f"unknown colour {c!r}: use '#rrggbb', a CSS colour "
                                    "name or three numbers in [0, 1]")
    try:
        v = np.asarray(c, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise TransferFunctionError(f"unknown colour {c!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise TransferFunctionError(f"a colour needs three finite numbers, got {c!r}")
    if np.any(v < 0) or np.any(v > 1):
        raise TransferFunctionError(f"colour components must be in [0, 1] (sRGB-encoded), "
                                    f"got {v.tolist()}")
    return cast(RGB, tuple(float(x) for x in v))


def _to_hex(rgb):
    return "#" + "".join(f"{int(round(float(x) * 255)):02x}" for x in rgb)


def _space(name):
    if not isinstance(name, str):
        raise TransferFunctionError(f"colour space must be a string, got {name!r}")
    key = name.strip().lower()
    key = _SPACE_ALIASES.get(key, key)
    if key not in COLOR_SPACES:
        raise TransferFunctionError(f"unknown colour space {name!r}; choose from "
                                    f"{', '.join(COLOR_SPACES)}")
    return key


def _piecewise_linear(t, xp, fp):
    """Linear interpolation of control points ``(xp, fp)`` at ``t``, constant
    outside; ``xp`` non-decreasing (an equal pair is a step: right value wins).

    Parameters
    ----------
    t : (n,) float
    xp : (k,) float
    fp : (k, c) float

    Returns
    -------
    (n, c) float64
    """
    t = np.asarray(t, np.float64)
    if len(xp) == 1:
        return np.repeat(fp[:1], len(t), axis=0)
    i = np.clip(np.searchsorted(xp, t, side="right") - 1, 0, len(xp) - 2)
    x0, x1 = xp[i], xp[i + 1]
    w = x1 - x0
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(w > 0, (t - x0) / np.where(w > 0, w, 1.0), 1.0)
    f = np.clip(f, 0.0, 1.0)[:, None]
    return fp[i] * (1.0 - f) + fp[i + 1] * f


def _positions(points, what):
    if len(points) == 0:
        raise TransferFunctionError(f"the transfer function needs at least one {what} point")
    pos = np.array([p for p, _ in points], dtype=np.float64)
    if not np.all(np.isfinite(pos)):
        raise TransferFunctionError(f"{what} positions must be finite numbers")
    if np.any(pos < 0) or np.any(pos > 1):
        bad = pos[(pos < 0) | (pos > 1)][0]
        raise TransferFunctionError(f"{what} position {bad} is outside [0, 1] (positions are "
                                    "fractions of the scalar range)")
    if np.any(np.diff(pos) < 0):
        raise TransferFunctionError(f"{what} positions must be sorted in increasing order, "
                                    f"got {pos.tolist()}")
    return pos


def _pair_list(items, what):
    out = []
    for it in items:
        if isinstance(it, dict):
            it = (it.get("position", it.get("x")), it.get("color", it.get("value")))
        try:
            p, v = it
            p = float(p)
        except (TypeError, ValueError):
            raise TransferFunctionError(f"each {what} point must be [position, value], "
                                        f"got {it!r}") from None
        out.append((p, v))
    return out


def range_pair(value, what, forms, spec="") -> tuple[float, float]:
    """``value`` as a finite ``(lo, hi)`` with ``lo <= hi``; otherwise a
    :class:`TransferFunctionError` naming ``what`` and the ``forms`` it takes
    (``spec``: the format of the numbers in the message).

    >>> range_pair([0, 2], "range", "[lo, hi]")
    (0.0, 2.0)
    """
    try:
        lo, hi = (float(x) for x in value)
    except (TypeError, ValueError):
        raise TransferFunctionError(f"{what} must be {forms}, got {value!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi < lo:
        raise TransferFunctionError(f"{what} must be finite with lo <= hi, "
                                    f"got [{lo:{spec}}, {hi:{spec}}]")
    return lo, hi


# --------------------------------------------------------------------- TF
@dataclass(frozen=True)
class TransferFunction:
    """A piecewise-linear transfer function (see the module docstring).

    Attributes
    ----------
    colors : tuple of (float, (float, float, float))
        Colour control points: position in [0, 1] of the scalar range, sRGB-encoded
        triple in [0, 1]. Positions non-decreasing.
    opacity : tuple of (float, float)
        Opacity control points: position in [0, 1], opacity per unit distance >= 0.
    range : (float, float) or None
        Scalar range ``(lo, hi)`` the positions refer to; None means the field's
        range, resolved with :meth:`with_range` before rendering.
    color_space : str
        One of :data:`COLOR_SPACES`: where colours are interpolated.
    unit_distance : float
        World distance over which the opacity value applies (> 0).
    name : str or None
        Preset it came from, if any (informational).
    recipe : tuple of (str, object)
        How it was made, when by name (``cmap``, ``opacity`` preset, ParaView
        file): scene files write these names back instead of the points (after
        checking they still give the same points). Not part of equality.
    """

    colors: tuple
    opacity: tuple
    range: tuple | None = None
    color_space: ColorSpace = "srgb"
    unit_distance: float = 1.0
    name: str | None = None
    recipe: tuple = dc_field(default=(), compare=False, repr=False)

    def __post_init__(self):
        cols = _pair_list(self.colors, "colour")
        _positions(cols, "colour")
        cols = tuple((float(p), parse_color(c)) for p, c in cols)
        ops = _pair_list(self.opacity, "opacity")
        _positions(ops, "opacity")
        op2 = []
        for p, a in ops:
            try:
                a = float(a)
            except (TypeError, ValueError):
                raise TransferFunctionError(f"opacity must be a number, got {a!r}") from None
            if not np.isfinite(a) or a < 0:
                raise TransferFunctionError(f"opacity must be a finite number >= 0 (per unit "
                                            f"distance), got {a} at position {p}")
            op2.append((float(p), a))
        rng = self.range
        if rng is not None:
            rng = range_pair(rng, "range", "[lo, hi] or 'auto'")
        try:
            ud = float(self.unit_distance)
        except (TypeError, ValueError):
            raise TransferFunctionError(f"unit_distance must be a number, "
                                        f"got {self.unit_distance!r}") from None
        if not np.isfinite(ud) or ud <= 0:
            raise TransferFunctionError(f"unit_distance must be a positive number, got {ud}")
        object.__setattr__(self, "colors", cols)
        object.__setattr__(self, "opacity", tuple(op2))
        object.__setattr__(self, "range", rng)
        object.__setattr__(self, "color_space", _space(self.color_space))
        object.__setattr__(self, "unit_distance", ud)

    # ----------------------------------------------------------- arrays
    @property
    def color_positions(self) -> np.ndarray:
        """(k,) float64: colour control-point positions."""
        return np.array([p for p, _ in self.colors], np.float64)

    @property
    def color_values(self) -> np.ndarray:
        """(k, 3) float64: colour control points, sRGB-encoded."""
        return np.array([c for _, c in self.colors], np.float64).reshape(-1, 3)

    @property
    def opacity_positions(self) -> np.ndarray:
        """(k,) float64: opacity control-point positions."""
        return np.array([p for p, _ in self.opacity], np.float64)

    @property
    def opacity_values(self) -> np.ndarray:
        """(k,) float64: opacity per unit distance at the control points."""
        return np.array([a for _, a in self.opacity], np.float64)

    @property
    def max_opacity(self) -> float:
        return float(self.opacity_values.max())

    # ----------------------------------------------------------- range
    def with_range(self, lo: float, hi: float) -> TransferFunction:
        """The same TF over the scalar range ``[lo, hi]``."""
        return replace(self, range=(float(lo), float(hi)))

    def for_mesh(self, mesh: TetMesh, field: str | None = None) -> TransferFunction:
        """This TF with an unset range resolved to the range of ``mesh``'s ``field``."""
        return self if self.range is not None else self.with_range(*mesh.scalar_range(field))

    def resolve(self, field_range: tuple[float, float]) -> TransferFunction:
        """Fill an unset range (``None``, "auto") with ``field_range``; keep a set one."""
        return self if self.range is not None else self.with_range(*field_range)

    def _require_range(self):
        if self.range is None:
            raise TransferFunctionError("the transfer function's range is unset ('auto'): "
                                        "call with_range(lo, hi) or resolve(field_range)")
        return self.range

    def scale_offset(self) -> tuple[float, float]:
        """``(scale, offset)`` with ``t = s * scale + offset`` the normalised scalar
        (before clamping to [0, 1]); a zero-width range gives ``(0, 0.5)``."""
        lo, hi = self._require_range()
        if hi > lo:
            return 1.0 / (hi - lo), -lo / (hi - lo)
        return 0.0, 0.5

    def normalize(self, scalars: ArrayLike) -> np.ndarray:
        """(...) float64: ``t`` in [0, 1] for each scalar (clamped)."""
        scale, offset = self.scale_offset()
        s = np.asarray(scalars, np.float64)
        return np.clip(s * scale + offset, 0.0, 1.0)

    # ------------------------------------------------------- evaluation
    def evaluate(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The TF at normalised positions, exactly (not through the LUT).

        Parameters
        ----------
        t : (n,) float
            Positions in [0, 1] (clamped).

        Returns
        -------
        rgb : (n, 3) float64
            sRGB-encoded colour, interpolated in :attr:`color_space`.
        opacity : (n,) float64
            Opacity per unit distance.
        """
        t = np.clip(np.asarray(t, np.float64).reshape(-1), 0.0, 1.0)
        coords = to_space(self.color_values, self.color_space)
        rgb = from_space(_piecewise_linear(t, self.color_positions, coords), self.color_space)
        # control points are reproduced bit-exactly despite the colour-space round trip
        hit = np.searchsorted(self.color_positions, t, side="right") - 1
        hit_ok = (hit >= 0) & (self.color_positions[np.clip(hit, 0, None)] == t)
        if np.any(hit_ok):
            rgb[hit_ok] = self.color_values[hit[hit_ok]]
        a = _piecewise_linear(t, self.opacity_positions, self.opacity_values[:, None])[:, 0]
        return rgb, a

    def lut(self, n: int = LUT_SIZE) -> np.ndarray:
        """The lookup table: the TF's definitive piecewise-linear form.

        Parameters
        ----------
        n : int
            Number of nodes, at ``t_j = j / (n - 1)``, ``j = 0 .. n - 1``
            (first and last nodes at the ends of the range).

        Returns
        -------
        (n, 4) float32
            sRGB-encoded RGB and, in A, opacity per unit distance (extinction
            coefficient times ``unit_distance``; not a per-slab alpha).
        """
        return _lut(self, int(n)).copy()

    def sample(self, scalars: ArrayLike, n: int = LUT_SIZE) -> tuple[np.ndarray, np.ndarray]:
        """Classify scalars by linear interpolation of the LUT (what the GL
        shader's linearly filtered texture lookup computes).

        Parameters
        ----------
        scalars : (...) float
        n : int
            LUT size.

        Returns
        -------
        rgb : (..., 3) float64
        opacity : (...) float64
            Opacity per unit distance.
        """
        s = np.asarray(scalars, np.float64)
        table = _lut(self, int(n)).astype(np.float64)
        u = self.normalize(s).reshape(-1) * (n - 1)
        i = np.minimum(np.floor(u).astype(np.int64), n - 2) if n > 1 else np.zeros(u.shape,
                                                                                   np.int64)
        f = (u - i)[:, None]
        j = np.minimum(i + 1, n - 1)
        v = table[i] * (1.0 - f) + table[j] * f
        return v[:, :3].reshape(s.shape + (3,)), v[:, 3].reshape(s.shape)

    def extinction(self, scalars: ArrayLike, n: int = LUT_SIZE) -> np.ndarray:
        """(...) float64: extinction coefficient ``tau = opacity / unit_distance``
        (per world unit), through the LUT."""
        return self.sample(scalars, n)[1] / self.unit_distance

    # ------------------------------------------------------------- I/O
    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TransferFunction:
        """Build from a scene file's ``[transfer]`` table.

        Keys: ``colors`` ([position, colour] pairs; colour a hex string, CSS
        name or RGB triple), ``opacity`` ([position, opacity per unit distance]
        pairs), ``range`` ("auto" or [lo, hi]), ``color_space``,
        ``unit_distance``; ``preset`` (a name from :data:`PRESETS`) supplies
        whatever the table leaves out. Unknown keys are ignored with a warning.
        """
        if isinstance(d, TransferFunction):
            return d
        if not isinstance(d, dict):
            raise TransferFunctionError(f"[transfer] must be a table, got {type(d).__name__}")
        known = {"colors", "opacity", "range", "color_space", "unit_distance", "preset", "name"}
        extra = set(d) - known
        if extra:  # other tools may add keys: accepted, but say so (typos show up)
            warnings.warn(f"ignoring unknown [transfer] keys: {', '.join(sorted(extra))} "
                          f"(known: {', '.join(sorted(known))})", SlicerWarning, stacklevel=2)
        base = preset(d["preset"]) if d.get("preset") else None
        if base is None and ("colors" not in d or "opacity" not in d):
            missing = [k for k in ("colors", "opacity") if k not in d]
            raise TransferFunctionError(f"[transfer] needs {' and '.join(missing)} "
                                        "(or a preset)")
        rng = d.get("range", base.range if base else None)
        if isinstance(rng, str):
            if rng.strip().lower() != "auto":
                raise TransferFunctionError(f"range must be 'auto' or [lo, hi], got {rng!r}")
            rng = None
        kw = dict(colors=d.get("colors", base.colors if base else None),
                  opacity=d.get("opacity", base.opacity if base else None),
                  range=rng,
                  color_space=d.get("color_space", base.color_space if base else "srgb"),
                  unit_distance=d.get("unit_distance", base.unit_distance if base else 1.0),
                  name=d.get("name", d.get("preset", base.name if base else None)))
        return cls(**kw)

    def to_dict(self) -> dict:
        """The ``[transfer]`` table (TOML-ready: lists, floats and strings)."""
        out = {"range": "auto" if self.range is None else [self.range[0], self.range[1]],
               "color_space": self.color_space,
               "colors": [[p, _to_hex(c) if _exact_hex(c) else list(c)] for p, c in self.colors],
               "opacity": [[p, a] for p, a in self.opacity],
               "unit_distance": self.unit_distance}
        if self.name:
            out["name"] = self.name
        return out

    @classmethod
    def from_paraview(cls, path: PathLike, name: str | None = None, *, rescale: bool = True,
                      unit_distance: float = 1.0) -> TransferFunction:
        """A ParaView colormap JSON file's entry ``name`` (default the first), or a
        shipped ParaView preset by name (``"Cool to Warm"``, ``"Jet"``, ...).

        ``rescale`` (ParaView's default when it applies a preset): the colour
        points' x range, and the opacity points' own, become the field's range
        (``range`` unset); otherwise ``range`` is the colour points' x range.
        Without ``Points`` the opacity is the presets' linear ramp. See
        ``docs/pyvista.md`` (ParaView colormaps) and :mod:`slicer.colour.paraview`.
        """
        from .paraview import resolve_colormap, tf_arguments
        cm, where = resolve_colormap(path, name)
        return cls(**tf_arguments(cm, rescale, unit_distance, where))

    def to_paraview(self, path: PathLike, name: str | None = None) -> str:
        """Write this TF as a ParaView colormap JSON file (one entry; x in data units
        when the range is set, else in [0, 1]); returns the path.

        ``srgb`` and ``cielab`` TFs are written as their control points (``RGB``,
        ``Lab``), the other spaces as RGB points at the lookup table's nodes, so
        :meth:`from_paraview` gives the same lookup table back. The opacity
        points become ``Points`` (midpoint 0.5, sharpness 0); the unit distance
        has no place in the file.
        """
        from .paraview import write_colormaps
        return write_colormaps(path, [self.paraview_entry(name)])

    def paraview_entry(self, name: str | None = None) -> dict:
        """This TF as one ParaView colormap object (see :meth:`to_paraview`)."""
        from .paraview import tf_entry
        return tf_entry(self, name)

    def scaled(self, opacity_scale: float = 1.0) -> TransferFunction:
        """The same TF with every opacity multiplied by ``opacity_scale``."""
        return replace(self, opacity=tuple((p, a * float(opacity_scale))
                                           for p, a in self.opacity))


@functools.lru_cache(maxsize=16)
def _paraview_preset(name):
    return TransferFunction.from_paraview(name)


def _exact_hex(c):
    return all(abs(round(x * 255) - x * 255) < 1e-9 for x in c)


@functools.lru_cache(maxsize=64)
def _lut(tf, n):
    if n < 2:
        raise TransferFunctionError(f"LUT size must be at least 2, got {n}")
    rgb, a = tf.evaluate(np.linspace(0.0, 1.0, n))
    out = np.empty((n, 4), np.float32)
    out[:, :3] = rgb
    out[:, 3] = a
    out.setflags(write=False)
    return out


# ----------------------------------------------------------------- presets
def colormap_points(name, n) -> tuple:
    """Colour control points of matplotlib's colormap ``name``: ``n`` entries at
    ``t_i = i / (n - 1)``, each as its 8-bit ``"#rrggbb"``.

    A listed map with ``n`` entries gives them all (``colormap_points("viridis", 256)``);
    a segmented one is sampled at its ``n`` nodes (``colormap_points("coolwarm", 33)``
    is Moreland's published 33-entry table).
    """
    import matplotlib
    from matplotlib.colors import to_hex
    try:
        cmap = matplotlib.colormaps[name].resampled(int(n))
    except KeyError:
        raise TransferFunctionError(f"matplotlib has no colormap {name!r}") from None
    return tuple((i / (n - 1), to_hex(cmap(i))) for i in range(n))


_RAMP = ((0.0, 0.0), (1.0, 1.0))

_PRESET_COLORS = {
    # van der Walt & Smith 2015; Nunez, Anderton & Renslow 2018: all 256 entries
    "viridis": lambda: colormap_points("viridis", 256),
    "cividis": lambda: colormap_points("cividis", 256),
    # Moreland, "Diverging Color Maps for Scientific Visualization" (ISVC 2009)
    "coolwarm": lambda: colormap_points("coolwarm", 33),
    # the scene-file example: blue, green, red, as the paper's figures
    "rainbow": lambda: ((0.0, "#0000ff"), (0.5, "#00ff00"), (1.0, "#ff0000")),
    "grayscale": lambda: ((0.0, "#000000"), (1.0, "#ffffff")),
}


class _Presets(Mapping):
    """The presets by name, each made on first use (so ``import slicer`` does
    not import matplotlib)."""

    def __init__(self):
        self._made = {}

    def __getitem__(self, name):
        if name not in self._made:
            colors = _PRESET_COLORS[name]()
            self._made[name] = TransferFunction(colors, _RAMP, name=name)
        return self._made[name]

    def __contains__(self, name):
        return name in _PRESET_COLORS

    def __iter__(self):
        return iter(_PRESET_COLORS)

    def __len__(self):
        return len(_PRESET_COLORS)


PRESETS = _Presets()
"""Named transfer functions: colour control points from published maps and a
linear opacity ramp from 0 to 1 per unit distance (``unit_distance`` 1, range
auto). Scale with :meth:`TransferFunction.scaled` / ``dataclasses.replace``."""

#: The transfer function used when nothing else is given.
DEFAULT_PRESET = "viridis"


def preset(name: str) -> TransferFunction:
    """The preset called ``name`` (see :data:`PRESETS`), one of the shipped
    ParaView presets (``"Cool to Warm"``, ``"Viridis (matplotlib)"``, ``"Jet"``, ...:
    :data:`slicer.colour.paraview.BUILTIN_NAMES`) or a ParaView colormap file,
    ``"FILE.json"`` or ``"FILE.json:NAME"`` (:meth:`TransferFunction.from_paraview`)."""
    key = str(name).strip().lower()
    if key not in PRESETS:
        from .paraview import BUILTIN_NAMES, builtin, is_spec
        found = builtin(name)
        if found is not None:
            return _paraview_preset(found.name)
        if is_spec(name):
            return TransferFunction.from_paraview(name)
        close = difflib.get_close_matches(str(name).strip(), BUILTIN_NAMES, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise TransferFunctionError(f"unknown transfer function preset {name!r}{hint}; choose "
                                    f"from {', '.join(PRESETS)} or ParaView's "
                                    f"{', '.join(repr(n) for n in BUILTIN_NAMES)}")
    return PRESETS[key]


def default_transfer(mesh, field=None, name=DEFAULT_PRESET) -> TransferFunction:
    """The transfer function used when none is given: preset ``name`` over the
    field's range, with ``unit_distance`` a tenth of the mesh's bounds diagonal
    (the ramp reaches 1 per unit distance, so the look does not depend on the
    mesh's scale)."""
    b = np.asarray(mesh.bounds, np.float64)
    diag = float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0
    tf = replace(preset(name), unit_distance=DEFAULT_UNIT_DISTANCE_FRACTION * diag)
    return tf.with_range(*mesh.scalar_range(field))
