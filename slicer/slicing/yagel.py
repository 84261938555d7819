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
    sweep = planes[k0:k1]
    # ---- per view: edges and cells sorted by their min depth, entry pointers
    ael, acl = _ActiveEdges(pm, sweep), _ActiveCells(pm, sweep)
    if pm.tet_sign is None:
        table = CUT_TRIANGLES
    else:
        table = CUT_ORIENTED[0 if pm.tet_sign > 0 else 1]
    out = StackBuilder(k1 - k0, max_vertices=_max_vertices(planes, ael, k0, k1))
    cut_count = np.zeros(len(pm.tets), np.int64)
    examined = 0
    empty = _empty_plane(pm.tets.dtype)
    p_prev = None
    for i, k in enumerate(range(k0, k1)):
        p = planes[k]
        ael.sweep_to(i, p, p_prev, incremental)     # steps 1 to 3
        acl.sweep_to(i, p)                          # step 4
        p_prev = p
        examined += len(acl.cell)
        plane = _cross_reference(pm, ael, acl, p, table, cut_count) if len(acl.cell) else None
        out.add(empty if plane is None else plane)
    return out.build(sweep.copy(), regions.spacing[k0:k1].copy(),
                     np.arange(k0, k1, dtype=np.int64),
                     _stats(regions, acl, k1 - k0, examined, cut_count), field,
                     {"yagel": _sizes(ael, acl, pm.tets.dtype, incremental)})


class _ActiveEdges:
    """The edges sorted by their minimum depth (the edge sort of Yagel et al.),
    their entry pointers per plane of ``sweep``, and the active edge list (AEL):
    edge ids in order of entry, their max depth (the leave test), their current
    values (x, y, scalar, weight) and slopes (d values / d depth); ``pos`` is
    the cross-reference edge id -> position in the AEL (-1: inactive)."""

    def __init__(self, pm, sweep):
        self.pm = pm
        idx = pm.tets.dtype
        za, zb = np.take(pm.z, pm.ea), np.take(pm.z, pm.eb)
        self.lo = np.minimum(za, zb)
        self.hi = np.maximum(za, zb)
        self.order = np.argsort(self.lo, kind="stable").astype(idx)
        # edges with min depth < plane k are the sorted prefix
        self.enter = np.searchsorted(np.take(self.lo, self.order), sweep, side="left")
        self.ptr = 0
        self.edge = np.zeros(0, idx)
        self.top = np.zeros(0)
        self.state = np.zeros((0, 4))
        self.slope = np.zeros((0, 4))
        self.pos = np.full(len(pm.ea), -1, idx)
        self.peak = 0

    def sweep_to(self, i, p, p_prev, incremental):
        """Steps 1 to 3 at plane ``i`` (depth ``p``; the previous one ``p_prev``)."""
        pm = self.pm
        if len(self.edge):
            # 1. edges whose max depth the plane has passed leave the AEL
            keep = self.top >= p
            if not keep.all():
                self.pos[self.edge[~keep]] = -1
                self.edge, self.top, self.state, self.slope = (
                    self.edge[keep], self.top[keep], self.state[keep], self.slope[keep])
            # 2. the survivors advance incrementally to the new plane
            if incremental:
                self.state += self.slope * (p - p_prev)
            else:
                self.state = _direct(self.edge, p, pm.x, pm.y, pm.z, pm.scalar, pm.ea, pm.eb)[0]
        # 3. edges whose min depth the plane has passed enter (computed directly once)
        new = self.order[self.ptr:self.enter[i]]
        self.ptr = self.enter[i]
        new = new[np.take(self.hi, new) >= p]
        if len(new):
            state, slope = _direct(new, p, pm.x, pm.y, pm.z, pm.scalar, pm.ea, pm.eb)
            self.edge = np.concatenate([self.edge, new])
            self.top = np.concatenate([self.top, np.take(self.hi, new)])
            self.state = np.concatenate([self.state, state])
            self.slope = np.concatenate([self.slope, slope])
        na = len(self.edge)
        self.pos[self.edge] = np.arange(na, dtype=self.pos.dtype)
        self.peak = max(self.peak, na)


class _ActiveCells:
    """The cells sorted by their minimum depth, their entry pointers, and the
    active cell list (ACL): cell ids in order of entry, their max depth, their
    six edges and the depth of their vertex 0 (which side of a cut it is)."""

    def __init__(self, pm, sweep):
        idx = pm.tets.dtype
        self.te = pm.tet_edges
        tz = np.take(pm.z, pm.tets)
        self.lo = tz.min(axis=1)
        self.hi = tz.max(axis=1)
        self.z0 = np.ascontiguousarray(tz[:, 0])
        self.order = np.argsort(self.lo, kind="stable").astype(idx)
        self.enter = np.searchsorted(np.take(self.lo, self.order), sweep, side="left")
        self.ptr = 0
        self.six = np.arange(6, dtype=idx)
        self.cell = np.zeros(0, idx)
        self.top = np.zeros(0)
        self.edges = np.zeros((0, 6), idx)
        self.cz0 = np.zeros(0)
        self.peak = 0

    def sweep_to(self, i, p):
        """Step 4 at plane ``i``: cells leave and enter the ACL as edges the AEL."""
        if len(self.cell):
            keep = self.top >= p
            if not keep.all():
                self.cell, self.top, self.edges, self.cz0 = (
                    self.cell[keep], self.top[keep], self.edges[keep], self.cz0[keep])
        new = self.order[self.ptr:self.enter[i]]
        self.ptr = self.enter[i]
        new = new[np.take(self.hi, new) >= p]
        if len(new):
            self.cell = np.concatenate([self.cell, new])
            self.top = np.concatenate([self.top, np.take(self.hi, new)])
            self.edges = np.concatenate([self.edges,
                                         np.take(self.te, (new * 6)[:, None] + self.six)])
            self.cz0 = np.concatenate([self.cz0, np.take(self.z0, new)])
        self.peak = max(self.peak, len(self.cell))


def _max_vertices(planes, ael, k0, k1):
    """Output size: every crossing of planes ``k0 .. k1 - 1`` is one vertex unless
    welded (then fewer)."""
    cnt = np.maximum(np.minimum(np.searchsorted(planes, ael.hi, side="right"), k1)
                     - np.maximum(np.searchsorted(planes, ael.lo, side="right"), k0), 0)
    return int(cnt.sum())


def _empty_plane(idx):
    """A plane without a polygon."""
    none, nothing = np.zeros(0), np.zeros(2, np.int64)
    return PlaneSlices(x=none, y=none, depth=none, scalars=none, edge_ids=np.zeros(0, idx),
                       weights=none, triangles=np.zeros((0, 3), idx), vertex_offsets=nothing,
                       triangle_offsets=nothing)


def _cross_reference(pm, ael, acl, p, table, cut_count):
    """Step 5: every active cell cross-referenced with the AEL gives its polygon;
    the plane's :class:`PlaneSlices` (None if welding leaves no triangle).
    ``cut_count`` counts the cells with a polygon."""
    nc = len(acl.cell)
    pe = np.take(ael.pos, acl.edges)                              # (c, 6), -1: inactive
    act = (pe >= 0).view(np.uint8)
    index = (act[:, 0] << 1 | act[:, 1] << 2 | act[:, 2] << 3 | act[:, 3] << 4
             | act[:, 4] << 5 | act[:, 5] << 6).astype(np.int32) + (acl.cz0 >= p)
    ntri = np.take(CUT_COUNT, index)
    tri_cell = np.repeat(np.arange(nc, dtype=acl.cell.dtype), ntri)
    second = np.zeros(len(tri_cell), np.int32)
    if len(tri_cell) > 1:
        second[1:] = tri_cell[1:] == tri_cell[:-1]
    local = np.take(table, np.take(index, tri_cell) * 2 + second, axis=0)   # (t, 3)
    slot = np.take(pe.reshape(-1), (tri_cell * 6)[:, None] + local)         # AEL positions

    # welding: crossings landing exactly on an edge's upper vertex
    on_v = ael.top == p
    if on_v.any():
        slot, tri_cell, xs, ve = _weld(slot, tri_cell, on_v, ael.edge, ael.state, pm.x, pm.y,
                                       pm.z, pm.scalar, pm.ea, pm.eb)
        if len(slot) == 0:
            return None
    else:
        xs, ve = ael.state, ael.edge   # every active edge is a vertex of some polygon
    hit = np.zeros(nc, bool)
    hit[tri_cell] = True
    cut_count[acl.cell[hit]] += 1
    if pm.tet_sign is None:  # counter-clockwise as seen from the camera, by area
        d1 = xs[slot[:, 1], :2] - xs[slot[:, 0], :2]
        d2 = xs[slot[:, 2], :2] - xs[slot[:, 0], :2]
        cw = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
        slot[cw, 1], slot[cw, 2] = slot[cw, 2].copy(), slot[cw, 1].copy()
    n = len(xs)
    return PlaneSlices(x=xs[:, 0], y=xs[:, 1], depth=np.full(n, p), scalars=xs[:, 2],
                       edge_ids=ve, weights=xs[:, 3], triangles=slot,
                       vertex_offsets=np.array([0, n]),
                       triangle_offsets=np.array([0, len(slot)]))


def _stats(regions, acl, n_planes, examined, cut_count):
    """The sweep's :class:`SliceStats`."""
    m = len(cut_count)
    r0, r1 = regions.assign(acl.lo, acl.hi)
    return SliceStats(
        n_tets=m, n_planes=n_planes, examined_pairs=int(examined),
        cut_pairs=int(cut_count.sum()),
        avg_slices_per_tet=float((r1 - r0 + 1).mean()) if m else 0.0,
        cut_planes_per_tet=float(cut_count.mean()) if m else 0.0,
        missed_tets=int(np.count_nonzero(cut_count == 0)))


def _sizes(ael, acl, idx, incremental):
    """Bytes of the method's own data structures: the sorted edge and cell lists,
    their entry pointers, the edge -> AEL cross-reference, and the two active
    lists at their largest (AEL: id, max depth, 4 values, 4 slopes; ACL: id,
    max depth, 6 edges, depth of vertex 0)."""
    static = (ael.order.nbytes + acl.order.nbytes + ael.enter.nbytes + acl.enter.nbytes
              + ael.pos.nbytes)
    isz = np.dtype(idx).itemsize
    active = ael.peak * (isz + 8 + 32 + 32) + acl.peak * (7 * isz + 8 + 8)
    return {"peak_active_edges": int(ael.peak), "peak_active_cells": int(acl.peak),
            "static_bytes": int(static), "active_bytes": int(active),
            "struct_bytes": int(static + active), "incremental": bool(incremental)}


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
