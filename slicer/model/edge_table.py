"""The edge table of a tetrahedral mesh, lean: int32 ids wherever they fit and
no ``np.unique`` copies of the connectivity (``docs/performance.md``, "Lean meshes").

The table is the same whichever way it is built: the unique edges sorted by
``(lo, hi)`` (``lo < hi``), and for every tet the id of each of its six local
edges (:data:`slicer.model.mesh.LOCAL_EDGES` order). Two builders:

* **offset classes** (structured grids split into tets, and any mesh whose
  edges join points a few fixed index offsets apart): a per-point bit mask of
  the offsets ``hi - lo`` its edges take, so the id of edge ``(lo, hi)`` is
  ``start[lo] + popcount(mask[lo] & below(class of hi - lo))``. No sort; the
  tet -> edge ids of any set of tets are computed on demand (the streamed
  renderer never holds all of them), about 6 bytes per point;
* **sorted keys** (any mesh): packed 64-bit keys ``lo * n + hi`` sorted and
  deduplicated bucket by bucket of ``lo``, so only a bounded part of the keys
  is held at once.
"""

from __future__ import annotations

import numpy as np

#: The six edges of a tetrahedron as pairs of local vertex indices.
LOCAL_EDGES = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)], dtype=np.int64)

#: Tets per block of the passes over the connectivity (bounds temporaries).
TET_BLOCK = 1 << 18

#: Most offset classes the implicit table takes (a structured grid split into
#: tets has at most 13: the forward neighbours of a point in a 3 x 3 x 3 block).
MAX_OFFSET_CLASSES = 16

#: Edge slots (six per tet) sorted at once by the sorted-keys builder.
SORT_SLOTS = 1 << 25


def _popcount_table():
    bits = np.unpackbits(np.arange(1 << 16, dtype=">u2").view(np.uint8)).reshape(-1, 16)
    return bits.sum(axis=1, dtype=np.uint8)


#: Set bits of a uint16 array (NumPy >= 2 has it built in).
popcount16 = getattr(np, "bitwise_count", None) or (lambda x, _t=_popcount_table(): _t[x])


#: Counts of ids up to this fit int32 indices (tests lower it to exercise int64).
INDEX32_LIMIT = 2 ** 31


def index_dtype(count):
    """The index type for ids ``0 .. count - 1``: int32 when they fit
    (``count <= 2**31``), else int64."""
    return np.dtype(np.int32) if int(count) <= INDEX32_LIMIT else np.dtype(np.int64)


def blocks(m, size=TET_BLOCK):
    """``(start, stop)`` of consecutive blocks of ``size`` covering ``0 .. m - 1``."""
    return [(s, min(s + size, m)) for s in range(0, int(m), size)]


def _ends(t, j):
    """(lo, hi) of local edge ``j`` of the tets ``t`` (m, 4)."""
    a, b = t[:, LOCAL_EDGES[j, 0]], t[:, LOCAL_EDGES[j, 1]]
    return np.minimum(a, b), np.maximum(a, b)


class EdgeTable:
    """The edge table of a mesh (build it with :func:`edge_table`).

    Attributes
    ----------
    edges : (e, 2) int
        Unique edges, ``edges[:, 0] < edges[:, 1]``, sorted (int32 when the
        point ids fit).
    n_edges : int
    implicit : bool
        Built from offset classes (a structured grid's edges).
    dtype : numpy dtype
        Of edge ids (int32 when they fit).
    """

    def __init__(self, tets, n_points, edges=None, classes=None, n_edges=None):
        self._tets = tets
        self.n_points = int(n_points)
        self._edges = edges
        self.n_edges = len(edges) if edges is not None else int(n_edges)
        self.dtype = index_dtype(self.n_edges)
        self._tet_edges = None
        self._classes = classes  # (offsets, mask, start, below) of the implicit table
        self._lo = None          # sparse points: the distinct lo values (sorted)
        if classes is None:      # first edge of every lo point (CSR of the sorted edges)
            lo = edges[:, 0]
            if self.n_points > 4 * self.n_edges + 1024:  # few points used: a compact CSR
                self._lo = np.unique(lo)
                self._start = np.searchsorted(lo, np.r_[self._lo, self.n_points])
            else:
                self._start = np.zeros(self.n_points + 1, np.int64)
                np.cumsum(np.bincount(lo, minlength=self.n_points), out=self._start[1:])

    @property
    def implicit(self) -> bool:
        return self._classes is not None

    @property
    def edges(self) -> np.ndarray:
        """(e, 2) int: the edges (an implicit table makes them on first use)."""
        if self._edges is None:
            edges = np.empty((self.n_edges, 2), index_dtype(self.n_points))
            offsets, mask, start, _ = self._classes
            for rank, off in enumerate(offsets):
                bit = np.uint16(1 << rank)
                pts = np.flatnonzero(mask & bit)
                ids = start[pts] + popcount16(mask[pts] & (bit - np.uint16(1)))
                edges[ids, 0] = pts
                edges[ids, 1] = pts + off
            edges.flags.writeable = False
            self._edges = edges
        return self._edges

    def ends(self, ids):
        """``(lo, hi)``: the two points of the edges ``ids`` (increasing ids are the
        fast case), without making :attr:`edges` for an implicit table."""
        if self._classes is None or self._edges is not None:
            e = self.edges[ids]
            return e[:, 0], e[:, 1]
        offsets, mask, start, _ = self._classes
        lo = np.searchsorted(start, ids, side="right") - 1
        m = mask[lo]
        rank = _select_bit()[m, (ids - start[lo]).astype(np.intp)]
        return lo, lo + offsets[rank]

    def min_length(self, points) -> float:
        """The shortest edge's length, without making :attr:`edges`."""
        if self._classes is None or self._edges is not None:
            e, best = self.edges, np.inf
            for s, t in blocks(len(e)):
                d = points[e[s:t, 1]] - points[e[s:t, 0]]
                best = min(best, float(np.linalg.norm(d, axis=1).min()))
            return best
        offsets, mask, _, _ = self._classes
        best = np.inf
        for rank, off in enumerate(offsets):
            pts = np.flatnonzero(mask & np.uint16(1 << rank))
            for s, t in blocks(len(pts)):
                p = pts[s:t]
                d = points[p + off] - points[p]
                best = min(best, float(np.linalg.norm(d, axis=1).min()))
        return best

    @property
    def nbytes(self) -> int:
        """Bytes held: the edges and the tet edges once they have been made, and the
        per-point look-up arrays."""
        per_point = (self._classes[1].nbytes + self._classes[2].nbytes
                     if self._classes is not None else self._start.nbytes)
        made = sum(a.nbytes for a in (self._edges, self._tet_edges) if a is not None)
        return int(made + per_point)

    def tet_edges(self, progress=None) -> np.ndarray:
        """(m, 6) int: the edge id of every tet's local edges (made once)."""
        if self._tet_edges is None:
            m = len(self._tets)
            out = np.empty((m, 6), self.dtype)
            for s, e in blocks(m):
                out[s:e] = self.of(self._tets[s:e])
                if progress is not None:
                    progress(e - s)
            out.flags.writeable = False
            self._tet_edges = out
        return self._tet_edges

    def select(self, ids) -> np.ndarray:
        """(k, 6) int: the edge ids of the local edges of the tets ``ids``: computed
        for an implicit table, else taken from :meth:`tet_edges`."""
        if self._classes is None or self._tet_edges is not None:
            return self.tet_edges()[ids]
        return self.of(self._tets[ids])

    def of(self, tets) -> np.ndarray:
        """(k, 6) int: the edge ids of the local edges of ``tets`` (k, 4), tets of
        the mesh (any subset, any vertex order)."""
        tets = np.asarray(tets)
        out = np.empty((len(tets), 6), self.dtype)
        for j in range(6):
            lo, hi = _ends(tets, j)
            out[:, j] = self._ids(lo, hi)
        return out

    def _ids(self, lo, hi):
        if self._classes is not None:
            _, mask, start, below = self._classes
            return start[lo] + popcount16(mask[lo] & below[hi - lo])
        # binary search of hi within lo's run of the sorted edges
        eb, last = self.edges[:, 1], self.n_edges - 1
        if self._lo is not None:
            lo = np.searchsorted(self._lo, lo)
        left, right = self._start[lo], self._start[lo + 1]
        while True:
            active = left < right
            if not active.any():
                return left
            mid = (left + right) >> 1
            less = eb[np.minimum(mid, last)] < hi
            left = np.where(active & less, mid + 1, left)
            right = np.where(active & ~less, mid, right)


def edge_table(tets, n_points, *, implicit=True, progress=None, grid=None) -> EdgeTable:
    """The edge table of ``tets`` (m, 4) over ``n_points`` points.

    Parameters
    ----------
    tets : (m, 4) int
    n_points : int
    implicit : bool
        Try the offset classes first (structured grids); False: sorted keys.
    progress : callable, optional
        Called with the number of tets processed since the last call.
    grid : ((3,) int, {5, 6}), optional
        The tets are exactly a structured grid's hexes of these point
        dimensions split 5 or 6 per hex (:func:`slicer.io.structured.hex_split`,
        any vertex order): the offset classes follow from the grid, without a
        pass over the tets.
    """
    tick = progress or (lambda n: None)
    if grid is not None:
        return _grid_table(tets, n_points, *grid)
    if implicit and len(tets) and n_points <= 8 * len(tets) + 1024:  # (a grid has n ~ m / 5)
        table = _offset_table(tets, n_points, tick)
        if table is not None:
            return table
    return _sorted_table(tets, n_points, tick)


# ----------------------------------------------------------- offset classes
def _offset_table(tets, n, tick):
    """The implicit table, or None when the edges take too many offsets."""
    m = len(tets)
    classes = _Classes()
    present = np.zeros((MAX_OFFSET_CLASSES, n), bool)  # class c has an edge at point lo
    flat = present.reshape(-1)
    for s, e in blocks(m):
        t = tets[s:e]
        for j in range(6):
            lo, hi = _ends(t, j)
            cls = classes(hi - lo)
            if cls is None:
                return None
            flat[cls.astype(np.int64) * n + lo] = True
        tick(e - s)
    order = np.argsort(classes.found)          # class id -> rank by offset value
    offsets = np.asarray(classes.found, np.int64)[order]
    mask = np.zeros(n, np.uint16)
    for rank, cid in enumerate(order):
        mask |= present[cid].astype(np.uint16) << np.uint16(rank)
    del present, flat
    return _implicit_table(tets, n, offsets, mask)


def _grid_table(tets, n, dims, tets_per_hex):
    """The implicit table of a split structured grid, from its dimensions: the
    edges of the forward neighbours of every point ``(i, j, k)`` that the split
    joins it to (5: the hex edges and the face diagonals between points of even
    ``i + j + k``; 6: the hex edges, the face diagonals and the body diagonal
    along (+1, +1, +1))."""
    ni, nj, nk = (int(d) for d in dims)
    if ni * nj * nk != n:
        raise ValueError(f"a {ni} x {nj} x {nk} grid has {ni * nj * nk} points, not {n}")
    k, j, i = np.meshgrid(np.arange(nk), np.arange(nj), np.arange(ni), indexing="ij",
                          sparse=True)
    ip, jp, kp = i < ni - 1, j < nj - 1, k < nk - 1          # a forward neighbour exists
    im, jm = i > 0, j > 0
    sheet = ni * nj
    rules = [(1, ip), (ni, jp), (sheet, kp)]
    if tets_per_hex == 5:
        even = (i + j + k) % 2 == 0
        rules += [(ni + 1, even & ip & jp), (ni - 1, even & im & jp),
                  (sheet + 1, even & ip & kp), (sheet - 1, even & im & kp),
                  (sheet + ni, even & jp & kp), (sheet - ni, even & jm & kp)]
    elif tets_per_hex == 6:
        rules += [(ni + 1, ip & jp), (sheet + 1, ip & kp), (sheet + ni, jp & kp),
                  (sheet + ni + 1, ip & jp & kp)]
    else:
        raise ValueError(f"tets_per_hex must be 5 or 6, got {tets_per_hex!r}")
    offsets = np.unique([off for off, _ in rules])
    mask = np.zeros((nk, nj, ni), np.uint16)
    for off, cond in rules:   # equal offsets (tiny grids) have disjoint conditions
        rank = int(np.searchsorted(offsets, off))
        mask |= np.where(cond, np.uint16(1 << rank), np.uint16(0))
    mask = mask.reshape(-1)
    return _implicit_table(tets, n, offsets.astype(np.int64), mask)


def _implicit_table(tets, n, offsets, mask):
    """The :class:`EdgeTable` of the offset classes ``offsets`` (sorted) and the
    per-point class bits ``mask`` (the edges are made when asked for)."""
    counts = popcount16(mask)
    n_edges = int(counts.sum(dtype=np.int64))
    dt = index_dtype(n_edges)
    start = np.zeros(n, dt)
    np.cumsum(counts[:-1], out=start[1:], dtype=dt)
    del counts
    below = np.zeros(int(offsets[-1]) + 1, np.uint16)   # offset -> bits of the smaller ones
    below[offsets] = (np.uint16(1) << np.arange(len(offsets), dtype=np.uint16)) - np.uint16(1)
    return EdgeTable(tets, n, classes=(offsets, mask, start, below), n_edges=n_edges)


_SELECT = []


def _select_bit():
    """(2^16, 16) uint8: the position of the k-th set bit of every uint16 (made once)."""
    if not _SELECT:
        bits = np.unpackbits(np.arange(1 << 16, dtype="<u2").view(np.uint8),
                             bitorder="little").reshape(-1, 16)
        table = np.zeros((1 << 16, 16), np.uint8)
        rows, cols = np.nonzero(bits)
        k = np.cumsum(bits, axis=1)[rows, cols] - 1
        table[rows, k] = cols
        _SELECT.append(table)
    return _SELECT[0]


class _Classes:
    """The offset classes seen so far, a look-up table from offset to class id,
    grown when new offsets appear (at most :data:`MAX_OFFSET_CLASSES`)."""

    def __init__(self):
        self.found = []
        self.lut = np.full(1, -1, np.int8)

    def __call__(self, off):
        """Class id of every offset (int8), or None when there are too many."""
        while True:
            if len(off) == 0:
                return np.zeros(0, np.int8)
            if int(off.max()) < len(self.lut):
                cls = self.lut[off]
                if cls.min() >= 0:
                    return cls
                unknown = off[cls < 0]
            else:
                unknown = off[off >= len(self.lut)]
            new = [int(x) for x in np.unique(unknown[:65536])]
            if len(self.found) + len(new) > MAX_OFFSET_CLASSES:
                return None
            self.found.extend(new)
            self.lut = np.full(max(self.found) + 1, -1, np.int8)
            self.lut[self.found] = np.arange(len(self.found))


# -------------------------------------------------------------- sorted keys
def _sorted_table(tets, n, tick):
    """Packed keys ``lo * n + hi`` sorted in place and deduplicated, a bucket of
    ``lo`` at a time (at most about :data:`SORT_SLOTS` keys held)."""
    m = len(tets)
    if n > 3_000_000_000:  # lo * n + hi must fit in int64
        raise ValueError(f"{n:,} points are too many for 64-bit edge keys")
    n_buckets = max(1, -(-6 * m // SORT_SLOTS))
    width = -(-n // n_buckets)
    parts = []
    for b in range(n_buckets):
        lo_b, hi_b = b * width, min((b + 1) * width, n)
        if n_buckets == 1:
            keys = np.empty((m, 6), np.int64)
        else:
            keys = []
        for s, e in blocks(m):
            t = tets[s:e]
            for j in range(6):
                lo, hi = _ends(t, j)
                if n_buckets == 1:
                    np.multiply(lo, np.int64(n), out=keys[s:e, j])
                    keys[s:e, j] += hi
                else:
                    sel = (lo >= lo_b) & (lo < hi_b)
                    keys.append(lo[sel].astype(np.int64) * n + hi[sel])
            if b == n_buckets - 1:
                tick(e - s)
        keys = keys.reshape(-1) if n_buckets == 1 else (
            np.concatenate(keys) if keys else np.zeros(0, np.int64))
        keys.sort()
        first = np.ones(len(keys), bool)
        np.not_equal(keys[1:], keys[:-1], out=first[1:])
        parts.append(keys[first])
        del keys, first
    uniq = np.concatenate(parts) if len(parts) > 1 else parts[0]
    del parts
    edges = np.empty((len(uniq), 2), index_dtype(n))
    np.floor_divide(uniq, n, out=edges[:, 0], casting="unsafe")
    np.remainder(uniq, n, out=edges[:, 1], casting="unsafe")
    del uniq
    edges.flags.writeable = False
    return EdgeTable(tets, n, edges)
