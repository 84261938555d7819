"""Decimating a slice stack with fast-simplification, keeping outline and scalars.

One fast-simplification run per stack (all eligible slices in one call: they
share no vertex) records every collapse down to the coarsest level; a finer
level is a prefix of the record, so levels cost a re-clustering, not a new
decimation. Slices under ``min_triangles`` and slices that are not oriented
2-manifolds are kept as they are; outlines (holes and pinched vertices
included) are pinned. Every level keeps only original slice vertices, in
plane-major order, with their scalars, edge ids and weights, and only
counter-clockwise triangles (fold-overs are undone), so every plane's
cross-section area is unchanged. Details and measurements: ``docs/lod.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field as dc_field

import numpy as np

from slicer.constants import (LOD_AGGRESSIVENESS, LOD_FOLD_RTOL, LOD_MAX_PASSES,
                              LOD_MIN_TRIANGLES, LOD_PASS_MIN_GAIN, LOD_WEIGHT)
from slicer.stack import PlaneSlices, SliceStack, StackBuilder

from .collapse import (cluster_roots, collapse_triangles, death_times, repair_foldovers,
                       representatives, vertex_quadrics)
from slicer.errors import LodError
from .lift import lift, normalisation
from .topology import manifold_defects


def check_reduction(reduction):
    """A reduction as a float in [0, 1), or a clear error."""
    try:
        r = float(reduction)
    except (TypeError, ValueError):
        raise LodError(f"reduction must be a number in [0, 1), got {reduction!r}") from None
    if not 0.0 <= r < 1.0:
        raise LodError(f"reduction must be in [0, 1), got {r}")
    return r


@dataclass(frozen=True, eq=False)
class Decimation:
    """One fast-simplification run over a stack: everything levels are cut from.

    Attributes
    ----------
    stack : SliceStack
        The full-resolution input.
    collapses : (c, 2) int64
        fast-simplification's collapse records in the stack's vertex ids.
    death : (t,) int64
        Per input triangle, the prefix length of ``collapses`` from which on
        it is gone (:func:`lod.collapse.death_times`).
    lifted : (v, 3) float64
        The height field that was decimated.
    quadrics : (v, 10) float64
        Per-vertex plane quadrics of the lifted slices.
    eligible : (k,) bool
        Planes handed to fast-simplification.
    skipped : dict of str to (k,) bool
        Planes kept as they are, by reason: ``small`` (under
        ``min_triangles``), ``non_manifold``.
    weight, aggressiveness : float
    min_triangles : int
    max_reduction : float
        The reduction the run was asked for (levels may not go coarser).
    passes : tuple of (int, int)
        Triangles before and after each fast-simplification pass.
    seconds : float
        Wall time of lifting, checking and fast-simplification.
    """

    stack: SliceStack
    collapses: np.ndarray
    death: np.ndarray
    lifted: np.ndarray
    quadrics: np.ndarray
    eligible: np.ndarray
    skipped: dict
    weight: float
    aggressiveness: float
    min_triangles: int
    max_reduction: float
    passes: tuple
    seconds: float
    _cache: dict = dc_field(default_factory=dict, repr=False)

    @property
    def n_collapses(self) -> int:
        return len(self.collapses)

    @property
    def tol(self) -> float:
        xy = self.stack.vertices[:, :2]
        ext = float(np.ptp(xy, axis=0).max()) if len(xy) else 1.0
        return LOD_FOLD_RTOL * ext * ext

    def triangles_after(self, prefix):
        """Triangle count after the first ``prefix`` collapses (before repair)."""
        return int(np.count_nonzero(self.death > int(prefix)))

    def prefix_for(self, n_triangles):
        """Shortest prefix leaving at most ``n_triangles`` (all records if none does).

        This is where fast-simplification itself stops when asked for that
        target count.
        """
        d = self._cache.get("sorted_death")
        if d is None:
            d = self._cache["sorted_death"] = np.sort(self.death)
        t = len(d)
        # count(m) = #(death > m) = t - searchsorted(d, m, 'right'); want count(m) <= n
        lo, hi = 0, self.n_collapses
        if t - np.searchsorted(d, hi, side="right") > n_triangles:
            return hi
        while lo < hi:
            mid = (lo + hi) // 2
            if t - np.searchsorted(d, mid, side="right") <= n_triangles:
                hi = mid
            else:
                lo = mid + 1
        return lo

    def cut(self, active, *, repair=True):
        """The stack with the collapses in ``active`` applied.

        Parameters
        ----------
        active : (c,) bool
        repair : bool
            Undo collapses that fold a triangle over (default). Without it the
            result may have clockwise triangles: for diagnostics only.

        Returns
        -------
        stack : SliceStack
        active : (c,) bool
            The collapses actually applied.
        rounds : int
            Repair rounds.
        """
        st = self.stack
        n = st.n_vertices
        active = np.asarray(active, bool)
        rounds = 0
        if repair and active.any():
            vplane = np.repeat(np.arange(st.n_planes), np.diff(st.vertex_offsets))
            active, rounds, (_, rep, mapped, keep, _) = repair_foldovers(
                st.vertices[:, :2], self.lifted, st.triangles, self.collapses, active,
                self.quadrics, tol=self.tol, groups=vplane)
        else:
            roots = cluster_roots(n, self.collapses, active)
            mapped, keep = collapse_triangles(st.triangles, roots)
            rep = representatives(roots, self.quadrics, self.lifted)
        return assemble(st, rep[mapped], keep), active, rounds


def assemble(stack, triangles, keep, **meta):
    """A :class:`SliceStack` holding the vertices ``triangles`` use.

    Parameters
    ----------
    stack : SliceStack
        The original.
    triangles : (t', 3) int
        Triangles in ``stack``'s vertex ids, in the order of ``stack``'s
        triangles they came from (``keep``), so still plane-major.
    keep : (t,) bool
        Which original triangles they replace (gives their planes).

    Returns
    -------
    SliceStack
        ``meta["lod_source_vertices"]`` holds the original id of each vertex.
    """
    k = stack.n_planes
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    used = np.zeros(stack.n_vertices, bool)
    used[tri.ravel()] = True
    src = np.flatnonzero(used)                  # sorted: plane-major order is kept
    new = np.full(stack.n_vertices, -1, np.int64)
    new[src] = np.arange(len(src))
    vplane = np.repeat(np.arange(k), np.diff(stack.vertex_offsets))
    tplane = stack.triangle_planes()[np.asarray(keep, bool)]
    vo = np.zeros(k + 1, np.int64)
    to = np.zeros(k + 1, np.int64)
    np.cumsum(np.bincount(vplane[src], minlength=k), out=vo[1:])
    np.cumsum(np.bincount(tplane, minlength=k), out=to[1:])
    v = stack.vertices[src]
    out = StackBuilder(k)
    out.add(PlaneSlices(x=v[:, 0], y=v[:, 1], depth=v[:, 2], scalars=stack.scalars[src],
                        edge_ids=stack.edge_ids[src], weights=stack.weights[src],
                        triangles=new[tri], vertex_offsets=vo, triangle_offsets=to))
    m = dict(stack.meta)
    m.update(meta)
    m["lod_source_vertices"] = src
    return out.build(stack.plane_depths, stack.plane_spacing, stack.plane_ids, stack.stats,
                     stack.field, m)


def simplify_stack(stack, reduction=0.95, *, weight=LOD_WEIGHT, aggressiveness=LOD_AGGRESSIVENESS,
                   min_triangles=LOD_MIN_TRIANGLES, max_passes=LOD_MAX_PASSES) -> Decimation:
    """Run fast-simplification once over the stack, down to ``reduction``.

    Parameters
    ----------
    stack : SliceStack
    reduction : float in [0, 1)
        Fraction of the stack's triangles to remove at the coarsest level.
    weight : float
        Lifting weight (:func:`lod.lift.lift`), one for the whole stack.
    aggressiveness : float
        fast-simplification's ``agg``.
    min_triangles : int
        Slices with fewer triangles are not decimated.
    max_passes : int
        fast-simplification runs (each on the previous one's output, with its
        vertices put back at original positions) while the target is not
        reached; 1 gives a single run.

    Returns
    -------
    Decimation
    """
    import fast_simplification  # the decimator (a declared dependency)

    if not isinstance(stack, SliceStack):
        raise LodError(f"expected a SliceStack, got {type(stack).__name__}")
    reduction = check_reduction(reduction)
    aggressiveness = float(aggressiveness)
    if not np.isfinite(aggressiveness) or aggressiveness < 0:
        raise LodError(f"aggressiveness must be a finite number >= 0, got {aggressiveness}")
    if int(min_triangles) < 0:
        raise LodError(f"min_triangles must be >= 0, got {min_triangles}")
    t_start = time.perf_counter()
    k, n, t = stack.n_planes, stack.n_vertices, stack.n_triangles
    xy = stack.vertices[:, :2]
    origin, extent, s0, s_range = normalisation(xy, stack.scalars)
    lifted = lift(xy, stack.scalars, weight, origin=origin, extent=extent, s0=s0,
                  s_range=s_range)
    quadrics = vertex_quadrics(lifted, stack.triangles)

    per_plane = np.diff(stack.triangle_offsets)
    vplane = np.repeat(np.arange(k), np.diff(stack.vertex_offsets))
    defects = manifold_defects(stack.triangles, n, vplane, k)
    bad = (defects["repeated"] + defects["misoriented_edges"]
           + defects["non_manifold_edges"]) > 0
    small = per_plane < int(min_triangles)
    skipped = {"small": small & (per_plane > 0), "non_manifold": bad & ~small}
    eligible = ~small & ~bad
    tplane = stack.triangle_planes()
    sel = eligible[tplane]
    n_keep_target = int(np.ceil((1.0 - reduction) * t - 1e-9))
    n_fixed = t - int(sel.sum())
    target = n_keep_target - n_fixed
    records = []
    passes = []
    tri = stack.triangles[sel]          # current triangles, in cluster-root labels
    rep = np.arange(n)
    for _ in range(int(max_passes)):
        if len(tri) == 0 or target >= len(tri):
            break
        used = np.unique(tri)
        local = np.full(n, -1, np.int64)
        local[used] = np.arange(len(used))
        _, _, col = fast_simplification.simplify(
            lifted[rep[used]], local[tri].astype(np.int32), target_count=max(target, 0),
            agg=aggressiveness, preserve_border=True, return_collapses=True)
        col = used[np.asarray(col, np.int64).reshape(-1, 2)]
        if len(col) == 0:
            break
        records.append(col)
        roots = cluster_roots(n, np.concatenate(records))
        before = len(tri)
        tri, _ = collapse_triangles(tri, roots)
        passes.append((before, len(tri)))
        rep = representatives(roots, quadrics, lifted)
        if before - len(tri) < LOD_PASS_MIN_GAIN * before:
            break
    collapses = np.concatenate(records) if records else np.zeros((0, 2), np.int64)
    death = death_times(n, collapses, stack.triangles)
    return Decimation(stack=stack, collapses=collapses, death=death, lifted=lifted,
                      quadrics=quadrics, eligible=eligible, skipped=skipped,
                      weight=float(weight), aggressiveness=aggressiveness,
                      min_triangles=int(min_triangles), max_reduction=reduction,
                      passes=tuple(passes), seconds=time.perf_counter() - t_start)
