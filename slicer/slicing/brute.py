"""Brute-force slicing: every tet against every plane, pair by pair.

The straightforward kernel the z-region kernel and Yagel's sweep are tested
against (the test oracle); same conventions and output layout.
"""

from __future__ import annotations

import numpy as np

from ..model.stack import PlaneSlices, SliceStats, StackBuilder
from ..planes.regions import ZRegionIndex
from ._cases import CASE_COUNT, CASE_TRIANGLES
from .zregion import DEFAULT_MAX_PAIRS, plane_chunks


def slice_brute(pm, regions, plane_range, max_pairs=DEFAULT_MAX_PAIRS, field=None):
    """Slice a :class:`~slicer.slicing._mesh.ProjectedMesh` by testing every tet
    against every plane of ``plane_range`` ``(k0, k1)``.

    Returns
    -------
    SliceStack
    """
    k0, k1 = plane_range
    planes = regions.planes
    nk = regions.num_regions
    vs = np.column_stack([pm.x, pm.y, pm.z])
    scalar = pm.scalar
    tets = np.asarray(pm.tets, np.int64)
    tet_edges = np.asarray(pm.tet_edges, np.int64).reshape(-1, 6)
    edges = pm.edges
    z = pm.z
    tz = z[tets]
    index = ZRegionIndex.build(tz, regions)
    m = len(tets)
    per_plane = np.full(nk, m, np.int64)
    chunks = plane_chunks(per_plane, k0, k1, max_pairs)

    ez = z[edges]
    elo = ez.min(axis=1)
    ehi = ez.max(axis=1)
    e_first_all = np.searchsorted(planes, elo, side="right")
    e_end_all = np.searchsorted(planes, ehi, side="right")

    builder = StackBuilder(k1 - k0)
    examined = 0
    cut_per_tet = np.zeros(m, np.int64)
    for c0, c1 in chunks:
        pk = np.repeat(np.arange(c0, c1, dtype=np.int64), m)
        pt = np.tile(np.arange(m, dtype=np.int64), c1 - c0)
        examined += pt.size
        part, pair_tets = _slice_pairs(vs, scalar, tets, tet_edges, edges, tz, planes, pt, pk,
                                       e_first_all, e_end_all, c0, c1)
        cut_per_tet += np.bincount(pair_tets, minlength=m)
        builder.add(part)

    stats = SliceStats(
        n_tets=m, n_planes=k1 - k0, examined_pairs=int(examined),
        cut_pairs=int(cut_per_tet.sum()),
        avg_slices_per_tet=index.avg_slices_per_tet,
        cut_planes_per_tet=float(cut_per_tet.mean()) if m else 0.0,
        missed_tets=int(np.count_nonzero(cut_per_tet == 0)))
    return builder.build(planes[k0:k1].copy(), regions.spacing[k0:k1].copy(),
                         np.arange(k0, k1, dtype=np.int64), stats, field)


def _slice_pairs(vs, scalar, tets, tet_edges, edges, tz, planes, pt, pk,
                 e_first_all, e_end_all, c0, c1):
    """Triangles and welded vertices of the given (plane-major) tet-plane pairs.

    Returns
    -------
    PlaneSlices
    pair_tets : (p,) int64
        The tet of every pair that gave a triangle.
    """
    p = planes[pk]
    tzp = tz[pt]
    cut = (tzp.min(axis=1) < p) & (tzp.max(axis=1) >= p)
    pt, pk, p, tzp = pt[cut], pk[cut], p[cut], tzp[cut]
    code = ((tzp >= p[:, None]) * np.array([1, 2, 4, 8])).sum(axis=1)
    ntri = CASE_COUNT[code]

    # one row per triangle: pair index and its 3 local edges
    tri_pair = np.repeat(np.arange(len(pt)), ntri)
    second = np.zeros(len(tri_pair), np.int64)
    firsts = np.cumsum(ntri) - ntri
    second[np.arange(len(tri_pair)) - firsts[tri_pair] == 1] = 1
    local = CASE_TRIANGLES[code[tri_pair], second]           # (t, 3)
    tk = pk[tri_pair]
    e = tet_edges[pt[tri_pair][:, None], local]               # (t, 3) global edges

    # slots: edge crossings of this chunk, then mesh vertices lying on a plane
    first = np.maximum(e_first_all, c0)
    cnt = np.maximum(np.minimum(e_end_all, c1) - first, 0)
    off = np.cumsum(cnt) - cnt
    n_edge_slots = int(cnt.sum())
    ea, eb = edges[e, 0], edges[e, 1]
    za, zb = vs[ea, 2], vs[eb, 2]
    top = np.where(za >= zb, ea, eb)                          # upper endpoint
    pc = planes[tk][:, None]
    on_vertex = vs[top, 2] == pc
    slot = np.where(on_vertex, n_edge_slots + top, off[e] + tk[:, None] - first[e])

    ok = (slot[:, 0] != slot[:, 1]) & (slot[:, 1] != slot[:, 2]) & (slot[:, 0] != slot[:, 2])
    slot, e, tk, on_vertex, top = slot[ok], e[ok], tk[ok], on_vertex[ok], top[ok]
    has_tri = np.zeros(len(pt), bool)                          # pairs with a triangle
    has_tri[tri_pair[ok]] = True
    pair_tets = pt[has_tri]

    # compact the used slots (edge-major order, then on-plane vertices)
    used = np.zeros(n_edge_slots + len(vs), bool)
    used[slot.ravel()] = True
    newid = np.cumsum(used) - 1
    tri = newid[slot]
    nv = int(used.sum())
    v_edge = np.empty(nv, np.int64)
    v_plane = np.empty(nv, np.int64)
    v_onv = np.empty(nv, bool)
    v_top = np.empty(nv, np.int64)
    flat = tri.ravel()
    v_edge[flat] = e.ravel()
    v_plane[flat] = np.repeat(tk, 3)
    v_onv[flat] = on_vertex.ravel()
    v_top[flat] = top.ravel()

    a, b = edges[v_edge, 0], edges[v_edge, 1]
    pz = planes[v_plane]
    w = (pz - vs[a, 2]) / (vs[b, 2] - vs[a, 2])
    w = np.where(v_onv, (v_top == b).astype(np.float64), w)
    xy = vs[a, :2] + w[:, None] * (vs[b, :2] - vs[a, :2])
    xy = np.where(v_onv[:, None], vs[v_top, :2], xy)
    s = scalar[a] + w * (scalar[b] - scalar[a])
    s = np.where(v_onv, scalar[v_top], s)

    # plane-major vertex order
    key = (v_plane - c0).astype(np.uint16) if c1 - c0 <= 65536 else v_plane
    order = np.argsort(key, kind="stable")
    rank = np.empty(nv, np.int64)
    rank[order] = np.arange(nv)
    tri = rank[tri]
    xy, s, pz, v_edge, w, v_plane = xy[order], s[order], pz[order], v_edge[order], w[order], \
        v_plane[order]

    # counter-clockwise as seen from the camera
    d1 = xy[tri[:, 1]] - xy[tri[:, 0]]
    d2 = xy[tri[:, 2]] - xy[tri[:, 0]]
    cw = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
    tri[cw, 1], tri[cw, 2] = tri[cw, 2].copy(), tri[cw, 1].copy()

    nkc = c1 - c0
    vo = np.zeros(nkc + 1, np.int64)
    to = np.zeros(nkc + 1, np.int64)
    np.cumsum(np.bincount(v_plane - c0, minlength=nkc), out=vo[1:])
    np.cumsum(np.bincount(tk - c0, minlength=nkc), out=to[1:])
    part = PlaneSlices(x=xy[:, 0], y=xy[:, 1], depth=pz, scalars=s, edge_ids=v_edge, weights=w,
                       triangles=tri, vertex_offsets=vo, triangle_offsets=to)
    return part, pair_tets
