"""The exact reference renderer: ray casting through the tetrahedra, integrated
in closed form. The judge of every slicing renderer; it shares no code with them.

Optical model (``docs/optics.md``): Max's emission-absorption model in the
transfer function's sRGB-encoded RGB values with VTK's unstructured-grid
scaling. Along a ray, with ``s(z)`` the scalar at depth ``z``,

    tau(z) = opacity(s(z)) / unit_distance,    c(z) = rgb(s(z)),
    C = int c tau exp(-int_0^z tau) dz,        alpha = 1 - exp(-int tau dz),

``C`` premultiplied. ``opacity`` and ``rgb`` are the TF's lookup table
interpolated linearly (:meth:`TransferFunction.sample`): the TF's definitive,
piecewise-linear form.

**Geometry.** One orthographic ray per pixel centre (:meth:`View.pixel_centers`,
row 0 at the top) along the view direction; view depth is distance along the
ray. For each tet, the candidate pixels are those inside its projected bounding
box; a ray enters through the front face and leaves through the back face whose
projected triangles contain the pixel centre. Containment uses 2D edge functions
evaluated *canonically* (each mesh edge from its lower to its higher global vertex
id, each face from its sorted vertices), and exact zeros are resolved by a fixed
symbolic perturbation of the pixel centre (a top-left rule), so the faces shared
by two tets give both the same answer bit for bit: rays that run exactly through
mesh vertices, along edges or inside faces are counted exactly once (watertight).
Entry and exit depth and scalar are interpolated on the face in the same
canonical order, so a segment ends bit-exactly where the next one begins. The
scalar is linear in a tet, hence along a segment.

**Integration.** Each segment is split at the LUT nodes its scalar crosses, so
on each piece ``tau`` and ``c`` are linear in depth. For a piece of length
``L`` with ``tau`` going from ``tau0`` to ``tau1`` and colour from ``c0`` to
``c1``, integrating by parts gives

    E = int_0^L c tau e^{-f} dt = c0 (1 - g) + c1 (g - T),   T = e^{-(A + B)},
    g(A, B) = int_0^1 exp(-(A x + B x^2)) dx,  A = tau0 L,  B = (tau1 - tau0) L / 2,

exactly. ``g`` is evaluated in closed form for optically thick pieces
(``A + |B| > 1``): ``sqrt(pi) / (2 sqrt(B)) (erfcx(u0) - erfcx(u1) T)`` for
``B > 0`` and ``(D(v0) - T D(v1)) / sqrt(-B)`` (Dawson's integral) for ``B < 0``,
where cancellation is bounded by a factor of about 4; for optically thin pieces
(``A + |B| <= 1``, where the closed forms cancel) by Gauss-Legendre quadrature
with 4, 6 or 12 nodes for ``A + |B|`` up to 0.005, 0.05 and 1, whose error for
this entire integrand is below 4e-19, 2e-20 and 3e-23 (Trefethen's
Bernstein-ellipse bound, :func:`gauss_error_bound`). Both are tested against
adaptive quadrature and against each other. Pieces are composited front to
back, within a segment and then along the ray, with exclusive prefix sums of
optical depth (in extended precision). The result is exact to float64
rounding, about 1e-12, for the piecewise-linear TF.

Vectorised over pixel-tet pairs in NumPy, tiled by image rows and chunked to
bound memory (:data:`~slicer.constants.REFERENCE_MAX_PAIRS`), with a tqdm bar.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, LUT_SIZE, REFERENCE_GAUSS_TIERS, \
    REFERENCE_EXACT_RTOL, REFERENCE_MAX_PAIRS, REFERENCE_MAX_PIECES, REFERENCE_THIN
from .errors import RenderError

__all__ = ["transmittance_integral", "gauss_error_bound", "piece_emission", "RaySegments",
           "ray_segments", "segment_emission", "integrate_segments", "render_reference",
           "ReferenceStats"]

# ---------------------------------------------------------------- 1-D integrals
_GAUSS = {}


def _gauss(n):
    """Gauss-Legendre nodes and weights on [0, 1]."""
    if n not in _GAUSS:
        x, w = np.polynomial.legendre.leggauss(n)
        _GAUSS[n] = (0.5 * (x + 1.0), 0.5 * w)
    return _GAUSS[n]


def gauss_error_bound(n, eps) -> float:
    """Bound on the error of ``n``-point Gauss-Legendre for ``g(A, B)`` with
    ``A + |B| <= eps``: Trefethen's (SIAM Review 2008, Thm 4.5)
    ``(64/15) M rho^(-2n) / (rho^2 - 1)``, halved for the interval [0, 1], with
    ``M = exp(eps * max(X, X^2))`` bounding the integrand on the Bernstein
    ellipse ``E_rho`` (``|x| <= X = ((rho + 1/rho)/2 + 1)/2``), minimised over rho."""
    rho = np.geomspace(1.01, 1e4, 20000)
    X = ((rho + 1.0 / rho) / 2.0 + 1.0) / 2.0
    log_b = (np.log(32.0 / 15.0) + eps * np.maximum(X, X * X) - 2 * n * np.log(rho)
             - np.log(rho * rho - 1.0))
    return float(np.exp(log_b.min()))


def transmittance_integral(A, B) -> np.ndarray:
    """``g(A, B) = int_0^1 exp(-(A x + B x^2)) dx``, vectorised.

    Parameters
    ----------
    A : (...) float
        ``tau0 * L`` >= 0.
    B : (...) float
        ``(tau1 - tau0) * L / 2``, with ``A + 2 B >= 0`` (``tau1 >= 0``).

    Returns
    -------
    (...) float64
        Closed form (erfcx / Dawson) where ``A + |B| > REFERENCE_THIN``;
        Gauss-Legendre with the rules of ``REFERENCE_GAUSS_TIERS`` elsewhere
        (error below 1e-18, :func:`gauss_error_bound`).
    """
    from scipy.special import dawsn, erfcx

    A, B = np.broadcast_arrays(np.asarray(A, np.float64), np.asarray(B, np.float64))
    shape = A.shape
    A, B = A.ravel(), B.ravel()
    out = np.empty(A.shape, np.float64)
    eps = A + np.abs(B)
    lower = -np.inf
    for emax, nodes in REFERENCE_GAUSS_TIERS:
        sel = (eps > lower) & (eps <= emax)
        lower = emax
        if sel.any():
            x, w = _gauss(nodes)
            a, b = A[sel, None], B[sel, None]
            out[sel] = np.exp(-(a * x + b * (x * x))) @ w
    thick = eps > REFERENCE_THIN
    T = np.exp(-(A + B))
    pos = thick & (B > 0)
    if pos.any():
        a, b, t = A[pos], B[pos], T[pos]
        rb = np.sqrt(b)
        u0 = a / (2.0 * rb)
        u1 = (a + 2.0 * b) / (2.0 * rb)
        out[pos] = (0.5 * np.sqrt(np.pi) / rb) * (erfcx(u0) - erfcx(u1) * t)
    neg = thick & (B < 0)
    if neg.any():
        a, b, t = A[neg], -B[neg], T[neg]
        rb = np.sqrt(b)
        v0 = a / (2.0 * rb)
        v1 = np.maximum(a - 2.0 * b, 0.0) / (2.0 * rb)
        out[neg] = (dawsn(v0) - t * dawsn(v1)) / rb
    zero = thick & (B == 0)
    if zero.any():
        a = A[zero]
        out[zero] = -np.expm1(-a) / a
    return out.reshape(shape)


def piece_emission(c0, c1, tau0, tau1, length):
    """Emission and optical depth of ray pieces with linear ``tau`` and colour.

    Parameters
    ----------
    c0, c1 : (p, 3) float
        Colour at the front and back end of each piece.
    tau0, tau1 : (p,) float
        Extinction coefficient (per world unit) at the two ends, >= 0.
    length : (p,) float
        Piece length, >= 0.

    Returns
    -------
    emission : (p, 3) float64
        ``int c tau exp(-int tau)`` over the piece (premultiplied colour).
    depth : (p,) float64
        Optical depth ``(tau0 + tau1) L / 2``; transmittance is ``exp(-depth)``.
    """
    L = np.asarray(length, np.float64)
    t0 = np.asarray(tau0, np.float64)
    t1 = np.asarray(tau1, np.float64)
    A = t0 * L
    B = 0.5 * (t1 - t0) * L
    depth = A + B
    g = transmittance_integral(A, B)
    T = np.exp(-depth)
    w0 = (1.0 - g)[:, None]
    w1 = (g - T)[:, None]
    e = np.asarray(c0, np.float64) * w0 + np.asarray(c1, np.float64) * w1
    e[depth <= 0] = 0.0
    return e, depth


# ------------------------------------------------------------------ geometry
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
        Entry and exit depth (``z0 <= z1``).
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


def _segments_of_pairs(st, tloc, px, py, pix, tet_ids, clip):
    """Ray-tet segments for candidate pairs (tet ``tloc`` in ``st``, pixel centre
    ``(px, py)``). Returns (RaySegments, anomalies)."""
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
        n0, n1 = s0 + f0 * (s1 - s0), s0 + f1 * (s1 - s0)
        z0, z1, s0, s1 = c0[keep], c1[keep], n0[keep], n1[keep]
        seg_pix, seg_tet = seg_pix[keep], seg_tet[keep]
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


def _iter_tile_segments(vs, scalar, tets, view, width, height, *, clip=None,
                        max_pairs=REFERENCE_MAX_PAIRS, progress=False, tile_factor=4):
    """Yield ``(row0, row1, RaySegments, n_pairs, anomalies)`` per tile of rows."""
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
                                             ids, clip)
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


def ray_segments(mesh, view, size=DEFAULT_IMAGE_SIZE, *, field=None, clip=None,
                 max_pairs=REFERENCE_MAX_PAIRS) -> RaySegments:
    """All ray-tet segments of an image (for tests and diagnostics; memory grows
    with the image, :func:`render_reference` streams tiles instead).

    Returns
    -------
    RaySegments
        Sorted by pixel, then depth.
    """
    width, height = _size(size)
    vs, scalar = _mesh_arrays(mesh, view, field)
    parts = [seg for _, _, seg, _, _ in _iter_tile_segments(
        vs, scalar, mesh.tets, view, width, height, clip=clip, max_pairs=max_pairs)]
    return RaySegments.concatenate(parts).sorted()


# --------------------------------------------------------------- integration
def _lut_pair(table, us, ue):
    """LUT values at both ends of pieces that lie within one LUT interval.

    Parameters
    ----------
    table : (n, 4) float64
    us, ue : (p,) float
        Node coordinates in [0, n - 1] of the two ends.
    """
    n = len(table)
    i = np.clip(np.floor(np.minimum(us, ue)).astype(np.int64), 0, n - 2)
    t0, t1 = table[i], table[i + 1]
    fs = (us - i)[:, None]
    fe = (ue - i)[:, None]
    return t0 * (1.0 - fs) + t1 * fs, t0 * (1.0 - fe) + t1 * fe


def _pieces(s0, s1, scale, offset, n):
    """Split segments at the LUT nodes their scalar crosses.

    Returns (segment index, u at both ends, fraction of the segment) per piece,
    in segment order and front to back within a segment.
    """
    u0 = (s0 * scale + offset) * (n - 1)
    u1 = (s1 * scale + offset) * (n - 1)
    lo, hi, ncross = _crossings(u0, u1, n)
    rep = ncross + 1
    idx = np.repeat(np.arange(len(s0)), rep)
    j = np.arange(len(idx)) - np.repeat(np.cumsum(rep) - rep, rep)
    asc = (u1 >= u0)[idx]
    nc = ncross[idx]
    lo_i, hi_i = lo[idx], hi[idx]
    a_u0, a_u1 = u0[idx], u1[idx]

    def node(b):  # node crossed at boundary b (1 .. ncross)
        return np.where(asc, lo_i + b - 1, hi_i - (b - 1)).astype(np.float64)

    du = a_u1 - a_u0
    first = j == 0
    last = j == nc
    k_start = node(j)
    k_end = node(j + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_start = np.where(first, 0.0, (k_start - a_u0) / du)
        x_end = np.where(last, 1.0, (k_end - a_u0) / du)
    us = np.where(first, a_u0, k_start)
    ue = np.where(last, a_u1, k_end)
    return idx, us, ue, np.clip(x_end - x_start, 0.0, 1.0)


def _crossings(u0, u1, n):
    """LUT nodes strictly between ``u0`` and ``u1`` (node coordinates): ``lo..hi``."""
    umin, umax = np.minimum(u0, u1), np.maximum(u0, u1)
    lo = np.maximum(np.floor(umin) + 1, 0).astype(np.int64)
    hi = np.minimum(np.ceil(umax) - 1, n - 1).astype(np.int64)
    return lo, hi, np.maximum(hi - lo + 1, 0)


def _exclusive_prefix(values, groups):
    """Exclusive prefix sums of ``values`` within runs of equal ``groups``
    (extended precision, so long runs do not lose digits)."""
    cs = np.cumsum(values.astype(np.longdouble)) - values
    start = np.flatnonzero(np.r_[True, groups[1:] != groups[:-1]])
    counts = np.diff(np.r_[start, len(groups)])
    return (cs - np.repeat(cs[start], counts)).astype(np.float64)


def segment_emission(seg, tf, *, lut_size=LUT_SIZE, max_pieces=REFERENCE_MAX_PIECES):
    """Emission and optical depth of whole ray segments (exact, see the module doc).

    Parameters
    ----------
    seg : RaySegments
    tf : TransferFunction
        With its range set.

    Returns
    -------
    emission : (k, 3) float64
        Premultiplied colour of each segment alone (over transparent black).
    depth : (k,) float64
        Optical depth of each segment.
    n_pieces : int
        Pieces after splitting at LUT nodes.
    """
    scale, offset = tf.scale_offset()
    table = np.asarray(tf.lut(lut_size), np.float64)
    n = len(table)
    k = len(seg)
    emission = np.zeros((k, 3))
    depth = np.zeros(k)
    if k == 0:
        return emission, depth, 0
    u0 = (seg.s0 * scale + offset) * (n - 1)
    u1 = (seg.s1 * scale + offset) * (n - 1)
    rep = _crossings(u0, u1, n)[2] + 1
    cum = np.cumsum(rep)
    inv_unit = 1.0 / tf.unit_distance
    n_pieces = int(cum[-1])
    lo = 0
    while lo < k:
        base = cum[lo - 1] if lo else 0
        hi = int(np.searchsorted(cum, base + max_pieces, side="right"))
        hi = min(max(hi, lo + 1), k)
        sl = slice(lo, hi)
        idx, us, ue, frac = _pieces(seg.s0[sl], seg.s1[sl], scale, offset, n)
        length = frac * (seg.z1[sl] - seg.z0[sl])[idx]
        v0, v1 = _lut_pair(table, np.clip(us, 0, n - 1), np.clip(ue, 0, n - 1))
        e, d = piece_emission(v0[:, :3], v1[:, :3], v0[:, 3] * inv_unit, v1[:, 3] * inv_unit,
                              length)
        trans = np.exp(-_exclusive_prefix(d, idx))
        for ch in range(3):
            emission[sl, ch] = np.bincount(idx, weights=trans * e[:, ch], minlength=hi - lo)
        depth[sl] = np.bincount(idx, weights=d, minlength=hi - lo)
        lo = hi
    return emission, depth, n_pieces


def integrate_segments(seg, tf, n_pixels, *, lut_size=LUT_SIZE,
                       max_pieces=REFERENCE_MAX_PIECES):
    """Integrate sorted ray segments under the emission-absorption model.

    Parameters
    ----------
    seg : RaySegments
        Sorted by pixel, then depth (:meth:`RaySegments.sorted`).
    tf : TransferFunction
        With its range set.
    n_pixels : int

    Returns
    -------
    rgba : (n_pixels, 4) float64
        Premultiplied colour and opacity, front-to-back composite of the segments.
    n_pieces : int
    """
    out = np.zeros((n_pixels, 4))
    if len(seg) == 0:
        return out, 0
    emission, depth, n_pieces = segment_emission(seg, tf, lut_size=lut_size,
                                                 max_pieces=max_pieces)
    trans = np.exp(-_exclusive_prefix(depth, seg.pixel))
    for ch in range(3):
        out[:, ch] = np.bincount(seg.pixel, weights=trans * emission[:, ch],
                                 minlength=n_pixels)
    out[:, 3] = -np.expm1(-np.bincount(seg.pixel, weights=depth, minlength=n_pixels))
    return out, n_pieces


# --------------------------------------------------------------- the renderer
def _size(size):
    try:
        w, h = (int(x) for x in size)
    except (TypeError, ValueError):
        raise RenderError(f"image size must be (width, height), got {size!r}") from None
    if w < 1 or h < 1 or w > 16384 or h > 16384:
        raise RenderError(f"image size must be between 1 and 16384 pixels a side, got {w}x{h}")
    return w, h


def _mesh_arrays(mesh, view, field):
    vs = view.project(mesh.points)
    if mesh.fields:
        scalar = mesh.fields[mesh.field_name(field)]
    elif field is not None:
        scalar = mesh.field(field)
    else:
        scalar = np.zeros(mesh.n_points)
    return vs, np.asarray(scalar, np.float64)


def render_reference(mesh, view, tf, size=DEFAULT_IMAGE_SIZE, *, field=None,
                     background=DEFAULT_BACKGROUND, lut_size=LUT_SIZE, clip=None,
                     progress=False, max_pairs=REFERENCE_MAX_PAIRS):
    """Render ``mesh`` exactly (see the module docstring).

    Parameters
    ----------
    mesh : TetMesh
    view : View
    tf : TransferFunction
        An unset range becomes the field's range.
    size : (int, int)
        (width, height).
    field : str, optional
        Default: the mesh's first field.
    background : (3,) float
        sRGB-encoded; used by :attr:`RenderResult.image` (``rgba`` is over
        transparent black).
    lut_size : int
        LUT nodes (the renderers' texture width).
    clip : (near, far), optional
        Integrate only depths in ``[near, far]`` (exact truncation of the ray).
    progress : bool
        Show a tqdm progress bar over pixel-tet pairs.
    max_pairs : int
        Pixel-tet pairs per chunk (memory bound).

    Returns
    -------
    RenderResult
        ``rgba`` (h, w, 4) float64 premultiplied, the renderers' format;
        ``meta["stats"]`` a :class:`ReferenceStats` dict; ``seconds["total"]``.
    """
    from .composite import RenderResult

    t_start = time.perf_counter()
    width, height = _size(size)
    vs, scalar = _mesh_arrays(mesh, view, field)
    if tf.range is None:
        tf = tf.with_range(*mesh.field_range(field)) if mesh.fields else tf.with_range(0.0, 1.0)
    if clip is not None:
        near, far = (float(c) for c in clip)
        if not near <= far:
            raise RenderError(f"clip range must have near <= far, got [{near}, {far}]")
        clip = (near, far)
    rgba = np.zeros((height * width, 4))
    n_pairs = n_seg = n_pieces = n_anom = 0
    for ra, rb, seg, pairs, anom in _iter_tile_segments(
            vs, scalar, mesh.tets, view, width, height, clip=clip, max_pairs=max_pairs,
            progress=progress):
        seg = seg.sorted()
        base = ra * width
        local = RaySegments(seg.pixel - base, seg.tet, seg.z0, seg.z1, seg.s0, seg.s1)
        out, npc = integrate_segments(local, tf, (rb - ra) * width, lut_size=lut_size)
        rgba[base:rb * width] = out
        n_pairs += pairs
        n_seg += len(seg)
        n_pieces += npc
        n_anom += anom
    elapsed = time.perf_counter() - t_start
    stats = ReferenceStats(n_pairs, n_seg, n_pieces, n_anom)
    bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
    return RenderResult(rgba.reshape(height, width, 4), bg,
                        {"slice": 0.0, "upload": 0.0, "draw": elapsed, "readback": 0.0,
                         "total": elapsed}, 0, 0,
                        {"backend": "reference", "stats": stats.to_dict(),
                         "lut_size": int(lut_size), "range": list(tf.range)})
