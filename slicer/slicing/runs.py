"""The run-expansion kernel: the z-region kernel's output written as runs of planes.

A tet's topology against a sweep of planes changes only where the sweep passes
one of its vertices. With the vertices' plane ranks sorted, ``s0 <= s1 <= s2 <=
s3``, the tet is cut by the planes ``s0 .. s3 - 1`` in at most three runs of
constant case: ``[s0, s1)`` one vertex below (one triangle), ``[s1, s2)`` two
and two (a quad: two triangles), ``[s2, s3)`` one vertex above (one
triangle); inside a run its triangles lie on fixed mesh edges. An edge crosses
one run of consecutive planes. So a stack is an expansion of runs: the case of
each run is derived once per tet (not per tet-plane pair), the per-edge
constants of the crossings once per edge and block of planes, and plane-major
order falls out of counting.

The planes are processed in blocks of a few planes; a block's candidate tets
and edges (those with a run in it, ascending id) span a small dense
``(planes, candidates)`` table whose non-zeros, read row by row, are the
stack's order: their running count numbers the slice vertices and triangles
plane by plane, without a sort. (``take(..., mode="clip")`` writes straight
into the outputs; the default mode buffers them.)
Only planes without mesh vertices on them come here (the welded planes take
:func:`slicer.slicing.zregion.slice_planes_welded`). Measurements and the cost
model: ``docs/performance.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._cases import oriented_case_table64

#: Largest block of planes (the dense tables are ``block x candidates``).
MAX_BLOCK = 64


def rank_dtype(n):
    """The smallest dtype holding plane ranks ``0 .. n`` (NumPy's comparisons are
    fastest on the smallest)."""
    return np.uint8 if n < 2**8 else np.uint16 if n < 2**16 else np.int32


@dataclass(frozen=True, eq=False)
class TetRuns:
    """The runs of planes that cut each tet.

    Attributes
    ----------
    s0, s1, s2, s3 : (m,) int
        The tet's vertex plane ranks, sorted: it is cut by planes
        ``s0 .. s3 - 1``, in run 0 ``[s0, s1)`` (one triangle), run 1
        ``[s1, s2)`` (two) and run 2 ``[s2, s3)`` (one).
    key : (m,) uint16
        ``code0 | code1 << 4 | code2 << 8``: the above/below codes of its
        three runs, which :func:`corner_table` turns into the local edges of
        its four possible triangles.
    """

    s0: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    s3: np.ndarray
    key: np.ndarray


def sort4(c0, c1, c2, c3, mn=np.minimum, mx=np.maximum):
    """Element-wise sort of four arrays (a five-comparator network of ``mn``
    and ``mx``: NumPy's, or ``jax.numpy``'s in a jitted kernel)."""
    a, b = mn(c0, c1), mx(c0, c1)
    c, d = mn(c2, c3), mx(c2, c3)
    s0, t1 = mn(a, c), mx(a, c)
    t2, s3 = mn(b, d), mx(b, d)
    return s0, mn(t1, t2), mx(t1, t2), s3


def _code(q, s, shift):
    """``code << shift`` (uint16): bit ``i`` of the code set where vertex ``i``'s key
    exceeds ``s``."""
    out = (q[0] > s).astype(np.uint16)
    for i in (1, 2, 3):
        out |= (q[i] > s).view(np.uint8) << np.uint8(i)
    if shift:
        out <<= np.uint16(shift)
    return out


_CORNERS = {}


def corner_table(tet_sign, dtype=np.int32):
    """(4096, 12): for a tet's :attr:`TetRuns.key`, the local edges (0..5) of the
    corners of its four possible triangles (run 0's, run 1's two, run 2's),
    counter-clockwise for tets of orientation ``tet_sign`` (None: +1)."""
    sign = 1 if tet_sign is None or tet_sign > 0 else -1
    t = _CORNERS.get((sign, np.dtype(dtype).str))
    if t is None:
        key = np.arange(4096)
        c0, c1, c2 = key & 15, (key >> 4) & 15, key >> 8
        rows = np.stack([2 * c0, 2 * c1, 2 * c1 + 1, 2 * c2], axis=1)
        t = oriented_case_table64(sign)[rows].reshape(4096, 12).astype(dtype)
        _CORNERS[(sign, np.dtype(dtype).str)] = t
    return t


def _corner_values(values, tets, tets_t):
    """(4, m): ``values`` at every tet's four corners."""
    if tets_t is not None:
        return np.take(values, tets_t)
    return np.take(values, tets).T.copy()


def tet_runs(rank, region, tets, nk, tets_t=None):
    """Per tet: its runs of planes and its z-regions.

    Parameters
    ----------
    rank : (n,) int
        Plane rank of every vertex (``#planes <= z``).
    region : (n,) int
        Z-region of every vertex.
    tets : (m, 4) int
    nk : int
        Number of planes.
    tets_t : (4, m) int, optional
        ``tets`` transposed (gathers corner by corner are faster).

    Returns
    -------
    runs : TetRuns
    r0, r1 : (m,) int
        The regions of the tet's minimum and maximum depth (``r0 <= r1``; an
        unsigned dtype when small).
    """
    d = region - rank
    if len(d) == 0 or (d.min() >= -1 and d.max() <= 0):
        # one key per vertex: q = rank + region + 1 = 2 rank + (0 or 1) is
        # monotone in depth; sorting it sorts the ranks and gives the regions
        dt = rank_dtype(2 * nk + 2)
        q = _corner_values((rank + region + 1).astype(dt), tets, tets_t)
        sq = sort4(*q)
        s0, s1, s2, s3 = (s >> 1 for s in sq)
        one = dt(1)
        r0 = (s0 + (sq[0] & one)) - one    # >= 0: a vertex of rank 0 has region 0
        r1 = (s3 + (sq[3] & one)) - one
        # vertex i is above plane s iff rank_i > s iff q_i > 2 s + 1
        keys = (sq[0] | one, sq[1] | one, sq[2] | one)
    else:
        dt = rank_dtype(nk + 1)
        q = _corner_values(rank.astype(dt), tets, tets_t)
        s0, s1, s2, s3 = sort4(*q)
        rr = np.take(region, tets)
        r0, r1 = rr.min(axis=1), rr.max(axis=1)
        keys = (s0, s1, s2)
    key = _code(q, keys[0], 0)
    key |= _code(q, keys[1], 4)
    key |= _code(q, keys[2], 8)
    return TetRuns(s0=s0, s1=s1, s2=s2, s3=s3, key=key), r0, r1


#: Cost of a block of planes (its ~40 NumPy calls) over the cost of one slot of its
#: dense tables (a few element operations): about 120 us over 5 ns on this machine.
BLOCK_OVER_SLOT = 24_000


def block_size(n_planes, n_items):
    """Planes per block for ``n_items`` candidate tets and edges over ``n_planes``.

    ``n_planes / B`` blocks cost a fixed overhead each; an item with a run of
    ``L`` planes fills about ``L + B - 1`` slots of the dense tables (``B - 1``
    of them empty). The sum ``(n_planes / B) C + n_items (L + B - 1)``, with
    ``C`` = :data:`BLOCK_OVER_SLOT` slots, is least at
    ``B = sqrt(n_planes C / n_items)``: few large blocks for small meshes, small
    ones for large meshes (``docs/performance.md``).
    """
    if n_items <= 0:
        return MAX_BLOCK
    return int(np.clip(round(np.sqrt(n_planes * BLOCK_OVER_SLOT / n_items)), 1, MAX_BLOCK))


def cut_items(runs, e_first, e_end):
    """The tets and the edges that some plane cuts: their ascending ids and their
    first and end planes, ``(ct, s0, s3), (ce, first, end)``."""
    ct = np.flatnonzero(runs.s3 > runs.s0)
    ce = np.flatnonzero(e_end > e_first)
    return ((ct, np.take(runs.s0, ct), np.take(runs.s3, ct)),
            (ce, np.take(e_first, ce), np.take(e_end, ce)))


def fill_planes(pm, planes, runs, e_first, e_end, c0, c1, out, v0, t0, voff, toff,
                block=None, cut=None):
    """Write planes ``c0 .. c1 - 1`` (none through a mesh vertex) into ``out``.

    Parameters
    ----------
    pm : ProjectedMesh
    planes : (k,) float64
    runs : TetRuns
    e_first, e_end : (e,) int
        Edge ``e`` crosses planes ``e_first[e] .. e_end[e] - 1``.
    c0, c1 : int
    out : tuple
        ``(vertices (v, 3), scalars, edge_ids, weights, triangles (t, 3))``,
        written from vertex ``v0`` and triangle ``t0`` on.
    voff, toff : (k1 - k0 + 1,) int64
        The stack's plane offsets; entries ``c0 + 1 - k0 .. c1 - k0`` are
        written here, relative to ``voff[0]``'s plane ``k0``: pass views that
        start at plane ``c0``.
    block : int, optional
        Planes per block (default: :func:`block_size`).
    cut : tuple, optional
        :func:`cut_items`, when the caller has it (several chunks).

    Returns
    -------
    (v1, t1) : the next free vertex and triangle.
    """
    (ct, t_first, t_end), (ce, e_lo, e_hi) = cut_items(runs, e_first, e_end) if cut is None \
        else cut
    if c0 > 0 or c1 < len(planes):
        sel = np.flatnonzero((t_first < c1) & (t_end > c0))
        ct, t_first, t_end = np.take(ct, sel), np.take(t_first, sel), np.take(t_end, sel)
        ce = np.take(ce, np.flatnonzero((e_lo < c1) & (e_hi > c0)))
    if block is None:
        block = block_size(c1 - c0, len(ct) + len(ce))
    # the chunk's candidates: their runs, and the mesh edges of the corners of
    # every tet's four possible triangles (once per chunk, not per pair)
    cs = [t_first, np.take(runs.s1, ct), np.take(runs.s2, ct), t_end]
    loc = np.take(corner_table(pm.tet_sign, np.int64), np.take(runs.key, ct), axis=0)
    loc += (ct * 6)[:, None]
    corners = np.take(pm.tet_edges, loc).reshape(-1, 3)
    # ... as positions among the chunk's candidate edges (a corner of a triangle
    # the chunk draws crosses one of its planes): the per-plane maps stay small
    local = np.empty(len(pm.ea), np.int64)
    local[ce] = np.arange(len(ce))
    corners = np.take(local, corners)
    ef, ee = np.take(e_first, ce), np.take(e_end, ce)
    vertices, scalars, edge_ids, weights, triangles = out
    vmap = np.empty(len(ce), np.int64)      # per plane: candidate edge -> slice vertex
    ks = np.arange(c0, c1).astype(ef.dtype if len(ef) else rank_dtype(c1))
    for b0 in range(c0, c1, block):
        b1 = min(b0 + block, c1)
        kk = ks[b0 - c0:b1 - c0, None]
        sel = np.flatnonzero((ef < b1) & (ee > b0))
        edges = np.take(ce, sel)                          # the block's candidate edges
        cross = (np.take(ef, sel) <= kk) & (kk < np.take(ee, sel))   # (planes, edges)
        vo = voff[b0 - c0:b1 + 1 - c0]
        np.cumsum(np.count_nonzero(cross, axis=1), out=vo[1:])
        vo[1:] += v0
        live = _vertices(pm, planes, edges, cross, b0, b1, vo, vertices, scalars, edge_ids,
                         weights)
        crossing = np.take(np.tile(sel, b1 - b0), live)    # chunk positions of the crossings
        sel = np.flatnonzero((cs[0] < b1) & (cs[3] > b0))
        to = toff[b0 - c0:b1 + 1 - c0]
        _triangles(sel, [np.take(a, sel) for a in cs], kk, corners, vo, to, crossing, vmap,
                   triangles)
        v0, t0 = int(vo[-1]), int(to[-1])
    return v0, t0


def _vertices(pm, planes, edges, cross, b0, b1, vo, vertices, scalars, edge_ids, weights):
    """The crossings of a block, plane-major, edges ascending (the stack's order):
    per-edge constants once, dense arithmetic over the block, gathered out.
    ``cross``: (planes, edges) bool; ``vo``: the block's vertex offsets. Returns
    the flat positions of the crossings in ``cross``."""
    v0, v1 = int(vo[0]), int(vo[-1])
    live = np.flatnonzero(cross.reshape(-1))
    if v1 == v0:
        return live
    a, b = np.take(pm.ea, edges), np.take(pm.eb, edges)
    z = pm.z
    za = np.take(z, a)
    w = planes[b0:b1, None] - za
    w /= np.take(z, b) - za                                 # w = (p - za) / (zb - za)
    tmp = np.empty_like(w)
    for src, dst in ((pm.x, vertices[v0:v1, 0]), (pm.y, vertices[v0:v1, 1]),
                     (pm.scalar, scalars[v0:v1])):
        sa = np.take(src, a)
        np.multiply(w, np.take(src, b) - sa, out=tmp)
        tmp += sa                                            # sa + w (sb - sa)
        np.take(tmp.reshape(-1), live, out=dst, mode="clip")
    np.take(w.reshape(-1), live, out=weights[v0:v1], mode="clip")
    np.take(np.tile(edges, b1 - b0), live, out=edge_ids[v0:v1], mode="clip")
    depth = vertices[:, 2]
    for i in range(b1 - b0):
        depth[vo[i]:vo[i + 1]] = planes[b0 + i]
    return live


def _triangles(sel, cs, kk, corners, vo, to, crossing, vmap, triangles):
    """The triangles of a block, plane-major, tets ascending, a quad's two in
    case-table order.

    ``sel``: the block's candidate tets (positions in the chunk's); ``cs``
    their sorted ranks; ``corners``: the edges (positions among the chunk's
    candidate edges) of the corners of the chunk's tets' four triangles; ``vo``,
    ``to``: the block's vertex and triangle offsets (``to`` is written here);
    ``crossing``: the edge (position) of each of the block's slice vertices;
    ``vmap``: scratch, one entry per candidate edge of the chunk."""
    s0, s1, s2, s3 = cs
    nb, nt = len(kk), len(sel)
    g1 = s1 <= kk
    g2 = s2 <= kk
    # two triangle slots per (plane, tet): the run's first, the quad's second
    live = np.empty((nb, nt, 2), bool)
    np.logical_and(s0 <= kk, kk < s3, out=live[..., 0])
    np.greater(g1, g2, out=live[..., 1])                   # run 1: s1 <= k < s2
    np.cumsum(np.count_nonzero(live.reshape(nb, -1), axis=1), out=to[1:])
    to[1:] += to[0]
    # row of each slot's triangle among its tet's four: 0 run 0, 1 and 2 run 1, 3 run 2
    q = np.empty((nb, nt, 2), np.uint8)
    np.add(g1.view(np.uint8), g2.view(np.uint8) << np.uint8(1), out=q[..., 0])
    q[..., 1] = 2
    four = np.repeat(sel * 4, 2)
    for i in range(nb):
        t0, t1 = to[i], to[i + 1]
        if t1 == t0:
            continue
        slots = np.flatnonzero(live[i].reshape(-1))
        row = np.take(four, slots)
        row += np.take(q[i].reshape(-1), slots)
        v0, v1 = vo[i], vo[i + 1]
        vmap[crossing[v0 - vo[0]:v1 - vo[0]]] = np.arange(v0, v1)
        np.take(vmap, np.take(corners, row, axis=0), out=triangles[t0:t1], mode="clip")
