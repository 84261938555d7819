"""Bricks: tetrahedra grouped along a space-filling curve, independent of the view.

The first level of the paper's "hierarchical z-region paradigm": tets are ordered
by the Morton code of their centroids and cut into bricks of about ``B`` tets.
Each brick keeps its world bounding box, so a view buckets bricks by the depth
range of their boxes in O(bricks), and only the bricks whose range meets a plane
of the frame need their tets projected and ranked.

The mesh itself is never reordered: a brick is a range of :attr:`Bricks.order`
(tet ids), so tet ids, edge ids and fields keep their meaning. The point order
(:attr:`Bricks.point_order`, points by first use) is what a brick-ordered store
lays points out by.

Pure NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import BRICK_TETS
from .edge_table import blocks
from ..errors import SlicingError

#: Bits of each axis in a Morton code (3 x 21 = 63 bits of a uint64).
MORTON_BITS = 21


def _spread3(v):
    """Spread the low 21 bits of ``v`` (uint64) to every third bit."""
    v = v & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def morton_codes(xyz, lo, hi) -> np.ndarray:
    """Morton (Z-order) codes of points in the box ``[lo, hi]``.

    Parameters
    ----------
    xyz : (k, 3) float
    lo, hi : (3,) float
        The box the codes quantise (``MORTON_BITS`` bits an axis).

    Returns
    -------
    codes : (k,) uint64
    """
    lo = np.asarray(lo, float)
    span = np.maximum(np.asarray(hi, float) - lo, 1e-300)
    top = (1 << MORTON_BITS) - 1
    q = np.clip((np.asarray(xyz, float) - lo) / span * top, 0, top).astype(np.uint64)
    return (_spread3(q[:, 0]) << np.uint64(2)) | (_spread3(q[:, 1]) << np.uint64(1)) | _spread3(q[:, 2])


@dataclass(frozen=True, eq=False)
class Bricks:
    """Tets in Morton order of their centroids, cut into bricks.

    Attributes
    ----------
    order : (m,) int64
        Tet ids in brick order; brick ``i`` holds ``order[offsets[i]:offsets[i + 1]]``.
    offsets : (b + 1,) int64
    lo, hi : (b, 3) float64
        World bounding box of each brick's tets.
    point_order : (n,) int64
        Point ids by first use in brick order (unused points last).
    point_ranges : (b, 2) int64
        ``[first, last + 1)`` of the positions in ``point_order`` of the points
        a brick's tets use (a brick's points lie in that range of a store laid
        out by ``point_order``).
    tets_per_brick : int
        The ``B`` they were built with.
    """

    order: np.ndarray
    offsets: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    point_order: np.ndarray
    point_ranges: np.ndarray
    tets_per_brick: int

    @property
    def count(self) -> int:
        """Number of bricks."""
        return len(self.offsets) - 1

    @property
    def sizes(self) -> np.ndarray:
        """(b,) int64: tets in each brick."""
        return np.diff(self.offsets)

    def brick_of(self) -> np.ndarray:
        """(m,) int64: the brick of every tet (indexed by tet id)."""
        out = np.empty(len(self.order), np.int64)
        out[self.order] = np.repeat(np.arange(self.count), self.sizes)
        return out

    def tets(self, mask) -> np.ndarray:
        """Increasing tet ids of the bricks selected by ``mask`` ((b,) bool)."""
        sel = np.flatnonzero(np.asarray(mask, bool))
        if len(sel) == 0:
            return np.zeros(0, np.int64)
        if len(sel) == self.count:
            return np.arange(len(self.order), dtype=np.int64)
        return np.sort(self.tets_unsorted(sel))

    def tets_unsorted(self, bricks) -> np.ndarray:
        """Tet ids of the bricks ``bricks`` ((j,) int), brick by brick (not sorted)."""
        bricks = np.asarray(bricks, np.int64)
        if len(bricks) == 0:
            return np.zeros(0, np.int64)
        n = self.offsets[bricks + 1] - self.offsets[bricks]
        starts = np.repeat(self.offsets[bricks] - np.cumsum(n) + n, n)
        return np.take(self.order, np.arange(int(n.sum()), dtype=np.int64) + starts)

    def corners(self) -> np.ndarray:
        """(b, 8, 3) float64: the eight corners of every brick box."""
        c = np.empty((self.count, 8, 3))
        for k in range(8):
            for a in range(3):
                c[:, k, a] = self.hi[:, a] if (k >> a) & 1 else self.lo[:, a]
        return c

    def depth_ranges(self, view) -> np.ndarray:
        """(b, 2) float64: min and max view depth over each brick's box.

        Depth is linear in world space (parallel and perspective views alike),
        so the box's corners bound it.
        """
        d = view.depth(self.corners().reshape(-1, 3)).reshape(self.count, 8)
        return np.stack([d.min(axis=1), d.max(axis=1)], axis=1)

    def touched(self, view, planes, tol=0.0) -> np.ndarray:
        """(b,) bool: bricks whose depth range meets one of ``planes``.

        Parameters
        ----------
        view : View
        planes : (k,) float, increasing
        tol : float
            Widening of every range (the plane snap tolerance), so the test
            is conservative.
        """
        planes = np.asarray(planes, float)
        r = self.depth_ranges(view)
        first = np.searchsorted(planes, r[:, 0] - tol, side="left")
        last = np.searchsorted(planes, r[:, 1] + tol, side="right")
        return last > first


def _corners(points, tets):
    """The four (k, 3) corner arrays of ``tets`` (a gather per corner: elementwise
    arithmetic on them is several times faster than reducing a (k, 4, 3) gather)."""
    return [points[tets[:, j]] for j in range(4)]


def _centroid_codes(points, tets, lo, hi):
    codes = np.empty(len(tets), np.uint64)
    for s, e in blocks(len(tets), 1 << 20):
        p0, p1, p2, p3 = _corners(points, tets[s:e])
        c = p0 + p1
        c += p2
        c += p3
        c /= 4             # the mean over the corners, summed in the same order
        codes[s:e] = morton_codes(c, lo, hi)
    return codes


def _boxes(points, tets, order, offsets):
    nb = len(offsets) - 1
    lo = np.empty((nb, 3))
    hi = np.empty((nb, 3))
    for s, e in blocks(len(order), 1 << 20):
        p0, p1, p2, p3 = _corners(points, tets[order[s:e]])
        plo = np.minimum(np.minimum(p0, p1), np.minimum(p2, p3))
        phi = np.maximum(np.maximum(p0, p1), np.maximum(p2, p3))
        b0 = int(np.searchsorted(offsets, s, side="right")) - 1
        b1 = int(np.searchsorted(offsets, e - 1, side="right"))
        starts = np.clip(offsets[b0:b1] - s, 0, None)
        lo_b = np.minimum.reduceat(plo, starts, axis=0)
        hi_b = np.maximum.reduceat(phi, starts, axis=0)
        if s > offsets[b0]:                                 # brick b0 began in an earlier block
            lo_b[0] = np.minimum(lo_b[0], lo[b0])
            hi_b[0] = np.maximum(hi_b[0], hi[b0])
        lo[b0:b1], hi[b0:b1] = lo_b, hi_b
    return lo, hi


def _point_order(n_points, tets, order, offsets):
    """Points by first use in brick order, and each brick's range of them."""
    flat = tets[order].reshape(-1)
    first = np.full(n_points, len(flat), np.int64)
    np.minimum.at(first, flat, np.arange(len(flat), dtype=np.int64))
    point_order = np.argsort(first, kind="stable")
    rank = np.empty(n_points, np.int64)
    rank[point_order] = np.arange(n_points)
    r = rank[flat].reshape(-1, 4)
    starts = offsets[:-1]
    nonempty = np.diff(offsets) > 0
    ranges = np.zeros((len(starts), 2), np.int64)
    if nonempty.any():
        mins = np.minimum.reduceat(r.min(axis=1), starts[nonempty])
        maxs = np.maximum.reduceat(r.max(axis=1), starts[nonempty])
        ranges[nonempty, 0] = mins
        ranges[nonempty, 1] = maxs + 1
    return point_order, ranges



def build_bricks(points, tets, tets_per_brick=BRICK_TETS) -> Bricks:
    """Order tets along a Morton curve of their centroids and cut them into bricks.

    Parameters
    ----------
    points : (n, 3) float
    tets : (m, 4) int
    tets_per_brick : int
        ``B``: every brick but the last holds exactly ``B`` tets.

    Returns
    -------
    Bricks
    """
    b = int(tets_per_brick)
    if b < 1:
        raise SlicingError(f"tets per brick must be a positive integer, got {tets_per_brick}")
    points = np.asarray(points, float)
    tets = np.asarray(tets)
    m = len(tets)
    if m == 0:
        z = np.zeros((0, 3))
        return Bricks(np.zeros(0, np.int64), np.zeros(1, np.int64), z, z,
                      np.arange(len(points), dtype=np.int64), np.zeros((0, 2), np.int64), b)
    lo, hi = points.min(axis=0), points.max(axis=0)
    order = np.argsort(_centroid_codes(points, tets, lo, hi), kind="stable").astype(np.int64)
    offsets = np.append(np.arange(0, m, b, dtype=np.int64), m)
    blo, bhi = _boxes(points, tets, order, offsets)
    point_order, ranges = _point_order(len(points), tets, order, offsets)
    return Bricks(order, offsets, blo, bhi, point_order, ranges, b)
