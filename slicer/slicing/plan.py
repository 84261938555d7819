"""The z-region draw plan: what a GPU needs to slice one view itself
(:mod:`slicer.renderers.gpu_slicing` draws it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import PLANE_SNAP_RTOL
from ._cases import plane_range, snap_depths
from .zregion import tet_planes


@dataclass(frozen=True)
class DrawPlan:
    """What a GPU needs to slice one view itself.

    The cut tets are listed once, grouped by the first plane that cuts them
    and, within a group, by decreasing number of planes; so the tets a plane
    ``k`` cuts at "level" ``j`` (its ``j``-th plane, ``k = first + j``) are a
    prefix of group ``k - j``. Each command draws one such prefix for one
    plane; commands run from the farthest plane to the nearest (back to
    front), and the shader classifies vertices with the exact integer plane
    ranks of the CPU kernel, so it makes the same triangles.

    Attributes
    ----------
    vertex_ranks : (n,) uint32
        ``2 * rank + on_plane`` of every mesh vertex: ``rank`` the number of
        planes at or in front of its depth (vertex above plane ``k`` iff
        ``k < rank``), ``on_plane`` 1 when it lies exactly on plane ``rank - 1``.
    tet_order : (p,) uint32
        The cut tets, grouped as described.
    commands : (c, 3) int64
        ``count, first, plane``: draw ``tet_order[first:first + count]``
        against ``plane`` (an index into the regions' planes).
    n_pairs : int
        Tet-plane pairs drawn (the sum of ``count``).
    """

    vertex_ranks: np.ndarray
    tet_order: np.ndarray
    commands: np.ndarray
    n_pairs: int


def draw_plan(mesh, view, regions, *, clip=None) -> DrawPlan:
    """The :class:`DrawPlan` of a view: O(n) vertex ranks and one counting
    sort of the tets; nothing per triangle.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    regions : ZRegions
    clip : (near, far), optional
    """
    planes = regions.planes
    nk = len(planes)
    k0, k1 = plane_range(regions, clip)
    z = snap_depths(view.project(mesh.points)[:, 2], planes,
                    PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
    rank = np.searchsorted(planes, z, side="right")
    on_plane = rank > 0
    on_plane[on_plane] = z[on_plane] == planes[rank[on_plane] - 1]
    vertex_ranks = (2 * rank + on_plane).astype(np.uint32)
    first, end, *_ = tet_planes(rank, regions.region_of(z), mesh.tets, nk)
    first = np.maximum(first.astype(np.int64), k0)
    n = np.maximum(np.minimum(end.astype(np.int64), k1) - first, 0)
    sel = np.flatnonzero(n)
    f, nn = first[sel], n[sel]
    levels = int(nn.max()) + 1 if len(nn) else 1
    order = sel[np.argsort(f * levels + (levels - 1 - nn), kind="stable")]
    # groups[b, j] = number of tets of group b cut by more than j planes
    hist = np.bincount(f * levels + nn, minlength=nk * levels).reshape(nk, levels)
    more = np.zeros_like(hist)
    more[:, :-1] = np.cumsum(hist[:, :0:-1], axis=1)[:, ::-1]
    start = np.zeros(nk, np.int64)
    np.cumsum(hist.sum(axis=1)[:-1], out=start[1:])
    k = np.arange(k1 - 1, k0 - 1, -1)[:, None]             # far to near
    j = np.arange(levels)[None, :]
    b = k - j
    ok = b >= k0
    b = np.where(ok, b, 0)
    count = np.where(ok, more[b, j], 0)
    ok &= count > 0
    commands = np.stack([count[ok], start[b[ok]], np.broadcast_to(k, ok.shape)[ok]], axis=1)
    return DrawPlan(vertex_ranks, order.astype(np.uint32), commands.astype(np.int64),
                    int(count[ok].sum()))
