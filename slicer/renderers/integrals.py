"""The 1-D integrals of the exact reference, in closed form and by Gauss-Legendre
quadrature with proven error bounds (see :mod:`slicer.renderers.reference`)."""

from __future__ import annotations

import numpy as np

from ..constants import REFERENCE_GAUSS_TIERS, REFERENCE_THIN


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
