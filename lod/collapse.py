"""Collapse records: clusters, representatives, and undoing fold-overs.

fast-simplification returns the history of its edge collapses,
``collapses[j] = (i0, i1)``: at step ``j`` vertex ``i1`` was merged into
``i0``. Every vertex is merged away at most once and only while alive, so the
records form a forest (``i1``'s parent is ``i0``) whose edge times increase
towards the roots. Any subset of the records (a prefix for a coarser or finer
level, minus the collapses undone by :func:`repair_foldovers`) defines a vertex
clustering; mapping each triangle's corners to their cluster and dropping the
triangles with a repeated cluster reproduces fast-simplification's
connectivity exactly (checked in ``tests/test_lod_collapse.py``).

fast-simplification also *moves* the surviving vertex of each collapse to the
quadric-optimal point (or to the edge midpoint when the quadric is singular,
as it is for a flat or linear patch), which would leave the cross-section
and invent scalars. We keep its connectivity and place every cluster at one of
its own original vertices instead (the member with the smallest cluster
quadric error, the "subset placement" of Garland and Heckbert; near-ties go
to the member nearest the cluster's centroid), so every
remaining vertex is an original slice vertex with its exact scalar, mesh edge
and weight.
"""

from __future__ import annotations

import numpy as np

from slicer.constants import LOD_QUADRIC_TIE

from .topology import signed_areas


def collapse_parents(n, collapses, active=None):
    """(n,) int64: parent of each vertex in the collapse forest (itself for roots).

    Parameters
    ----------
    n : int
        Number of vertices.
    collapses : (c, 2) int
        ``(i0, i1)``: ``i1`` merged into ``i0``.
    active : (c,) bool, optional
        Which records apply (default all).
    """
    par = np.arange(n, dtype=np.int64)
    c = np.asarray(collapses, np.int64).reshape(-1, 2)
    if active is not None:
        c = c[np.asarray(active, bool)]
    par[c[:, 1]] = c[:, 0]
    return par


def cluster_roots(n, collapses, active=None):
    """(n,) int64: the root (surviving label) of each vertex's cluster.

    Pointer jumping: ``O(n log depth)``.
    """
    r = collapse_parents(n, collapses, active)
    while True:
        r2 = r[r]
        if np.array_equal(r2, r):
            return r
        r = r2


def death_times(n, collapses, triangles):
    """Number of collapse records after which each triangle has disappeared.

    A triangle is deleted by the first collapse that merges two of its
    corners, so with the first ``m`` records applied it survives iff
    ``m < death``; ``death == len(collapses) + 1`` for triangles that survive
    them all. Computed for all prefixes at once with lowest common ancestors
    in the collapse forest (binary lifting).

    Parameters
    ----------
    n : int
    collapses : (c, 2) int
    triangles : (t, 3) int

    Returns
    -------
    (t,) int64
    """
    c = np.asarray(collapses, np.int64).reshape(-1, 2)
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    never = len(c) + 1
    if len(c) == 0 or len(tri) == 0:
        return np.full(len(tri), never, np.int64)
    par = collapse_parents(n, c)
    etime = np.full(n, -1, np.int64)      # step at which a vertex merged into its parent
    etime[c[:, 1]] = np.arange(len(c))
    # depth (distance to the root) by pointer jumping; d[v] = length of v -> up[v]
    depth = (par != np.arange(n)).astype(np.int64)
    up = par
    while not np.array_equal(up[up], up):
        depth, up = depth + depth[up], up[up]
    table = [par]                         # table[k][v]: 2**k-th ancestor (roots loop)
    while (1 << len(table)) <= int(depth.max()):
        table.append(table[-1][table[-1]])

    def ancestor(v, k):
        for j, t in enumerate(table):
            v = np.where((k >> j) & 1 == 1, t[v], v)
        return v

    def merge_time(a, b):
        """First prefix length at which a and b are in one cluster."""
        swap = depth[a] < depth[b]
        a, b = np.where(swap, b, a), np.where(swap, a, b)    # a is the deeper one
        diff = depth[a] - depth[b]
        a_child = ancestor(a, np.maximum(diff - 1, 0))        # a's ancestor one below b's depth
        a1 = np.where(diff > 0, par[a_child], a)              # a lifted to b's depth
        x, y = a1, b
        for t in reversed(table):
            tx, ty = t[x], t[y]
            move = tx != ty
            x, y = np.where(move, tx, x), np.where(move, ty, y)
        # b is an ancestor of a: a's chain reaches b's cluster at a_child's step
        on_path = a1 == b
        t_path = etime[a_child] + 1
        # otherwise the lca is par[x] == par[y]; both chains must have reached it
        met = (x != y) & (par[x] == par[y])
        t_lca = np.maximum(etime[x], etime[y]) + 1
        return np.where(on_path, t_path, np.where(met, t_lca, never))

    d = np.full(len(tri), never, np.int64)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        d = np.minimum(d, merge_time(tri[:, i], tri[:, j]))
    return d


def collapse_triangles(triangles, roots):
    """Triangles after clustering, in cluster labels, and which triangles survive.

    Parameters
    ----------
    triangles : (t, 3) int
    roots : (n,) int
        From :func:`cluster_roots`.

    Returns
    -------
    mapped : (t', 3) int64
        Corners replaced by their cluster roots; repeated-corner triangles dropped.
    keep : (t,) bool
        Which input triangles survive (in order).
    """
    m = roots[np.asarray(triangles, np.int64)]
    keep = (m[:, 0] != m[:, 1]) & (m[:, 1] != m[:, 2]) & (m[:, 0] != m[:, 2])
    return m[keep], keep


# ---------------------------------------------------------------- quadrics
_IU = np.triu_indices(4)
_OFF = np.where(_IU[0] == _IU[1], 1.0, 2.0)   # off-diagonal terms count twice


def vertex_quadrics(points, triangles):
    """(n, 10) float64: Garland-Heckbert plane quadric of each vertex.

    The sum over the vertex's triangles of ``p p^T`` with ``p = (n, -n . a)``
    the unit plane of the (lifted) triangle; upper triangle of the 4x4
    matrix, row by row. Zero-area triangles contribute nothing.
    """
    P = np.asarray(points, np.float64)
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    n = len(P)
    a, b, c = P[tri[:, 0]], P[tri[:, 1]], P[tri[:, 2]]
    nrm = np.cross(b - a, c - a)
    ln = np.linalg.norm(nrm, axis=1)
    ok = ln > 0
    nrm = np.where(ok[:, None], nrm / np.where(ok, ln, 1.0)[:, None], 0.0)
    pl = np.column_stack([nrm, -(nrm * a).sum(axis=1)])
    q = pl[:, _IU[0]] * pl[:, _IU[1]]                      # (t, 10)
    out = np.empty((n, 10))
    idx = tri.ravel()
    for k in range(10):
        out[:, k] = np.bincount(idx, weights=np.repeat(q[:, k], 3), minlength=n)
    return out


def quadric_error(q, points):
    """(n,) float64: ``v^T Q v`` for homogeneous ``v = (x, y, z, 1)``."""
    v = np.column_stack([points, np.ones(len(points))])
    t = (v[:, _IU[0]] * v[:, _IU[1]]) * _OFF * q
    # column by column, so a row's value does not depend on the array's size
    # (a sum over axis 1 may vectorise differently): the representatives of a
    # sub-problem must be those of the whole stack
    e = t[:, 0].copy()
    for k in range(1, 10):
        e += t[:, k]
    return e


def representatives(roots, quadrics, points, *, tie=LOD_QUADRIC_TIE):
    """The original vertex that stands for each cluster.

    The member with the smallest error of the summed cluster quadric; members
    within ``tie`` of that smallest error count as equal (on a linear patch
    every member has error 0 up to round-off), and among them the one nearest
    the cluster's centroid wins: a central vertex is the least likely to
    fold a neighbouring triangle over.

    Returns
    -------
    (n,) int64
        ``rep[v]`` is the vertex standing for ``v``'s cluster.
    """
    n = len(roots)
    if n == 0:
        return np.zeros(0, np.int64)
    qc = np.empty_like(quadrics)
    for k in range(10):
        qc[:, k] = np.bincount(roots, weights=quadrics[:, k], minlength=n)
    err = quadric_error(qc[roots], points)
    size = np.bincount(roots, minlength=n)
    cx = np.bincount(roots, weights=points[:, 0], minlength=n) / np.maximum(size, 1)
    cy = np.bincount(roots, weights=points[:, 1], minlength=n) / np.maximum(size, 1)
    # members grouped by cluster (stable: the root's own index order inside)
    order = np.argsort(roots, kind="stable")
    r = roots[order]
    starts = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
    emin = np.minimum.reduceat(err[order], starts)
    grp = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, n]))
    dx = points[order, 0] - cx[r]
    dy = points[order, 1] - cy[r]
    # score: near-optimal members first, then distance to the centroid (< 2 in
    # lifted units), the root winning exact ties
    score = np.where(err[order] > emin[grp] + tie, 10.0, 0.0) + (dx * dx + dy * dy)
    smin = np.minimum.reduceat(score, starts)
    hit = score == smin[grp]
    hit_root = hit & (order == r)
    # first hit per group, preferring the root when it is a hit
    pos = np.where(hit, np.arange(n), n)
    first_hit = np.minimum.reduceat(pos, starts)
    root_pos = np.minimum.reduceat(np.where(hit_root, np.arange(n), n), starts)
    choice = np.where(root_pos < n, root_pos, first_hit)
    best = np.empty(n, np.int64)
    best[r[starts]] = order[choice]
    return best[roots]


def clustered(xy, points, triangles, collapses, active, quadrics):
    """Roots, representatives and surviving triangles of one clustering.

    Returns
    -------
    roots : (n,) int64
    rep : (n,) int64
        Representative of each vertex's cluster (:func:`representatives`).
    mapped : (t', 3) int64
        Surviving triangles in root labels.
    keep : (t,) bool
    areas : (t',) float64
        Signed areas of the surviving triangles at the representatives.
    """
    roots = cluster_roots(len(xy), collapses, active)
    mapped, keep = collapse_triangles(triangles, roots)
    rep = representatives(roots, quadrics, points)
    return roots, rep, mapped, keep, signed_areas(xy, rep[mapped])


def repair_foldovers(xy, points, triangles, collapses, active, quadrics, *, tol,
                     groups=None, max_rounds=100_000):
    """Undo collapses until no decimated triangle is folded over.

    With every cluster placed at an original vertex, a triangle may turn
    clockwise (fast-simplification checked flips at the positions it chose,
    not at ours). Each round undoes, for every cluster at a corner of a
    folded (or new and degenerate) triangle, the latest collapse into it, and
    re-clusters. Undoing
    all collapses gives back the input, which has no fold-over, so this ends.
    With every triangle counter-clockwise and the outline untouched, the
    triangles cover the cross-section exactly once (the degree of the map is
    fixed by the outline), so the slice keeps its area and its shape.

    Parameters
    ----------
    xy : (n, 2) float
        Slice positions (the geometry that must stay valid).
    points : (n, 3) float
        Lifted positions (for the representatives).
    triangles : (t, 3) int
    collapses : (c, 2) int
    active : (c,) bool
        Records to apply; a repaired copy is returned.
    quadrics : (n, 10) float
    tol : float
        Signed areas below ``-tol`` count as folded.
    groups : (n,) int, optional
        Independent groups of vertices (the planes of a stack); rounds after
        the first only revisit the groups that still have folds.

    Returns
    -------
    active : (c,) bool
    rounds : int
    result : tuple
        :func:`clustered` of the repaired records (checked on the whole input).
    """
    active = np.array(active, bool)
    c = np.asarray(collapses, np.int64).reshape(-1, 2)
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    n = len(xy)
    groups = np.zeros(n, np.int64) if groups is None else np.asarray(groups, np.int64)

    def folds(roots, mapped, areas):
        # folded, or new and degenerate (zero-area pairs of opposite orientation
        # appear where collinear vertices collapse onto each other)
        size = np.bincount(roots, minlength=len(roots))
        new_tri = (size[mapped] > 1).any(axis=1)
        return (areas < -tol) | (new_tri & (areas <= tol))

    def undo(roots, mapped, bad, sub_c, sub_idx):
        is_bad = np.zeros(len(roots), bool)
        is_bad[mapped[bad].ravel()] = True
        cand = np.flatnonzero(active[sub_idx] & is_bad[roots[sub_c[:, 0]]])
        cr = roots[sub_c[cand, 0]]
        o = np.lexsort((-cand, cr))                 # latest first within each cluster
        first = np.ones(len(o), bool)
        first[1:] = cr[o][1:] != cr[o][:-1]
        active[sub_idx[cand[o][first]]] = False

    rounds = 0
    all_c = np.arange(len(c))
    while rounds < max_rounds:
        result = clustered(xy, points, tri, c, active, quadrics)   # the whole stack
        roots, rep, mapped, keep, areas = result
        bad = folds(roots, mapped, areas)
        if not bad.any():
            return active, rounds, result
        rounds += 1
        undo(roots, mapped, bad, c, all_c)
        # then only the groups that had folds, until they are clean
        bad_groups = np.unique(groups[mapped[bad, 0]])
        while rounds < max_rounds:
            vsel = np.flatnonzero(np.isin(groups, bad_groups))
            loc = np.full(n, -1, np.int64)
            loc[vsel] = np.arange(len(vsel))
            sub_tri = loc[tri[np.isin(groups[tri[:, 0]], bad_groups)]]
            csel = np.flatnonzero(np.isin(groups[c[:, 0]], bad_groups))
            sub_c = loc[c[csel]]
            r, _, mp, _, ar = clustered(xy[vsel], points[vsel], sub_tri, sub_c, active[csel],
                                        quadrics[vsel])
            b = folds(r, mp, ar)
            if not b.any():
                break
            rounds += 1
            undo(r, mp, b, sub_c, csel)
            bad_groups = np.unique(groups[vsel[mp[b, 0]]])
    raise RuntimeError("fold-over repair did not converge")  # pragma: no cover
