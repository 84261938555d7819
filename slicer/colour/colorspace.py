"""sRGB <-> CIE XYZ <-> CIELAB, Oklab, CAM16-UCS: the toolkit's one colour
conversion, through colour-science.

Transfer functions interpolate their colours in these spaces
(:mod:`slicer.colour.transfer`, see ``docs/optics.md``); the metrics measure CIEDE2000
in CIELAB (:mod:`slicer.colour.metrics`, see ``docs/quality.md``).

sRGB is IEC 61966-2-1's: its transfer function (colour-science's ``"sRGB"``
CCTF), its RGB -> XYZ matrix and its white point D65 (CIE 1931 2 degree,
xy = (0.3127, 0.3290)), which is also CIELAB's reference white. The standard's
matrix has 4-decimal entries, so RGB (1, 1, 1) lands at xy (0.31272, 0.32900):
sRGB white is L* = 100, a* = 0.0077, b* = 0.0035 (a CIEDE2000 of 0.012 from
neutral).
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

from ..constants import COLOR_SPACES
from ..errors import TransferFunctionError

__all__ = ["srgb_to_xyz", "xyz_to_linear_srgb", "srgb_to_lab", "lab_to_srgb", "to_space",
           "from_space", "srgb_white"]


def _quiet():
    # colour-science warns about values outside a function's domain (negative
    # XYZ of out-of-gamut colours, ...): those are clipped or kept on purpose
    return warnings.catch_warnings(action="ignore")


@functools.lru_cache(maxsize=1)
def _srgb():
    """sRGB's RGB -> XYZ matrix, its exact inverse (round trips to ~1e-14) and
    its white point xy."""
    import colour
    cs = colour.RGB_COLOURSPACES["sRGB"]
    m = np.array(cs.matrix_RGB_to_XYZ, np.float64)
    out = m, np.linalg.inv(m), np.array(cs.whitepoint, np.float64)
    for a in out:
        a.setflags(write=False)
    return out


def srgb_white() -> np.ndarray:
    """(2,) float64: the CIE xy of sRGB's white point (D65), CIELAB's reference white."""
    return _srgb()[2]


def srgb_to_xyz(rgb) -> np.ndarray:
    """(..., 3) sRGB-encoded values in [0, 1] -> CIE XYZ (Y = 1 for white)."""
    import colour
    m = _srgb()[0]
    with _quiet():
        return colour.cctf_decoding(np.asarray(rgb, np.float64), function="sRGB") @ m.T


def xyz_to_linear_srgb(xyz) -> np.ndarray:
    """(..., 3) CIE XYZ -> linear (not encoded) sRGB, unclipped."""
    return np.asarray(xyz, np.float64) @ _srgb()[1].T


def srgb_to_lab(rgb) -> np.ndarray:
    """(..., 3) sRGB-encoded values in [0, 1] -> CIELAB (reference white D65)."""
    import colour
    with _quiet():
        return colour.XYZ_to_Lab(srgb_to_xyz(rgb), srgb_white())


def lab_to_srgb(lab) -> np.ndarray:
    """(..., 3) CIELAB -> sRGB-encoded values (unclipped): the inverse of :func:`srgb_to_lab`."""
    import colour
    with _quiet():
        lin = xyz_to_linear_srgb(colour.Lab_to_XYZ(np.asarray(lab, np.float64), srgb_white()))
        return colour.cctf_encoding(lin, function="sRGB")


def _check(space):
    if space not in COLOR_SPACES:
        raise TransferFunctionError(f"unknown colour space {space!r}; choose from {', '.join(COLOR_SPACES)}")


def to_space(rgb, space) -> np.ndarray:
    """(..., 3) sRGB-encoded values -> coordinates in ``space`` (one of
    :data:`~slicer.constants.COLOR_SPACES`; ``srgb`` is the encoded values
    themselves). CAM16-UCS uses colour-science's default (sRGB) viewing conditions."""
    _check(space)
    rgb = np.asarray(rgb, np.float64)
    if space == "srgb":
        return rgb.copy()
    if space == "cielab":
        return srgb_to_lab(rgb)
    import colour
    xyz = srgb_to_xyz(rgb)
    with _quiet():
        if space == "oklab":
            return colour.XYZ_to_Oklab(xyz)
        return colour.XYZ_to_CAM16UCS(xyz)


def from_space(x, space) -> np.ndarray:
    """(..., 3) coordinates in ``space`` -> sRGB-encoded values, clipped to the
    gamut [0, 1] (linear values clipped before encoding)."""
    _check(space)
    x = np.asarray(x, np.float64)
    if space == "srgb":
        return np.clip(x, 0.0, 1.0)
    import colour
    with _quiet():
        if space == "oklab":
            xyz = colour.Oklab_to_XYZ(x)
        elif space == "cielab":
            xyz = colour.Lab_to_XYZ(x, srgb_white())
        else:
            xyz = colour.CAM16UCS_to_XYZ(x)
        lin = np.clip(np.nan_to_num(xyz_to_linear_srgb(xyz)), 0.0, 1.0)
        return np.clip(colour.cctf_encoding(lin, function="sRGB"), 0.0, 1.0)
