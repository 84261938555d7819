"""Decimating a slice stack with fast-simplification, keeping outline and scalars.

One fast-simplification run per stack (all eligible slices in one call: they
share no vertex) records every collapse down to the coarsest level; a finer
level is a prefix of the record, so levels cost a re-clustering, not a new
decimation. Slices under ``min_triangles`` and slices that are not oriented
2-manifolds are kept as they are; outlines (holes and pinched vertices
included) are pinned, or simplified within a Hausdorff bound
(:mod:`lod.outline`) by collapses recorded before the run's. Every level
keeps only original slice vertices, in plane-major order, with their scalars,
edge ids and weights, and only counter-clockwise triangles (fold-overs are
undone, :mod:`lod.repair`). Details and measurements: ``docs/lod.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field as dc_field

import numpy as np

from slicer.constants import (LOD_AGGRESSIVENESS, LOD_FOLD_RTOL, LOD_GUIDE_SMOOTHING,
                              LOD_MAX_PASSES, LOD_MIN_TRIANGLES, LOD_OUTLINE_PASSES,
                              LOD_PASS_MIN_GAIN, LOD_PASS_WEIGHT_DECAY, LOD_WEIGHT)
from slicer.errors import LodError
from slicer.model.stack import PlaneSlices, SliceStack, StackBuilder

from .collapse import (cluster_roots, collapse_triangles, death_times, incidence,
                       representatives, vertex_quadrics)
from .lift import lift, normalisation
from .outline import outline_records, resolve_outline
from .repair import Cut, CutContext
from .topology import EdgeCensus

#: Why a decimation's records end short of the requested reduction.
STOP_REASONS = {
    "target": "the records reach the requested reduction",
    "outline": "the outline: what is left is mostly triangles fanning out from outline "
               "vertices (simplify the outline within a bound to go further)",
    "refused": "fast-simplification stopped short: it refuses collapses that would turn a "
               "triangle too far from its normal or leave it nearly degenerate (more passes "
               "may go further)",
    "empty": "nothing to decimate",
}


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
    """One decimation run over a stack: everything levels are cut from.

    Attributes
    ----------
    stack : SliceStack
        The full-resolution input.
    collapses : (c, 2) int64
        Collapse records ``(kept, removed)`` in the stack's vertex ids:
        fast-simplification's, with the outline's after its first pass.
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
        Wall time of the whole run (the measured decimation cost).
    fs_seconds : float
        Of which inside fast-simplification.
    outline : OutlineBound or None
        The outline's bound (None: pinned).
    outline_records : (int, int)
        ``collapses[start:stop]`` are the outline's (after the first pass).
    deviation : (stop - start,) float64
        Hausdorff bound of the outline once each outline record is applied
        (view units).
    stop : dict
        Where the records end: ``reason`` (a key of :data:`STOP_REASONS`),
        ``triangles``, ``outline_vertices`` and ``inner_vertices`` left.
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
    fs_seconds: float = 0.0
    outline: object = None
    outline_records: tuple = (0, 0)
    deviation: np.ndarray = dc_field(default_factory=lambda: np.zeros(0))
    stop: dict = dc_field(default_factory=dict)
    _cache: dict = dc_field(default_factory=dict, repr=False)

    @property
    def n_collapses(self) -> int:
        return len(self.collapses)

    @property
    def tol(self) -> float:
        return _fold_tol(self.stack)

    @property
    def context(self) -> CutContext:
        """The shared state of every cut (:class:`lod.repair.CutContext`)."""
        ctx = self._cache.get("context")
        if ctx is None:
            st = self.stack
            simplified = self.outline is not None
            ctx = self._cache["context"] = CutContext(
                st.vertices[:, :2], self.lifted, st.triangles, self.collapses, self.quadrics,
                self.tol, forced=self._cache.get("on_outline") if simplified else None,
                groups=_vertex_planes(st), outline=self._cache.get("outline_keys")
                if simplified else None, vertex_triangles=self._cache.get("vertex_triangles"))
        return ctx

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
        if t - np.searchsorted(d, self.n_collapses, side="right") > n_triangles:
            return self.n_collapses
        # death > m for the survivors: the (t - n)-th smallest death time is the prefix
        k = t - int(max(n_triangles, 0))
        return int(d[k - 1]) if k > 0 else 0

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
        c = Cut(self.context, active)
        if repair:
            c.repair()
        return assemble(self.stack, c.triangles(), c.alive, c.rep[c.roots]), c.active, c.rounds


def _fold_tol(stack):
    xy = stack.vertices[:, :2]
    ext = float(np.ptp(xy, axis=0).max()) if len(xy) else 1.0
    return LOD_FOLD_RTOL * ext * ext


def _vertex_planes(stack):
    return np.repeat(np.arange(stack.n_planes), np.diff(stack.vertex_offsets))


def assemble(stack, triangles, keep, rep=None, **meta):
    """A :class:`SliceStack` holding the vertices ``triangles`` use.

    Parameters
    ----------
    stack : SliceStack
        The original.
    triangles : (t', 3) int
        Triangles in ``stack``'s vertex ids, plane-major.
    keep : (t,) bool or (t',) int
        Which original triangles they replace (gives their planes), or the
        plane of each.
    rep : (v,) int, optional
        The original vertex standing for each original vertex (its cluster's).

    Returns
    -------
    SliceStack
        ``meta["lod_source_vertices"]`` holds the original id of each vertex,
        ``meta["lod_cluster"]`` (with ``rep``) the new id of the vertex standing
        for each original one (-1 if it has no triangle left).
    """
    k = stack.n_planes
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    used = np.zeros(stack.n_vertices, bool)
    used[tri.ravel()] = True
    src = np.flatnonzero(used)                  # sorted: plane-major order is kept
    new = np.full(stack.n_vertices, -1, np.int64)
    new[src] = np.arange(len(src))
    vplane = _vertex_planes(stack)
    keep = np.asarray(keep)
    tplane = stack.triangle_planes()[keep] if keep.dtype == bool else keep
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
    if rep is not None:
        m["lod_cluster"] = new[np.asarray(rep, np.int64)]
    return out.build(stack.plane_depths, stack.plane_spacing, stack.plane_ids, stack.stats,
                     stack.field, m)


def simplify_stack(stack, reduction=0.95, *, weight=LOD_WEIGHT, aggressiveness=LOD_AGGRESSIVENESS,
                   min_triangles=LOD_MIN_TRIANGLES, max_passes=None, outline=None,
                   pass_weight_decay=LOD_PASS_WEIGHT_DECAY,
                   smoothing=LOD_GUIDE_SMOOTHING) -> Decimation:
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
    max_passes : int, optional
        fast-simplification runs while the target is not reached, each on the
        previous one's output (vertices back at original positions, so its
        flip test starts from the current normals); 1 gives a single run.
        Default ``LOD_MAX_PASSES`` with the outline pinned, else
        ``LOD_OUTLINE_PASSES``.
    outline : None, float, (float, unit[, pixel_size]) or OutlineBound
        None (default): the outline is pinned. Otherwise the largest Hausdorff
        distance of a simplified outline to the original
        (:class:`lod.outline.OutlineBound`; a number is a fraction of each
        plane's spacing).
    pass_weight_decay : float
        Each further pass lifts the scalar this much less (a flatter field
        passes fast-simplification's flip test more often); 1 keeps the weight.
    smoothing : int
        Further passes see positions smoothed this many times (thin
        triangles fatten and pass its degenerate-triangle test); 0 for none.

    Returns
    -------
    Decimation
    """
    reduction, aggressiveness, decay, bound, max_passes = _checked_options(
        stack, reduction, aggressiveness, min_triangles, max_passes, outline,
        pass_weight_decay, smoothing)
    t_start = time.perf_counter()
    k, n, t = stack.n_planes, stack.n_vertices, stack.n_triangles
    xy = stack.vertices[:, :2]
    origin, extent, s0, s_range = normalisation(xy, stack.scalars)
    lifted = lift(xy, stack.scalars, weight, origin=origin, extent=extent, s0=s0,
                  s_range=s_range)
    inc = incidence(stack.triangles, n)
    quadrics = vertex_quadrics(lifted, stack.triangles, inc)
    csr = inc.tocsr()
    vertex_triangles = (csr.indptr.astype(np.int64), csr.indices.astype(np.int64))

    tplane = stack.triangle_planes()
    vplane = _vertex_planes(stack)
    per_plane = np.diff(stack.triangle_offsets)
    census = EdgeCensus(stack.triangles, n)
    bad = np.bincount(tplane[census.bad_triangles], minlength=k) > 0
    small = per_plane < int(min_triangles)
    skipped = {"small": small & (per_plane > 0), "non_manifold": bad & ~small}
    eligible = ~small & ~bad
    sel = eligible[tplane]
    cache = {"vertex_triangles": vertex_triangles}
    tol = _fold_tol(stack)

    on_outline = np.zeros(n, bool)
    outline_edges = census.boundary[eligible[vplane[census.boundary[:, 0]]]]
    on_outline[outline_edges.ravel()] = True
    forced = None
    if bound is not None:
        forced = on_outline
        b_all = census.boundary                   # every plane's: the original outline
        cache.update(on_outline=on_outline,
                     outline_keys=np.sort(b_all[:, 0] * np.int64(n) + b_all[:, 1]))

    n_keep_target = int(np.ceil((1.0 - reduction) * t - 1e-9))
    target = n_keep_target - (t - int(sel.sum()))
    tri = stack.triangles[sel]          # current triangles, in cluster-root labels
    tri, records, passes, fs_seconds, outline_at, deviation = _passes(
        stack, tri, target, lifted, quadrics, bound, outline_edges, tol, forced, vplane, cache,
        aggressiveness=aggressiveness, max_passes=max_passes, decay=decay, smoothing=smoothing)
    stop, n_on, n_in = _stop_reason(tri, target, t, n, on_outline)
    collapses = np.concatenate(records) if records else np.zeros((0, 2), np.int64)
    death = death_times(n, collapses, stack.triangles)
    return Decimation(stack=stack, collapses=collapses, death=death, lifted=lifted,
                      quadrics=quadrics, eligible=eligible, skipped=skipped,
                      weight=float(weight), aggressiveness=aggressiveness,
                      min_triangles=int(min_triangles), max_reduction=reduction,
                      passes=tuple(passes), seconds=time.perf_counter() - t_start,
                      fs_seconds=fs_seconds, outline=bound,
                      outline_records=(outline_at, outline_at + len(deviation)),
                      deviation=deviation,
                      stop={"reason": stop, "triangles": int(len(tri)) + t - int(sel.sum()),
                            "outline_vertices": n_on, "inner_vertices": n_in},
                      _cache=cache)


def _checked_options(stack, reduction, aggressiveness, min_triangles, max_passes, outline,
                     pass_weight_decay, smoothing):
    """:func:`simplify_stack`'s options checked: ``(reduction, aggressiveness,
    decay, bound, max_passes)``."""
    if not isinstance(stack, SliceStack):
        raise LodError(f"expected a SliceStack, got {type(stack).__name__}")
    reduction = check_reduction(reduction)
    aggressiveness = float(aggressiveness)
    if not np.isfinite(aggressiveness) or aggressiveness < 0:
        raise LodError(f"aggressiveness must be a finite number >= 0, got {aggressiveness}")
    if int(min_triangles) < 0:
        raise LodError(f"min_triangles must be >= 0, got {min_triangles}")
    decay = float(pass_weight_decay)
    if not 0.0 <= decay <= 1.0:
        raise LodError(f"pass_weight_decay must be in [0, 1], got {pass_weight_decay}")
    bound = resolve_outline(outline)
    if max_passes is None:
        max_passes = LOD_MAX_PASSES if bound is None else LOD_OUTLINE_PASSES
    if int(max_passes) < 1 or int(smoothing) < 0:
        raise LodError(f"max_passes must be >= 1 and smoothing >= 0, got {max_passes}, "
                       f"{smoothing}")
    return reduction, aggressiveness, decay, bound, max_passes


def _passes(stack, tri, target, lifted, quadrics, bound, outline_edges, tol, forced, vplane,
            cache, *, aggressiveness, max_passes, decay, smoothing):
    """The passes of :func:`simplify_stack`: fast-simplification runs (and the
    outline's step, once the interior is coarse) until ``target`` triangles.

    Returns
    -------
    tri : (m, 3) int64
        The triangles left, in cluster-root labels.
    records : list of (r, 2) int64
        Each pass's collapses.
    passes : list of (before, after)
    fs_seconds : float
    outline_at : int
        The first collapse of the outline's step.
    deviation : (r,) float64
        The outline collapses' deviations.
    """
    import fast_simplification  # the decimator (a declared dependency)

    n = stack.n_vertices
    records, deviation, outline_at = [], np.zeros(0), 0
    passes = []
    fs_seconds = 0.0
    points = lifted
    outline_done = bound is None
    n_pass = 0
    while len(tri) and target < len(tri):
        if n_pass >= 1 and not outline_done:
            # the outline goes once the interior is coarse (before, its fans fold)
            outline_done = True
            outline_at = sum(len(r) for r in records)
            rec, deviation = _outline_step(stack, records, bound, outline_edges, lifted,
                                           quadrics, tol, forced, vplane, cache)
            if len(rec):
                records.append(rec)
                before = len(tri)
                tri, _ = collapse_triangles(tri, cluster_roots(n, np.concatenate(records)))
                passes.append((before, len(tri)))
            continue
        if n_pass >= int(max_passes):
            break
        t_fs = time.perf_counter()
        _, _, col = fast_simplification.simplify(
            points, tri.astype(np.int32), target_count=max(target, 0), agg=aggressiveness,
            preserve_border=True, return_collapses=True)
        fs_seconds += time.perf_counter() - t_fs
        n_pass += 1
        col = np.asarray(col, np.int64).reshape(-1, 2)
        before = len(tri)
        if len(col):
            records.append(col)
            roots = cluster_roots(n, np.concatenate(records))
            tri, _ = collapse_triangles(tri, roots)
        passes.append((before, len(tri)))
        if before - len(tri) < LOD_PASS_MIN_GAIN * before:
            if outline_done:
                break
            n_pass = max(n_pass, int(max_passes) - 1)   # one more pass after the outline
        if len(col) and target < len(tri) and n_pass < int(max_passes):
            # the next pass starts at the representatives, lifted less
            points = lifted[representatives(roots, quadrics, lifted, forced=forced)]
            points[:, 2] *= decay ** n_pass
            if smoothing:
                points = _smoothed(points, tri, n, smoothing)
    return tri, records, passes, fs_seconds, outline_at, deviation


def _stop_reason(tri, target, t, n, on_outline):
    """Why the decimation stopped: ``(reason, outline vertices, inner vertices)``
    of the triangles ``tri`` left."""
    left = np.zeros(n, bool)
    left[tri.ravel()] = True
    n_on = int(np.count_nonzero(left & on_outline))
    n_in = int(np.count_nonzero(left & ~on_outline))
    if target >= len(tri):
        stop = "target" if t else "empty"
    else:
        stop = "outline" if n_on >= 2 * n_in else "refused"   # outline: half the triangles
    return stop, n_on, n_in


def _outline_step(stack, records, bound, outline_edges, lifted, quadrics, tol, forced, vplane,
                  cache):
    """Outline collapses within the bound that keep the current level valid.

    Returns
    -------
    records : (r, 2) int64
    deviation : (r,) float64
    """
    xy = stack.vertices[:, :2]
    rec, dev = outline_records(xy, outline_edges, vplane, bound.absolute(stack.plane_spacing))
    if len(rec) == 0:
        return rec, dev
    before = np.concatenate(records) if records else np.zeros((0, 2), np.int64)
    ctx = CutContext(xy, lifted, stack.triangles, np.concatenate([before, rec]), quadrics, tol,
                     forced=forced, groups=vplane, outline=cache["outline_keys"],
                     vertex_triangles=cache["vertex_triangles"])
    ok = Cut(ctx, np.ones(ctx.n_collapses, bool)).repair().active[len(before):]
    return rec[ok], dev[ok]


def _smoothed(points, tri, n, iterations):
    """Guide positions for a later pass: interior vertices moved halfway to the mean
    of their neighbours, ``iterations`` times (thin triangles fatten, so fewer
    collapses fail fast-simplification's near-degenerate test)."""
    import scipy.sparse as sp
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    a = sp.csr_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                      shape=(n, n))
    a.data[:] = 1.0
    deg = np.asarray(a.sum(axis=1)).ravel()
    fixed = np.zeros(n, bool)
    fixed[EdgeCensus(tri, n).boundary.ravel()] = True
    move = (deg > 0) & ~fixed
    p = points.copy()
    for _ in range(int(iterations)):
        avg = (a @ p[:, :2])[move] / deg[move, None]
        p[move, :2] = 0.5 * p[move, :2] + 0.5 * avg
    return p
