"""Simplifying a slice's outline under a Hausdorff bound, and measuring it.

The outline of a slice (holes included) is pinned by default. Given a bound
``eps`` (a fraction of the plane spacing or of the image's pixel size,
:class:`OutlineBound`), every outline chain between two fixed vertices is
simplified by Douglas-Peucker, run for all chains of the stack at once. A
removed vertex collapses into the left end of its Douglas-Peucker segment;
the records are ordered so that a vertex goes only after its whole subtree,
and only when the largest deviation in that subtree is within the bound. Any
prefix of them, and any state fold-over repair leaves, then keeps every point
of the new outline within ``eps`` of the old one and back (checked exactly,
polygon to polygon, by :func:`polyline_hausdorff` in the tests). Method and
measurements: ``docs/lod.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slicer.errors import LodError

#: Candidate (segment, segment) pairs tested at once when checking crossings.
_CHUNK = 2_000_000
UNITS = ("spacing", "pixel")


@dataclass(frozen=True)
class OutlineBound:
    """How far a simplified outline may be from the original (Hausdorff distance).

    Attributes
    ----------
    value : float
        The bound, as a fraction of ``unit``.
    unit : {"spacing", "pixel"}
        ``spacing``: each plane's own spacing; ``pixel``: ``pixel_size``.
    pixel_size : float, optional
        View-space size of a pixel (:meth:`for_image` computes it).
    """

    value: float
    unit: str = "spacing"
    pixel_size: float | None = None

    def __post_init__(self):
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not np.isfinite(v) or v < 0:
            raise LodError(f"outline bound must be a finite number >= 0, got {v!r}")
        if self.unit not in UNITS:
            raise LodError(f"outline bound unit must be one of {', '.join(UNITS)}, "
                           f"got {self.unit!r}")
        if self.unit == "pixel":
            p = self.pixel_size
            if p is None or not np.isfinite(p) or p <= 0:
                raise LodError("an outline bound in pixels needs the pixel size "
                               "(OutlineBound.for_image(value, view, size))")

    @classmethod
    def for_image(cls, value, view, size):
        """A bound in pixels of an image of ``size = (width, height)`` seen by ``view``."""
        w, h = (int(size), int(size)) if np.isscalar(size) else (int(size[0]), int(size[1]))
        half_w, half_h = view.half_extent(w, h)
        return cls(float(value), "pixel", 2.0 * half_h / h)

    def absolute(self, plane_spacing):
        """(k,) float64: the bound in view-space units for each plane."""
        s = np.asarray(plane_spacing, np.float64)
        if self.unit == "pixel":
            return np.full(len(s), float(self.value) * float(self.pixel_size))
        return float(self.value) * s

    def describe(self) -> str:
        return f"{self.value:g} {'of the plane spacing' if self.unit == 'spacing' else 'pixel'}"


def resolve_outline(outline):
    """``None`` (pinned), an :class:`OutlineBound`, a number (fraction of the spacing)
    or ``(value, unit[, pixel_size])``."""
    if outline is None or isinstance(outline, OutlineBound):
        return outline
    if isinstance(outline, str) and outline.strip().lower() == "pinned":
        return None
    if isinstance(outline, (tuple, list)):
        return OutlineBound(*outline)
    return OutlineBound(outline)


# ------------------------------------------------------------------ chains
def _segment_distance(p, a, b):
    """(m,) distance of points ``p`` to segments ``a b`` (all (m, 2))."""
    ab = b - a
    ap = p - a
    den = np.einsum("ij,ij->i", ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.einsum("ij,ij->i", ap, ab) / den, 0.0, 1.0)
    t = np.where(den > 0, t, 0.0)
    d = ap - t[:, None] * ab
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def _double(nxt, steps):
    for _ in range(steps):
        nxt = nxt[nxt]
    return nxt


def outline_chains(xy, boundary, n):
    """Outline chains between fixed vertices, in order.

    Fixed: vertices with more than one outline edge in or out (pinched), and
    on each loop without one, its lowest-numbered vertex and the vertex
    farthest from it.

    Parameters
    ----------
    xy : (n, 2) float
    boundary : (b, 2) int
        Directed outline edges (interior on the left).
    n : int

    Returns
    -------
    seq : (s,) int64
        Vertex ids, chain after chain, each from its first fixed vertex to
        its last (fixed vertices appear in every chain they end).
    starts : (c + 1,) int64
        Chain ``i`` is ``seq[starts[i]:starts[i + 1]]``.
    fixed : (n,) bool
    """
    b = np.asarray(boundary, np.int64).reshape(-1, 2)
    outdeg = np.bincount(b[:, 0], minlength=n)
    indeg = np.bincount(b[:, 1], minlength=n)
    on = (outdeg > 0) | (indeg > 0)
    fixed = on & ((outdeg != 1) | (indeg != 1))
    succ = np.arange(n, dtype=np.int64)
    single = outdeg[b[:, 0]] == 1
    succ[b[single, 0]] = b[single, 1]
    steps = max(int(np.ceil(np.log2(max(len(b), 2)))) + 1, 1)
    # loops without a fixed vertex: label each by its smallest vertex
    nxt = np.where(fixed | ~on, np.arange(n), succ)
    free = on & ~fixed[_double(nxt, steps)]
    if free.any():
        lab = np.where(free, np.arange(n), n)
        s = succ.copy()
        for _ in range(steps):
            lab = np.minimum(lab, lab[s])
            s = s[s]
        v = np.flatnonzero(free)
        head = lab[v]
        size = np.bincount(head, minlength=n)
        fixed[head] = True
        d = np.hypot(*(xy[v] - xy[head]).T)
        far = np.full(n, -1.0)
        np.maximum.at(far, head, d)
        pick = v[(d == far[head]) & (size[head] > 3)]
        first = np.full(n, n, np.int64)
        np.minimum.at(first, head[np.isin(v, pick)], pick)
        fixed[first[first < n]] = True
        fixed[v[size[head] <= 3]] = True
    # chains: each outline edge leaving a fixed vertex starts one
    last_of = np.where(fixed[succ] | ~on | fixed, np.arange(n), succ)   # walk to the chain's end
    dist = np.where(fixed[succ] | ~on | fixed, 0, 1).astype(np.int64)
    nxt = last_of
    for _ in range(steps):
        dist = dist + dist[nxt]
        nxt = nxt[nxt]
    inner = np.flatnonzero(on & ~fixed)
    heads = b[fixed[b[:, 0]] & ~fixed[b[:, 1]]]             # (fixed, first inner)
    if len(inner) == 0 or len(heads) == 0:
        return np.zeros(0, np.int64), np.zeros(1, np.int64), fixed
    # order inner vertices by chain (its last inner vertex), then from the head on
    order = np.lexsort((-dist[inner], nxt[inner]))
    inner = inner[order]
    last = nxt[inner]
    brk = np.flatnonzero(np.r_[True, last[1:] != last[:-1]])
    m = np.diff(np.r_[brk, len(inner)])
    pred = np.zeros(n, np.int64)
    pred[b[:, 1]] = b[:, 0]
    start_v = pred[inner[brk]]
    end_v = succ[inner[brk + m - 1]]
    c = len(brk)
    starts = np.zeros(c + 1, np.int64)
    np.cumsum(m + 2, out=starts[1:])
    seq = np.empty(int(starts[-1]), np.int64)
    seq[starts[:-1]] = start_v
    seq[starts[1:] - 1] = end_v
    pos = np.repeat(starts[:-1] + 1 - brk, m) + np.arange(len(inner))
    seq[pos] = inner
    return seq, starts, fixed


def douglas_peucker(xy, seq, starts):
    """The Douglas-Peucker tree of every chain, computed for all chains at once.

    Returns
    -------
    split : (k,) int64
        Positions in ``seq`` of the vertices that split a segment.
    deviation : (k,) float64
        Their distance to the segment they split (its largest).
    parent : (k,) int64
        Index (in these arrays) of the split of the enclosing segment, -1 at
        the top.
    left : (k,) int64
        Position of the segment's first end (where the vertex collapses to).
    depth : (k,) int64
    """
    s = starts[:-1].copy()
    e = starts[1:] - 1
    par = np.full(len(s), -1, np.int64)
    out = []
    depth = 0
    while True:
        keep = e - s >= 2
        s, e, par = s[keep], e[keep], par[keep]
        if len(s) == 0:
            break
        cnt = e - s - 1
        off = np.cumsum(cnt) - cnt
        g = np.repeat(np.arange(len(s)), cnt)
        pos = np.repeat(s + 1 - off, cnt) + np.arange(int(cnt.sum()))
        v = seq[pos]
        d = _segment_distance(xy[v], xy[seq[s[g]]], xy[seq[e[g]]])
        dmax = np.maximum.reduceat(d, off)
        at = np.minimum.reduceat(np.where(d == dmax[g], pos, np.iinfo(np.int64).max), off)
        base = sum(len(o[0]) for o in out)
        out.append((at, dmax, par, s, np.full(len(s), depth)))
        ids = base + np.arange(len(s))
        s, e, par = np.r_[s, at], np.r_[at, e], np.r_[ids, ids]
        depth += 1
    if not out:
        z = np.zeros(0, np.int64)
        return z, np.zeros(0), z, z, z
    return tuple(np.concatenate(x) for x in zip(*out))


def outline_records(xy, boundary, vertex_plane, eps):
    """Outline collapses within per-plane bounds, in the order they may be applied.

    Parameters
    ----------
    xy : (n, 2) float
    boundary : (b, 2) int
        Directed outline edges of the planes to simplify.
    vertex_plane : (n,) int
    eps : (k,) float
        Bound per plane (view units).

    Returns
    -------
    records : (r, 2) int64
        ``(kept, removed)``: collapses of outline vertices into outline vertices.
    deviation : (r,) float64
        Largest distance of the original outline to the new outline edge once
        the record (and everything before it in its chain) is applied.
    """
    n = len(xy)
    seq, starts, _ = outline_chains(xy, boundary, n)
    split, dev, parent, left, depth = douglas_peucker(xy, seq, starts)
    if len(split) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    # a vertex may go once its whole subtree may: the subtree's largest deviation
    key = dev.copy()
    for dd in range(int(depth.max()), 0, -1):
        sel = np.flatnonzero(depth == dd)
        np.maximum.at(key, parent[sel], key[sel])
    v = seq[split]
    bound = np.asarray(eps, np.float64)[vertex_plane[v]]
    ok = key <= bound
    rel = np.where(bound > 0, key / np.where(bound > 0, bound, 1.0), 0.0)
    sel = np.flatnonzero(ok)
    order = sel[np.lexsort((-depth[sel], rel[sel]))]
    return np.column_stack([seq[left[order]], v[order]]), key[order]


# -------------------------------------------------------------- crossings
def _orient(a, b, c):
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def segment_crossings(xy, edges, groups, test):
    """Which of the ``test`` segments cross (or touch) another segment of their group.

    Segments sharing an end vertex are not compared; orientations within
    round-off of zero count as collinear (then only overlap counts).

    Parameters
    ----------
    xy : (n, 2) float
    edges : (e, 2) int
        Segments as vertex pairs.
    groups : (e,) int
    test : (e,) bool

    Returns
    -------
    (k,) int64
        Indices of the test segments that cross.
    """
    E = np.asarray(edges, np.int64).reshape(-1, 2)
    g = np.asarray(groups, np.int64)
    test = np.asarray(test, bool)
    if not test.any() or len(E) < 2:
        return np.zeros(0, np.int64)
    a, b = xy[E[:, 0]], xy[E[:, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    length = np.hypot(*(b - a).T)
    span = float(max(np.ptp(np.concatenate([lo, hi]), axis=0).max(), 1e-300))
    h = max(float(np.median(length[test])), span / 2048.0, 1e-300)
    tol = 64 * np.finfo(np.float64).eps * span * span
    origin = lo.min(axis=0)
    i0 = np.floor((lo - origin) / h).astype(np.int64)
    i1 = np.floor((hi - origin) / h).astype(np.int64)
    ncell = int(i1.max()) + 2
    w = i1[:, 0] - i0[:, 0] + 1
    cnt = w * (i1[:, 1] - i0[:, 1] + 1)
    sid = np.repeat(np.arange(len(E)), cnt)
    o = np.arange(len(sid)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    key = (g[sid] * ncell + i0[sid, 0] + o % w[sid]) * ncell + i0[sid, 1] + o // w[sid]
    order = np.argsort(key, kind="stable")
    key, sid = key[order], sid[order]
    first = np.searchsorted(key, key, side="left")
    last = np.searchsorted(key, key, side="right")
    mine = np.flatnonzero(test[sid])
    c = last[mine] - first[mine]
    hit = np.zeros(len(E), bool)
    off = 0
    while off < len(mine):
        end = off + max(1, int(np.searchsorted(np.cumsum(c[off:]), _CHUNK)))
        cc = c[off:end]
        i = np.repeat(sid[mine[off:end]], cc)
        j = sid[np.repeat(first[mine[off:end]], cc)
                + np.arange(int(cc.sum())) - np.repeat(np.cumsum(cc) - cc, cc)]
        share = (E[i, 0] == E[j, 0]) | (E[i, 0] == E[j, 1]) | (E[i, 1] == E[j, 0]) | \
            (E[i, 1] == E[j, 1])
        i, j = i[~share], j[~share]
        # orientations within round-off of zero are zero (collinear outline runs)
        d1, d2, d3, d4 = (np.where(np.abs(d) <= tol, 0.0, d) for d in (
            _orient(a[i], b[i], a[j]), _orient(a[i], b[i], b[j]),
            _orient(a[j], b[j], a[i]), _orient(a[j], b[j], b[i])))
        proper = (d1 * d2 < 0) & (d3 * d4 < 0)
        # touching: an end on the other segment (collinear and inside its box)
        box = (np.maximum(lo[i], lo[j]) <= np.minimum(hi[i], hi[j])).all(axis=1)
        touch = box & ((d1 == 0) | (d2 == 0) | (d3 == 0) | (d4 == 0))
        hit[i[proper | touch]] = True
        off = end
    return np.flatnonzero(hit & test)


def new_edge_crossings(xy, edges, keys, original_keys, groups):
    """The outline edges not in the original outline that cross the outline.

    Parameters
    ----------
    xy : (n, 2) float
    edges : (e, 2) int
        Outline edges (their ends' positions are ``xy[edges]``).
    keys : (e,) int64
        Their keys, comparable with ``original_keys`` (sorted).
    groups : (e,) int
        Plane of each edge.
    """
    k = np.asarray(original_keys, np.int64)
    pos = np.minimum(np.searchsorted(k, keys), max(len(k) - 1, 0))
    new = (k[pos] != keys) if len(k) else np.ones(len(keys), bool)
    return segment_crossings(xy, edges, groups, new)


# ------------------------------------------------------------ measurement
def _point_segment_distance(p, s):
    """(m, q) distances of points ``p`` (m, 2) to segments ``s`` (q, 2, 2)."""
    a = s[None, :, 0]
    ab = s[None, :, 1] - a
    ap = p[:, None, :] - a
    den = np.einsum("...i,...i->...", ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.einsum("...i,...i->...", ap, ab) / den, 0.0, 1.0)
    t = np.where(den > 0, t, 0.0)
    d = ap - t[..., None] * ab
    return np.sqrt(np.einsum("...i,...i->...", d, d))


def _segment_segment_distance(a0, a1, B):
    """(q,) distance of the segment ``a0 a1`` to each segment of ``B`` (q, 2, 2)."""
    A = np.array([[a0, a1]])
    d = np.minimum(_point_segment_distance(np.array([a0, a1]), B).min(axis=0),
                   _point_segment_distance(B.reshape(-1, 2), A).reshape(-1, 2).min(axis=1))
    p, q = B[:, 0], B[:, 1]
    o1 = _orient(np.broadcast_to(a0, p.shape), np.broadcast_to(a1, p.shape), p)
    o2 = _orient(np.broadcast_to(a0, p.shape), np.broadcast_to(a1, p.shape), q)
    o3 = _orient(p, q, np.broadcast_to(a0, p.shape))
    o4 = _orient(p, q, np.broadcast_to(a1, p.shape))
    return np.where((o1 * o2 < 0) & (o3 * o4 < 0), 0.0, d)


def directed_hausdorff(A, B):
    """Exact ``max over points x of A of dist(x, B)`` for two sets of segments.

    On a segment of ``A`` the distance to ``B`` is the lower envelope of the
    distances to ``B``'s vertices and to the lines of its segments (each
    counted where it is the segment's distance); each is convex along the
    segment, so a maximum lies at an end or where two of them are equal.
    Every such crossing is a candidate (a superset does no harm: the value at
    a candidate is the true distance), so the largest value over the
    candidates is exact. Only features of ``B`` within the segment's upper
    bound (the distance is 1-Lipschitz) can be nearest, so only they are paired.

    Parameters
    ----------
    A, B : (p, 2, 2), (q, 2, 2) float
        Segments ``(start, end)``.
    """
    A = np.asarray(A, np.float64).reshape(-1, 2, 2)
    B = np.asarray(B, np.float64).reshape(-1, 2, 2)
    if len(A) == 0:
        return 0.0
    if len(B) == 0:
        return float("inf")
    best = 0.0
    for p0, p1 in A:
        dd = p1 - p0
        ends = _point_segment_distance(np.array([p0, p1]), B).min(axis=1)
        upper = 0.5 * float(ends.sum() + np.hypot(*dd)) * (1 + 1e-12) + 1e-300
        near = B[_segment_segment_distance(p0, p1, B) <= upper]
        V = np.unique(near.reshape(-1, 2), axis=0)
        V = V[_point_segment_distance(V, np.array([[p0, p1]]))[:, 0] <= upper]
        d = near[:, 1] - near[:, 0]
        ln = np.hypot(d[:, 0], d[:, 1])
        ok = ln > 0
        N = np.column_stack([-d[ok, 1], d[ok, 0]]) / ln[ok, None]    # unit normals
        Q = near[ok, 0]
        roots = []
        with np.errstate(divide="ignore", invalid="ignore"):
            # vertex-vertex: |p + t dd - v1|^2 = |p + t dd - v2|^2 (linear in t)
            i, j = np.triu_indices(len(V), 1)
            dv = V[j] - V[i]
            roots.append(((V[j] * V[j]).sum(1) - (V[i] * V[i]).sum(1) - 2 * dv @ p0)
                         / (2 * dv @ dd))
            # line-line: (p + t dd - q1).n1 = +-(p + t dd - q2).n2 (linear)
            i, j = np.triu_indices(len(N), 1)
            s1 = ((p0 - Q[i]) * N[i]).sum(1)
            s2 = ((p0 - Q[j]) * N[j]).sum(1)
            c1, c2 = N[i] @ dd, N[j] @ dd
            roots.append((s2 - s1) / (c1 - c2))
            roots.append(-(s1 + s2) / (c1 + c2))
            # vertex-line: |p + t dd - v|^2 = ((p + t dd - q).n)^2 (quadratic)
            i, j = (x.ravel() for x in np.meshgrid(np.arange(len(V)), np.arange(len(N)),
                                                    indexing="ij"))
            w = p0 - V[i]
            u = ((p0 - Q[j]) * N[j]).sum(1)
            c = N[j] @ dd
            qa = dd @ dd - c * c
            qb = 2 * (w @ dd - u * c)
            qc = (w * w).sum(1) - u * u
            sq = np.sqrt(np.maximum(qb * qb - 4 * qa * qc, 0.0))
            roots += [(-qb + sq) / (2 * qa), (-qb - sq) / (2 * qa), -qc / qb]
        t = np.concatenate(roots + [np.array([0.0, 1.0])])
        t = t[np.isfinite(t) & (t >= 0) & (t <= 1)]
        pts = p0 + t[:, None] * dd
        best = max(best, float(_point_segment_distance(pts, near).min(axis=1).max()))
    return best


def polyline_hausdorff(A, B):
    """Exact symmetric Hausdorff distance between two sets of segments (polygons)."""
    return max(directed_hausdorff(A, B), directed_hausdorff(B, A))
