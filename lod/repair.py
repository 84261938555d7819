"""Cutting a level from collapse records: clusters, fold-over repair, final checks.

A level applies a subset of the records (a prefix, minus the collapses that
repair undoes). Its clustering puts every cluster at one of its own original
vertices (:func:`lod.collapse.cluster_choice`), which may fold a triangle over;
each repair round undoes, for every cluster at a corner of a folded (or new
and degenerate) triangle, the latest collapse into it. Rounds are local: only
the clusters that split are re-clustered and only their triangles re-checked,
so a round costs what it touches, not the stack. When no fold is left, the
level is checked as a whole (every edge in at most two triangles of opposite
orientation; a simplified outline that crosses itself) and repaired again if
needed. Method: ``docs/lod.md``.
"""

from __future__ import annotations

import numpy as np

from .collapse import cluster_choice, incidence, member_scores
from .topology import EdgeCensus, signed_areas


class CutContext:
    """What every cut of one set of records shares (built once per run).

    Parameters
    ----------
    xy : (n, 2) float
        Slice positions (the geometry that must stay valid).
    lifted : (n, 3) float
        Lifted positions (for the representatives).
    triangles : (t, 3) int
    collapses : (c, 2) int
    quadrics : (n, 10) float
    tol : float
        Signed areas below ``-tol`` count as folded.
    forced : (n,) bool, optional
        Vertices that stand for their cluster when they are its root (outline
        vertices, when the outline is simplified).
    groups : (n,) int
        Plane of each vertex.
    outline : (b,) int64, optional
        Sorted keys ``a * n + b`` of the original outline's directed edges;
        given when the outline may change, so new outline edges are checked
        for crossings.
    vertex_triangles : (indptr, indices), optional
        Each vertex's triangles (CSR); computed when not given.
    """

    def __init__(self, xy, lifted, triangles, collapses, quadrics, tol, *, forced=None,
                 groups=None, outline=None, vertex_triangles=None):
        self.xy = np.asarray(xy, np.float64)
        self.lifted = lifted
        self.tri = np.asarray(triangles, np.int64).reshape(-1, 3)
        c = np.asarray(collapses, np.int64).reshape(-1, 2)
        self.c0, self.c1 = c[:, 0].copy(), c[:, 1].copy()
        self.quadrics = quadrics
        self.tol = float(tol)
        self.forced = forced
        self.n = len(self.xy)
        self.groups = np.zeros(self.n, np.int64) if groups is None else groups
        self.outline = outline
        if vertex_triangles is None:
            csr = incidence(self.tri, self.n).tocsr()
            vertex_triangles = (csr.indptr.astype(np.int64), csr.indices.astype(np.int64))
        self.vt_ptr, self.vt_idx = vertex_triangles
        # collapses into each vertex, in time order
        order = np.argsort(self.c0, kind="stable")
        self.into_idx = order
        self.into_ptr = np.zeros(self.n + 1, np.int64)
        np.cumsum(np.bincount(self.c0, minlength=self.n), out=self.into_ptr[1:])

    @property
    def n_collapses(self):
        return len(self.c0)


def _ranges(ptr, items):
    """Concatenated CSR rows of ``items``, and the row starts in the result."""
    lo = ptr[items]
    cnt = ptr[items + 1] - lo
    starts = np.cumsum(cnt) - cnt
    flat = np.repeat(lo - starts, cnt) + np.arange(int(cnt.sum()))
    return flat, starts, cnt


class Cut:
    """One clustering of the records and its repair (mutable working state).

    Attributes
    ----------
    active : (c,) bool
        The collapses applied.
    roots : (n,) int64
        Cluster root of each vertex.
    rep : (n,) int64
        ``rep[r]`` stands for the cluster rooted at ``r``.
    mapped : (t, 3) int64
        Triangles in root labels; ``alive`` marks those with three clusters.
    rounds : int
        Repair rounds so far.
    """

    def __init__(self, ctx: CutContext, active):
        self.ctx = ctx
        n, c = ctx.n, ctx.n_collapses
        self.active = np.array(active, bool).reshape(c)
        self.par = np.arange(n, dtype=np.int64)
        self.par[ctx.c1[self.active]] = ctx.c0[self.active]
        r = self.par
        while True:
            r2 = r[r]
            if np.array_equal(r2, r):
                break
            r = r2
        self.roots = r.copy()
        self.size = np.bincount(self.roots, minlength=n)
        self.rep = np.arange(n, dtype=np.int64)
        multi = np.flatnonzero(self.size[self.roots] > 1)
        cl, rp = cluster_choice(multi, self.roots, ctx.quadrics, ctx.lifted, forced=ctx.forced)
        self.rep[cl] = rp
        t = len(ctx.tri)
        self.mapped = np.empty((t, 3), np.int64)
        self.alive = np.zeros(t, bool)
        self.area = np.zeros(t)
        self.bad = np.zeros(t, bool)
        self._vmark = np.zeros(n, bool)
        self._tmark = np.zeros(t, bool)
        self._loc = np.zeros(n, np.int64)
        self.moved = np.zeros(n, bool)       # clusters already given another representative
        self.rounds = 0
        self.placed = 0
        self.unfixable = 0
        self._update(np.arange(t))

    # ------------------------------------------------------------ bookkeeping
    @property
    def n_triangles(self) -> int:
        return int(np.count_nonzero(self.alive))

    def triangles(self):
        """(t', 3) int64: surviving triangles at their representatives (original ids)."""
        return self.rep[self.mapped[self.alive]]

    def _update(self, tris):
        """Recompute labels, survival, areas and folds of these triangles."""
        ctx = self.ctx
        m = self.roots[ctx.tri[tris]]
        self.mapped[tris] = m
        alive = (m[:, 0] != m[:, 1]) & (m[:, 1] != m[:, 2]) & (m[:, 0] != m[:, 2])
        self.alive[tris] = alive
        area = signed_areas(ctx.xy, self.rep[m])
        self.area[tris] = area
        # folded, or new and degenerate (zero-area pairs of opposite orientation
        # appear where collinear vertices collapse onto each other)
        new = (self.size[m] > 1).any(axis=1)
        self.bad[tris] = alive & ((area < -ctx.tol) | (new & (area <= ctx.tol)))

    def _unique(self, items):
        """Sorted distinct vertex ids (a scratch mask instead of a sort)."""
        self._vmark[items] = True
        out = np.flatnonzero(self._vmark)
        self._vmark[out] = False
        return out

    def _members(self, cluster_roots):
        self._vmark[cluster_roots] = True
        out = np.flatnonzero(self._vmark[self.roots])
        self._vmark[cluster_roots] = False
        return out

    def _recluster(self, members):
        """Re-derive roots, sizes and representatives of these whole clusters,
        then of their triangles; returns the triangles touched."""
        ctx = self.ctx
        loc = self._loc
        loc[members] = np.arange(len(members))
        lp = loc[self.par[members]]          # local parent (clusters are closed)
        while True:
            lp2 = lp[lp]
            if np.array_equal(lp2, lp):
                break
            lp = lp2
        self.roots[members] = members[lp]
        cnt = np.bincount(lp, minlength=len(members))
        self.size[members] = cnt
        self.rep[members] = members
        self.moved[members] = False
        multi = members[cnt[lp] > 1]
        cl, rp = cluster_choice(multi, self.roots, ctx.quadrics, ctx.lifted, forced=ctx.forced)
        self.rep[cl] = rp
        flat, _, _ = _ranges(ctx.vt_ptr, members)
        tris = ctx.vt_idx[flat]
        self._tmark[tris] = True
        tris = np.flatnonzero(self._tmark)
        self._tmark[tris] = False
        self._update(tris)
        return tris

    # ----------------------------------------------------------------- editing
    def undo(self, bad_triangles):
        """Fix the clusters at the corners of these triangles: give a cluster another
        of its members when one keeps all its triangles counter-clockwise, else
        undo the latest collapse into it. Returns the triangles whose state changed."""
        ctx = self.ctx
        corners = self.mapped[bad_triangles].ravel()
        cand = self._unique(corners[self.size[corners] > 1])
        if len(cand) == 0:
            return np.zeros(0, np.int64)
        placed, tried, touched = self._replace(cand)
        self.rounds += 1
        drop = np.zeros(ctx.n, bool)
        drop[cand] = True
        drop[placed] = False
        drop[tried] = False
        if len(placed) == 0 and not drop.any():
            drop[tried] = True              # nothing moved: undo rather than stall
        cand = np.flatnonzero(drop)
        if len(cand) == 0:
            return touched
        flat, starts, cnt = _ranges(ctx.into_ptr, cand)
        j = ctx.into_idx[flat]
        val = np.where(self.active[j], j, -1)
        latest = np.maximum.reduceat(val, starts[cnt > 0]) if len(val) else val
        latest = latest[latest >= 0]
        self.active[latest] = False
        self.par[ctx.c1[latest]] = ctx.c1[latest]
        more = self._recluster(self._members(cand))
        return np.union1d(touched, more) if len(touched) else more

    def _replace(self, cand):
        """Another representative for clusters not tried before: the member with the
        smallest cluster-quadric error (then nearest the centroid) that leaves all the
        cluster's triangles counter-clockwise.

        Returns
        -------
        placed : roots given a new representative
        tried : roots tried this round whose representative stays (it is valid:
            the fold is another corner's doing)
        touched : triangles whose state changed
        """
        ctx = self.ctx
        z = np.zeros(0, np.int64)
        ok = ~self.moved[cand]
        if ctx.forced is not None:
            ok &= ~ctx.forced[cand]
        cand = cand[ok]
        if len(cand) == 0:
            return z, z, z
        self.moved[cand] = True
        ms, r, starts, err, dist2 = member_scores(self._members(cand), self.roots,
                                                  ctx.quadrics, ctx.lifted)
        m = len(ms)
        g_of = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, m]))
        gid = np.full(ctx.n, -1, np.int64)
        gid[r[starts]] = np.arange(len(starts))
        # the clusters' triangles, and which corner is the cluster
        flat, _, _ = _ranges(ctx.vt_ptr, ms)
        tris = ctx.vt_idx[flat]
        self._tmark[tris] = True
        tris = np.flatnonzero(self._tmark)
        self._tmark[tris] = False
        tris = tris[self.alive[tris]]
        mt = self.mapped[tris]
        ft, fc, fg = [], [], []
        for k in range(3):
            g = gid[mt[:, k]]
            sel = g >= 0
            ft.append(tris[sel])
            fc.append(np.full(int(sel.sum()), k))
            fg.append(g[sel])
        ft, fc, fg = np.concatenate(ft), np.concatenate(fc), np.concatenate(fg)
        o = np.argsort(fg, kind="stable")
        ft, fc, fg = ft[o], fc[o], fg[o]
        nf = np.bincount(fg, minlength=len(starts))
        f0 = np.cumsum(nf) - nf
        # every member against every triangle of its cluster
        per = nf[g_of]
        pm = np.repeat(np.arange(m), per)
        pf = np.repeat(f0[g_of], per) + np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per,
                                                                             per)
        corner = self.rep[self.mapped[ft[pf]]]
        corner[np.arange(len(pf)), fc[pf]] = ms[pm]
        area = signed_areas(ctx.xy, corner)
        mstart = np.cumsum(per) - per
        valid = np.minimum.reduceat(area, mstart) > ctx.tol if len(area) else np.zeros(m, bool)
        # best valid member per cluster
        o = np.lexsort((dist2, err, ~valid, g_of))
        first = o[np.r_[True, g_of[o][1:] != g_of[o][:-1]]]
        first = first[valid[first]]
        cl = r[first]
        new = ms[first]
        change = new != self.rep[cl]
        placed = cl[change]
        self.rep[placed] = new[change]
        self.placed += len(placed)
        tried = cl[~change]
        touched = ft[np.isin(fg, gid[placed])] if len(placed) else z
        if len(touched):
            self._tmark[touched] = True
            touched = np.flatnonzero(self._tmark)
            self._tmark[touched] = False
            self._update(touched)
        return placed, tried, touched

    def extend(self, prefix):
        """Apply every record before ``prefix`` (those undone included): the state a
        fresh cut of that prefix starts from. Returns the triangles touched (the
        only ones that can be bad, if the state before was repaired)."""
        ctx = self.ctx
        j = np.flatnonzero(~self.active[:int(prefix)])
        if len(j) == 0:
            return np.zeros(0, np.int64)
        touched = self._unique(np.concatenate([self.roots[ctx.c0[j]], self.roots[ctx.c1[j]]]))
        self.active[j] = True
        self.par[ctx.c1[j]] = ctx.c0[j]
        return self._recluster(self._members(touched))

    def repair(self, candidates=None, *, check=True):
        """Undo collapses until no triangle is folded and the checks pass.

        Parameters
        ----------
        candidates : (k,) int, optional
            Triangles that may be bad (default: all).
        check : bool
            Run the whole-level checks (:meth:`problems`) when no fold is left.
        """
        bad = np.flatnonzero(self.bad) if candidates is None else \
            np.asarray(candidates, np.int64)[self.bad[candidates]]
        while True:
            while len(bad):
                touched = self.undo(bad)
                if len(touched) == 0:        # only original triangles: nothing to undo
                    self.unfixable += len(bad)
                    self.bad[bad] = False
                    break
                bad = touched[self.bad[touched]]
            if not check:
                return self
            extra = self.problems()
            if len(extra) == 0:
                return self
            self.bad[extra] = True
            bad = extra
            if not self.undo_possible(bad):         # nothing left to undo there: stop
                self.unfixable += len(bad)
                self.bad[bad] = False
                return self

    def undo_possible(self, triangles):
        """Whether any corner of these triangles is a cluster with a collapse to undo."""
        corners = self.mapped[triangles].ravel()
        return bool((self.size[corners] > 1).any())

    # ------------------------------------------------------------------ checks
    def problems(self):
        """Triangles of edges in more than two triangles or twice in one direction,
        and (when the outline may change) next to new outline edges that cross
        the outline. Empty when the level is valid."""
        ctx = self.ctx
        idx = np.flatnonzero(self.alive)
        census = EdgeCensus(self.mapped[idx], ctx.n)
        bad = census.bad_triangles
        if ctx.outline is not None and len(census.boundary):
            from .outline import new_edge_crossings
            b = census.boundary                            # (e, 2) root labels
            crossing = new_edge_crossings(ctx.xy, self.rep[b], b[:, 0] * ctx.n + b[:, 1],
                                          ctx.outline, ctx.groups[b[:, 0]])
            if len(crossing):
                bad = np.union1d(bad, census.triangles_of(b[crossing]))
        # only changed triangles can be repaired (and only they can be the problem)
        bad = bad[(self.size[self.mapped[idx[bad]]] > 1).any(axis=1)]
        return idx[bad]
