"""The z-region kernel (NumPy): the paper's method, tets bucketed by the
regions of their minimum and maximum depth, no sort of edges or cells.

It works from one number per mesh vertex, its *plane rank*
``r(v) = #{k : p_k <= z_v}``: vertex ``v`` is above plane ``k`` iff
``k < r(v)``; a tet is cut by exactly the planes ``min r .. max r - 1`` of its
four vertices (the planes of its z-regions that pass the candidate test), and
an edge crosses planes ``min r .. max r - 1`` of its two ends. Everything
after the per-vertex ranks is integer table look-ups; triangles are oriented
from the case table and the tets' orientation (exact). The implementation is
described in ``docs/performance.md``.

Layout of the output (every method): plane-major; within a plane the
crossing vertices in increasing edge id, then the welded mesh vertices in
increasing vertex id; triangles in increasing tet id, a quad's two triangles
in :data:`CASE_TRIANGLES` order. The crossing of edge ``e`` with plane ``k``
is slot ``offset[e] + k - first_plane[e]`` (no hashing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..memory import check_stack_memory
from ..model.stack import PlaneSlices, SliceStack, SliceStats
from ._cases import CASE_COUNT8, oriented_case_table64
from .runs import cut_items, fill_planes, rank_dtype, tet_runs

#: Tet-plane pairs processed at once; bounds the working memory (about 100
#: bytes a pair) of large stacks such as Nyquist slicing. Small enough that a
#: chunk's temporaries are recycled by the allocator instead of being fresh
#: pages each time (first touch of fresh pages is the dear part: see
#: ``docs/performance.md``).
DEFAULT_MAX_PAIRS = 500_000


@dataclass(frozen=True, eq=False)
class Cuts:
    """Per view: the planes that cut each tet and each edge.

    Attributes
    ----------
    first, end : (m,) int
        Tet ``t`` is cut by planes ``first[t] .. end[t] - 1``.
    e_first, e_end : (e,) int
        Edge ``e`` crosses planes ``e_first[e] .. e_end[e] - 1``.
    above : callable
        ``above(pt, pk)`` -> (p,) uint8: the 4-bit code of the vertices above
        plane ``pk`` of each (tet, plane) pair.
    weld : dict or None
        Mesh vertices lying exactly on a plane (``top``: the upper end of each
        edge; ``ov``: the plane its upper end lies on, or -1; ``plane``,
        ``on_plane``, ``rank`` per vertex); None when there are none.
    """

    first: np.ndarray
    end: np.ndarray
    e_first: np.ndarray
    e_end: np.ndarray
    above: object
    weld: dict | None


def small_uint(n):
    """The smallest unsigned dtype holding ``0 .. n``."""
    return np.uint8 if n < 2**8 else np.uint16 if n < 2**16 else np.int64


def plane_sort(key, n):
    """Stable order of ``key`` (values ``0 .. n - 1``): a radix sort for small n."""
    return np.argsort(key.astype(small_uint(n), copy=False), kind="stable")


def tet_planes(rank, region, tets, nk):
    """Per tet: the planes that cut it, its z-regions, and a pair-code function.

    Returns
    -------
    first, end : (m,) int
        Tet ``t`` is cut by planes ``first[t] .. end[t] - 1``.
    span : (m,) int
        ``r1 - r0 + 1``: the regions it is assigned to (the paper's count).
    r0, r1 : (m,) int
    above : callable
        ``above(pt, pk)`` -> (p,) uint8, the 4-bit code of vertices above
        plane ``pk`` of each (tet, plane) pair.
    """
    m = len(tets)
    d = region - rank
    packed = nk < 127 and len(d) and d.min() >= -1 and d.max() <= 0
    if packed:
        # one byte per vertex: q = rank + region + 1 is monotone in depth and
        # decodes to rank = q >> 1, region = rank + (q & 1) - 1, so the min
        # and max of q over a tet's vertices give both its planes and regions
        q = np.take((rank + region + 1).astype(np.uint8), tets)
        qmin, qmax = _min_max4(q)
        first, end = qmin >> 1, qmax >> 1
        r0 = first + (qmin & 1) - 1
        r1 = end + (qmax & 1) - 1
        r = q >> 1
    else:
        r = np.take(rank.astype(small_uint(nk + 1)), tets)
        first, end = _min_max4(r)
        r0, r1 = _min_max4(np.take(region, tets))
    span = r1 - r0 + 1

    if nk < 127:  # four 7-bit lanes in a uint32: SWAR compare
        above = _swar_above(r, m, 8)
    elif nk < 32767:  # four 15-bit lanes in a uint64
        above = _swar_above(r, m, 16)
    else:
        def above(pt, pk):
            rr = np.take(r, pt, axis=0)
            return ((rr > pk[:, None]) * np.array([1, 2, 4, 8])).sum(axis=1).astype(np.uint8)
    return first, end, span, r0, r1, above


#: SWAR lanes of ``bits`` bits: (lane dtype, word dtype, the lanes' high bits,
#: their low bits, the multiplier gathering lane bits 0, b, 2b, 3b into bits 3b .. 3b + 3).
_LANES = {8: (np.uint8, np.uint32, 0x80808080, 0x01010101, 0x01020408),
          16: (np.uint16, np.uint64, 0x8000800080008000, 0x0001000100010001,
               0x0001000200040008)}


def _swar_above(r, m, bits):
    """``above(pt, pk)`` of :func:`tet_planes` comparing a tet's four plane ranks
    ``r`` (below ``2 ** (bits - 1) - 1``) with ``pk`` at once, in one word."""
    lane, word, high, low, gather = _LANES[bits]
    rows = np.ascontiguousarray(r, lane).view(word).reshape(m)
    high, low, gather = word(high), word(low), word(gather)
    down, out = word(bits - 1), word(3 * bits)

    def above(pt, pk):
        x = np.take(rows, pt) | high
        x -= (pk + 1).astype(word) * low
        x >>= down
        x &= low
        x *= gather
        return (x >> out).astype(np.uint8)
    return above


def _min_max4(a):
    """Row minimum and maximum of an (m, 4) array (faster than ``min(axis=1)``)."""
    c = [a[:, j] for j in range(4)]
    return (np.minimum(np.minimum(c[0], c[1]), np.minimum(c[2], c[3])),
            np.maximum(np.maximum(c[0], c[1]), np.maximum(c[2], c[3])))


def slice_zregion(pm, regions, plane_range, max_pairs=DEFAULT_MAX_PAIRS, field=None,
                  block=None, fill=None):
    """Slice a :class:`~slicer.slicing._mesh.ProjectedMesh` by the z-region kernel.

    Parameters
    ----------
    pm : ProjectedMesh
    regions : ZRegions
    plane_range : (k0, k1)
        Produce planes ``k0 .. k1 - 1``.
    max_pairs : int
        Candidate tet-plane pairs per chunk of planes (memory bound).
    field : str, optional
        Name recorded in the stack.
    block : int, optional
        Planes per block of the run kernel (default: from the runs' lengths).
    fill : callable, optional
        Replaces :func:`slicer.slicing.runs.fill_planes` (chunks without welded
        vertices) by another implementation with its signature (the JAX
        backend's).

    Returns
    -------
    SliceStack
    """
    k0, k1 = plane_range
    planes = regions.planes
    nk = len(planes)
    idx = np.int64  # intp: numpy's gathers are several times faster with intp indices
    m = pm.n_tets

    # --- per vertex: plane rank (#planes <= z) and region; per tet: its runs
    rank = np.searchsorted(planes, pm.z, side="right")
    region = regions.region_of(pm.z)
    runs, r0, r1 = tet_runs(rank, region, pm.tets, nk, pm.tets_t)
    first, end = runs.s0, runs.s3
    span, examined, n_all = _candidates(first, end, r0, r1, k0, k1, nk)

    # --- per edge: planes it crosses
    rank_s = rank.astype(rank_dtype(nk + 1))
    ra, rb = np.take(rank_s, pm.ea), np.take(rank_s, pm.eb)
    e_first = np.minimum(ra, rb)
    e_end = np.maximum(ra, rb)
    cuts = _welded_cuts(pm, planes, rank, region, first, end, e_first, e_end)
    weld = None if cuts is None else cuts.weld

    total = int(n_all.sum(dtype=np.int64))
    check_stack_memory(total)  # a stack that cannot fit fails now, not chunks later
    chunks = _pair_chunks(first, end, total, k0, k1, nk, max_pairs)

    # --- outputs, allocated once: exact sizes without welds (welds only merge
    # vertices and drop triangles, so these are bounds otherwise)
    n_v = _clipped(e_first, e_end, k0, k1)
    n_t = total + _clipped(runs.s1, runs.s2, k0, k1)
    out = _outputs(n_v, n_t)
    voff = np.zeros(k1 - k0 + 1, np.int64)
    toff = np.zeros(k1 - k0 + 1, np.int64)
    v0 = t0 = 0
    welded = np.zeros(0, np.int64)
    if weld is not None:  # the welded planes alone take the general path
        welded = np.unique(weld["plane"][weld["on_plane"]])
        chunks = split_welded(chunks, welded)
    cut = cut_items(runs, e_first, e_end) if len(chunks) > 1 else None
    cut_per_tet = None
    nt_sum = None  # candidate pairs per tet of the chunks before the first weld
    for c0, c1 in chunks:
        if weld is not None:  # candidate pairs of the chunk per tet, for the counts
            if (c0, c1) == (k0, k1):
                lo, n_t = (first if c0 == 0 else np.maximum(first, c0)), n_all
            else:
                lo = np.maximum(first.astype(idx), c0)
                n_t = np.maximum(np.minimum(end.astype(idx), c1) - lo, 0)
        if np.searchsorted(welded, c0) < np.searchsorted(welded, c1):  # a welded chunk
            part, cpt = slice_planes_welded(pm, planes, cuts, lo, n_t, c0, c1)
            v0, t0 = _copy_part(part, out, v0, t0, voff[c0 - k0:], toff[c0 - k0:])
            if cut_per_tet is None:
                cut_per_tet = np.zeros(m, np.int64)
                if nt_sum is not None:
                    cut_per_tet += nt_sum
            cut_per_tet += cpt
            continue
        t_start = t0
        v0, t0 = (fill or fill_planes)(pm, planes, runs, e_first, e_end, c0, c1, out, v0, t0,
                                       voff[c0 - k0:], toff[c0 - k0:], block=block, cut=cut)
        if pm.tet_sign is None:
            orient_by_area(out[4][t_start:t0], out[0][:, 0], out[0][:, 1])
        if weld is None:
            continue
        if cut_per_tet is None:  # (only needed if a later chunk has welds)
            nt_sum = n_t.astype(np.int64) if nt_sum is None else nt_sum + n_t
        else:
            cut_per_tet += n_t
    if cut_per_tet is None:  # no welds: every candidate pair gives a triangle
        cut_per_tet = n_all
    stats = SliceStats(
        n_tets=m, n_planes=k1 - k0, examined_pairs=examined,
        cut_pairs=int(cut_per_tet.sum(dtype=np.int64)),
        avg_slices_per_tet=float(span.mean()) if m else 0.0,
        cut_planes_per_tet=float(cut_per_tet.mean()) if m else 0.0,
        missed_tets=int(np.count_nonzero(cut_per_tet == 0)))
    vertices, scalars, edge_ids, weights, triangles = out
    return SliceStack(
        vertices=vertices[:v0], scalars=scalars[:v0], edge_ids=edge_ids[:v0],
        weights=weights[:v0], triangles=triangles[:t0], vertex_offsets=voff,
        triangle_offsets=toff, plane_depths=planes[k0:k1].copy(),
        plane_spacing=regions.spacing[k0:k1].copy(),
        plane_ids=np.arange(k0, k1, dtype=np.int64), stats=stats, field=field)


def _candidates(first, end, r0, r1, k0, k1, nk):
    """The candidate test per tet: its region count ``span`` (the paper's), the
    examined tet-plane pairs of planes ``k0 .. k1 - 1`` (all tets together) and
    the candidate pairs per tet."""
    span = r1 - r0 + 1
    if (k0, k1) == (0, nk):
        return span, int(span.sum(dtype=np.int64)), end - first
    r0, r1 = r0.astype(np.int64), r1.astype(np.int64)
    examined = int(np.maximum(np.minimum(r1, k1 - 1) - np.maximum(r0, k0) + 1, 0).sum())
    return span, examined, np.maximum(np.minimum(end.astype(np.int64), k1)
                                      - np.maximum(first, k0), 0)


def _welded_cuts(pm, planes, rank, region, first, end, e_first, e_end):
    """The :class:`Cuts` of the general path when mesh vertices lie exactly on a
    plane (welded crossings), else None."""
    z = pm.z
    on_plane = rank > 0
    on_plane[on_plane] = z[on_plane] == planes[rank[on_plane] - 1]
    if not on_plane.any():
        return None
    za, zb = np.take(z, pm.ea), np.take(z, pm.eb)
    top = np.where(za >= zb, pm.ea, pm.eb)
    ov = np.where(np.take(on_plane, top), np.take(rank, top) - 1, -1)
    weld = dict(top=top, ov=ov, plane=np.where(on_plane, rank - 1, -1), on_plane=on_plane,
                rank=rank)
    above = tet_planes(rank, region, pm.tets, len(planes))[-1]
    return Cuts(first=first, end=end, e_first=e_first, e_end=e_end, above=above, weld=weld)


def _pair_chunks(first, end, total, k0, k1, nk, max_pairs):
    """Runs of planes of ``k0 .. k1 - 1`` with at most ``max_pairs`` candidate
    pairs each (one run when all ``total`` fit)."""
    if total <= max_pairs:
        return [(k0, k1)] if k1 > k0 else []
    f = np.clip(first.astype(np.int64), k0, k1)
    diff = np.bincount(f, minlength=nk + 2)[:nk + 1].astype(np.int64)
    diff -= np.bincount(np.clip(end.astype(np.int64), k0, k1), minlength=nk + 2)[:nk + 1]
    per_plane = np.cumsum(diff)[:nk]
    return plane_chunks(per_plane, k0, k1, max_pairs)


def stack_size(pm, regions, plane_range=None):
    """``(n_vertices, n_triangles)`` of the stack of planes ``plane_range`` (all by
    default): exact without welded vertices, upper bounds with them; O(n + m),
    nothing per pair."""
    nk = regions.num_regions
    k0, k1 = (0, nk) if plane_range is None else plane_range
    rank = np.searchsorted(regions.planes, pm.z, side="right")
    runs, _, _ = tet_runs(rank, regions.region_of(pm.z), pm.tets, nk, pm.tets_t)
    rank_s = rank.astype(rank_dtype(nk + 1))
    ra, rb = np.take(rank_s, pm.ea), np.take(rank_s, pm.eb)
    return (_clipped(np.minimum(ra, rb), np.maximum(ra, rb), k0, k1),
            _clipped(runs.s0, runs.s3, k0, k1) + _clipped(runs.s1, runs.s2, k0, k1))


def _outputs(n_v, n_t):
    """The stack's arrays: vertices (v, 3), scalars, edge ids, weights, triangles (t, 3)."""
    return (np.empty((n_v, 3)), np.empty(n_v), np.empty(n_v, np.int64), np.empty(n_v),
            np.empty((n_t, 3), np.int64))


def _clipped(first, end, k0, k1):
    """``sum(max(min(end, k1) - max(first, k0), 0))``: pairs or crossings in ``k0 .. k1 - 1``."""
    if len(first) == 0:
        return 0
    if k0 == 0 and k1 >= int(end.max()):
        return int(end.sum(dtype=np.int64) - first.sum(dtype=np.int64))
    lo = np.maximum(first.astype(np.int64), k0)
    return int(np.maximum(np.minimum(end.astype(np.int64), k1) - lo, 0).sum())


def _copy_part(p, out, v0, t0, voff, toff):
    """Copy a run of planes (:class:`PlaneSlices`) into the outputs at ``v0``, ``t0``."""
    p.put_offsets(voff, toff, v0, t0)
    return p.put_vertices(v0, *out[:4]), p.put_triangles(t0, out[4], v0)


def split_welded(chunks, welded):
    """``chunks`` split so that each run of consecutive planes of ``welded`` (sorted
    plane ids with a mesh vertex on them) is a chunk of its own."""
    out = []
    for c0, c1 in chunks:
        w = welded[(welded >= c0) & (welded < c1)]
        if len(w) == 0:
            out.append((c0, c1))
            continue
        start = c0
        # runs of consecutive welded planes: [w[i], w[j] + 1)
        breaks = np.flatnonzero(np.diff(w) > 1)
        for a, b in zip(np.r_[0, breaks + 1], np.r_[breaks, len(w) - 1]):
            lo, hi = int(w[a]), int(w[b]) + 1
            if lo > start:
                out.append((start, lo))
            out.append((lo, hi))
            start = hi
        if start < c1:
            out.append((start, c1))
    return out


def plane_chunks(per_plane, k0, k1, max_pairs):
    """Consecutive plane ranges ``(c0, c1)`` covering ``k0 .. k1 - 1`` with at most
    ``max_pairs`` candidate pairs each (``per_plane``), one plane at least."""
    if k1 <= k0:
        return []
    c = np.cumsum(per_plane[k0:k1])
    out = []
    start = k0
    base = 0
    while start < k1:
        # largest end such that pairs in [start, end) <= max_pairs (at least one plane)
        end = int(np.searchsorted(c, base + max_pairs, side="right")) + k0
        end = min(max(end, start + 1), k1)
        out.append((start, end))
        base = int(c[end - k0 - 1])
        start = end
    return out


def ranges(first, n):
    """Flattened ``first[i] + arange(n[i])`` (int64) and the owner ``i`` of each."""
    sel = np.flatnonzero(n)
    cnt = np.take(n, sel)
    lo = np.take(first, sel).astype(np.int64)
    if len(cnt) == 0 or cnt.max() == 1:
        return sel, lo
    cnt = cnt.astype(np.int64)
    owner = np.repeat(sel, cnt)
    step = np.ones(len(owner), np.int64)
    ends = np.cumsum(cnt)[:-1]
    step[0] = lo[0]
    step[ends] = lo[1:] - lo[:-1] - cnt[:-1] + 1
    return owner, np.cumsum(step)


def pairs(lo, n_t, above, c0, nkc):
    """Cut tet-plane pairs, plane-major (tets ascending within a plane), their
    codes and the first pair of each plane."""
    pt, pk = ranges(lo, n_t)
    order = plane_sort(pk - c0, nkc)
    pt, pk = np.take(pt, order), np.take(pk, order)
    code = above(pt, pk)
    poff = np.searchsorted(pk, np.arange(c0, c0 + nkc + 1))
    return pt, pk, code, poff


def triangle_codes(code):
    """Pair of every triangle and its row ``2 * code + i`` in the case tables."""
    ntri = np.take(CASE_COUNT8, code)
    tri_pair = np.repeat(np.arange(len(code)), ntri)
    nt = len(tri_pair)
    second = np.zeros(nt, np.uint8)
    if nt:
        np.equal(tri_pair[1:], tri_pair[:-1], out=second[1:].view(bool))
    tcode = np.take(code, tri_pair) * np.uint8(2) + second
    return tri_pair, tcode


def triangle_edges(pt, code, te, tet_sign):
    """Mesh edges of the corners of every pair's triangles, and pair of each."""
    tri_pair, tcode = triangle_codes(code)
    loc = np.take(oriented_case_table64(tet_sign), tcode, axis=0)
    loc += np.take(pt * 6, tri_pair)[:, None]
    return np.take(te, loc), tri_pair       # (t, 3) mesh edges, (t,) pair


def crossings(e_first, e_end, c0, c1, skip_last=None):
    """Edge-plane crossings of planes ``c0 .. c1 - 1``: edge and plane of each,
    edge-major, and the per-edge first plane and count."""
    if c0 == 0 and c1 >= int(e_end.max(initial=0)):
        e_lo, n_e = e_first, e_end - e_first
    else:
        e_lo = np.maximum(e_first.astype(np.int64), c0)
        n_e = np.maximum(np.minimum(e_end.astype(np.int64), c1) - e_lo, 0)
    if skip_last is not None:
        n_e = n_e - skip_last.astype(n_e.dtype)
    pe, pkv = ranges(e_lo, n_e)
    return pe, pkv, e_lo, n_e


def vertex_values(pm, planes, ve, vk):
    """Position, depth, scalar and weight of every crossing (edge ``ve``, plane ``vk``)."""
    x, y, z, scalar = pm.x, pm.y, pm.z, pm.scalar
    a, b = np.take(pm.ea, ve), np.take(pm.eb, ve)
    za = np.take(z, a)
    pz = np.take(planes, vk)
    w = (pz - za) / (np.take(z, b) - za)
    xa, ya, sa = np.take(x, a), np.take(y, a), np.take(scalar, a)
    vx = xa + w * (np.take(x, b) - xa)
    vy = ya + w * (np.take(y, b) - ya)
    s = sa + w * (np.take(scalar, b) - sa)
    return vx, vy, pz, s, w


def orient_by_area(tri, vx, vy):
    """Make every triangle of ``tri`` (in place) counter-clockwise in (x, y)."""
    d1x = np.take(vx, tri[:, 1]) - np.take(vx, tri[:, 0])
    d1y = np.take(vy, tri[:, 1]) - np.take(vy, tri[:, 0])
    d2x = np.take(vx, tri[:, 2]) - np.take(vx, tri[:, 0])
    d2y = np.take(vy, tri[:, 2]) - np.take(vy, tri[:, 0])
    cw = d1x * d2y - d1y * d2x < 0
    tri[cw, 1], tri[cw, 2] = tri[cw, 2].copy(), tri[cw, 1].copy()


def slice_planes_welded(pm, planes, cuts, lo, n_t, c0, c1):
    """Planes ``c0 .. c1 - 1`` when mesh vertices lie on some of them: crossings
    landing on a vertex are welded, zero-area triangles dropped.

    Returns
    -------
    PlaneSlices
    cut_per_tet : (m,) int64
        Planes of the chunk that cut each tet with a non-zero area.
    """
    nkc = c1 - c0
    weld = cuts.weld
    ea, eb = pm.ea, pm.eb
    n = len(pm.x)
    pt, pk, code, poff = pairs(lo, n_t, cuts.above, c0, nkc)
    e, tri_pair = triangle_edges(pt, code, pm.tet_edges, pm.tet_sign)
    tk = np.take(pk, tri_pair)

    # edge slots: crossings that do not land on the edge's upper vertex
    ov = weld["ov"]
    last_on_vertex = (ov >= np.maximum(cuts.e_first.astype(np.int64), c0)) & (ov < c1)
    pe, pkv, e_lo, n_e = crossings(cuts.e_first, cuts.e_end, c0, c1, last_on_vertex)
    ns = len(pe)
    sel = np.flatnonzero(n_e)
    cnt = np.take(n_e, sel).astype(np.int64)
    base = np.zeros(len(ea), np.int64)
    base[sel] = np.cumsum(cnt) - cnt - np.take(e_lo, sel)
    slot = np.take(base, e) + tk[:, None]
    on_v = np.take(ov, e) == tk[:, None]
    tops = np.take(weld["top"], e)
    slot = np.where(on_v, ns + tops, slot)
    ok = (slot[:, 0] != slot[:, 1]) & (slot[:, 1] != slot[:, 2]) & (slot[:, 0] != slot[:, 2])
    if not ok.all():
        slot, e, tk, on_v, tops, tri_pair = (slot[ok], e[ok], tk[ok], on_v[ok], tops[ok],
                                             tri_pair[ok])
    has_tri = np.zeros(len(pt), bool)
    has_tri[tri_pair] = True
    cut_per_tet = np.bincount(pt[has_tri], minlength=len(lo))
    # the welded vertices used, each with one of the edges that reach it
    v_edge = np.full(n, -1, np.int64)
    v_edge[tops[on_v]] = e[on_v]
    used_v = np.flatnonzero(v_edge >= 0)
    vmap = np.zeros(n, np.int64)
    vmap[used_v] = np.arange(len(used_v))
    slot = np.where(on_v, ns + np.take(vmap, tops), slot)
    pe = np.concatenate([pe, np.take(v_edge, used_v)])
    pkv = np.concatenate([pkv, np.take(weld["plane"], used_v)])

    vorder = plane_sort(pkv - c0, nkc)
    nv = len(vorder)
    inv = np.empty(nv, np.int64)
    inv[vorder] = np.arange(nv)
    tri = np.take(inv, slot)
    ve, vk = np.take(pe, vorder), np.take(pkv, vorder)
    vx, vy, pz, s, w = vertex_values(pm, planes, ve, vk)
    welded = vorder >= ns
    if welded.any():
        v = np.take(used_v, vorder[welded] - ns)
        w[welded] = (np.take(eb, ve[welded]) == v).astype(np.float64)
        vx[welded], vy[welded] = pm.x[v], pm.y[v]
        s[welded] = pm.scalar[v]
    if pm.tet_sign is None:
        orient_by_area(tri, vx, vy)
    bounds = np.arange(c0, c1 + 1)
    part = PlaneSlices(x=vx, y=vy, depth=pz, scalars=s, edge_ids=ve, weights=w, triangles=tri,
                       vertex_offsets=np.searchsorted(vk, bounds),
                       triangle_offsets=np.searchsorted(tk, bounds))
    return part, cut_per_tet
