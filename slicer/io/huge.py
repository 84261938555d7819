"""The ``huge`` dataset: a generated mesh of 10^8 tetrahedra for scale figures.

A thick 270-degree annular sector (a horseshoe with a hole, like the embedded
mesh), graded geometrically towards the inner wall and the mid-plane, gently
twisted, as a structured grid of 200 x 500 x 200 hexahedra split 5 per hex
(:func:`.structured.hex_split`'s alternating split, ``oriented``: positive
tets). The field is smooth: a swirl, a hot spot and
a wall layer, normalised to [0, 1]. Deterministic NumPy, built slab by slab
into preallocated int32 / float64 arrays (no validation pass: the geometry is
positive by construction, which the tests check on small sizes).
See ``docs/datasets.md``.
"""

from __future__ import annotations

import numpy as np

from ..model.edge_table import index_dtype
from ..memory import release_free_memory
from ..model.mesh import TetMesh
from .default_mesh import geometric_grading
from .structured import hex_split, stride_ids

#: Hexahedra (radius, angle, height) of ``huge``: 5 x 200 x 500 x 200 = 10^8 tets.
HUGE_CELLS = (200, 500, 200)

#: Inner and outer radius, half height and angle of the sector.
_R0, _R1, _HALF, _ANGLE = 0.5, 1.0, 0.35, 1.5 * np.pi


def huge_cells(n_tets):
    """Cells (nr, nt, nz) of a ``huge``-shaped mesh of about ``n_tets`` tets."""
    f = (float(n_tets) / (5 * np.prod(HUGE_CELLS))) ** (1.0 / 3.0)
    return tuple(max(2, int(round(c * f))) for c in HUGE_CELLS)


def huge_mesh(cells=HUGE_CELLS, *, stride=1, source="huge", progress=None) -> TetMesh:
    """The ``huge`` mesh (or one of its shape with other cell counts).

    Parameters
    ----------
    cells : (3,) int
        Hexahedra in radius, angle and height (5 tets each).
    stride : int
        Keep every ``stride``-th grid point along each axis.
    progress : callable, optional
        Called with the number of grid slabs done (default: a progress bar).
    """
    from ..progress import bar
    with bar(int(cells[2]) + 1, "generating huge", "slab") as pb:
        return _huge_mesh(cells, stride, source, progress or pb.update)


def _huge_mesh(cells, stride, source, progress):
    nr, nt, nz = (int(c) for c in cells)
    r = _R0 + geometric_grading(nr, _R1 - _R0, 0.08 * (_R1 - _R0) / nr)
    th = np.linspace(0.0, _ANGLE, nt + 1)
    half = geometric_grading(max(nz // 2, 1), _HALF, 0.25 * _HALF / max(nz // 2, 1))
    zz = np.concatenate([-half[::-1], half[1:]]) if nz > 1 else np.array([-_HALF, _HALF])
    dims, axes = stride_ids((len(r), len(th), len(zz)), stride)
    r, th, zz = r[axes[0]], th[axes[1]], zz[axes[2]]
    ni, nj, nk = dims
    points = np.empty((nk, nj, ni, 3))
    field = np.empty((nk, nj, ni))
    R = r[None, :]
    T = th[:, None]
    cos, sin = np.cos(T), np.sin(T)
    twist = 1.0 + 0.12 * np.sin(2.0 * T)
    for k, z0 in enumerate(zz):
        p = points[k]
        p[..., 0] = R * cos
        p[..., 1] = R * sin
        p[..., 2] = z0 * twist
        field[k] = _field(p[..., 0], p[..., 1], p[..., 2], R)
        progress(1)
    lo, hi = float(field.min()), float(field.max())
    field -= lo
    field /= hi - lo
    tets = hex_split(dims, 5, oriented=True)
    points = points.reshape(-1, 3)
    field = field.reshape(-1)
    for a in (points, tets, field):
        a.flags.writeable = False
    release_free_memory()
    return TetMesh(points, tets, {"scalar": field}, source=source, positive=True,
                   grid=(tuple(dims), 5))


def _field(x, y, z, r):
    """The smooth scalar: a swirl, a hot spot and a wall layer."""
    th = np.arctan2(y, x)
    swirl = np.sin(3.0 * th + 6.0 * (r - _R0)) * np.exp(-4.0 * z ** 2)
    hot = np.exp(-((x + 0.55) ** 2 + (y - 0.45) ** 2 + (z - 0.1) ** 2) / 0.03)
    layer = np.exp(-(r - _R0) / 0.03)
    return 0.45 * swirl + 1.2 * hot + 0.6 * layer


def huge_counts(cells=HUGE_CELLS):
    """``n_points``, ``n_tets`` and ``dims`` of the mesh of ``cells``."""
    nr, nt, nz = cells
    return {"n_points": (nr + 1) * (nt + 1) * (nz + 1), "n_tets": 5 * nr * nt * nz,
            "dims": [nr + 1, nt + 1, nz + 1], "n_cells": nr * nt * nz, "n_degenerate": 0,
            "index_dtype": index_dtype((nr + 1) * (nt + 1) * (nz + 1)).name}
