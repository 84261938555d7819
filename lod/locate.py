"""Point location in triangle meshes, vectorised, many planes at once.

Used to measure a decimated slice against the original: every original vertex
is located in the decimated triangles of its own plane and the decimated
scalar is interpolated there. A uniform grid of buckets keyed by (plane, cell)
replaces a per-point search: triangles are scattered into the cells their
bounding boxes overlap, points look up their cell, and barycentric
coordinates decide among the candidates.
"""

from __future__ import annotations

import numpy as np

from slicer.constants import LOD_LOCATE_TOL

from slicer.errors import LodError

#: Candidate (point, triangle) pairs tested at once; bounds working memory.
_CHUNK = 2_000_000


def barycentric(p, a, b, c):
    """(n, 3) float64: barycentric coordinates of ``p`` in triangles ``(a, b, c)``.

    Rows of zero-area triangles are NaN.
    """
    ab = b - a
    ac = c - a
    ap = p - a
    det = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (ap[:, 0] * ac[:, 1] - ap[:, 1] * ac[:, 0]) / det
        v = (ab[:, 0] * ap[:, 1] - ab[:, 1] * ap[:, 0]) / det
    out = np.column_stack([1.0 - u - v, u, v])
    out[det == 0] = np.nan
    return out


def locate(points, point_groups, vertices, triangles, triangle_groups, *,
           tol=LOD_LOCATE_TOL):
    """The triangle of the same group containing each point.

    Parameters
    ----------
    points : (n, 2) float
    point_groups : (n,) int
        Group (plane) of each point; a point is only searched among the
        triangles of its own group.
    vertices : (v, 2) float
    triangles : (t, 3) int
    triangle_groups : (t,) int
    tol : float
        Barycentric tolerance: a point counts as inside when every
        coordinate is at least ``-tol``. When several triangles contain a point
        (it lies on a shared edge or vertex) the one it is deepest inside wins.

    Returns
    -------
    tri : (n,) int64
        Containing triangle, -1 where none does.
    bary : (n, 3) float64
        Barycentric coordinates in it (NaN where ``tri == -1``).
    """
    p = np.asarray(points, np.float64).reshape(-1, 2)
    pg = np.asarray(point_groups, np.int64).reshape(-1)
    V = np.asarray(vertices, np.float64).reshape(-1, 2)
    T = np.asarray(triangles, np.int64).reshape(-1, 3)
    tg = np.asarray(triangle_groups, np.int64).reshape(-1)
    if len(pg) != len(p) or len(tg) != len(T):
        raise LodError("locate: one group per point and per triangle is required")
    n = len(p)
    tri = np.full(n, -1, np.int64)
    bary = np.full((n, 3), np.nan)
    if n == 0 or len(T) == 0:
        return tri, bary

    corners = V[T]                                        # (t, 3, 2)
    lo = corners.min(axis=1)
    hi = corners.max(axis=1)
    origin = np.minimum(lo.min(axis=0), p.min(axis=0))
    size = hi - lo
    # cells about the size of an average triangle's box
    h = float(np.sqrt(np.mean(size[:, 0] * size[:, 1]) + 1e-300))
    span = float(max(np.ptp(np.concatenate([lo, hi, p]), axis=0).max(), 1e-300))
    h = max(h, span / 4096.0)
    pad = tol * max(span, 1e-300)
    i0 = np.floor((lo - pad - origin) / h).astype(np.int64)
    i1 = np.floor((hi + pad - origin) / h).astype(np.int64)
    ncell = int(max(i1.max(), np.floor((p - origin) / h).max())) + 2
    w = i1[:, 0] - i0[:, 0] + 1
    cnt = w * (i1[:, 1] - i0[:, 1] + 1)
    tid = np.repeat(np.arange(len(T)), cnt)
    o = np.arange(len(tid)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    cx = i0[tid, 0] + o % w[tid]
    cy = i0[tid, 1] + o // w[tid]
    key = (tg[tid] * ncell + cx) * ncell + cy
    order = np.argsort(key, kind="stable")
    key = key[order]
    tid = tid[order]

    q = np.floor((p - origin) / h).astype(np.int64)
    pkey = (pg * ncell + q[:, 0]) * ncell + q[:, 1]
    start = np.searchsorted(key, pkey, side="left")
    count = np.searchsorted(key, pkey, side="right") - start
    best = np.full(n, -np.inf)
    # chunk the (point, candidate) pairs
    csum = np.cumsum(count)
    begin = 0
    while begin < n:
        base = csum[begin - 1] if begin else 0
        end = int(np.searchsorted(csum, base + _CHUNK, side="right"))
        end = min(max(end, begin + 1), n)
        pts = np.arange(begin, end)
        c = count[pts]
        pid = np.repeat(pts, c)
        j = np.arange(len(pid)) - np.repeat(np.cumsum(c) - c, c)
        cand = tid[start[pid] + j]
        t3 = T[cand]
        lam = barycentric(p[pid], V[t3[:, 0]], V[t3[:, 1]], V[t3[:, 2]])
        score = np.nanmin(lam, axis=1) if len(lam) else np.zeros(0)
        score = np.where(np.isnan(score), -np.inf, score)
        ok = score >= -tol
        pid, cand, lam, score = pid[ok], cand[ok], lam[ok], score[ok]
        # deepest candidate per point
        o = np.lexsort((-score, pid))
        first = np.ones(len(o), bool)
        first[1:] = pid[o][1:] != pid[o][:-1]
        sel = o[first]
        better = score[sel] > best[pid[sel]]
        sel = sel[better]
        best[pid[sel]] = score[sel]
        tri[pid[sel]] = cand[sel]
        bary[pid[sel]] = lam[sel]
        begin = end
    return tri, bary
