"""The edge table of a tetrahedral mesh, lean: int32 ids wherever they fit and
no ``np.unique`` copies of the connectivity (``docs/performance.md``, "Lean meshes").

The table is the same whichever way it is built: the unique edges sorted by
``(lo, hi)`` (``lo < hi``), and for every tet the id of each of its six local
edges (:data:`slicer.mesh.LOCAL_EDGES` order). Two builders:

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


def index_dtype(count):
    """The index type for ids ``0 .. count - 1``: int32 when they fit, else int64."""
    return np.dtype(np.int32) if int(count) <= 2 ** 31 else np.dtype(np.int64)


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

    def __init__(self, tets, n_points, edges, classes=None):
        self._tets = tets
        self.n_points = int(n_points)
        self.edges = edges
        self.n_edges = len(edges)
        self.dtype = index_dtype(self.n_edges)
        self._tet_edges = None
        self._classes = classes  # (offsets, mask, start) of the implicit table
        if classes is None:      # first edge of every lo point (CSR of the sorted edges)
            self._start = np.zeros(self.n_points + 1, np.int64)
            np.cumsum(np.bincount(edges[:, 0], minlength=self.n_points),
                      out=self._start[1:])

    @property
    def implicit(self) -> bool:
        return self._classes is not None

    @property
    def nbytes(self) -> int:
        """Bytes held: the edges, the per-point look-up arrays and the tet edges
        once they have been materialised."""
        per_point = (self._classes[1].nbytes + self._classes[2].nbytes
                     if self._classes is not None else self._start.nbytes)
        te = self._tet_edges.nbytes if self._tet_edges is not None else 0
        return int(self.edges.nbytes + per_point + te)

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
            offsets, mask, start = self._classes
            k = np.searchsorted(offsets, (hi - lo).astype(np.int64))
            below = (np.uint16(1) << k.astype(np.uint16)) - np.uint16(1)
            return start[lo] + popcount16(mask[lo] & below)
        # binary search of hi within lo's run of the sorted edges
        eb, last = self.edges[:, 1], self.n_edges - 1
        left, right = self._start[lo], self._start[lo + 1]
        while True:
            active = left < right
            if not active.any():
                return left
            mid = (left + right) >> 1
            less = eb[np.minimum(mid, last)] < hi
            left = np.where(active & less, mid + 1, left)
            right = np.where(active & ~less, mid, right)


def edge_table(tets, n_points, *, implicit=True, progress=None) -> EdgeTable:
    """The edge table of ``tets`` (m, 4) over ``n_points`` points.

    Parameters
    ----------
    tets : (m, 4) int
    n_points : int
    implicit : bool
        Try the offset classes first (structured grids); False: sorted keys.
    progress : callable, optional
        Called with the number of tets processed since the last call.
    """
    tick = progress or (lambda n: None)
    if implicit and len(tets):
        table = _offset_table(tets, n_points, tick)
        if table is not None:
            return table
    return _sorted_table(tets, n_points, tick)


# ----------------------------------------------------------- offset classes
def _offset_table(tets, n, tick):
    """The implicit table, or None when the edges take too many offsets."""
    m = len(tets)
    found = []                    # offsets in order of discovery (class ids)
    present = np.zeros((MAX_OFFSET_CLASSES, n), bool)  # class c has an edge at point lo
    for s, e in blocks(m):
        t = tets[s:e]
        for j in range(6):
            lo, hi = _ends(t, j)
            cls = _classify((hi - lo).astype(np.int64), found)
            if cls is None:
                return None
            present[cls, lo] = True
        tick(e - s)
    order = np.argsort(found)                 # class id -> rank by offset value
    offsets = np.asarray(found, np.int64)[order]
    mask = np.zeros(n, np.uint16)
    for rank, cid in enumerate(order):
        mask |= present[cid].astype(np.uint16) << np.uint16(rank)
    del present
    counts = popcount16(mask)
    n_edges = int(counts.sum(dtype=np.int64))
    dt = index_dtype(n_edges)
    start = np.zeros(n, dt)
    np.cumsum(counts[:-1], out=start[1:], dtype=dt)
    edges = np.empty((n_edges, 2), index_dtype(n))
    for rank, off in enumerate(offsets):
        bit = np.uint16(1 << rank)
        pts = np.flatnonzero(mask & bit)
        ids = start[pts] + popcount16(mask[pts] & (bit - np.uint16(1)))
        edges[ids, 0] = pts
        edges[ids, 1] = pts + off
    edges.flags.writeable = False
    return EdgeTable(tets, n, edges, classes=(offsets, mask, start))


def _classify(off, found):
    """Class id (index in ``found``, extended in place) of every offset, or None
    when there would be more than :data:`MAX_OFFSET_CLASSES`."""
    while True:
        if found:
            vals = np.asarray(found, np.int64)
            order = np.argsort(vals)
            sv = vals[order]
            k = np.minimum(np.searchsorted(sv, off), len(sv) - 1)
            hit = sv[k] == off
            if hit.all():
                return order[k]
            new = np.unique(off[~hit][:65536])
        else:
            new = np.unique(off[:65536])
        if len(found) + len(new) > MAX_OFFSET_CLASSES:
            return None
        found.extend(int(x) for x in new)


# -------------------------------------------------------------- sorted keys
def _sorted_table(tets, n, tick):
    """Packed keys ``lo * n + hi`` sorted in place and deduplicated, a bucket of
    ``lo`` at a time (at most about :data:`SORT_SLOTS` keys held)."""
    m = len(tets)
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
