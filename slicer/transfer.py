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

import functools
import re
import warnings
from dataclasses import dataclass, replace

import numpy as np

from .colorspace import from_space, to_space
from .constants import COLOR_SPACES, DEFAULT_UNIT_DISTANCE_FRACTION, LUT_SIZE, OPACITY_MODELS
from .errors import TransferFunctionError

__all__ = ["TransferFunction", "TransferFunctionError", "COLOR_SPACES", "PRESETS", "preset",
           "parse_color", "slab_alpha", "OPACITY_MODELS", "default_transfer"]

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
_HEX = re.compile(r"^#?([0-9a-fA-F]{6}|[0-9a-fA-F]{3})$")


def parse_color(c) -> tuple[float, float, float]:
    """An sRGB triple in [0, 1] from ``"#rrggbb"``, ``"#rgb"``, a CSS colour
    name (``"steelblue"``) or a sequence of three numbers in [0, 1]."""
    if isinstance(c, str):
        s = c.strip()
        m = _HEX.match(s)
        if m and (s.startswith("#") or len(s) == 6):
            h = m.group(1)
            if len(h) == 3:
                h = "".join(ch * 2 for ch in h)
            return tuple(int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4))
        from matplotlib.colors import CSS4_COLORS  # a published, fixed name table
        name = s.lower().replace(" ", "")
        if name in CSS4_COLORS:
            return parse_color(CSS4_COLORS[name])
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
    return tuple(float(x) for x in v)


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
    """

    colors: tuple
    opacity: tuple
    range: tuple | None = None
    color_space: str = "srgb"
    unit_distance: float = 1.0
    name: str | None = None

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
            try:
                lo, hi = (float(x) for x in rng)
            except (TypeError, ValueError):
                raise TransferFunctionError(f"range must be [lo, hi] or 'auto', "
                                            f"got {rng!r}") from None
            if not (np.isfinite(lo) and np.isfinite(hi)) or hi < lo:
                raise TransferFunctionError(f"range must be finite with lo <= hi, "
                                            f"got [{lo}, {hi}]")
            rng = (lo, hi)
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
    def with_range(self, lo, hi) -> "TransferFunction":
        """The same TF over the scalar range ``[lo, hi]``."""
        return replace(self, range=(float(lo), float(hi)))

    def for_mesh(self, mesh, field=None) -> "TransferFunction":
        """This TF with an unset range resolved to the range of ``mesh``'s ``field``."""
        return self if self.range is not None else self.with_range(*mesh.scalar_range(field))

    def resolve(self, field_range) -> "TransferFunction":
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

    def normalize(self, scalars) -> np.ndarray:
        """(...) float64: ``t`` in [0, 1] for each scalar (clamped)."""
        scale, offset = self.scale_offset()
        s = np.asarray(scalars, np.float64)
        return np.clip(s * scale + offset, 0.0, 1.0)

    # ------------------------------------------------------- evaluation
    def evaluate(self, t):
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

    def lut(self, n=LUT_SIZE) -> np.ndarray:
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

    def sample(self, scalars, n=LUT_SIZE):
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

    def extinction(self, scalars, n=LUT_SIZE) -> np.ndarray:
        """(...) float64: extinction coefficient ``tau = opacity / unit_distance``
        (per world unit), through the LUT."""
        return self.sample(scalars, n)[1] / self.unit_distance

    # ------------------------------------------------------------- I/O
    @classmethod
    def from_dict(cls, d) -> "TransferFunction":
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
                          f"(known: {', '.join(sorted(known))})", stacklevel=2)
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

    def scaled(self, opacity_scale=1.0) -> "TransferFunction":
        """The same TF with every opacity multiplied by ``opacity_scale``."""
        return replace(self, opacity=tuple((p, a * float(opacity_scale))
                                           for p, a in self.opacity))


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
# matplotlib's viridis and cividis (van der Walt & Smith 2015; Nunez, Anderton &
# Renslow 2018): all 256 published entries, at positions i / 255, as 8-bit hex.
_VIRIDIS = (
    "440154", "440256", "450457", "450559", "46075a", "46085c", "460a5d", "460b5e", "470d60",
    "470e61", "471063", "471164", "471365", "481467", "481668", "481769", "48186a", "481a6c",
    "481b6d", "481c6e", "481d6f", "481f70", "482071", "482173", "482374", "482475", "482576",
    "482677", "482878", "482979", "472a7a", "472c7a", "472d7b", "472e7c", "472f7d", "46307e",
    "46327e", "46337f", "463480", "453581", "453781", "453882", "443983", "443a83", "443b84",
    "433d84", "433e85", "423f85", "424086", "424186", "414287", "414487", "404588", "404688",
    "3f4788", "3f4889", "3e4989", "3e4a89", "3e4c8a", "3d4d8a", "3d4e8a", "3c4f8a", "3c508b",
    "3b518b", "3b528b", "3a538b", "3a548c", "39558c", "39568c", "38588c", "38598c", "375a8c",
    "375b8d", "365c8d", "365d8d", "355e8d", "355f8d", "34608d", "34618d", "33628d", "33638d",
    "32648e", "32658e", "31668e", "31678e", "31688e", "30698e", "306a8e", "2f6b8e", "2f6c8e",
    "2e6d8e", "2e6e8e", "2e6f8e", "2d708e", "2d718e", "2c718e", "2c728e", "2c738e", "2b748e",
    "2b758e", "2a768e", "2a778e", "2a788e", "29798e", "297a8e", "297b8e", "287c8e", "287d8e",
    "277e8e", "277f8e", "27808e", "26818e", "26828e", "26828e", "25838e", "25848e", "25858e",
    "24868e", "24878e", "23888e", "23898e", "238a8d", "228b8d", "228c8d", "228d8d", "218e8d",
    "218f8d", "21908d", "21918c", "20928c", "20928c", "20938c", "1f948c", "1f958b", "1f968b",
    "1f978b", "1f988b", "1f998a", "1f9a8a", "1e9b8a", "1e9c89", "1e9d89", "1f9e89", "1f9f88",
    "1fa088", "1fa188", "1fa187", "1fa287", "20a386", "20a486", "21a585", "21a685", "22a785",
    "22a884", "23a983", "24aa83", "25ab82", "25ac82", "26ad81", "27ad81", "28ae80", "29af7f",
    "2ab07f", "2cb17e", "2db27d", "2eb37c", "2fb47c", "31b57b", "32b67a", "34b679", "35b779",
    "37b878", "38b977", "3aba76", "3bbb75", "3dbc74", "3fbc73", "40bd72", "42be71", "44bf70",
    "46c06f", "48c16e", "4ac16d", "4cc26c", "4ec36b", "50c46a", "52c569", "54c568", "56c667",
    "58c765", "5ac864", "5cc863", "5ec962", "60ca60", "63cb5f", "65cb5e", "67cc5c", "69cd5b",
    "6ccd5a", "6ece58", "70cf57", "73d056", "75d054", "77d153", "7ad151", "7cd250", "7fd34e",
    "81d34d", "84d44b", "86d549", "89d548", "8bd646", "8ed645", "90d743", "93d741", "95d840",
    "98d83e", "9bd93c", "9dd93b", "a0da39", "a2da37", "a5db36", "a8db34", "aadc32", "addc30",
    "b0dd2f", "b2dd2d", "b5de2b", "b8de29", "bade28", "bddf26", "c0df25", "c2df23", "c5e021",
    "c8e020", "cae11f", "cde11d", "d0e11c", "d2e21b", "d5e21a", "d8e219", "dae319", "dde318",
    "dfe318", "e2e418", "e5e419", "e7e419", "eae51a", "ece51b", "efe51c", "f1e51d", "f4e61e",
    "f6e620", "f8e621", "fbe723", "fde725",
)
_CIVIDIS = (
    "00224e", "00234f", "002451", "002553", "002554", "002656", "002758", "002859", "00285b",
    "00295d", "002a5f", "002a61", "002b62", "002c64", "002c66", "002d68", "002e6a", "002e6c",
    "002f6d", "00306f", "003070", "003170", "003171", "013271", "053371", "083370", "0c3470",
    "0f3570", "123570", "143670", "163770", "18376f", "1a386f", "1c396f", "1e3a6f", "203a6f",
    "213b6e", "233c6e", "243c6e", "263d6e", "273e6e", "293f6e", "2a3f6d", "2b406d", "2d416d",
    "2e416d", "2f426d", "31436d", "32436d", "33446d", "34456c", "35456c", "36466c", "38476c",
    "39486c", "3a486c", "3b496c", "3c4a6c", "3d4a6c", "3e4b6c", "3f4c6c", "404c6c", "414d6c",
    "424e6c", "434e6c", "444f6c", "45506c", "46516c", "47516c", "48526c", "49536c", "4a536c",
    "4b546c", "4c556c", "4d556c", "4e566c", "4f576c", "50576c", "51586d", "52596d", "535a6d",
    "545a6d", "555b6d", "555c6d", "565c6d", "575d6d", "585e6d", "595e6e", "5a5f6e", "5b606e",
    "5c616e", "5d616e", "5e626e", "5e636f", "5f636f", "60646f", "61656f", "62656f", "636670",
    "646770", "656870", "656870", "666970", "676a71", "686a71", "696b71", "6a6c71", "6b6d72",
    "6c6d72", "6c6e72", "6d6f72", "6e6f73", "6f7073", "707173", "717274", "727274", "727374",
    "737475", "747475", "757575", "767676", "777776", "777777", "787877", "797977", "7a7a78",
    "7b7a78", "7c7b78", "7d7c78", "7e7c78", "7e7d78", "7f7e78", "807f78", "817f78", "828079",
    "838179", "848279", "858279", "868379", "878478", "888578", "898578", "8a8678", "8b8778",
    "8c8878", "8d8878", "8e8978", "8f8a78", "908b78", "918b78", "928c78", "928d78", "938e78",
    "948e77", "958f77", "969077", "979177", "989277", "999277", "9a9376", "9b9476", "9c9576",
    "9d9576", "9e9676", "9f9775", "a09875", "a19975", "a29975", "a39a74", "a49b74", "a59c74",
    "a69c74", "a79d73", "a89e73", "a99f73", "aaa073", "aba072", "aca172", "ada272", "aea371",
    "afa471", "b0a571", "b1a570", "b3a670", "b4a76f", "b5a86f", "b6a96f", "b7a96e", "b8aa6e",
    "b9ab6d", "baac6d", "bbad6d", "bcae6c", "bdae6c", "beaf6b", "bfb06b", "c0b16a", "c1b26a",
    "c2b369", "c3b369", "c4b468", "c5b568", "c6b667", "c7b767", "c8b866", "c9b965", "cbb965",
    "ccba64", "cdbb63", "cebc63", "cfbd62", "d0be62", "d1bf61", "d2c060", "d3c05f", "d4c15f",
    "d5c25e", "d6c35d", "d7c45c", "d9c55c", "dac65b", "dbc75a", "dcc859", "ddc858", "dec958",
    "dfca57", "e0cb56", "e1cc55", "e2cd54", "e4ce53", "e5cf52", "e6d051", "e7d150", "e8d24f",
    "e9d34e", "ead34c", "ebd44b", "edd54a", "eed649", "efd748", "f0d846", "f1d945", "f2da44",
    "f3db42", "f5dc41", "f6dd3f", "f7de3e", "f8df3c", "f9e03a", "fbe138", "fce236", "fde334",
    "fee434", "fee535", "fee636", "fee838",
)
# Moreland's cool-warm diverging map ("Diverging Color Maps for Scientific
# Visualization", ISVC 2009), his published 33-entry 8-bit table.
_COOLWARM = (
    "3b4cc0", "445acc", "4d68d7", "5775e1", "6282ea", "6c8ef1", "779af7", "82a5fb",
    "8db0fe", "98b9ff", "a3c2ff", "aec9fd", "b8d0f9", "c2d5f4", "ccd9ee", "d5dbe6",
    "dddddd", "e5d8d1", "ecd3c5", "f1ccb9", "f5c4ad", "f7bba0", "f7b194", "f7a687",
    "f49a7b", "f18d6f", "ec7f63", "e57058", "de604d", "d55042", "cb3e38", "c0282f",
    "b40426",
)
_RAMP = ((0.0, 0.0), (1.0, 1.0))

PRESETS = {
    "viridis": TransferFunction(tuple((i / 255, "#" + h) for i, h in enumerate(_VIRIDIS)), _RAMP,
                                name="viridis"),
    "cividis": TransferFunction(tuple((i / 255, "#" + h) for i, h in enumerate(_CIVIDIS)), _RAMP,
                                name="cividis"),
    "coolwarm": TransferFunction(tuple((i / 32, "#" + h) for i, h in enumerate(_COOLWARM)),
                                 _RAMP, name="coolwarm"),
    # the scene-file example: blue, green, red, as the paper's figures
    "rainbow": TransferFunction(((0.0, "#0000ff"), (0.5, "#00ff00"), (1.0, "#ff0000")),
                                _RAMP, name="rainbow"),
    "grayscale": TransferFunction(((0.0, "#000000"), (1.0, "#ffffff")), _RAMP,
                                  name="grayscale"),
}
"""Named transfer functions: colour control points from published maps and a
linear opacity ramp from 0 to 1 per unit distance (``unit_distance`` 1, range
auto). Scale with :meth:`TransferFunction.scaled` / ``dataclasses.replace``."""

#: The transfer function used when nothing else is given.
DEFAULT_PRESET = "viridis"


def preset(name) -> TransferFunction:
    """The preset called ``name`` (see :data:`PRESETS`)."""
    key = str(name).strip().lower()
    if key not in PRESETS:
        raise TransferFunctionError(f"unknown transfer function preset {name!r}; choose from "
                                    f"{', '.join(PRESETS)}")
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
