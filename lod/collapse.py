"""Collapse records: clusters, representatives, and undoing fold-overs.

fast-simplification returns the history of its edge collapses,
``collapses[j] = (i0, i1)``: at step ``j`` vertex ``i1`` was merged into
``i0``. Every vertex is merged away at most once and only while alive, so the
records form a forest (``i1``'s parent is ``i0``) whose edge times increase
towards the roots. Any subset of the records (a prefix for a coarser or finer
level, minus the collapses undone by :func:`repair_foldovers`) defines a vertex
clustering; mapping each triangle's corners to their cluster and dropping the
triangles with a repeated cluster reproduces fast-simplification's
connectivity exactly (checked in ``tests/lod/test_levels.py``).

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
import scipy.sparse as sp

from slicer.constants import LOD_QUADRIC_TIE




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

    # every edge of every triangle; most never merge (different final clusters) or
    # merge by a collapse of the edge itself, which needs no common ancestor
    x = tri.T.ravel()
    y = tri[:, [1, 2, 0]].T.ravel()
    m = np.full(len(x), never, np.int64)
    direct = par[y] == x
    m[direct] = etime[y[direct]] + 1
    rev = par[x] == y
    m[rev] = etime[x[rev]] + 1
    rest = np.flatnonzero(~direct & ~rev & (up[x] == up[y]))
    if len(rest):
        m[rest] = merge_time(x[rest], y[rest])
    return m.reshape(3, -1).min(axis=0)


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


def incidence(triangles, n):
    """Vertex-triangle incidence: ``(n, t)`` sparse, one column of three ones per triangle.

    ``incidence(...) @ values`` sums per-triangle values at their corners;
    ``.tocsr()`` lists each vertex's triangles (``indptr``, ``indices``).
    """
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    t = len(tri)
    return sp.csc_matrix((np.ones(3 * t), tri.ravel(), np.arange(0, 3 * t + 1, 3)),
                         shape=(int(n), t))


# ---------------------------------------------------------------- quadrics
_IU = np.triu_indices(4)
_OFF = np.where(_IU[0] == _IU[1], 1.0, 2.0)   # off-diagonal terms count twice


def vertex_quadrics(points, triangles, incidence_matrix=None, *, chunk=1 << 16):
    """(n, 10) float64: Garland-Heckbert plane quadric of each vertex.

    The sum over the vertex's triangles of ``p p^T`` with ``p = (n, -n . a)``
    the unit plane of the (lifted) triangle; upper triangle of the 4x4
    matrix, row by row. Zero-area triangles contribute nothing. Computed
    ``chunk`` triangles at a time, so the temporaries stay in cache.
    """
    P = np.asarray(points, np.float64)
    tri = np.asarray(triangles, np.int64).reshape(-1, 3)
    m = incidence(tri, len(P)) if incidence_matrix is None else incidence_matrix
    out = np.zeros((len(P), 10))
    for i0 in range(0, len(tri), chunk):
        i1 = min(i0 + chunk, len(tri))
        out += m[:, i0:i1] @ _plane_quadrics(P, tri[i0:i1])
    return out


def _plane_quadrics(P, tri):
    """(t, 10) float64: the plane quadric of each triangle."""
    c = P[tri]                                            # (t, 3 corners, 3)
    ax, ay, az = c[:, 0, 0], c[:, 0, 1], c[:, 0, 2]
    ux, uy, uz = c[:, 1, 0] - ax, c[:, 1, 1] - ay, c[:, 1, 2] - az
    vx, vy, vz = c[:, 2, 0] - ax, c[:, 2, 1] - ay, c[:, 2, 2] - az
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    inv = np.divide(1.0, ln, out=np.zeros_like(ln), where=ln > 0)
    nx *= inv
    ny *= inv
    nz *= inv
    plane = (nx, ny, nz, -(nx * ax + ny * ay + nz * az))
    q = np.empty((len(tri), 10))
    for k, (i, j) in enumerate(zip(*_IU)):
        np.multiply(plane[i], plane[j], out=q[:, k])
    return q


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


def cluster_choice(members, roots, quadrics, points, *, tie=LOD_QUADRIC_TIE, forced=None):
    """The original vertex that stands for each cluster among ``members``.

    The member with the smallest error of the summed cluster quadric; members
    within ``tie`` of that smallest error count as equal (on a linear patch
    every member has error 0 up to round-off), and among them the one nearest
    the cluster's centroid wins (a central vertex is the least likely to fold
    a neighbouring triangle over), the root winning exact ties. A cluster
    whose root is ``forced`` is represented by its root (a kept outline
    vertex standing for the outline vertices merged into it).

    Parameters
    ----------
    members : (m,) int
        Whole clusters' vertices, ascending; the result depends only on each
        cluster's own members, so a sub-problem agrees with the whole stack.
    roots : (n,) int
        Cluster root of every vertex.
    quadrics : (n, 10) float
    points : (n, 3) float
        Lifted positions.
    forced : (n,) bool, optional

    Returns
    -------
    cluster : (g,) int64
        The roots of the clusters.
    rep : (g,) int64
        Their representatives.
    """
    ms, r, starts, err, dist2 = member_scores(members, roots, quadrics, points)
    m = len(ms)
    if m == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    grp = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, m]))
    emin = np.minimum.reduceat(err, starts)
    # near-optimal members first, then distance to the centroid (< 2 in lifted units)
    score = np.where(err > emin[grp] + tie, 10.0, 0.0) + dist2
    hit = score == np.minimum.reduceat(score, starts)[grp]
    pos = np.arange(m)
    is_root = ms == r
    first_hit = np.minimum.reduceat(np.where(hit, pos, m), starts)
    root_hit = np.minimum.reduceat(np.where(hit & is_root, pos, m), starts)
    choice = np.where(root_hit < m, root_hit, first_hit)
    cluster = r[starts]
    if forced is not None:
        root_pos = np.minimum.reduceat(np.where(is_root, pos, m), starts)
        choice = np.where(np.asarray(forced, bool)[cluster] & (root_pos < m), root_pos, choice)
    return cluster, ms[choice]


def member_scores(members, roots, quadrics, points):
    """Members grouped by cluster, with their cluster-quadric error and centroid distance.

    Returns
    -------
    ms : (m,) int64
        The members, by cluster root, ascending inside.
    r : (m,) int64
        Their roots.
    starts : (g,) int64
        Where each cluster starts in ``ms``.
    err : (m,) float64
        ``v^T Q v`` of the summed cluster quadric at each member.
    dist2 : (m,) float64
        Squared xy distance (lifted units) to the cluster's centroid.
    """
    members = np.asarray(members, np.int64)
    n_all = np.int64(max(len(roots), 1))
    key = np.sort(roots[members] * n_all + members)
    r, ms = key // n_all, key % n_all
    m = len(ms)
    if m == 0:
        z = np.zeros(0, np.int64)
        return z, z, z, np.zeros(0), np.zeros(0)
    starts = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
    size = np.diff(np.r_[starts, m])
    grp = np.repeat(np.arange(len(starts)), size)
    qc = np.add.reduceat(quadrics[ms], starts, axis=0)
    p = points[ms]
    err = quadric_error(qc[grp], p)
    cen = np.add.reduceat(p[:, :2], starts, axis=0) / size[:, None]
    dx = p[:, 0] - cen[grp, 0]
    dy = p[:, 1] - cen[grp, 1]
    return ms, r, starts, err, dx * dx + dy * dy


def representatives(roots, quadrics, points, *, tie=LOD_QUADRIC_TIE, forced=None):
    """(n,) int64: ``rep[v]``, the original vertex standing for ``v``'s cluster.

    :func:`cluster_choice` for every cluster (singletons stand for themselves).
    """
    roots = np.asarray(roots, np.int64)
    n = len(roots)
    best = np.arange(n, dtype=np.int64)
    if n == 0:
        return best
    size = np.bincount(roots, minlength=n)
    multi = np.flatnonzero(size[roots] > 1)
    cluster, rep = cluster_choice(multi, roots, quadrics, points, tie=tie, forced=forced)
    best[cluster] = rep
    return best[roots]
