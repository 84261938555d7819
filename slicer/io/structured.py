"""Structured grids of hexahedra split into tetrahedra in NumPy (conforming, int32).

ImageData (``.vti``, legacy structured points), RectilinearGrid, StructuredGrid
and PLOT3D grids are split here, block by block, never through VTK's
``triangulate()`` (which holds int64 copies of everything). Two splits:

* 5 tets per hex, alternating with the cell's parity ``(i + j + k) % 2``
  (:data:`FIVE_TETS`): every face diagonal joins the face's two points of even
  ``i + j + k``, so neighbouring hexes share their diagonals (conforming). The
  tets and their vertex order are VTK's (``vtkDataSetTriangleFilter`` on
  structured data), so PLOT3D meshes are the same as through VTK;
* 6 tets per hex, the Kuhn split along each hex's v0-v6 diagonal
  (:data:`KUHN_TETS`), the same in every hex (conforming too).

``stride`` keeps every ``stride``-th grid point along each axis (a quick look
at a huge grid). See ``docs/datasets.md``.
"""

from __future__ import annotations

import numpy as np

from ..model.edge_table import index_dtype

#: VTK hexahedron corner offsets (i, j, k), the order PLOT3D and VTK cells have.
HEX_CORNERS = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                        (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)])

#: The 6-tet Kuhn split of a hexahedron along its v0-v6 diagonal (conforming
#: across neighbours, every hex split the same way), in :data:`HEX_CORNERS` ids.
KUHN_TETS = np.array([(0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6),
                      (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6)])

#: VTK's alternating 5-tet split, for even and odd cells, in voxel corner ids
#: ``di + 2 dj + 4 dk``; the fifth tet of each joins the hex's four corners of
#: even ``i + j + k``.
FIVE_TETS = np.array([[(3, 1, 5, 0), (0, 3, 2, 6), (3, 5, 7, 6), (0, 6, 4, 5), (0, 3, 6, 5)],
                      [(0, 1, 2, 4), (1, 4, 5, 7), (1, 4, 7, 2), (1, 2, 7, 3), (2, 7, 6, 4)]])

#: Cells per block while splitting.
CELL_BLOCK = 1 << 14

_VOXEL = np.array([(v & 1, (v >> 1) & 1, v >> 2) for v in range(8)])


def _templates(dims, tets_per_hex, oriented=False):
    """(2, T, 4) point-id offsets of every tet corner from the cell's first point,
    for even and odd cells (``oriented``: vertices 2 and 3 swapped where the tet
    is negative in index space)."""
    ni, nj, _ = dims
    if tets_per_hex == 5:
        ijk = _VOXEL[FIVE_TETS]                       # (2, 5, 4, 3)
    elif tets_per_hex == 6:
        ijk = np.broadcast_to(HEX_CORNERS[KUHN_TETS], (2, 6, 4, 3))
    else:
        raise ValueError(f"tets_per_hex must be 5 or 6, got {tets_per_hex!r}")
    if oriented:
        d = ijk[..., 1:, :] - ijk[..., :1, :]
        neg = np.linalg.det(d.astype(float)) < 0
        ijk = ijk.copy()
        ijk[neg, 2], ijk[neg, 3] = ijk[neg, 3].copy(), ijk[neg, 2].copy()
    return ijk[..., 0] + ni * (ijk[..., 1] + nj * ijk[..., 2])


def hex_split(dims, tets_per_hex=5, *, i_fastest=True, oriented=False) -> np.ndarray:
    """Tet connectivity of a structured grid of points, split 5 or 6 per hex.

    Parameters
    ----------
    dims : (3,) int
        Points ``(ni, nj, nk)``, each at least 2; point ``(i, j, k)`` is
        ``i + ni * (j + nj * k)``.
    tets_per_hex : {5, 6}
    i_fastest : bool
        Hexes in VTK's cell order (``i`` fastest, the default); else ``k`` fastest.
    oriented : bool
        Every tet positive in index space (vertices 2 and 3 of the others
        swapped), hence positive for any orientation-preserving grid.

    Returns
    -------
    (T * (ni - 1) * (nj - 1) * (nk - 1), 4) int32 (int64 beyond 2^31 points)
        Hex-major, ``T`` tets per hex.
    """
    ni, nj, nk = (int(d) for d in dims)
    if min(ni, nj, nk) < 2:
        raise ValueError(f"a grid of {ni} x {nj} x {nk} points has no hexahedra")
    tpl = _templates((ni, nj, nk), tets_per_hex, oriented)
    ci, cj, ck = ni - 1, nj - 1, nk - 1
    n_cells = ci * cj * ck
    t = tpl.shape[1]
    out = np.empty((n_cells * t, 4), index_dtype(ni * nj * nk))
    for c0 in range(0, n_cells, CELL_BLOCK):
        c = np.arange(c0, min(c0 + CELL_BLOCK, n_cells), dtype=np.int64)
        if i_fastest:
            rest, i = np.divmod(c, ci)
            k, j = np.divmod(rest, cj)
        else:
            rest, k = np.divmod(c, ck)
            i, j = np.divmod(rest, cj)
        base = i + ni * (j + nj * k)
        parity = (i + j + k) & 1
        out[c0 * t:(c0 + len(c)) * t] = (base[:, None, None] + tpl[parity]).reshape(-1, 4)
    return out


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
    (6 * (ni - 1) * (nj - 1) * (nk - 1), 4) int32 (int64 beyond 2^31 points)
        Hex-major, six tets per hex.
    """
    return hex_split(shape, 6, i_fastest=i_fastest)


def check_stride(stride, path=None) -> int:
    """``stride`` as a positive int, or a :class:`MeshError` naming the option."""
    from ..errors import MeshError
    try:
        ok = not isinstance(stride, bool) and int(stride) == stride and int(stride) >= 1
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise MeshError(f"stride must be a positive integer (--stride K keeps every K-th "
                        f"grid point along each axis), got {stride!r}", path=path)
    return int(stride)


def stride_ids(dims, stride):
    """The points kept by ``stride``: every ``stride``-th along each axis, and the
    last one (so the grid keeps its extent and an O-grid its seam).

    Returns
    -------
    dims : (3,) tuple of int
        The strided grid's points per axis.
    axes : tuple of three (n_a,) int64
        The kept indices along each axis.
    """
    axes = tuple(np.unique(np.r_[np.arange(0, int(n), int(stride)), int(n) - 1]).astype(np.int64)
                 for n in dims)
    return tuple(len(a) for a in axes), axes


def strided_ids(dims, axes) -> np.ndarray:
    """(n',) int64: flat ids (``i + ni * (j + nj * k)`` of ``dims``) of the points
    on the grid of ``axes``, i fastest."""
    ni, nj, _ = (int(d) for d in dims)
    ai, aj, ak = axes
    return (ai[None, None, :] + ni * (aj[None, :, None] + nj * ak[:, None, None])).reshape(-1)


def grid_bytes(dims, tets_per_hex=5, n_fields=1) -> int:
    """Estimated bytes of the mesh of a grid of ``dims`` points: float64 points and
    fields, the tets, and the edge table (about 7 edges per point)."""
    n = int(np.prod([int(d) for d in dims], dtype=np.int64))
    cells = int(np.prod([max(int(d) - 1, 0) for d in dims], dtype=np.int64))
    isz = index_dtype(n).itemsize
    return int(n * (24 + 8 * n_fields) + cells * tets_per_hex * 4 * isz + n * 7 * 2 * isz)
