"""The embedded default dataset: a graded, non-convex tetrahedral mesh.

A 270-degree annular sector (a "horseshoe" with a hole), built from a
structured grid of hexahedra split into 6 tetrahedra each (Kuhn split along
each hex's v0-v6 diagonal, which conforms across neighbours). Cells are
graded geometrically towards the inner wall and towards the mid-plane, like a
boundary layer and a shear layer, so cell sizes vary more than tenfold and
the z-regions are unevenly loaded. The scalar is smooth (a swirl plus a hot
spot), normalised to [0, 1].

Deterministic; generated in well under a second and cached per process.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..model.mesh import TetMesh
from .structured import structured_tets

def geometric_grading(n, length, first):
    """Cumulative positions (n + 1,) of ``n`` cells growing geometrically from
    ``first`` to fill ``length``."""
    lo, hi = 1.0, 2.0
    for _ in range(200):  # bisection on the growth ratio
        q = 0.5 * (lo + hi)
        total = first * (q ** n - 1) / (q - 1)
        lo, hi = (q, hi) if total < length else (lo, q)
    q = 0.5 * (lo + hi)
    x = np.concatenate([[0.0], np.cumsum(first * q ** np.arange(n))])
    return x * (length / x[-1])


@lru_cache(maxsize=4)
def default_mesh(nr=24, nt=48, nz=16) -> TetMesh:
    """The embedded default mesh (about 110k tets with the default sizes).

    Parameters
    ----------
    nr, nt, nz : int
        Cells in radius, angle and height.
    """
    r = 0.5 + geometric_grading(nr, 0.5, 0.0032)
    t = np.linspace(0.0, 1.5 * np.pi, nt + 1)
    half = geometric_grading(nz // 2, 0.35, 0.01)
    zz = np.concatenate([-half[::-1], half[1:]])
    R, T, Z = np.meshgrid(r, t, zz, indexing="ij")
    # a gentle twist keeps the boundary non-planar
    Z = Z * (1.0 + 0.12 * np.sin(2.0 * T))
    x = R * np.cos(T)
    y = R * np.sin(T)
    pts = np.stack([x.ravel(order="F"), y.ravel(order="F"), Z.ravel(order="F")], axis=1)
    tets = structured_tets(R.shape)
    xs, ys, zs = pts.T
    rr = np.hypot(xs, ys)
    th = np.arctan2(ys, xs)
    swirl = np.sin(3.0 * th + 6.0 * (rr - 0.5)) * np.exp(-4.0 * zs ** 2)
    hot = np.exp(-((xs + 0.55) ** 2 + (ys - 0.45) ** 2 + (zs - 0.1) ** 2) / 0.03)
    layer = np.exp(-(rr - 0.5) / 0.03)
    s = 0.45 * swirl + 1.2 * hot + 0.6 * layer
    s = (s - s.min()) / (s.max() - s.min())
    return TetMesh.from_arrays(pts, tets, {"scalar": s, "radius": rr}, source="default")
