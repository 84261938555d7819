"""The planes of one view's progressive refinement (``docs/viewer.md``).

The still image has ``n`` uniform z-regions over the view's depth range: the
planes ``z_min + (j + 1/2) ds``, ``j = 0 .. n - 1``, of :func:`slicer.render`
with ``regions=n``. Level ``p`` of the ladder is the planes ``j = m + i 2**p``
(any integer ``i``) around the middle one ``m = (n - 1) // 2``, so a coarse
level samples the volume's middle rather than its nearly empty ends. Going
from level ``p`` to ``p - 1`` adds ``j = m + (2 i + 1) 2**(p - 1)``: the planes
midway between the current ones, and at most one more beyond each end. They
are evenly spaced, so they are sliced in one call, and merged with
:func:`slicer.planes.progressive.merge_stacks`; at level 0 the merged stack's
Voronoi spacing is the uniform ``ds`` again, so the last pass is, to
rounding, the stack ``slicer render`` slices for ``regions = n``, and a scene
file saying ``regions = n`` reproduces it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..planes.regions import ZRegions


@dataclass(frozen=True)
class Ladder:
    """Refinement levels of one view.

    Attributes
    ----------
    z_min, z_max : float
        The view's depth range (that of :func:`slicer.planes.spacing.depth_range`).
    n : int
        Planes of the finest level (the still image's region count).
    top : int
        The coarsest level: the first frame shows it.
    """

    z_min: float
    z_max: float
    n: int
    top: int

    @classmethod
    def plan(cls, z_min, z_max, target, max_planes) -> "Ladder":
        """The ladder for a still image of ``target`` planes whose first frame
        has at most ``max_planes`` planes (at least 1: the middle one)."""
        n, k = max(int(target), 1), max(int(max_planes), 1)
        top = 0
        while _count(n, top) > k:
            top += 1
        return cls(float(z_min), float(z_max), n, top)

    @property
    def spacing(self) -> float:
        """Region width of the finest level."""
        return (self.z_max - self.z_min) / self.n

    @property
    def middle(self) -> int:
        return (self.n - 1) // 2

    def indices(self, level) -> np.ndarray:
        """(k,) int64: plane indices of ``level`` (``middle + i 2**level``)."""
        step = 1 << int(level)
        m = self.middle
        return np.arange(m % step, self.n, step, dtype=np.int64)

    def added(self, level) -> np.ndarray:
        """(k,) int64: planes ``level`` adds to ``level + 1``, evenly spaced."""
        step = 1 << int(level)
        first = (self.middle + step) % (2 * step)
        return np.arange(first, self.n, 2 * step, dtype=np.int64)

    def count(self, level) -> int:
        """Planes of ``level``."""
        return _count(self.n, level)

    def depths(self, idx) -> np.ndarray:
        """(k,) float64: depths of the planes ``idx``."""
        return self.z_min + (np.asarray(idx, np.float64) + 0.5) * self.spacing

    def regions(self, level) -> ZRegions:
        """Z-regions whose planes are those of ``level`` (level 0: exactly the
        uniform regions ``slicer render`` uses for ``n``)."""
        if level == 0:
            return ZRegions.uniform_regions(self.z_min, self.z_max, self.n)
        return regions_through(self.depths(self.indices(level)))

    def added_regions(self, level) -> ZRegions:
        """Z-regions whose planes are those :meth:`added` by ``level``."""
        return regions_through(self.depths(self.added(level)))


def _count(n, level):
    step = 1 << int(level)
    m = (n - 1) // 2
    return m // step + (n - 1 - m) // step + 1


def regions_through(planes) -> ZRegions:
    """Z-regions whose planes (region centres) are ``planes``: a strictly
    increasing (k,) float array (evenly spaced, or gaps that allow it).

    Region ``i`` is ``planes[i] +- h_i`` with ``h_i + h_{i+1}`` the gap
    between the planes; ``h_0`` is chosen so every ``h`` is positive. Which
    region a tet falls in only decides which planes it is tested against;
    every crossing of a plane is found whatever the widths.
    """
    p = np.asarray(planes, np.float64)
    if len(p) == 1:
        h = max(abs(p[0]), 1.0) * 1e-6
        return ZRegions.from_bounds([p[0] - h, p[0] + h])
    g = np.diff(p)
    # h_i = s_i + (-1)**i h_0, with s_0 = 0, s_{i+1} = g_i - s_i
    s = np.zeros(len(p))
    for i in range(len(g)):
        s[i + 1] = g[i] - s[i]
    sign = np.where(np.arange(len(p)) % 2 == 0, 1.0, -1.0)
    lo, hi = 0.0, float(g[0])
    for i in range(len(p)):               # 0 < h_i (< g_i but for the last)
        upper = g[i] if i < len(g) else np.inf
        a, b = (-s[i], upper - s[i]) if sign[i] > 0 else (s[i] - upper, s[i])
        lo, hi = max(lo, a), min(hi, b)
    if not lo < hi:
        raise ValueError("no regions are centred on these planes")
    h0 = 0.5 * (lo + hi) if np.isfinite(hi) else lo + 0.5 * float(g[0])
    h = s + sign * h0
    bounds = np.concatenate([p - h, [p[-1] + h[-1]]])
    return ZRegions.from_bounds(bounds)


__all__ = ["Ladder", "regions_through"]
