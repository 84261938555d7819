"""Two-level z-regions: bricks first, then the tets of the bricks a plane meets.

The paper's "hierarchical z-region paradigm". Bricks (:mod:`slicer.model.bricks`,
built once per mesh) are bucketed by the depth range of their world boxes,
widened by the plane-snap tolerance; only the bricks whose range meets a plane
of the frame are *opened*: their tets (a sorted subset of tet ids), the points
and the edges those use are handed to the flat kernel, which slices them as it
would the whole mesh. Every tet a plane cuts lies in an opened brick, and
every edge a plane crosses belongs to such a tet, so the stack is the flat
kernel's bit for bit once the subset's edge ids are mapped back (the order
within a plane is by edge id and tet id, both kept by a sorted subset).

The statistics are the flat kernel's too: the tets of the bricks left closed
are cut by no plane of the frame; their z-region spans come from the brick box
when it lies in one region, else from their vertices' regions (the only
per-tet work outside the opened bricks). Measurements: ``docs/performance.md``.
"""

from __future__ import annotations

import contextvars
import threading
import weakref
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np

from ..constants import BRICK_AUTO_MIN_TETS, BRICK_AUTO_MAX_OPEN, PLANE_SNAP_RTOL
from ..errors import SlicingError
from ..model.stack import SliceStats
from ._cases import snap_depths
from ._mesh import ProjectedMesh, kernel_mesh

#: The ``bricks`` setting of the slicing calls that do not name one (``render``
#: sets it for the calls it makes, :func:`bricks_setting`).
_SETTING = contextvars.ContextVar("slicer_bricks", default="auto")

#: Relative widening of brick depth ranges beyond the snap tolerance (the box
#: corners' depths and the points' are rounded differently).
_ROUNDING = 1e-9


@contextmanager
def bricks_setting(value):
    """Use ``value`` (``"auto"``, 0 or N; None: keep the current one) for the
    slicing calls inside the block that do not name one."""
    if value is None:
        yield
        return
    token = _SETTING.set(check_bricks(value))
    try:
        yield
    finally:
        _SETTING.reset(token)


def current_bricks():
    """The bricks setting in force here (what :func:`bricks_setting` set; for
    work sent elsewhere, e.g. a distributed frame's slabs)."""
    return _SETTING.get()


def check_bricks(value):
    """``value`` as a bricks setting: ``"auto"``, 0 (flat) or N tets per brick."""
    if value is None or value == "auto":
        return "auto"
    try:
        n = int(value)
    except (TypeError, ValueError):
        n = -1
    if isinstance(value, bool) or n < 0 or (not isinstance(value, str) and n != value):
        raise SlicingError(f"bricks must be 'auto', 0 (flat) or a number of tets per brick, "
                           f"got {value!r}")
    return n


def mesh_bricks(mesh, value=None):
    """``(bricks, auto)``: the :class:`~slicer.model.bricks.Bricks` a slicing call of
    ``mesh`` uses (None: flat) and whether the call may still slice flat.

    ``"auto"``: the default size for meshes of at least
    :data:`~slicer.constants.BRICK_AUTO_MIN_TETS` tets, flat when a frame opens
    more than :data:`~slicer.constants.BRICK_AUTO_MAX_OPEN` of the tets; 0: flat;
    N: always bricks of N tets."""
    value = check_bricks(_SETTING.get() if value is None else value)
    if value == 0 or mesh.n_tets == 0:
        return None, False
    if value == "auto":
        return (mesh.bricks() if mesh.n_tets >= BRICK_AUTO_MIN_TETS else None), True
    return mesh.bricks(value), False


@dataclass(frozen=True, eq=False)
class Opened:
    """The bricks of a view that meet planes ``k0 .. k1 - 1``.

    Attributes
    ----------
    mask : (b,) bool
        The opened bricks.
    ranges : (b, 2) float64
        Every brick's depth range, widened by the snap tolerance.
    tets : (k,) int64 or None
        Increasing ids of the opened bricks' tets (None: too many to be worth
        gathering, :func:`open_bricks`' ``max_open``).
    """

    mask: np.ndarray
    ranges: np.ndarray
    tets: np.ndarray

    def info(self, bricks) -> dict:
        """The ``"bricks"`` record of ``--json`` and the tets examined."""
        n = len(self.tets) if self.tets is not None else int(bricks.sizes[self.mask].sum())
        return {"count": bricks.count, "touched": int(self.mask.sum()),
                "tets_per_brick": bricks.tets_per_brick, "tets_examined": int(n)}


def open_bricks(bricks, view, regions, k0, k1, max_open=None) -> Opened:
    """The bricks whose depth range (widened by the plane-snap tolerance) meets one
    of the planes ``k0 .. k1 - 1`` of ``regions`` seen from ``view`` (``max_open``:
    when they hold more tets, ``tets`` is left None: not gathered)."""
    planes = regions.planes[k0:k1]
    extent = regions.z_max - regions.z_min
    r = bricks.depth_ranges(view)
    w = PLANE_SNAP_RTOL * extent + _ROUNDING * (extent + np.abs(r).max(initial=0.0))
    r = np.stack([r[:, 0] - w, r[:, 1] + w], axis=1)
    first = np.searchsorted(planes, r[:, 0], side="left")
    last = np.searchsorted(planes, r[:, 1], side="right")
    mask = last > first
    if max_open is not None and int(bricks.sizes[mask].sum()) > max_open:
        return Opened(mask=mask, ranges=r, tets=None)
    return Opened(mask=mask, ranges=r, tets=bricks.tets(mask))


def worth_opening(opened, m) -> bool:
    """Whether slicing the opened tets beats the flat pass (few enough of them)."""
    return opened.tets is not None and len(opened.tets) <= BRICK_AUTO_MAX_OPEN * m


def submesh(mesh, vs, scalar, tets, regions, tet_sign, index=np.int64):
    """The :class:`ProjectedMesh` of the tets ``tets`` (increasing ids) of ``mesh``:
    their points and edges only, in increasing id, and the edge ids of the mesh
    for each of its edges.

    Parameters
    ----------
    vs : (n, 3) float64
        View-space coordinates of every point (``view.project(mesh.points)``).
    scalar : (n,) float64
    tets : (k,) int64, increasing

    Returns
    -------
    pm : ProjectedMesh
    edges : (e',) int64
        Mesh edge id of each of ``pm``'s edges.
    """
    km = kernel_mesh(mesh, index)
    t = np.take(km.tets, tets, axis=0)
    te = np.take(km.tet_edges.reshape(-1, 6), tets, axis=0)
    with _LOCK:
        scratch = _scratch(mesh, len(km.ea))
        pts, t_local = _compact(t, *scratch[:2])
        edges, te_local = _compact(te, *scratch[2:])
        remap = scratch[1]
        remap[pts] = np.arange(len(pts))
        ea, eb = np.take(remap, np.take(km.ea, edges)), np.take(remap, np.take(km.eb, edges))
    pm = ProjectedMesh.from_arrays(np.take(vs, pts, axis=0), np.take(scalar, pts), t_local,
                                   te_local, (ea, eb), regions, tet_sign=tet_sign,
                                   tets_t=np.ascontiguousarray(t_local.T))
    return pm, edges


_LOCK = threading.Lock()
_SCRATCH = weakref.WeakKeyDictionary()


def _scratch(mesh, n_edges):
    """Per mesh, kept: a cleared mark and a renumbering array for points and for
    edges (fresh pages each view would cost more than the gathers)."""
    s = _SCRATCH.get(mesh)
    if s is None:
        n = mesh.n_points
        s = _SCRATCH[mesh] = (np.zeros(n, bool), np.empty(n, np.int64),
                              np.zeros(n_edges, bool), np.empty(n_edges, np.int64))
    return s


def _compact(a, used, remap):
    """The ids used in ``a`` (increasing) and ``a`` renumbered into them (``used``:
    a cleared mark of every id, cleared again on return; ``remap``: scratch)."""
    flat = a.reshape(-1)
    used[flat] = True
    ids = np.flatnonzero(used)
    used[ids] = False
    remap[ids] = np.arange(len(ids))
    return ids, np.take(remap, a)


def closed_stats(mesh, bricks, opened, vz, regions, k0, k1):
    """``(tets, span sum, examined pairs)`` of the bricks left closed, as the flat
    z-region kernel counts them (``vz``: raw depth of every point)."""
    closed = ~opened.mask
    b0 = regions.region_of(opened.ranges[:, 0])
    b1 = regions.region_of(opened.ranges[:, 1])
    sizes = bricks.sizes
    one = closed & (b0 == b1)                           # the whole box in one region
    span = int(sizes[one].sum())
    examined = int(sizes[one & (b0 >= k0) & (b0 < k1)].sum())
    many = np.flatnonzero(closed & (b0 != b1))
    if len(many):
        ids = bricks.tets_unsorted(many)
        # closed tets meet no plane of k0 .. k1 - 1: only the others can snap them
        if (k0, k1) != (0, regions.num_regions):
            vz = snap_depths(vz, regions.planes,
                             PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
        reg = regions.region_of(vz).astype(np.int32 if regions.num_regions < 2**31 else np.int64)
        tets_t = kernel_mesh(mesh).tets_t
        corner = [np.take(reg, np.take(tets_t[j], ids)) for j in range(4)]
        r0 = np.minimum(np.minimum(corner[0], corner[1]), np.minimum(corner[2], corner[3]))
        r1 = np.maximum(np.maximum(corner[0], corner[1]), np.maximum(corner[2], corner[3]))
        span += int((r1 - r0).sum()) + len(ids)
        examined += int(np.maximum(np.minimum(r1, k1 - 1) - np.maximum(r0, k0) + 1, 0).sum())
    return int(sizes[closed].sum()), span, examined


def merge_stats(sub, k, m, closed):
    """The flat kernel's :class:`SliceStats` of the whole mesh (``m`` tets) from
    those of its ``k`` opened tets (``sub``) and :func:`closed_stats`."""
    n_closed, span_closed, examined_closed = closed
    span_sub = int(round(sub.avg_slices_per_tet * k)) if k else 0
    return SliceStats(
        n_tets=m, n_planes=sub.n_planes, examined_pairs=sub.examined_pairs + examined_closed,
        cut_pairs=sub.cut_pairs, avg_slices_per_tet=(span_sub + span_closed) / m,
        cut_planes_per_tet=sub.cut_pairs / m, missed_tets=sub.missed_tets + n_closed)


def slice_bricked(mesh, view, regions, k, bricks, dispatch, field=None, auto=False):
    """Slice the opened bricks of ``mesh`` with ``dispatch(pm, k, name)`` (a flat
    kernel over planes ``k = (k0, k1)``) and return the whole mesh's stack, or
    ``(None, opened)`` when ``auto`` and the bricks would not pay (then slice flat).

    ``stack.meta["bricks"]`` records the bricks: ``count``, ``touched``,
    ``tets_per_brick``, ``tets_examined``."""
    k0, k1 = k
    m = mesh.n_tets
    opened = open_bricks(bricks, view, regions, k0, k1,
                         max_open=BRICK_AUTO_MAX_OPEN * m if auto else None)
    if auto and not worth_opening(opened, m):
        return None, opened
    name, scalar = mesh.scalar(field)
    km = kernel_mesh(mesh)
    tet_sign = int(np.sign(np.linalg.det(view.basis))) if km.positive else None
    vs = view.project(mesh.points)
    pm, edges = submesh(mesh, vs, scalar, opened.tets, regions, tet_sign)
    sub = dispatch(pm, k, name)
    stats = merge_stats(sub.stats, len(opened.tets), m,
                        closed_stats(mesh, bricks, opened, vs[:, 2], regions, k0, k1))
    meta = dict(sub.meta, bricks=opened.info(bricks))
    return replace(sub, edge_ids=np.take(edges, sub.edge_ids), stats=stats, meta=meta), opened
