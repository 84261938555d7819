"""Structured grids of hexahedra split into tetrahedra (NumPy, conforming)."""

from __future__ import annotations

import numpy as np

#: VTK hexahedron corner offsets (i, j, k), the order PLOT3D and VTK cells have.
HEX_CORNERS = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                        (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)])

#: The 6-tet Kuhn split of a hexahedron along its v0-v6 diagonal (conforming
#: across neighbours, every hex split the same way).
KUHN_TETS = np.array([(0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6),
                      (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6)])


def structured_tets(shape, *, i_fastest=False) -> np.ndarray:
    """Tet connectivity (6 per hex, :data:`KUHN_TETS`) of a structured point grid.

    Parameters
    ----------
    shape : (3,) int
        Points ``(ni, nj, nk)``, point ``(i, j, k)`` indexed ``i + ni * (j + nj * k)``.
    i_fastest : bool
        Hexes in VTK's cell order (``i`` fastest); default ``k`` fastest.

    Returns
    -------
    (6 * (ni - 1) * (nj - 1) * (nk - 1), 4) int64
        Hex-major, six tets per hex.
    """
    ni, nj, nk = (int(d) for d in shape)
    i, j, k = np.meshgrid(np.arange(ni - 1), np.arange(nj - 1), np.arange(nk - 1),
                          indexing="ij")
    order = "F" if i_fastest else "C"
    base = np.stack([i.ravel(order=order), j.ravel(order=order), k.ravel(order=order)],
                    axis=1)
    corners = base[:, None, :] + HEX_CORNERS[None]
    ids = corners[..., 0] + ni * (corners[..., 1] + nj * corners[..., 2])
    return ids[:, KUHN_TETS].reshape(-1, 4).astype(np.int64)
