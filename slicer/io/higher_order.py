"""Higher-order cells as linear cells on their own nodes, conformally.

VTK's ``vtkCell::Triangulate`` of a quadratic hexahedron, wedge or pyramid
splits each cell by a pattern of its own node order, so two cells of a real
mesh (gmsh's, whose neighbours are oriented any way) split a shared face
differently: cracks (a gmsh mesh of hex20, wedge15, pyramid13 and tet10 had
120 unmatched faces inside). Here every higher-order cell becomes linear
cells first, by one rule per mesh:

* **subdivided** when every higher-order cell of the mesh has a node at the
  middle of each edge and of each quadrilateral face (10-node tets, 27-node
  hexahedra, 18-node wedges, 14-node pyramids): a tet into 8 tets, a
  hexahedron into 8 hexahedra, a wedge into 8 wedges, a pyramid into 6
  pyramids and 4 tets, through all the nodes (every node keeps its value);
* **split by its corners** otherwise (serendipity cells: 20-node hexahedra,
  15-node wedges, 13-node pyramids, ..., and every higher-order cell beside
  them, tets of order 3 and up too): the linear cell of its corner nodes
  (the other nodes carry no tet; exact volume for straight-sided cells).

Either way a face two cells share is cut into the same pieces from both
sides, and the linear cells are then split by VTK's ordered triangulator,
which cuts each quadrilateral by the global ids of its corners, the same way
from both sides. Lagrange and Bezier hexahedra and wedges are left to VTK.
"""

from __future__ import annotations

import numpy as np

TET, HEX, WEDGE, PYRAMID = 10, 12, 13, 14

#: Higher-order types split here; (VTK type, node count) -> their linear type.
CORNERS = {24: (TET, 4), 71: (TET, 4), 78: (TET, 4), 25: (HEX, 8), 29: (HEX, 8),
           33: (HEX, 8), 26: (WEDGE, 6), 31: (WEDGE, 6), 32: (WEDGE, 6),
           27: (PYRAMID, 5), 37: (PYRAMID, 5)}

#: Cell-data array of a 13-node quadratic pyramid (VTK type 27): the point id
#: of the centre of its base, or -1. gmsh's 14-node pyramid has no VTK type: it
#: becomes a type-27 cell with this array (:mod:`.meshio_formats`).
BASE_CENTRE = "__slicer_pyramid_base_centre"

#: The 8 tets of a 10-node tetrahedron (corners 0-3, mid-edge nodes 4-9 on the
#: edges (0,1), (1,2), (2,0), (0,3), (1,3), (2,3)): four corner tets and the
#: inner octahedron cut along its diagonal 4-9.
TET10 = np.array([[0, 4, 6, 7], [1, 5, 4, 8], [2, 6, 5, 9], [3, 8, 7, 9],
                  [4, 9, 5, 6], [4, 9, 6, 7], [4, 9, 7, 8], [4, 9, 8, 5]])


def _by_coords(pc, corners, maps):
    """Sub-cells of a cell whose nodes sit at parametric points ``pc``: the
    linear cell ``corners`` (parametric points of its corners) moved by each
    of ``maps`` (functions of a point)."""
    key = {tuple(np.round(p, 6)): i for i, p in enumerate(pc)}
    return np.array([[key[tuple(np.round(m(np.asarray(c, float)), 6))] for c in corners]
                     for m in maps])


def _shrink(o):
    return lambda c: np.asarray(o) + 0.5 * c


def _turned(h):  # the middle triangle of the cut, turned round in the plane
    return lambda c: np.array([0.5 - 0.5 * c[0], 0.5 - 0.5 * c[1], h + 0.5 * c[2]])


_HEX_PC = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1),
           (0, 1, 1)]
_HEX27_PC = _HEX_PC + [(.5, 0, 0), (1, .5, 0), (.5, 1, 0), (0, .5, 0), (.5, 0, 1), (1, .5, 1),
                       (.5, 1, 1), (0, .5, 1), (0, 0, .5), (1, 0, .5), (1, 1, .5), (0, 1, .5),
                       (0, .5, .5), (1, .5, .5), (.5, 0, .5), (.5, 1, .5), (.5, .5, 0),
                       (.5, .5, 1), (.5, .5, .5)]
#: The 8 hexahedra of a 27-node hexahedron (VTK's node order, type 29).
HEX27 = _by_coords(_HEX27_PC, _HEX_PC,
                   [_shrink((x, y, z)) for z in (0, .5) for y in (0, .5) for x in (0, .5)])

_WEDGE_PC = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1)]
_WEDGE18_PC = _WEDGE_PC + [(.5, 0, 0), (.5, .5, 0), (0, .5, 0), (.5, 0, 1), (.5, .5, 1),
                           (0, .5, 1), (0, 0, .5), (1, 0, .5), (0, 1, .5), (.5, 0, .5),
                           (.5, .5, .5), (0, .5, .5)]
#: The 8 wedges of an 18-node wedge (VTK's node order, type 32): the triangle
#: cut into 4 (the middle one turned round in its plane), in 2 layers.
WEDGE18 = _by_coords(_WEDGE18_PC, _WEDGE_PC,
                     [f(h) for h in (0, .5) for f in (
                         lambda h: _shrink((0, 0, h)), lambda h: _shrink((.5, 0, h)),
                         lambda h: _shrink((0, .5, h)), _turned)])

#: The 6 pyramids and 4 tets of a 14-node pyramid (VTK's 13-node order: base
#: 0-3, apex 4, mid-edge nodes 5-8 on the base edges (0,1), (1,2), (2,3), (3,0)
#: and 9-12 on (0,4) ... (3,4); 13 the centre of the base).
PYRAMID14_PYRAMIDS = np.array([
    [0, 5, 13, 8, 9], [5, 1, 6, 13, 10], [13, 6, 2, 7, 11], [8, 13, 7, 3, 12],
    [9, 10, 11, 12, 4], [9, 12, 11, 10, 13]])
PYRAMID14_TETS = np.array([[5, 10, 9, 13], [6, 11, 10, 13], [7, 12, 11, 13], [8, 9, 12, 13]])

#: Field-data array of a grid whose cells of order 3 and up (no VTK type for
#: them from meshio) were made linear by their corners (:mod:`.meshio_formats`):
#: their meshio names.
CORNERS_ONLY = "__slicer_corners_only"

#: gmsh's node order of its 14-node pyramid -> VTK's (13 nodes, then the base centre).
GMSH_PYRAMID14 = [0, 1, 2, 3, 4, 5, 8, 10, 6, 7, 9, 11, 12, 13]
#: gmsh's node order of its 18-node wedge -> VTK's (type 32); meshio keeps gmsh's.
GMSH_WEDGE18 = [0, 1, 2, 3, 4, 5, 6, 9, 7, 12, 14, 13, 8, 10, 11, 15, 17, 16]


def linearise(types, offsets, connectivity, centre=None):
    """Linear cells for the higher-order cells (:data:`CORNERS`) of a grid.

    Parameters
    ----------
    types, offsets, connectivity : arrays
        The grid's cell types, offsets (n + 1) and connectivity.
    centre : (n,) int array, optional
        :data:`BASE_CENTRE` of each cell (-1 where none).

    Returns
    -------
    (cells, owner, rule) : (dict, dict, str)
        ``cells`` {linear VTK type: (k, n) point ids}, ``owner`` {type: (k,)
        index of the cell each came from}, and ``rule`` ("subdivided" or
        "corners"; "" when there is no higher-order cell).
    """
    types = np.asarray(types)
    off = np.asarray(offsets, np.int64)
    conn = np.asarray(connectivity, np.int64)
    size = np.diff(off)
    centre = np.full(len(types), -1, np.int64) if centre is None else np.asarray(centre)
    ho = np.isin(types, list(CORNERS))
    if not ho.any():
        return {}, {}, ""
    full = ((np.isin(types, (24, 71, 78)) & (size == 10)) | (types == 29) | (types == 32)
            | ((types == 27) & (centre >= 0)))
    rule = "subdivided" if full[ho].all() else "corners"
    cells: dict = {}
    owner: dict = {}

    def add(t, nodes, ids):
        cells.setdefault(t, []).append(nodes)
        owner.setdefault(t, []).append(ids)

    def nodes_of(ids, n):
        return conn[off[ids][:, None] + np.arange(n)]

    for t in np.unique(types[ho]).tolist():
        ids = np.flatnonzero(types == t)
        lin, n = CORNERS[t]
        if rule == "corners":
            add(lin, nodes_of(ids, n), ids)
            continue
        if t in (24, 71, 78):
            nodes, pattern = nodes_of(ids, 10), TET10
        elif t == 29:
            nodes, pattern = nodes_of(ids, 27), HEX27
        elif t == 32:
            nodes, pattern = nodes_of(ids, 18), WEDGE18
        else:  # 14-node pyramid
            nodes = np.c_[nodes_of(ids, 13), centre[ids]]
            add(TET, nodes[:, PYRAMID14_TETS].reshape(-1, 4), np.repeat(ids, 4))
            pattern = PYRAMID14_PYRAMIDS
        add(lin, nodes[:, pattern].reshape(-1, pattern.shape[1]),
            np.repeat(ids, len(pattern)))
    return ({t: np.concatenate(v) for t, v in cells.items()},
            {t: np.concatenate(v) for t, v in owner.items()}, rule)
