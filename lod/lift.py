"""Lifting a slice into a height field, so that quadric decimation sees the scalar.

A slice is flat: every triangle lies in one plane, every edge collapse costs
nothing to a quadric error metric, and fast-simplification would decimate it
blindly. Lifted to ``(x, y, w * s)`` (coordinates normalised by the slice
extent, the scalar by its range) the quadric error of a collapse is the squared
distance the piecewise-linear scalar surface moves, so decimation removes
vertices where the scalar is locally linear first.
"""

from __future__ import annotations

import numpy as np

from slicer.constants import LOD_WEIGHT as DEFAULT_WEIGHT

from slicer.errors import LodError


def normalisation(xy, scalars):
    """Origin, extent and scalar offset, range used by :func:`lift`.

    Parameters
    ----------
    xy : (n, 2) float
    scalars : (n,) float

    Returns
    -------
    origin : (2,) float
        Lower corner of the xy bounding box.
    extent : float
        Larger side of that box (1 when the box is a point).
    s0 : float
        Minimum scalar.
    s_range : float
        Scalar range (1 when the scalar is constant: the lifted slice is flat,
        and blind decimation is then exact).
    """
    xy = np.asarray(xy, np.float64)
    s = np.asarray(scalars, np.float64)
    if len(xy) == 0:
        return np.zeros(2), 1.0, 0.0, 1.0
    origin = xy.min(axis=0)
    extent = float((xy.max(axis=0) - origin).max())
    s0 = float(s.min())
    s_range = float(s.max()) - s0
    return origin, (extent if extent > 0 else 1.0), s0, (s_range if s_range > 0 else 1.0)


def lift(xy, scalars, weight=DEFAULT_WEIGHT, *, origin=None, extent=None, s0=None,
         s_range=None):
    """Points of the lifted height field ``(x', y', weight * s')``.

    Parameters
    ----------
    xy : (n, 2) float
        View-space positions of the slice vertices.
    scalars : (n,) float
        Scalar at each vertex.
    weight : float
        Height of the whole scalar range in units of the slice extent: larger
        values make the decimation follow the scalar more closely (and leave
        fewer edges cheap enough to collapse), 0 decimates blindly.
    origin, extent, s0, s_range : optional
        Normalisation (default: from the data, :func:`normalisation`). Pass
        the same values for every slice of a stack so that errors compare.

    Returns
    -------
    (n, 3) float64
        ``((x - ox) / extent, (y - oy) / extent, weight * (s - s0) / s_range)``.
    """
    xy = np.asarray(xy, np.float64)
    s = np.asarray(scalars, np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise LodError(f"xy must be (n, 2), got {xy.shape}")
    if s.shape != (len(xy),):
        raise LodError(f"scalars must be ({len(xy)},), got {s.shape}")
    weight = float(weight)
    if not np.isfinite(weight) or weight < 0:
        raise LodError(f"lift weight must be a finite number >= 0, got {weight}")
    if origin is None or extent is None or s0 is None or s_range is None:
        o, e, m, r = normalisation(xy, s)
    else:
        o = e = m = r = None
    origin = o if origin is None else np.asarray(origin, np.float64)
    extent = e if extent is None else float(extent)
    s0 = m if s0 is None else float(s0)
    s_range = r if s_range is None else float(s_range)
    out = np.empty((len(xy), 3))
    out[:, :2] = (xy - origin) / extent
    out[:, 2] = weight * (s - s0) / s_range
    return out
