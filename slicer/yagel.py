"""Yagel et al. (1996) incremental slicing: the baseline the paper improves on.

Yagel, Reed, Law, Shih and Shareef, "Hardware assisted volume rendering of
unstructured grids by incremental slicing" (VolVis 1996), sweep a plane of
constant depth through the mesh and keep two lists up to date:

* the **active edge list** (AEL): the edges the current plane cuts. Edges are
  sorted by their minimum depth once per view; an edge enters when the plane
  passes its minimum depth and leaves after its maximum depth. Each active
  edge carries its current intersection point (x, y, scalar; here also the
  weight along the edge) and the per-unit-depth increments of these values,
  so moving to the next plane is ``state += slope * dz`` - the *incremental*
  part - instead of an interpolation from the edge's endpoints;
* the **active cell list** (ACL): the cells the current plane cuts, entering
  and leaving the same way (cells sorted by their minimum depth).

For every plane each active cell is *cross-referenced* with the active edges
(its six edges are looked up in the AEL) to form its intersection polygon: a
triangle (three active edges) or a quad (four), which goes to the renderer.

Output conventions are exactly those of :mod:`slicer.slicing`, so the three
methods give the same :class:`SliceStack` up to vertex order (and rounding of
the incremental positions): a vertex is above plane ``p`` iff its depth is
``>= p``; an edge is active iff ``lo < p <= hi``; a crossing with ``hi == p``
*is* the edge's upper vertex and all such crossings are welded into one slice
vertex placed exactly on it; triangles with repeated corners are dropped; the
quad is split along the same diagonal as :data:`slicer.slicing.CASE_TRIANGLES`;
triangles are counter-clockwise seen from the camera. All combinatorial
decisions (which edges and cells are active, which crossings are welded) are
exact depth comparisons; only positions, scalars and weights are incremental.

See ``docs/yagel.md`` for what is taken from the original and what had to
be chosen.
"""

from __future__ import annotations

import numpy as np

from .constants import PLANE_SNAP_RTOL
from .mesh import LOCAL_EDGES
from .slicing import CASE_COUNT, CASE_TRIANGLES, _plane_range, snap_depths
from .spacing import make_regions
from .stack import SliceStack, SliceStats
from .zregion import ZRegions

_BITS6 = np.array([1, 2, 4, 8, 16, 32], np.int64)


def _mask_tables():
    """Triangles of each 6-bit *active-edge* mask, as local edge ids.

    A cell's polygon is determined by which of its six edges are active. The
    vertex-side code and its complement give the same active edges and (see
    :data:`CASE_TRIANGLES`) the same triangles, so the table is well defined.
    """
    tris = np.full((64, 2, 3), -1, np.int64)
    count = np.zeros(64, np.int64)
    for code in range(16):
        side = [code >> i & 1 for i in range(4)]
        mask = sum(1 << j for j, (a, b) in enumerate(LOCAL_EDGES) if side[a] != side[b])
        if count[mask]:  # the complement: same triangles, maybe listed in another order
            assert sorted(map(sorted, tris[mask, :count[mask]].tolist())) == \
                sorted(map(sorted, CASE_TRIANGLES[code, :CASE_COUNT[code]].tolist()))
            continue
        tris[mask] = CASE_TRIANGLES[code]
        count[mask] = CASE_COUNT[code]
    return tris, count


MASK_TRIANGLES, MASK_COUNT = _mask_tables()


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
    if mesh.fields:
        name = mesh.field_name(field)
        scalar = mesh.fields[name]
    elif field is not None:
        scalar = mesh.field(field)  # raises FieldError
    else:
        name, scalar = None, np.zeros(mesh.n_points)
    vs = view.project(mesh.points)
    return slice_projected_yagel(vs, scalar, mesh.tets, mesh.tet_edges, mesh.edges, regions,
                                 plane_range=_plane_range(regions, clip), field=name,
                                 incremental=incremental)


def slice_projected_yagel(vs, scalar, tets, tet_edges, edges, regions, *, plane_range=None,
                          field=None, incremental=True) -> SliceStack:
    """Array-level sweep (what :func:`slice_mesh_yagel` calls).

    Parameters
    ----------
    vs : (n, 3) float64
        View-space x, y, depth of every mesh point.
    scalar : (n,) float64
    tets : (m, 4) int64
    tet_edges : (m, 6) int64
    edges : (e, 2) int64
    regions : ZRegions
    plane_range : (k0, k1), optional
        Sweep planes ``k0 .. k1 - 1`` only.
    field : str, optional
        Name recorded in the stack.
    incremental : bool
        See :func:`slice_mesh_yagel`.
    """
    planes = regions.planes
    nk = regions.num_regions
    k0, k1 = plane_range if plane_range is not None else (0, nk)
    m, ne = len(tets), len(edges)
    # the same snapping of near-plane vertices as every method (slicing.snap_depths)
    z = snap_depths(vs[:, 2], planes, PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))

    # ---- per-view preprocessing: depth ranges, sort edges and cells by min depth
    ea, eb = edges[:, 0], edges[:, 1]
    za, zb = z[ea], z[eb]
    e_lo = np.minimum(za, zb)
    e_hi = np.maximum(za, zb)
    e_top = np.where(za >= zb, ea, eb)                 # upper endpoint (the welded vertex)
    e_order = np.argsort(e_lo, kind="stable")          # the edge sort of Yagel et al.
    tz = z[tets]
    c_lo = tz.min(axis=1)
    c_hi = tz.max(axis=1)
    c_order = np.argsort(c_lo, kind="stable")          # cells, likewise
    sweep = planes[k0:k1]
    # entry pointers: edges/cells with min depth < plane k are the sorted prefix
    e_enter = np.searchsorted(e_lo[e_order], sweep, side="left")
    c_enter = np.searchsorted(c_lo[c_order], sweep, side="left")
    base = np.column_stack([vs[ea, :2], scalar[ea], np.zeros(ne)])   # value at endpoint a
    delta = np.column_stack([vs[eb, :2] - vs[ea, :2], scalar[eb] - scalar[ea], np.ones(ne)])

    # ---- the sweep state
    a_edge = np.zeros(0, np.int64)     # AEL: edge ids, in order of entry
    a_hi = np.zeros(0)                 # their max depth (leave test)
    a_state = np.zeros((0, 4))         # current x, y, scalar, weight
    a_slope = np.zeros((0, 4))         # d(x, y, scalar, weight) / d depth
    c_cell = np.zeros(0, np.int64)     # ACL: cell ids
    c_hi_act = np.zeros(0)
    pos = np.full(ne, -1, np.int64)    # edge id -> position in the AEL (cross-reference)
    e_ptr = c_ptr = 0
    cut_count = np.zeros(m, np.int64)
    examined = 0
    peak_ael = peak_acl = 0
    out_xy, out_s, out_edge, out_w, out_tri = [], [], [], [], []
    vcount = np.zeros(k1 - k0, np.int64)
    tcount = np.zeros(k1 - k0, np.int64)
    v_base = 0
    p_prev = None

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
                a_state = base[a_edge] + a_slope * (p - z[edges[a_edge, 0]])[:, None]
        # 3. edges whose min depth the plane has passed enter (computed directly once)
        e_new = e_order[e_ptr:e_enter[i]]
        e_ptr = e_enter[i]
        e_new = e_new[e_hi[e_new] >= p]
        if len(e_new):
            slope = delta[e_new] / (zb[e_new] - za[e_new])[:, None]
            state = base[e_new] + slope * (p - za[e_new])[:, None]
            a_edge = np.concatenate([a_edge, e_new])
            a_hi = np.concatenate([a_hi, e_hi[e_new]])
            a_state = np.concatenate([a_state, state])
            a_slope = np.concatenate([a_slope, slope])
        na = len(a_edge)
        pos[a_edge] = np.arange(na)
        # 4. the ACL, likewise
        if len(c_cell):
            keep = c_hi_act >= p
            if not keep.all():
                c_cell, c_hi_act = c_cell[keep], c_hi_act[keep]
        c_new = c_order[c_ptr:c_enter[i]]
        c_ptr = c_enter[i]
        c_new = c_new[c_hi[c_new] >= p]
        if len(c_new):
            c_cell = np.concatenate([c_cell, c_new])
            c_hi_act = np.concatenate([c_hi_act, c_hi[c_new]])
        peak_ael = max(peak_ael, na)
        peak_acl = max(peak_acl, len(c_cell))
        p_prev = p
        nc = len(c_cell)
        examined += nc
        if nc == 0:
            continue

        # 5. cross-reference every active cell with the AEL: its polygon
        pe = pos[tet_edges[c_cell]]                                   # (c, 6), -1 inactive
        mask = ((pe >= 0) * _BITS6).sum(axis=1)
        ntri = MASK_COUNT[mask]
        tri_cell = np.repeat(np.arange(nc), ntri)
        firsts = np.cumsum(ntri) - ntri
        second = (np.arange(len(tri_cell)) - firsts[tri_cell]).astype(np.int64)
        local = MASK_TRIANGLES[mask[tri_cell], second]                # (t, 3)
        slot = pe[tri_cell[:, None], local]                           # AEL positions

        # welding: crossings landing exactly on an edge's upper vertex
        on_v = a_hi == p
        wverts = None
        if on_v.any():
            where = np.flatnonzero(on_v)
            tops = e_top[a_edge[where]]
            wverts, first = np.unique(tops, return_index=True)
            slot_of = np.arange(na)
            slot_of[where] = na + np.searchsorted(wverts, tops)
            slot = slot_of[slot]
        ok = (slot[:, 0] != slot[:, 1]) & (slot[:, 1] != slot[:, 2]) & \
            (slot[:, 0] != slot[:, 2])
        if not ok.all():
            slot, tri_cell = slot[ok], tri_cell[ok]
        if len(slot) == 0:
            continue
        hit = np.zeros(nc, bool)
        hit[tri_cell] = True
        cut_count[c_cell[hit]] += 1

        # compact the used slots into this plane's vertices
        nslots = na + (0 if wverts is None else len(wverts))
        used = np.zeros(nslots, bool)
        used[slot.ravel()] = True
        newid = np.cumsum(used) - 1
        tri = newid[slot]
        u = np.flatnonzero(used)
        ue = u[u < na]
        xy = a_state[ue, :2]
        s = a_state[ue, 2]
        w = a_state[ue, 3]
        ve = a_edge[ue]
        if wverts is not None and len(u) > len(ue):
            uv = u[len(ue):] - na
            vv = wverts[uv]
            ve_w = a_edge[where[first[uv]]]
            xy = np.concatenate([xy, vs[vv, :2]])
            s = np.concatenate([s, scalar[vv]])
            w = np.concatenate([w, (edges[ve_w, 1] == vv).astype(np.float64)])
            ve = np.concatenate([ve, ve_w])

        # counter-clockwise as seen from the camera
        d1 = xy[tri[:, 1]] - xy[tri[:, 0]]
        d2 = xy[tri[:, 2]] - xy[tri[:, 0]]
        cw = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
        tri[cw, 1], tri[cw, 2] = tri[cw, 2].copy(), tri[cw, 1].copy()

        out_xy.append(xy)
        out_s.append(s)
        out_w.append(w)
        out_edge.append(ve)
        out_tri.append(tri + v_base)
        vcount[i] = len(xy)
        tcount[i] = len(tri)
        v_base += len(xy)

    # ---- pack
    nk_out = k1 - k0
    vo = np.zeros(nk_out + 1, np.int64)
    to = np.zeros(nk_out + 1, np.int64)
    np.cumsum(vcount, out=vo[1:])
    np.cumsum(tcount, out=to[1:])
    if out_xy:
        xy = np.concatenate(out_xy)
        depth = np.repeat(sweep, vcount)
        vertices = np.column_stack([xy, depth])
        scalars = np.concatenate(out_s)
        edge_ids = np.concatenate(out_edge)
        weights = np.concatenate(out_w)
        triangles = np.concatenate(out_tri)
    else:
        vertices, scalars, edge_ids = np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64)
        weights, triangles = np.zeros(0), np.zeros((0, 3), np.int64)

    r0, r1 = regions.assign(c_lo, c_hi)
    stats = SliceStats(
        n_tets=m, n_planes=nk_out, examined_pairs=int(examined),
        cut_pairs=int(cut_count.sum()),
        avg_slices_per_tet=float((r1 - r0 + 1).mean()) if m else 0.0,
        cut_planes_per_tet=float(cut_count.mean()) if m else 0.0,
        missed_tets=int(np.count_nonzero(cut_count == 0)))
    # bytes of the method's own data structures: sorted lists, pointers, the
    # cross-reference map, and the two active lists at their largest
    static = (e_order.nbytes + c_order.nbytes + e_enter.nbytes + c_enter.nbytes + pos.nbytes
              + e_lo.nbytes + e_hi.nbytes + c_lo.nbytes + c_hi.nbytes)
    active = peak_ael * (8 + 8 + 32 + 32) + peak_acl * (8 + 8)
    meta = {"yagel": {"peak_active_edges": int(peak_ael), "peak_active_cells": int(peak_acl),
                      "static_bytes": int(static), "active_bytes": int(active),
                      "struct_bytes": int(static + active), "incremental": bool(incremental)}}
    return SliceStack(
        vertices=vertices, scalars=scalars, edge_ids=edge_ids, weights=weights,
        triangles=triangles, vertex_offsets=vo, triangle_offsets=to,
        plane_depths=sweep.copy(), plane_spacing=regions.spacing[k0:k1].copy(),
        plane_ids=np.arange(k0, k1, dtype=np.int64), stats=stats, field=field, meta=meta)
