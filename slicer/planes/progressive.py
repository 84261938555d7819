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

from ..slicing import slice_mesh
from .spacing import make_regions, nyquist_count
from ..model.stack import SliceStack, SliceStats, StackBuilder
from .regions import ZRegions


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
    return merge_many([a, b], z_min, z_max)


def merge_many(stacks, z_min, z_max) -> SliceStack:
    """:func:`merge_stacks` for any number of stacks, in one pass."""
    depth = np.concatenate([s.plane_depths for s in stacks])
    order = np.argsort(depth, kind="stable")
    if len(depth) > 1 and np.any(np.diff(depth[order]) <= 0):
        raise ValueError("stacks to merge share a plane depth")
    which = np.concatenate([np.full(s.n_planes, i, np.int64) for i, s in enumerate(stacks)])
    local = np.concatenate([np.arange(s.n_planes) for s in stacks])
    out = StackBuilder(len(depth))
    for i in order:
        out.add(stacks[which[i]].planes(local[i], local[i] + 1))
    st = [s.stats for s in stacks]
    stats = SliceStats(n_tets=st[0].n_tets, n_planes=len(depth),
                       examined_pairs=sum(s.examined_pairs for s in st),
                       cut_pairs=sum(s.cut_pairs for s in st),
                       avg_slices_per_tet=sum(s.avg_slices_per_tet for s in st),
                       cut_planes_per_tet=sum(s.cut_planes_per_tet for s in st),
                       missed_tets=-1)  # unknown without the per-tet counts
    return out.build(depth[order], voronoi_spacing(depth[order], z_min, z_max),
                     np.arange(len(depth), dtype=np.int64), stats, stacks[0].field,
                     {"progressive": True})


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
    limit = nyquist_count(mesh, view) if max_planes is None else int(max_planes)
    stack = slice_mesh(mesh, view, regions, field=field, backend=backend)
    yield stack
    while 2 * stack.n_planes - 1 <= limit:
        stack = refine(mesh, view, stack, z_min, z_max, field=field, backend=backend)
        yield stack


__all__ = ["voronoi_spacing", "merge_stacks", "merge_many", "refine", "progressive_stacks"]
