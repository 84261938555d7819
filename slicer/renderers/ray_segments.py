"""Where pixel rays run through tetrahedra, exactly: the geometry of the exact
reference (see :mod:`slicer.renderers.reference` for the conventions).

Containment uses canonical edge functions with exact orientation predicates
(Shewchuk's floating-point filters, exact rational arithmetic for the few
uncertain cases), so faces shared by two tets give both the same answer bit
for bit and rays through vertices, edges and faces are counted exactly once.
Perspective rays run through the mesh mapped by :mod:`.eye_rays` (where they
are parallel); ``rays`` turns the mapped depths back into view depths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import REFERENCE_EXACT_RTOL, REFERENCE_MAX_PAIRS


_FACES = np.array([(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)], np.int64)  # face l: not l
_EDGES = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)], np.int64)
_EDGE_OF = np.full((4, 4), -1, np.int64)
for _j, (_u, _v) in enumerate(_EDGES):
    _EDGE_OF[_u, _v] = _EDGE_OF[_v, _u] = _j


# Exact orientation predicates: Shewchuk's floating-point filters ("Adaptive
# precision floating-point arithmetic and fast robust geometric predicates",
# 1997, errboundA), with exact rational arithmetic for the few uncertain cases.
_EPS = 2.0 ** -53
_CCW_ERRBOUND = (3.0 + 16.0 * _EPS) * _EPS
_O3D_ERRBOUND = (7.0 + 56.0 * _EPS) * _EPS


def _orient2d(ax, ay, bx, by, cx, cy, rtol=1.0):
    """Value and exact sign of ``(bx - ax)(cy - ay) - (by - ay)(cx - ax)``.

    Parameters
    ----------
    ax, ay, bx, by, cx, cy : (...) float64
    rtol : float
        Values whose floating-point error bound exceeds ``rtol * |value|`` are
        recomputed exactly (rational arithmetic), then rounded; ``rtol = 1``
        only guarantees the sign.

    Returns
    -------
    value : (...) float64
        Accurate to ``rtol`` relative (for interpolation).
    sign : (...) int8
        Its exact sign (-1, 0, 1) for the given floating-point coordinates.
    """
    left = (bx - ax) * (cy - ay)
    right = (by - ay) * (cx - ax)
    det = left - right
    bound = _CCW_ERRBOUND * (np.abs(left) + np.abs(right))
    sign = np.sign(det).astype(np.int8)
    unsure = ~((np.abs(det) * rtol > bound) | (bound == 0))
    if unsure.any():
        from fractions import Fraction as F
        args = [np.broadcast_to(v, det.shape)[unsure] for v in (ax, ay, bx, by, cx, cy)]
        n = int(unsure.sum())
        exact_sign = np.empty(n, np.int8)
        exact_val = np.empty(n, np.float64)
        for k, vals in enumerate(zip(*(v.tolist() for v in args))):
            x0, y0, x1, y1, x2, y2 = map(F, vals)
            d = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
            exact_sign[k] = (d > 0) - (d < 0)
            exact_val[k] = float(d)
        sign[unsure] = exact_sign
        det = det.copy()
        det[unsure] = exact_val
    return det, sign


def _orient3d_sign(p):
    """(m,) int8: exact sign of ``det[p1 - p0, p2 - p0, p3 - p0]`` for (m, 4, 3) points."""
    a, b, c, d = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    ad, bd, cd = a - d, b - d, c - d
    t1 = bd[:, 0] * cd[:, 1], bd[:, 1] * cd[:, 0]
    t2 = cd[:, 0] * ad[:, 1], cd[:, 1] * ad[:, 0]
    t3 = ad[:, 0] * bd[:, 1], ad[:, 1] * bd[:, 0]
    det = ad[:, 2] * (t1[0] - t1[1]) + bd[:, 2] * (t2[0] - t2[1]) + cd[:, 2] * (t3[0] - t3[1])
    perm = ((np.abs(t1[0]) + np.abs(t1[1])) * np.abs(ad[:, 2])
            + (np.abs(t2[0]) + np.abs(t2[1])) * np.abs(bd[:, 2])
            + (np.abs(t3[0]) + np.abs(t3[1])) * np.abs(cd[:, 2]))
    sign = -np.sign(det).astype(np.int8)      # Shewchuk's orient3d is -det[b-a, c-a, d-a]
    unsure = ~((np.abs(det) > _O3D_ERRBOUND * perm) | (perm == 0))
    if unsure.any():
        from fractions import Fraction as F
        for k in np.flatnonzero(unsure):
            q = [[F(x) for x in row] for row in p[k].tolist()]
            u = [[q[i][j] - q[0][j] for j in range(3)] for i in (1, 2, 3)]
            dd = (u[0][0] * (u[1][1] * u[2][2] - u[1][2] * u[2][1])
                  - u[0][1] * (u[1][0] * u[2][2] - u[1][2] * u[2][0])
                  + u[0][2] * (u[1][0] * u[2][1] - u[1][1] * u[2][0]))
            sign[k] = (dd > 0) - (dd < 0)
    return sign


def _parity(perm):
    """(..., 4) int permutations of 0..3 -> (...,) +1 / -1."""
    p = np.asarray(perm)
    inv = np.zeros(p.shape[:-1], np.int64)
    for i in range(4):
        for j in range(i + 1, 4):
            inv += p[..., i] > p[..., j]
    return 1 - 2 * (inv % 2)


@dataclass(frozen=True)
class _TetSetup:
    """Per-tet data for the ray-tet test, in canonical orders (see module doc)."""

    ex0: np.ndarray   # (m, 6) canonical start x of each local edge
    ey0: np.ndarray
    ex1: np.ndarray   # (m, 6) canonical end
    ey1: np.ndarray
    fe: np.ndarray    # (m, 4, 3) local edge ids of (ab, bc, ac) of each face
    fv: np.ndarray    # (m, 4, 3) local vertex ids a, b, c (global-id order)
    sign: np.ndarray  # (m, 4) sign of the projected face's area (canonical order)
    tie: np.ndarray   # (m, 4, 3) bool: an exact zero of that edge counts as inside
    front: np.ndarray  # (m, 4) bool
    z: np.ndarray     # (m, 4) vertex depth
    s: np.ndarray     # (m, 4) vertex scalar


def _setup(vs, scalar, tets):
    """Precompute :class:`_TetSetup` for ``tets`` ((m, 4) global ids)."""
    q = vs[tets]                                         # (m, 4, 3)
    gid = tets
    m = len(tets)
    # canonical edges: from the lower global id to the higher
    u, v = _EDGES[:, 0], _EDGES[:, 1]
    flip = gid[:, u] > gid[:, v]                         # (m, 6)
    start = np.where(flip, v, u)
    end = np.where(flip, u, v)
    rows = np.arange(m)[:, None]
    ex0 = q[rows, start, 0]
    ey0 = q[rows, start, 1]
    ex1 = q[rows, end, 0]
    ey1 = q[rows, end, 1]
    # faces: vertices sorted by global id
    fl = np.broadcast_to(_FACES, (m, 4, 3))
    order = np.argsort(np.take_along_axis(gid[:, None, :].repeat(4, 1), fl, axis=2), axis=2)
    fv = np.take_along_axis(fl, order, axis=2)           # (m, 4, 3) local a, b, c
    a, b, c = fv[..., 0], fv[..., 1], fv[..., 2]
    fe = np.stack([_EDGE_OF[a, b], _EDGE_OF[b, c], _EDGE_OF[a, c]], axis=-1)
    r4 = np.arange(m)[:, None]
    xa, ya = q[r4, a, 0], q[r4, a, 1]
    xb, yb = q[r4, b, 0], q[r4, b, 1]
    xc, yc = q[r4, c, 0], q[r4, c, 1]
    sign = _orient2d(xa, ya, xb, yb, xc, yc)[1].astype(np.float64)
    # oriented edges a->b, b->c, c->a, made counter-clockwise (exact signs of differences)
    dx = np.stack([xb - xa, xc - xb, xa - xc], axis=-1) * sign[..., None]
    dy = np.stack([yb - ya, yc - yb, ya - yc], axis=-1) * sign[..., None]
    tie = (dy < 0) | ((dy == 0) & (dx > 0))
    # front faces: the tet lies behind them; det(a, b, c, l) = orientation * parity
    orient = _orient3d_sign(q).astype(np.float64)
    lvert = np.broadcast_to(np.arange(4), (m, 4))
    par = _parity(np.concatenate([fv, lvert[..., None]], axis=-1))
    front = (orient[:, None] * par * sign) > 0
    return _TetSetup(ex0, ey0, ex1, ey1, fe, fv, sign, tie, front, q[..., 2],
                     np.asarray(scalar, np.float64)[tets])


@dataclass(frozen=True)
class RaySegments:
    """The pieces of pixel rays inside tetrahedra.

    Attributes
    ----------
    pixel : (k,) int64
        Flat pixel index ``row * width + column``.
    tet : (k,) int64
        The tetrahedron.
    z0, z1 : (k,) float64
        Entry and exit along the ray (``z0 <= z1``): view depth, divided by
        ``cos(theta)`` for a perspective ray at angle ``theta`` to the view
        direction (the distance along it from the focal plane), so ``z1 - z0``
        is the segment's length either way.
    s0, s1 : (k,) float64
        Scalar at entry and exit (linear in between).
    """

    pixel: np.ndarray
    tet: np.ndarray
    z0: np.ndarray
    z1: np.ndarray
    s0: np.ndarray
    s1: np.ndarray

    def __len__(self):
        return len(self.pixel)

    @classmethod
    def concatenate(cls, parts):
        if not parts:
            e = np.zeros(0)
            return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), e, e, e, e)
        return cls(*(np.concatenate([getattr(p, k) for p in parts])
                     for k in ("pixel", "tet", "z0", "z1", "s0", "s1")))

    def sorted(self) -> "RaySegments":
        """Sorted by pixel, then front to back."""
        o = np.lexsort((self.z0, self.pixel))
        return RaySegments(self.pixel[o], self.tet[o], self.z0[o], self.z1[o], self.s0[o],
                           self.s1[o])

    def path_lengths(self, n_pixels) -> np.ndarray:
        """(n_pixels,) float64: total length of each ray inside the mesh."""
        return np.bincount(self.pixel, weights=self.z1 - self.z0, minlength=n_pixels)


@dataclass(frozen=True)
class ReferenceStats:
    """Counts of one reference render.

    Attributes
    ----------
    pairs : int
        Pixel-tet candidate pairs examined (projected bounding boxes).
    segments, pieces : int
        Ray-tet segments found, and pieces after splitting at LUT nodes.
    anomalies : int
        Pairs whose front and back faces disagreed (one owns the pixel, the
        other does not: floating-point edge cases near a vertex); 0 expected.
    """

    pairs: int
    segments: int
    pieces: int
    anomalies: int

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _pixel_axes(view, width, height):
    c = view.pixel_centers(width, height)
    return c[0, :, 0].copy(), c[:, 0, 1].copy()   # x of columns (increasing), y of rows


def _tet_pixel_boxes(vs, tets, xs, ys):
    """Column range [i0, i1) and row range [j0, j1) of pixel centres in each
    tet's projected bounding box (closed box: centres on its border included)."""
    p = vs[tets]
    xmin, xmax = p[..., 0].min(1), p[..., 0].max(1)
    ymin, ymax = p[..., 1].min(1), p[..., 1].max(1)
    i0 = np.searchsorted(xs, xmin, side="left")
    i1 = np.searchsorted(xs, xmax, side="right")
    nys = -ys                                        # increasing with the row
    j0 = np.searchsorted(nys, -ymax, side="left")
    j1 = np.searchsorted(nys, -ymin, side="right")
    return i0, i1, j0, j1


def _segments_of_pairs(st, tloc, px, py, pix, tet_ids, clip, rays=None):
    """Ray-tet segments for candidate pairs (tet ``tloc`` in ``st``, pixel centre
    ``(px, py)``); ``rays`` (:class:`~.eye_rays.EyeRays`) for perspective rays.
    Returns (RaySegments, anomalies)."""
    P = len(tloc)
    w, wsign = _orient2d(st.ex0[tloc], st.ey0[tloc], st.ex1[tloc], st.ey1[tloc],
                         px[:, None], py[:, None], rtol=REFERENCE_EXACT_RTOL)   # (P, 6)
    rows = np.arange(P)
    z_in = np.full(P, np.nan)
    s_in = np.full(P, np.nan)
    z_out = np.full(P, np.nan)
    s_out = np.full(P, np.nan)
    n_front = np.zeros(P, np.int8)
    n_back = np.zeros(P, np.int8)
    zt, stt = st.z[tloc], st.s[tloc]
    for f in range(4):
        sg = st.sign[tloc, f]
        fe = st.fe[tloc, f]
        tie = st.tie[tloc, f]
        e1 = sg * wsign[rows, fe[:, 0]]
        e2 = sg * wsign[rows, fe[:, 1]]
        e3 = -sg * wsign[rows, fe[:, 2]]
        own = (sg != 0) & ((e1 > 0) | ((e1 == 0) & tie[:, 0])) \
            & ((e2 > 0) | ((e2 == 0) & tie[:, 1])) & ((e3 > 0) | ((e3 == 0) & tie[:, 2]))
        if not own.any():
            continue
        k = np.flatnonzero(own)
        fv = st.fv[tloc[k], f]
        fek = fe[k]
        sgk = sg[k]
        # barycentric weights of a, b, c (canonical order: identical in both tets of a face)
        la = np.maximum(sgk * w[k, fek[:, 1]], 0.0)
        lb = np.maximum(-sgk * w[k, fek[:, 2]], 0.0)
        lc = np.maximum(sgk * w[k, fek[:, 0]], 0.0)
        den = (la + lb) + lc
        bad = den == 0
        if bad.any():
            la[bad] = lb[bad] = lc[bad] = 1.0
            den[bad] = 3.0
        za, zb, zc = (zt[k, fv[:, i]] for i in range(3))
        sa, sb, sc = (stt[k, fv[:, i]] for i in range(3))
        zz = ((la * za + lb * zb) + lc * zc) / den
        ss = ((la * sa + lb * sb) + lc * sc) / den
        fr = st.front[tloc[k], f]
        kf, kb = k[fr], k[~fr]
        z_in[kf], s_in[kf] = zz[fr], ss[fr]
        z_out[kb], s_out[kb] = zz[~fr], ss[~fr]
        n_front[kf] += 1
        n_back[kb] += 1
    hit = (n_front == 1) & (n_back == 1)
    anomalies = int(np.count_nonzero((n_front + n_back > 0) & ~hit))
    z0, z1, s0, s1 = z_in[hit], z_out[hit], s_in[hit], s_out[hit]
    if rays is not None:  # mapped -d/e and s * (-d/e) -> depth and scalar
        z0, s0 = rays.unproject(z0, s0)
        z1, s1 = rays.unproject(z1, s1)
    inverted = z1 < z0      # rounding inside a sliver: an empty segment, never negative
    if inverted.any():
        z1[inverted] = z0[inverted]
        s1[inverted] = s0[inverted]
    seg_pix, seg_tet = pix[hit], tet_ids[tloc[hit]]
    if clip is not None:
        near, far = clip
        c0, c1 = np.maximum(z0, near), np.minimum(z1, far)
        keep = c1 > c0
        length = z1 - z0
        with np.errstate(divide="ignore", invalid="ignore"):
            f0 = np.where(length > 0, (c0 - z0) / length, 0.0)
            f1 = np.where(length > 0, (c1 - z0) / length, 1.0)
        # (an end the clip does not move keeps its scalar bit for bit: segments meet)
        n0 = np.where(c0 > z0, s0 + f0 * (s1 - s0), s0)
        n1 = np.where(c1 < z1, s0 + f1 * (s1 - s0), s1)
        z0, z1, s0, s1 = c0[keep], c1[keep], n0[keep], n1[keep]
        seg_pix, seg_tet = seg_pix[keep], seg_tet[keep]
        if rays is not None:
            hit = np.flatnonzero(hit)[keep]
    if rays is not None:  # depth -> distance along the ray
        sec = rays.secant(px[hit], py[hit])
        z0, z1 = z0 * sec, z1 * sec
    return RaySegments(seg_pix, seg_tet, z0, z1, s0, s1), anomalies


def _row_tiles(row_pairs, budget):
    """Split rows into consecutive tiles with at most ``budget`` pairs (a row at least)."""
    tiles = []
    start, acc = 0, 0
    for r, c in enumerate(row_pairs):
        if r > start and acc + c > budget:
            tiles.append((start, r))
            start, acc = r, 0
        acc += int(c)
    tiles.append((start, len(row_pairs)))
    return tiles


def iter_tile_segments(vs, scalar, tets, view, width, height, *, clip=None,
                        max_pairs=REFERENCE_MAX_PAIRS, progress=False, tile_factor=4,
                        rays=None):
    """Yield ``(row0, row1, RaySegments, n_pairs, anomalies)`` per tile of rows.

    ``vs``, ``scalar`` and ``tets`` are the mapped mesh of
    :func:`.eye_rays.to_parallel_rays` when ``rays`` is given (perspective)."""
    xs, ys = _pixel_axes(view, width, height)
    i0, i1, j0, j1 = _tet_pixel_boxes(vs, tets, xs, ys)
    ni = np.maximum(i1 - i0, 0)
    nj = np.maximum(j1 - j0, 0)
    live = np.flatnonzero((ni > 0) & (nj > 0))
    diff = np.zeros(height + 1, np.int64)
    np.add.at(diff, j0[live], ni[live])
    np.add.at(diff, j1[live], -ni[live])
    row_pairs = np.cumsum(diff[:-1])
    total = int(row_pairs.sum())
    tiles = _row_tiles(row_pairs, max_pairs * tile_factor)
    bar = _bar(total, progress)
    try:
        for ra, rb in tiles:
            sel = live[(j0[live] < rb) & (j1[live] > ra)]
            a = np.maximum(j0[sel], ra)
            b = np.minimum(j1[sel], rb)
            cnt = ni[sel] * (b - a)
            parts, n_anom, n_pairs = [], 0, 0
            cum = np.cumsum(cnt)
            lo = 0
            while lo < len(sel):
                base = cum[lo - 1] if lo else 0
                hi = int(np.searchsorted(cum, base + max_pairs, side="right"))
                hi = min(max(hi, lo + 1), len(sel))
                ids = sel[lo:hi]
                st = _setup(vs, scalar, tets[ids])
                c = cnt[lo:hi]
                P = int(c.sum())
                tloc = np.repeat(np.arange(len(ids)), c)
                off = np.repeat(np.cumsum(c) - c, c)
                k = np.arange(P) - off
                nii = ni[ids][tloc]
                col = i0[ids][tloc] + k % nii
                row = a[lo:hi][tloc] + k // nii
                seg, an = _segments_of_pairs(st, tloc, xs[col], ys[row], row * width + col,
                                             ids, clip, rays)
                parts.append(seg)
                n_anom += an
                n_pairs += P
                if bar is not None:
                    bar.update(P)
                lo = hi
            yield ra, rb, RaySegments.concatenate(parts), n_pairs, n_anom
    finally:
        if bar is not None:
            bar.close()


def _bar(total, progress):
    if not progress:
        return None
    from tqdm.auto import tqdm
    return tqdm(total=total, unit="pair", unit_scale=True, desc="reference", leave=False)
