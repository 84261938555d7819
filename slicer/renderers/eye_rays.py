"""Perspective rays for the exact reference: rays from the eye made parallel.

The projective map ``(x, y, e) -> (x d / e, y d / e, -d / e)`` (``e`` the eye
depth, ``d`` the camera distance) sends the rays through the eye to lines
parallel to the view direction, and every tetrahedron in front of the eye to a
tetrahedron (planes stay planes). Each mesh vertex is mapped once, so the
mapped mesh shares its faces bit for bit and the orthographic reference's
exact, watertight face tests (:mod:`.ray_segments`) apply to it unchanged. On
each mapped face ``-d / e`` and ``s * (-d / e)`` are affine, so the reference
interpolates those and recovers the depth and the scalar. Tets reaching
behind the near plane are first cut at half its distance into tets, with cut
points computed once per mesh edge and prisms split by Dompierre et al.'s
minimum-vertex rule, so the cut mesh is conforming too. The argument:
``docs/quality.md`` (Perspective rays).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Dompierre, Labbé, Vallet & Camarero (1999), "How to subdivide pyramids,
#: prisms and hexahedra into tetrahedra": prism vertex orders that bring vertex
#: ``i`` to position 0 (triangles 0 1 2 / 3 4 5, vertical edges 0-3, 1-4, 2-5) ...
_PRISM_TURN = np.array([(0, 1, 2, 3, 4, 5), (1, 2, 0, 4, 5, 3), (2, 0, 1, 5, 3, 4),
                        (3, 5, 4, 0, 2, 1), (4, 3, 5, 1, 0, 2), (5, 4, 3, 2, 1, 0)], np.int64)
#: ... and the three tets, by the diagonal of face 1-2-5-4 through its smallest vertex.
_PRISM_TETS = {True: np.array([(0, 1, 2, 5), (0, 1, 5, 4), (0, 4, 5, 3)], np.int64),
               False: np.array([(0, 1, 2, 4), (0, 4, 2, 5), (0, 4, 5, 3)], np.int64)}


@dataclass(frozen=True)
class EyeRays:
    """How mapped coordinates go back to depth, scalar and ray length.

    Attributes
    ----------
    distance : float
        Eye to focal point.
    """

    distance: float

    def unproject(self, w, sw):
        """View depth and scalar from the interpolated ``-d / e`` and ``s * (-d / e)``."""
        return -self.distance / w - self.distance, sw / w

    def secant(self, px, py):
        """``1 / cos(theta)`` of the rays through focal-plane points ``(px, py)``."""
        return np.sqrt(1.0 + (px * px + py * py) / (self.distance * self.distance))


def to_parallel_rays(vs, scalar, tets, view):
    """The mesh in mapped coordinates, where the view's rays are parallel.

    Parameters
    ----------
    vs : (n, 3) float64
        View-space points (``view.project``).
    scalar : (n,) float64
    tets : (m, 4) int
    view : View
        A perspective view.

    Returns
    -------
    mapped : (n', 3) float64
        Focal-plane ``x, y`` and ``-d / e`` of every point (cut points appended);
        points of no remaining tet are NaN.
    sw : (n',) float64
        ``scalar * (-d / e)``.
    tets : (m', 4) int64
        Tets in front of the cut plane (whole or cut).
    source : (m',) int64
        The original tet of each.
    rays : EyeRays
    """
    d = float(view.distance)
    vs2, s2, tets2, source = cut_tets(vs, scalar, tets, vs[:, 2] + d, 0.5 * view.near_distance)
    eye = vs2[:, 2] + d
    used = np.zeros(len(vs2), bool)
    used[tets2.ravel()] = True
    mapped = np.full((len(vs2), 3), np.nan)
    k = d / eye[used]
    mapped[used, 0] = vs2[used, 0] * k
    mapped[used, 1] = vs2[used, 1] * k
    mapped[used, 2] = -k
    sw = np.full(len(vs2), np.nan)
    sw[used] = -s2[used] * k
    return mapped, sw, tets2, source, EyeRays(d)


def cut_tets(vs, scalar, tets, eye, cut):
    """Keep the parts of tets with eye depth above ``cut``, as tets.

    A tet with 1 vertex in front becomes 1 tet, with 2 or 3 a prism split into
    3 tets (the minimum-vertex rule: every quadrilateral face is split by its
    diagonal through its smallest point id, the same on both of its sides);
    cut points are computed once per edge, from its lower-id end.

    Returns
    -------
    vs, scalar : (n + c, 3), (n + c,) float64
        Points with the ``c`` cut points appended (ids ``n ..``).
    tets : (m', 4) int64
    source : (m',) int64
        Original tet of each output tet.
    """
    tets = np.asarray(tets, np.int64)
    n = len(vs)
    front = eye > cut
    nf = front[tets].sum(axis=1)
    whole = np.flatnonzero(nf == 4)
    part = np.flatnonzero((nf > 0) & (nf < 4))
    if len(part) == 0:
        return vs, scalar, tets[whole], whole
    # vertices of the cut tets, front ones first (stable: in tet order otherwise)
    order = np.argsort(~front[tets[part]], axis=1, kind="stable")
    t = np.take_along_axis(tets[part], order, axis=1)
    k = nf[part]
    # every edge from a front vertex to a behind one gets one cut point
    ea, eb = [], []
    for i in range(4):
        for j in range(4):
            sel = (i < k) & (j >= k)
            ea.append(t[sel, i])
            eb.append(t[sel, j])
    ea, eb = np.concatenate(ea), np.concatenate(eb)
    lo, hi = np.minimum(ea, eb), np.maximum(ea, eb)
    keys = np.unique(lo * n + hi)
    lo, hi = keys // n, keys % n
    w = (cut - eye[lo]) / (eye[hi] - eye[lo])
    pts = vs[lo] + w[:, None] * (vs[hi] - vs[lo])
    sc = scalar[lo] + w * (scalar[hi] - scalar[lo])

    def cp(a, b):  # id of the cut point on edge (a, b)
        return n + np.searchsorted(keys, np.minimum(a, b) * n + np.maximum(a, b))

    out, src = [tets[whole]], [whole]
    one = k == 1
    a = t[one, 0]
    out.append(np.stack([a, cp(a, t[one, 1]), cp(a, t[one, 2]), cp(a, t[one, 3])], axis=1))
    src.append(part[one])
    three = k == 3
    A, B, C, D = (t[three, i] for i in range(4))
    prisms = [np.stack([A, B, C, cp(A, D), cp(B, D), cp(C, D)], axis=1)]
    owners = [part[three]]
    two = k == 2
    A, B, C, D = (t[two, i] for i in range(4))
    prisms.append(np.stack([A, cp(A, C), cp(A, D), B, cp(B, C), cp(B, D)], axis=1))
    owners.append(part[two])
    p, owner = np.concatenate(prisms), np.concatenate(owners)
    if len(p):
        p = np.take_along_axis(p, _PRISM_TURN[np.argmin(p, axis=1)], axis=1)
        diag15 = np.minimum(p[:, 1], p[:, 5]) < np.minimum(p[:, 2], p[:, 4])
        for flag in (True, False):
            sel = diag15 == flag
            out.append(p[sel][:, _PRISM_TETS[flag]].reshape(-1, 4))
            src.append(np.repeat(owner[sel], 3))
    return (np.concatenate([vs, pts]), np.concatenate([scalar, sc]), np.concatenate(out),
            np.concatenate(src))
