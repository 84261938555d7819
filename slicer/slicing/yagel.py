"""Yagel et al. (1996) incremental slicing: the baseline the paper improves on.

A plane of constant depth sweeps through the mesh keeping an **active edge
list** (edges sorted by their minimum depth once per view; each carries its
current intersection point and its per-unit-depth increments, advanced by
``state += slope * dz``: the *incremental* part) and an **active cell list**;
for every plane each active cell is *cross-referenced* with the active edges
to form its triangle or quad. Output conventions are exactly those of the
other methods (:mod:`slicer.slicing`), so the stacks agree up to the rounding
of the incremental positions; every combinatorial decision is an exact depth
comparison. What is taken from the original and what had to be chosen:
``docs/yagel.md``.
"""

from __future__ import annotations

import numpy as np

from ..model.mesh import LOCAL_EDGES
from ..planes.spacing import make_regions
from ..model.stack import PlaneSlices, SliceStack, SliceStats, StackBuilder
from ..planes.regions import ZRegions
from ._cases import CASE_COUNT, CASE_ORIENTATION, CASE_TRIANGLES, plane_range
from ._mesh import compact_index, project


def _tables():
    """Triangles of every cut case, indexed by the cross-reference's result.

    The polygon of a cell follows from which of its six edges are active (a
    6-bit *mask*) - the information Yagel et al.'s cross-reference yields. The
    mask alone does not say which side is which (a case and its complement
    cut the same edges), and orientation needs that, so the index is
    ``2 * mask + above0`` (``above0``: vertex 0 is on the far side). Entries
    are the triangles of :data:`CASE_TRIANGLES` of the corresponding case,
    as local edge ids; ``ORIENTED[s]`` has them counter-clockwise for tets of
    orientation ``+1`` (s = 0) or ``-1`` (s = 1) in (x, y, depth).

    Returns
    -------
    count : (128,) uint8
    plain : (256, 3) int64
        Row ``2 * index + i``: triangle ``i`` as in :data:`CASE_TRIANGLES`.
    oriented : (2, 256, 3) int64
    """
    count = np.zeros(128, np.uint8)
    plain = np.zeros((256, 3), np.int64)
    oriented = np.zeros((2, 256, 3), np.int64)
    orient = CASE_ORIENTATION
    for code in range(16):
        side = [code >> i & 1 for i in range(4)]
        mask = sum(1 << j for j, (a, b) in enumerate(LOCAL_EDGES) if side[a] != side[b])
        index = 2 * mask + side[0]
        count[index] = CASE_COUNT[code]
        for i in range(CASE_COUNT[code]):
            t = CASE_TRIANGLES[code, i]
            plain[2 * index + i] = t
            oriented[0, 2 * index + i] = t if orient[code, i] > 0 else t[[0, 2, 1]]
            oriented[1, 2 * index + i] = t if orient[code, i] < 0 else t[[0, 2, 1]]
    return count, plain, oriented


CUT_COUNT, CUT_TRIANGLES, CUT_ORIENTED = _tables()

def slice_mesh_yagel(mesh, view, regions=None, *, field=None, clip=None,
                     incremental=True) -> SliceStack:
    """Slice ``mesh`` by Yagel et al.'s sweep with active edge and cell lists.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    regions : ZRegions or int or "nyquist", optional
        The planes (one per region, at its centre); None means 32.
    field : str, optional
        Scalar field carried by the slices (default: the mesh's first field).
    clip : (near, far), optional
        Keep only the planes whose depth is in ``[near, far]``.
    incremental : bool
        Advance intersection points by ``slope * dz`` from plane to plane (the
        method); False recomputes them from the edge endpoints (for tests).

    Returns
    -------
    SliceStack
        ``meta["yagel"]`` holds the sizes of the method's data structures.
    """
    if not isinstance(regions, ZRegions):
        regions = make_regions(mesh, view, regions=regions)
    name, pm = project(mesh, view, regions, field, index=compact_index(mesh))
    return slice_yagel(pm, regions, plane_range(regions, clip), field=name,
                       incremental=incremental)


def slice_yagel(pm, regions, plane_range, *, field=None, incremental=True) -> SliceStack:
    """The sweep over planes ``plane_range`` ``(k0, k1)`` of a
    :class:`~slicer.slicing._mesh.ProjectedMesh` (what :func:`slice_mesh_yagel`
    and ``slice_mesh(..., method="yagel")`` call).

    Parameters
    ----------
    pm : ProjectedMesh
    regions : ZRegions
    plane_range : (k0, k1)
    field : str, optional
        Name recorded in the stack.
    incremental : bool
        See :func:`slice_mesh_yagel`.
    """
    planes = regions.planes
    k0, k1 = plane_range
    x, y, z, scalar = pm.x, pm.y, pm.z, pm.scalar
    tets, te, ea, eb = pm.tets, pm.tet_edges, pm.ea, pm.eb
    idx = tets.dtype
    tet_sign = pm.tet_sign
    m, ne = len(tets), len(ea)

    # ---- per view: depth ranges; edges and cells sorted by their min depth
    za, zb = np.take(z, ea), np.take(z, eb)
    e_lo = np.minimum(za, zb)
    e_hi = np.maximum(za, zb)
    e_order = np.argsort(e_lo, kind="stable").astype(idx)   # the edge sort of Yagel et al.
    tz = np.take(z, tets)
    c_lo = tz.min(axis=1)
    c_hi = tz.max(axis=1)
    z0 = np.ascontiguousarray(tz[:, 0])                     # vertex 0: side of the cell
    c_order = np.argsort(c_lo, kind="stable").astype(idx)   # cells, likewise
    sweep = planes[k0:k1]
    # entry pointers: edges/cells with min depth < plane k are the sorted prefix
    e_enter = np.searchsorted(np.take(e_lo, e_order), sweep, side="left")
    c_enter = np.searchsorted(np.take(c_lo, c_order), sweep, side="left")
    if tet_sign is None:
        table = CUT_TRIANGLES
    else:
        table = CUT_ORIENTED[0 if tet_sign > 0 else 1]
    six = np.arange(6, dtype=idx)

    # output sizes: every crossing is one vertex unless welded (then fewer)
    e_cnt = np.maximum(np.minimum(np.searchsorted(planes, e_hi, side="right"), k1)
                       - np.maximum(np.searchsorted(planes, e_lo, side="right"), k0), 0)
    nv_max = int(e_cnt.sum())
    e_cnt = None
    out = StackBuilder(k1 - k0, max_vertices=nv_max)

    # ---- the sweep state
    a_edge = np.zeros(0, idx)          # AEL: edge ids, in order of entry
    a_hi = np.zeros(0)                 # their max depth (leave test)
    a_state = np.zeros((0, 4))         # current x, y, scalar, weight
    a_slope = np.zeros((0, 4))         # d(x, y, scalar, weight) / d depth
    c_cell = np.zeros(0, idx)          # ACL: cell ids, in order of entry,
    c_hi_act = np.zeros(0)             # their max depth,
    c_edges = np.zeros((0, 6), idx)    # their six edges,
    c_z0 = np.zeros(0)                 # and the depth of their vertex 0
    pos = np.full(ne, -1, idx)         # edge id -> position in the AEL (cross-reference)
    e_ptr = c_ptr = 0
    cut_count = np.zeros(m, np.int64)
    examined = 0
    peak_ael = peak_acl = 0
    p_prev = None
    none, nothing = np.zeros(0), np.zeros(2, np.int64)  # a plane without a polygon
    empty = PlaneSlices(x=none, y=none, depth=none, scalars=none, edge_ids=np.zeros(0, idx),
                        weights=none, triangles=np.zeros((0, 3), idx), vertex_offsets=nothing,
                        triangle_offsets=nothing)

    for i, k in enumerate(range(k0, k1)):
        p = planes[k]
        # 1. edges whose max depth the plane has passed leave the AEL
        if len(a_edge):
            keep = a_hi >= p
            if not keep.all():
                pos[a_edge[~keep]] = -1
                a_edge, a_hi, a_state, a_slope = (a_edge[keep], a_hi[keep], a_state[keep],
                                                  a_slope[keep])
            # 2. the survivors advance incrementally to the new plane
            if incremental:
                a_state += a_slope * (p - p_prev)
            else:
                a_state = _direct(a_edge, p, x, y, z, scalar, ea, eb)[0]
        # 3. edges whose min depth the plane has passed enter (computed directly once)
        e_new = e_order[e_ptr:e_enter[i]]
        e_ptr = e_enter[i]
        e_new = e_new[np.take(e_hi, e_new) >= p]
        if len(e_new):
            state, slope = _direct(e_new, p, x, y, z, scalar, ea, eb)
            a_edge = np.concatenate([a_edge, e_new])
            a_hi = np.concatenate([a_hi, np.take(e_hi, e_new)])
            a_state = np.concatenate([a_state, state])
            a_slope = np.concatenate([a_slope, slope])
        na = len(a_edge)
        pos[a_edge] = np.arange(na, dtype=idx)
        # 4. the ACL, likewise
        if len(c_cell):
            keep = c_hi_act >= p
            if not keep.all():
                c_cell, c_hi_act, c_edges, c_z0 = (c_cell[keep], c_hi_act[keep], c_edges[keep],
                                                   c_z0[keep])
        c_new = c_order[c_ptr:c_enter[i]]
        c_ptr = c_enter[i]
        c_new = c_new[np.take(c_hi, c_new) >= p]
        if len(c_new):
            c_cell = np.concatenate([c_cell, c_new])
            c_hi_act = np.concatenate([c_hi_act, np.take(c_hi, c_new)])
            c_edges = np.concatenate([c_edges, np.take(te, (c_new * 6)[:, None] + six)])
            c_z0 = np.concatenate([c_z0, np.take(z0, c_new)])
        peak_ael = max(peak_ael, na)
        peak_acl = max(peak_acl, len(c_cell))
        p_prev = p
        nc = len(c_cell)
        examined += nc
        if nc == 0:
            out.add(empty)
            continue

        # 5. cross-reference every active cell with the AEL: its polygon
        pe = np.take(pos, c_edges)                                    # (c, 6), -1: inactive
        act = (pe >= 0).view(np.uint8)
        index = (act[:, 0] << 1 | act[:, 1] << 2 | act[:, 2] << 3 | act[:, 3] << 4
                 | act[:, 4] << 5 | act[:, 5] << 6).astype(np.int32) + (c_z0 >= p)
        ntri = np.take(CUT_COUNT, index)
        tri_cell = np.repeat(np.arange(nc, dtype=idx), ntri)
        second = np.zeros(len(tri_cell), np.int32)
        if len(tri_cell) > 1:
            second[1:] = tri_cell[1:] == tri_cell[:-1]
        local = np.take(table, np.take(index, tri_cell) * 2 + second, axis=0)   # (t, 3)
        slot = np.take(pe.reshape(-1), (tri_cell * 6)[:, None] + local)         # AEL positions

        # welding: crossings landing exactly on an edge's upper vertex
        on_v = a_hi == p
        if on_v.any():
            slot, tri_cell, xs, ve = _weld(slot, tri_cell, on_v, a_edge, a_state, x, y, z,
                                           scalar, ea, eb)
            if len(slot) == 0:
                out.add(empty)
                continue
        else:
            xs, ve = a_state, a_edge   # every active edge is a vertex of some polygon
        hit = np.zeros(nc, bool)
        hit[tri_cell] = True
        cut_count[c_cell[hit]] += 1
        if tet_sign is None:  # counter-clockwise as seen from the camera, by area
            d1 = xs[slot[:, 1], :2] - xs[slot[:, 0], :2]
            d2 = xs[slot[:, 2], :2] - xs[slot[:, 0], :2]
            cw = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
            slot[cw, 1], slot[cw, 2] = slot[cw, 2].copy(), slot[cw, 1].copy()
        n = len(xs)
        out.add(PlaneSlices(x=xs[:, 0], y=xs[:, 1], depth=np.full(n, p), scalars=xs[:, 2],
                            edge_ids=ve, weights=xs[:, 3], triangles=slot,
                            vertex_offsets=np.array([0, n]),
                            triangle_offsets=np.array([0, len(slot)])))

    nk_out = k1 - k0

    r0, r1 = regions.assign(c_lo, c_hi)
    stats = SliceStats(
        n_tets=m, n_planes=nk_out, examined_pairs=int(examined),
        cut_pairs=int(cut_count.sum()),
        avg_slices_per_tet=float((r1 - r0 + 1).mean()) if m else 0.0,
        cut_planes_per_tet=float(cut_count.mean()) if m else 0.0,
        missed_tets=int(np.count_nonzero(cut_count == 0)))
    # bytes of the method's own data structures: the sorted edge and cell
    # lists, their entry pointers, the edge -> AEL cross-reference, and the two
    # active lists at their largest (AEL: id, max depth, 4 values, 4 slopes;
    # ACL: id, max depth, 6 edges, depth of vertex 0)
    static = (e_order.nbytes + c_order.nbytes + e_enter.nbytes + c_enter.nbytes + pos.nbytes)
    isz = np.dtype(idx).itemsize
    active = peak_ael * (isz + 8 + 32 + 32) + peak_acl * (7 * isz + 8 + 8)
    meta = {"yagel": {"peak_active_edges": int(peak_ael), "peak_active_cells": int(peak_acl),
                      "static_bytes": int(static), "active_bytes": int(active),
                      "struct_bytes": int(static + active), "incremental": bool(incremental)}}
    return out.build(sweep.copy(), regions.spacing[k0:k1].copy(),
                     np.arange(k0, k1, dtype=np.int64), stats, field, meta)


def _direct(e, p, x, y, z, scalar, ea, eb):
    """Values (x, y, scalar, weight) of edges ``e`` at depth ``p`` computed from
    their endpoints, and their derivatives along depth (the increments)."""
    a, b = np.take(ea, e), np.take(eb, e)
    za = np.take(z, a)
    inv = 1.0 / (np.take(z, b) - za)
    base = np.column_stack([np.take(x, a), np.take(y, a), np.take(scalar, a),
                            np.zeros(len(e))])
    delta = np.column_stack([np.take(x, b), np.take(y, b), np.take(scalar, b),
                             np.ones(len(e))])
    delta[:, :3] -= base[:, :3]
    slope = delta * inv[:, None]
    return base + slope * (p - za)[:, None], slope


def _weld(slot, tri_cell, on_v, a_edge, a_state, x, y, z, scalar, ea, eb):
    """Crossings on an edge's upper vertex become that mesh vertex (one slice
    vertex however many edges reach it); zero-area triangles are dropped and
    the plane's vertices compacted. Returns (slots, cells, values, edge ids)."""
    na = len(a_edge)
    where = np.flatnonzero(on_v)
    we = a_edge[where]
    a, b = np.take(ea, we), np.take(eb, we)
    tops = np.where(np.take(z, a) >= np.take(z, b), a, b)
    wverts, first = np.unique(tops, return_index=True)
    slot_of = np.arange(na)
    slot_of[where] = na + np.searchsorted(wverts, tops)
    slot = slot_of[slot]
    ok = (slot[:, 0] != slot[:, 1]) & (slot[:, 1] != slot[:, 2]) & (slot[:, 0] != slot[:, 2])
    slot, tri_cell = slot[ok], tri_cell[ok]
    used = np.zeros(na + len(wverts), bool)
    used[slot.ravel()] = True
    newid = np.cumsum(used) - 1
    u = np.flatnonzero(used)
    ue = u[u < na]
    uv = u[len(ue):] - na
    vv = wverts[uv]
    ve_w = we[first[uv]]
    welded = np.column_stack([np.take(x, vv), np.take(y, vv), np.take(scalar, vv),
                              (np.take(eb, ve_w) == vv).astype(np.float64)])
    values = np.concatenate([a_state[ue], welded])
    edges = np.concatenate([a_edge[ue], ve_w])
    return newid[slot], tri_cell, values, edges
