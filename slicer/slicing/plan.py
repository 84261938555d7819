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


def draw_plan(mesh, view, regions, *, clip=None, tets=None) -> DrawPlan:
    """The :class:`DrawPlan` of a view: O(n) vertex ranks and one counting
    sort of the tets; nothing per triangle.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    regions : ZRegions
    clip : (near, far), optional
    tets : (k,) int64, increasing, optional
        Rank only these tets (the opened bricks',
        :func:`slicer.slicing.bricked.open_bricks`): when they hold every tet
        a plane cuts, the plan is the whole mesh's, array for array.
    """
    planes = regions.planes
    nk = len(planes)
    k0, k1 = plane_range(regions, clip)
    z, rank, vertex_ranks = _vertex_ranks(mesh, view, regions)
    ids = mesh.tets if tets is None else np.take(mesh.tets, tets, axis=0)
    first, end, *_ = tet_planes(rank, regions.region_of(z), ids, nk)
    first = np.maximum(first.astype(np.int64), k0)
    n = np.maximum(np.minimum(end.astype(np.int64), k1) - first, 0)
    sel = np.flatnonzero(n)
    f, nn = first[sel], n[sel]
    levels = int(nn.max()) + 1 if len(nn) else 1
    order = sel[np.argsort(f * levels + (levels - 1 - nn), kind="stable")]
    if tets is not None:
        order = np.take(tets, order)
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


def _vertex_ranks(mesh, view, regions):
    """Snapped depths, plane ranks and packed ``2 * rank + on_plane`` of every vertex."""
    planes = regions.planes
    z = snap_depths(view.project(mesh.points)[:, 2], planes,
                    PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
    rank = np.searchsorted(planes, z, side="right")
    on_plane = rank > 0
    on_plane[on_plane] = z[on_plane] == planes[rank[on_plane] - 1]
    return z, rank, (2 * rank + on_plane).astype(np.uint32)


@dataclass(frozen=True)
class BrickPlan:
    """What a GPU needs to slice one view over bricks (:func:`brick_draw_plan`):
    no per-tet work on the CPU.

    The tets are drawn through :attr:`slicer.model.bricks.Bricks.order` (tet ids in
    brick order, uploaded once per mesh): for every plane, one command per run
    of consecutive bricks whose depth range meets it, far to near. The shader
    classifies each tet of a run against the command's plane with the exact
    integer ranks and emits nothing for a tet the plane does not cut, so the
    triangles of each plane are those of :func:`draw_plan` (in brick order
    within the plane instead of by tet id).

    Attributes
    ----------
    vertex_ranks : (n,) uint32
        As :attr:`DrawPlan.vertex_ranks`.
    commands : (c, 3) int64
        ``count, first, plane``: draw ``bricks.order[first:first + count]``
        against ``plane``.
    n_pairs : int
        Tet-plane pairs drawn (the sum of ``count``; the cut ones among them
        make triangles).
    info : dict
        The ``"bricks"`` record (``count``, ``touched``, ``tets_per_brick``,
        ``tets_examined``: the tets of the touched bricks, each classified on
        the GPU against the planes that meet its brick).
    """

    vertex_ranks: np.ndarray
    commands: np.ndarray
    n_pairs: int
    info: dict


def _pieces(f, l, g, h):
    """``[f, l) \\ [g, h)`` per element, as two intervals (either may be empty)."""
    empty = h <= g
    g = np.where(empty, l, g)
    h = np.where(empty, l, h)
    return (f, np.minimum(l, g)), (np.maximum(f, h), l)


def _expand(intervals):
    """``(k, b)``: every integer ``k`` of every interval ``[lo[b], hi[b])``."""
    ks, bs = [], []
    for lo, hi in intervals:
        n = np.maximum(hi - lo, 0)
        b = np.repeat(np.arange(len(n), dtype=np.int64), n)
        start = np.cumsum(n) - n
        ks.append(np.repeat(lo, n) + np.arange(int(n.sum()), dtype=np.int64)
                  - np.repeat(start, n))
        bs.append(b)
    return np.concatenate(ks), np.concatenate(bs)


def brick_runs(first, last, k0, k1):
    """``(plane, start brick, end brick)`` of every run of consecutive bricks whose
    plane interval ``[first[b], last[b])`` (clamped to ``[k0, k1)``) holds the plane,
    ordered far to near (decreasing plane) and by brick within a plane."""
    f = np.clip(np.asarray(first, np.int64), k0, k1)
    l = np.clip(np.asarray(last, np.int64), k0, k1)
    l = np.maximum(l, f)
    nb = len(f)
    if nb == 0:
        z = np.zeros(0, np.int64)
        return z, z, z
    none = np.zeros(1, np.int64)
    # a run starts at brick b for plane k when b holds k and b - 1 does not
    pf, pl = np.concatenate([none, f[:-1]]), np.concatenate([none, l[:-1]])
    ks, bs = _expand(_pieces(f, l, pf, pl))
    nf, nl = np.concatenate([f[1:], none]), np.concatenate([l[1:], none])
    ke, be = _expand(_pieces(f, l, nf, nl))
    s = np.lexsort((bs, ks))
    e = np.lexsort((be, ke))
    k, start, end = ks[s], bs[s], be[e]
    o = np.lexsort((start, -k))
    return k[o], start[o], end[o]


def brick_draw_plan(mesh, view, regions, bricks, *, clip=None, opened=None) -> BrickPlan:
    """The :class:`BrickPlan` of a view: O(n) vertex ranks, O(bricks) runs.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    regions : ZRegions
    bricks : Bricks
    clip : (near, far), optional
    opened : Opened, optional
        :func:`slicer.slicing.bricked.open_bricks` of the frame's planes, if known.
    """
    from .bricked import open_bricks
    k0, k1 = plane_range(regions, clip)
    if opened is None:
        opened = open_bricks(bricks, view, regions, k0, k1, max_open=0)
    _, _, vertex_ranks = _vertex_ranks(mesh, view, regions)
    planes = regions.planes
    first = np.searchsorted(planes, opened.ranges[:, 0], side="left")
    last = np.searchsorted(planes, opened.ranges[:, 1], side="right")
    k, start, end = brick_runs(first, last, k0, k1)
    off = bricks.offsets
    count = off[end + 1] - off[start]
    commands = np.stack([count, off[start], k], axis=1).astype(np.int64).reshape(-1, 3)
    return BrickPlan(vertex_ranks, commands, int(count.sum()), opened.info(bricks))
