"""What each plane of a streamed frame costs, before slicing it: per-tet counts
(the flat plan, one pass over the tets) and the bricked plan's estimates from the
bricks' depth ranges, with the tally that ranks a brick's tets the first time a
window opens it (:mod:`.stream` sizes its windows from these)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.edge_table import blocks
from ..model.mesh import GEOMETRY_BLOCK
from ..progress import bar


def _vertex_codes(z, regions):
    """Per vertex (in blocks): ``code = 2 rank + (not on its plane)`` and its region."""
    planes = regions.planes
    nk = len(planes)
    code = np.empty(len(z), _small(2 * nk + 2))
    region = np.empty(len(z), _small(nk))
    for s in range(0, len(z), 1 << 20):
        zb = z[s:s + (1 << 20)]
        rank = np.searchsorted(planes, zb, side="right")
        on = rank > 0
        on[on] = zb[on] == planes[rank[on] - 1]
        code[s:s + len(zb)] = 2 * rank + 1 - on
        region[s:s + len(zb)] = regions.region_of(zb)
    return code, region


def _small(n):
    return np.uint8 if n < 2 ** 8 else np.uint16 if n < 2 ** 16 else np.int32


@dataclass(frozen=True, eq=False)
class _PerTet:
    """What the plan keeps and counts per tet (:func:`_per_tet`)."""

    first: np.ndarray      # (m,) the planes first .. end - 1 cut the tet
    end: np.ndarray
    pairs: np.ndarray      # (k1 - k0,) cut pairs per plane
    starts: np.ndarray     # (k1 - k0 + 1,) cut tets by first plane of the frame
    stops: np.ndarray      # (k1 - k0 + 1,) ... by end plane
    examined: int          # the z-region method's examined pairs (regions x tets)
    span_sum: int          # sum of r1 - r0 + 1
    missed: int            # tets no plane cuts with a non-zero area


def _min_max4(a):
    """Row minimum and maximum of an (m, 4) array (faster than ``min(axis=1)``)."""
    c = [a[:, j] for j in range(4)]
    return (np.minimum(np.minimum(c[0], c[1]), np.minimum(c[2], c[3])),
            np.maximum(np.maximum(c[0], c[1]), np.maximum(c[2], c[3])))


def _per_tet(mesh, pm, regions, k0, k1):
    """One pass over the tets (in blocks), as the z-region kernel sees them: the
    planes that cut each one, per plane of ``k0 .. k1 - 1`` the cut pairs, and
    the whole stack's counts.

    Per vertex, ``code = 2 rank + (not on its plane)`` with ``rank`` the number
    of planes at or below it: a tet's ``max code // 2`` is its end plane, and an
    even maximum means every top-rank vertex lies on plane ``end - 1``."""
    nk, n = regions.num_regions, k1 - k0
    code, region = _vertex_codes(pm.z, regions)
    m = mesh.n_tets
    first = np.empty(m, _small(nk + 1))
    end = np.empty(m, _small(nk + 1))
    starts = np.zeros(n + 2, np.int64)
    stops = np.zeros(n + 2, np.int64)
    examined = span_sum = missed = 0
    with bar(m, "planning windows", "tet") as pb:
        for s, e in blocks(m, GEOMETRY_BLOCK):
            t = mesh.tets[s:e]
            ct = code[t]
            cmin, cmax = _min_max4(ct)
            f, en = cmin >> 1, cmax >> 1
            first[s:e], end[s:e] = f, en
            r0, r1 = (x.astype(np.int64) for x in _min_max4(region[t]))
            span_sum += int((r1 - r0).sum()) + (e - s)
            examined += int(np.maximum(np.minimum(r1, k1 - 1) - np.maximum(r0, k0) + 1,
                                       0).sum())
            a = np.clip(f, k0, k1).astype(np.int64) - k0
            b = np.clip(en, k0, k1).astype(np.int64) - k0
            cut = a < b
            a[~cut] = b[~cut] = n + 1                 # uncut tets go to a spare bin
            starts += np.bincount(a, minlength=n + 2)
            stops += np.bincount(b, minlength=n + 2)
            # missed: no plane, or only the top one through a vertex or an edge (not a face)
            top = cut & (b == a + 1) & (b + k0 == en) & (cmax % 2 == 0)
            if top.any():
                at_top = sum((ct[:, j] == cmax).astype(np.int8) for j in range(4))
                top &= at_top != 3
            missed += int(np.count_nonzero(~cut | top))
            pb.update(e - s)
    return _PerTet(first=first, end=end, pairs=np.cumsum(starts - stops)[:n],
                   starts=starts[:n + 1], stops=stops[:n + 1], examined=examined,
                   span_sum=span_sum, missed=missed)


@dataclass(frozen=True, eq=False)
class _BrickPlan:
    """Bricked windows (:func:`plan_stream` with bricks): every brick's z-regions
    ``r0 .. r1`` (those of its box's depth range widened as
    :func:`slicer.slicing.bricked.open_bricks` widens it, so they include the
    z-regions of each of its tets) and the view's per-vertex codes and regions
    (:func:`_vertex_codes`): O(bricks + points) per view, no pass over the tets."""

    bricks: object
    r0: np.ndarray          # (b,) int64: z-regions r0 .. r1
    r1: np.ndarray
    p0: np.ndarray          # (b,) int64: the planes p0 .. p1 - 1 meet the brick's range
    p1: np.ndarray
    code: np.ndarray        # (n,) per vertex
    region: np.ndarray

    def estimate(self, k0, k1) -> _PerTet:
        """Per plane, the tets of the bricks whose depth range it meets (an upper
        bound of its cut pairs), as the counts :func:`_windows` sizes windows by."""
        n, sizes = k1 - k0, self.bricks.sizes
        a = np.clip(self.p0, k0, k1) - k0
        b = np.clip(self.p1, k0, k1) - k0
        live = a < b
        starts = np.bincount(a[live], weights=sizes[live], minlength=n + 1).astype(np.int64)
        stops = np.bincount(b[live], weights=sizes[live], minlength=n + 1).astype(np.int64)
        return _PerTet(first=None, end=None, pairs=np.cumsum(starts - stops)[:n],
                       starts=starts[:n + 1], stops=stops[:n + 1], examined=0, span_sum=0,
                       missed=0)

    def opened(self, k0, k1, regions=False) -> np.ndarray:
        """Ids of the bricks whose depth range meets one of the planes ``k0 .. k1 - 1``
        (those hold every tet the planes cut), or with ``regions`` whose z-regions
        meet them (those hold every tet the z-region kernel examines there)."""
        if regions:
            return np.flatnonzero((self.r0 < k1) & (self.r1 >= k0))
        return np.flatnonzero(np.maximum(self.p0, k0) < np.minimum(self.p1, k1))


def _brick_plan(bricks, view, regions, pm) -> _BrickPlan:
    from ..slicing.bricked import open_bricks
    ranges = open_bricks(bricks, view, regions, 0, 0).ranges   # widened; opens none
    code, region = _vertex_codes(pm.z, regions)
    return _BrickPlan(bricks=bricks, r0=regions.region_of(ranges[:, 0]),
                      r1=regions.region_of(ranges[:, 1]),
                      p0=np.searchsorted(regions.planes, ranges[:, 0], side="left"),
                      p1=np.searchsorted(regions.planes, ranges[:, 1], side="right"),
                      code=code, region=region)


class _Tally:
    """A bricked plan's windows as they open their bricks: each brick's tets are
    ranked (their cut planes from the vertex codes) the first time a window opens
    it, and kept by position in brick order for the later windows that open it
    again; with ``count``, the whole stack's counts too: each tet's span and
    whether a plane of the frame cuts it, when its brick is first opened (bricks
    opened by z-regions: every brick a plane cuts or the kernel examines),
    examined pairs per window (a tet whose z-regions meet a window lies in a brick
    it opens), and the bricks no window opens (no plane of the frame meets them)
    in :meth:`finish`."""

    def __init__(self, plan, count=True):
        bp = plan.bricks
        self.plan, self.count = plan, count
        self.examined = self.span = self.missed = 0
        m, nk = plan.mesh.n_tets, plan.regions.num_regions
        self.done = np.zeros(bp.bricks.count, bool)
        self.first = np.empty(m, _small(nk + 1))     # by position in bricks.order
        self.end = np.empty(m, _small(nk + 1))
        if count:
            self.r0 = np.empty(m, _small(nk))
            self.r1 = np.empty(m, _small(nk))

    def _rank(self, new, pos):
        """Rank the tets of the bricks ``new`` (first opened; positions ``pos``)."""
        plan, bp = self.plan, self.plan.bricks
        t = plan.mesh.tets[bp.bricks.order[pos]]
        ct = bp.code[t]
        cmin, cmax = _min_max4(ct)
        self.first[pos], self.end[pos] = cmin >> 1, cmax >> 1
        self.done[new] = True
        if not self.count:
            return
        r0, r1 = _min_max4(bp.region[t])
        self.r0[pos], self.r1[pos] = r0, r1
        self.span += int((r1.astype(np.int64) - r0).sum()) + len(pos)
        f, en = (cmin >> 1).astype(np.int64), (cmax >> 1).astype(np.int64)
        a, b = np.clip(f, plan.k0, plan.k1), np.clip(en, plan.k0, plan.k1)
        cut = a < b
        # missed: no plane, or only the top one through a vertex or an edge (not a face)
        top = cut & (b == a + 1) & (b == en) & (cmax % 2 == 0)
        if top.any():
            at_top = sum((ct[:, j] == cmax).astype(np.int8) for j in range(4))
            top &= at_top != 3
        self.missed += int(np.count_nonzero(~cut | top))

    def cut(self, k0, k1) -> np.ndarray:
        """(k,) int64: the tets planes ``k0 .. k1 - 1`` cut, in order."""
        bp = self.plan.bricks
        opened = bp.opened(k0, k1, regions=self.count)
        new = opened[~self.done[opened]]
        if len(new):
            self._rank(new, _positions(bp.bricks, new))
        pos = _positions(bp.bricks, opened)
        f, en = self.first[pos], self.end[pos]
        hit = f < k1
        hit &= en > k0
        hit &= f < en
        if self.count:
            r0, r1 = self.r0[pos].astype(np.int64), self.r1[pos].astype(np.int64)
            self.examined += int(np.maximum(np.minimum(r1, k1 - 1) - np.maximum(r0, k0) + 1,
                                            0).sum())
        return np.sort(bp.bricks.order[pos[hit]])

    def finish(self):
        """The bricks no window opened: all missed; their spans from their boxes
        when those lie in one z-region, else from their tets."""
        bp = self.plan.bricks
        closed = ~self.done
        sizes = bp.bricks.sizes
        self.missed += int(sizes[closed].sum())
        one = closed & (bp.r0 == bp.r1)
        self.span += int(sizes[one].sum())
        many = np.flatnonzero(closed & (bp.r0 != bp.r1))
        if len(many):
            r0, r1 = _min_max4(bp.region[self.plan.mesh.tets[bp.bricks.tets_unsorted(many)]])
            self.span += int((r1.astype(np.int64) - r0).sum()) + len(r0)
        return self


def _positions(bricks, ids) -> np.ndarray:
    """(k,) int64: the positions in ``bricks.order`` of the tets of bricks ``ids``."""
    n = bricks.offsets[ids + 1] - bricks.offsets[ids]
    starts = np.repeat(bricks.offsets[ids] - np.cumsum(n) + n, n)
    return np.arange(int(n.sum()), dtype=np.int64) + starts
