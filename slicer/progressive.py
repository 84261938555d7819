"""Progressive refinement: a coarse stack first, refined towards Nyquist.

Doubling the region count does **not** reuse planes under the z-region
convention: the planes of ``K`` uniform regions sit at region centres
``z0 + (k + 1/2) ds``, those of ``2K`` at ``z0 + (j + 1/2) ds / 2``, and the two
sets are disjoint. What *can* be reused is every slice already made, if the
refinement adds planes *between* the existing ones instead of re-slicing:
the new planes are the midpoints of consecutive old planes, which are
exactly the centres of the regions bounded by the old planes
(``ZRegions.from_bounds(old_planes)``), so the ordinary kernel slices them.
Each level then slices only its new planes (``K - 1``, then ``2K - 2``, ...):
half the work of slicing the finer stack from scratch.

The merged stack is no longer "planes at region centres": each plane stands
for its depth Voronoi cell (half-way to its neighbours, the end planes out to
the mesh's depth range), which is the spacing the renderer's per-plane
opacity correction uses, so the slabs still tile ``[z_min, z_max]``.
"""

from __future__ import annotations

import numpy as np

from .slicing import slice_mesh
from .spacing import make_regions, nyquist_regions
from .stack import SliceStack, SliceStats
from .zregion import ZRegions


def voronoi_spacing(planes, z_min, z_max) -> np.ndarray:
    """(k,) float64: depth extent each plane stands for (half-way to its
    neighbours; the first and last out to ``z_min`` and ``z_max``)."""
    p = np.asarray(planes, np.float64)
    if len(p) == 0:
        return np.zeros(0)
    edges = np.concatenate([[z_min], 0.5 * (p[1:] + p[:-1]), [z_max]])
    return np.diff(edges)


def merge_stacks(a, b, z_min, z_max) -> SliceStack:
    """The planes of two stacks (of the same mesh, view and field), in depth
    order, with Voronoi spacing over ``[z_min, z_max]``.

    Parameters
    ----------
    a, b : SliceStack
        Their plane depths must be distinct.
    """
    depth = np.concatenate([a.plane_depths, b.plane_depths])
    order = np.argsort(depth, kind="stable")
    if len(depth) > 1 and np.any(np.diff(depth[order]) <= 0):
        raise ValueError("stacks to merge share a plane depth")
    src = [a, b]
    which = np.concatenate([np.zeros(a.n_planes, np.int64), np.ones(b.n_planes, np.int64)])
    local = np.concatenate([np.arange(a.n_planes), np.arange(b.n_planes)])
    verts, scal, eid, wts, tris = [], [], [], [], []
    vo, to = [0], [0]
    for i in order:
        s, k = src[which[i]], local[i]
        v0, v1 = s.vertex_offsets[k], s.vertex_offsets[k + 1]
        t0, t1 = s.triangle_offsets[k], s.triangle_offsets[k + 1]
        verts.append(s.vertices[v0:v1])
        scal.append(s.scalars[v0:v1])
        eid.append(s.edge_ids[v0:v1])
        wts.append(s.weights[v0:v1])
        tris.append(s.triangles[t0:t1] - v0 + vo[-1])
        vo.append(vo[-1] + v1 - v0)
        to.append(to[-1] + t1 - t0)
    cat = lambda xs, shape, dt: np.concatenate(xs) if xs else np.zeros(shape, dt)
    sa, sb = a.stats, b.stats
    m = sa.n_tets
    stats = SliceStats(n_tets=m, n_planes=len(depth),
                       examined_pairs=sa.examined_pairs + sb.examined_pairs,
                       cut_pairs=sa.cut_pairs + sb.cut_pairs,
                       avg_slices_per_tet=sa.avg_slices_per_tet + sb.avg_slices_per_tet,
                       cut_planes_per_tet=sa.cut_planes_per_tet + sb.cut_planes_per_tet,
                       missed_tets=-1)  # unknown without the per-tet counts
    return SliceStack(
        vertices=cat(verts, (0, 3), np.float64), scalars=cat(scal, (0,), np.float64),
        edge_ids=cat(eid, (0,), np.int64), weights=cat(wts, (0,), np.float64),
        triangles=cat(tris, (0, 3), np.int64), vertex_offsets=np.asarray(vo, np.int64),
        triangle_offsets=np.asarray(to, np.int64), plane_depths=depth[order],
        plane_spacing=voronoi_spacing(depth[order], z_min, z_max),
        plane_ids=np.arange(len(depth), dtype=np.int64), stats=stats, field=a.field,
        meta={"progressive": True})


def refine(mesh, view, stack, z_min, z_max, *, field=None, backend="numpy") -> SliceStack:
    """``stack`` plus a plane half-way between each two consecutive planes.

    Only the new planes are sliced (the centres of the regions bounded by the
    old planes); the old slices are reused as they are.
    """
    if stack.n_planes < 2:
        raise ValueError("refining needs at least two planes")
    new = slice_mesh(mesh, view, ZRegions.from_bounds(stack.plane_depths), field=field,
                     backend=backend)
    return merge_stacks(stack, new, z_min, z_max)


def progressive_stacks(mesh, view, start=16, *, field=None, max_planes=None,
                       backend="numpy"):
    """Stacks of increasing quality for an interactive view: ``start`` uniform
    regions, then repeated :func:`refine` (about twice the planes each time)
    until the Nyquist count (or ``max_planes``) is reached.

    Yields
    ------
    SliceStack
        The coarse stack first; show each as it comes, stop when the view moves.
    """
    regions = make_regions(mesh, view, regions=start)
    z_min, z_max = regions.z_min, regions.z_max
    limit = nyquist_regions(mesh, view) if max_planes is None else int(max_planes)
    stack = slice_mesh(mesh, view, regions, field=field, backend=backend)
    yield stack
    while 2 * stack.n_planes - 1 <= limit:
        stack = refine(mesh, view, stack, z_min, z_max, field=field, backend=backend)
        yield stack


__all__ = ["voronoi_spacing", "merge_stacks", "refine", "progressive_stacks"]
