"""VTK cells in, tetrahedra out, and what a file held: its blocks and element
types, which arrays are bookkeeping, cell data at the points by volume.

Linear cells (hexahedra, wedges, pyramids, pentagonal and hexagonal prisms,
voxels, polyhedra) are split by VTK's ``vtkDataSetTriangleFilter``
(pyvista's ``triangulate()``), whose ordered triangulator orders each cell's
points by their global ids, so that two cells sharing a face split it the
same way (no cracks). Quadratic cells become linear cells first
(:mod:`.higher_order`: subdivided through all their nodes, or split by their
corners), because VTK's own split of them follows each cell's node order and
cracks real meshes; Lagrange and Bezier hexahedra and wedges are left to
VTK. ``docs/datasets.md`` ("Formats and cell types") has the table of what
is read and tested.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import MeshError, SlicerWarning

VTK_TETRA = 10

#: Names of VTK's 3D cell types (its class names without ``vtk``).
VOLUME_CELLS = {
    10: "Tetra", 11: "Voxel", 12: "Hexahedron", 13: "Wedge", 14: "Pyramid",
    15: "PentagonalPrism", 16: "HexagonalPrism", 24: "QuadraticTetra",
    25: "QuadraticHexahedron", 26: "QuadraticWedge", 27: "QuadraticPyramid",
    29: "TriQuadraticHexahedron", 31: "QuadraticLinearWedge",
    32: "BiQuadraticQuadraticWedge", 33: "BiQuadraticQuadraticHexahedron",
    37: "TriQuadraticPyramid", 41: "ConvexPointSet", 42: "Polyhedron",
    71: "LagrangeTetra", 72: "LagrangeHexahedron", 73: "LagrangeWedge",
    78: "BezierTetra", 79: "BezierHexahedron", 80: "BezierWedge",
}

#: Names of the 0-, 1- and 2-D cell types a volume file carries for its boundaries.
OTHER_CELLS = {
    1: "Vertex", 2: "PolyVertex", 3: "Line", 4: "PolyLine", 5: "Triangle",
    6: "TriangleStrip", 7: "Polygon", 8: "Pixel", 9: "Quad", 21: "QuadraticEdge",
    22: "QuadraticTriangle", 23: "QuadraticQuad", 28: "BiQuadraticQuad",
    30: "QuadraticLinearQuad", 34: "BiQuadraticTriangle", 35: "CubicLine",
    36: "QuadraticPolygon", 68: "LagrangeCurve", 69: "LagrangeTriangle",
    70: "LagrangeQuadrilateral", 75: "BezierCurve", 76: "BezierTriangle",
    77: "BezierQuadrilateral",
}

#: Arrays that number or tag things rather than measure them: never fields.
BOOKKEEPING_NAMES = frozenset({
    "PointId", "PointIds", "CellId", "CellIds", "GlobalNodeId", "GlobalElementId",
    "PedigreeNodeId", "PedigreeElementId", "ObjectId", "ElementBlockIds", "BlockId",
    "SourceElementId", "SourceElementSide", "vtkIdFilter_Ids", "vtkCompositeIndex",
    "vtkBlockColors", "vtkValidPointMask", "vtkProcessId", "vtkOriginalIndices",
    "cell_tags", "CellEntityIds",
})

#: Prefixes of bookkeeping arrays: VTK's ``vtkOriginal*Ids``/``vtkGhostType`` and
#: meshio's per-format tags (``gmsh:physical``, ``medit:ref``, ...).
BOOKKEEPING_PREFIXES = ("vtkOriginal", "vtkGhost", "gmsh:", "medit:", "tetgen:", "flac3d:",
                        "ugrid:", "su2:", "avsucd:", "nastran:", "abaqus:", "ansys:",
                        "permas:", "netgen:", "xdmf:")

#: Cell arrays this module adds to follow cells through the split.
BLOCK_ARRAY, TYPE_ARRAY = "__slicer_block", "__slicer_type"
#: Cell arrays of ours (:data:`.higher_order.BASE_CENTRE` too): never fields.
_OURS = (BLOCK_ARRAY, TYPE_ARRAY, "__slicer_pyramid_base_centre")
#: Field-data array naming the blocks of :data:`BLOCK_ARRAY` (meshio's cell sets).
BLOCK_NAMES = "__slicer_block_names"


def is_bookkeeping(name) -> bool:
    """Whether an array name is bookkeeping (ids, tags, ghost flags), not data."""
    name = str(name)
    return name in BOOKKEEPING_NAMES or name.startswith(BOOKKEEPING_PREFIXES)


def cell_name(t) -> str:
    """VTK's name of a cell type (``12`` -> ``"Hexahedron"``)."""
    t = int(t)
    return VOLUME_CELLS.get(t) or OTHER_CELLS.get(t) or f"type {t}"


# ------------------------------------------------------------------ blocks
def leaves(data, prefix=""):
    """``[(name, dataset)]`` of a MultiBlock's non-empty leaves, nested names
    joined by ``/``."""
    import pyvista as pv
    out = []
    for i in range(data.n_blocks):
        b = data[i]
        name = data.get_block_name(i) or f"block {i}"
        name = f"{prefix}{name}"
        if isinstance(b, pv.MultiBlock):
            out += leaves(b, prefix=f"{name}/")
        elif b is not None and b.n_points and b.n_cells:
            out.append((name, b))
    return out


def tag_blocks(data):
    """``(dataset, block names)``: a MultiBlock combined into one grid whose cell
    array :data:`BLOCK_ARRAY` numbers the leaf each cell came from; any other
    dataset as it is, with no block names."""
    import pyvista as pv
    if not isinstance(data, pv.MultiBlock):
        return data, []
    parts = leaves(data)
    if not parts:
        return data.combine(), []
    tagged = pv.MultiBlock()
    for k, (name, b) in enumerate(parts):
        b = b.copy(deep=False)
        b.cell_data[BLOCK_ARRAY] = np.full(b.n_cells, k, np.int32)
        tagged.append(b, name)
    return tagged.combine(), [name for name, _ in parts]


def block_summary(types, block_ids, names) -> list[dict]:
    """``[{"name", "cell_types": {name: count}}]`` of each block (one unnamed
    block when there are no names)."""
    types = np.asarray(types)
    if not names:
        block_ids, names = np.zeros(len(types), np.int64), [""]
    out = []
    for k, name in enumerate(names):
        t = types[block_ids == k]
        u, c = np.unique(t, return_counts=True)
        out.append({"name": name, "cell_types": {cell_name(a): int(b) for a, b in zip(u, c)}})
    return out


def no_volume_message(blocks) -> str:
    """``no volume cells`` and what each block holds instead."""
    def one(b):
        kinds = ", ".join(f"{n} {t}" for t, n in b["cell_types"].items()) or "no cells"
        return f"{b['name']!r} ({kinds})" if b["name"] else kinds
    what = "; ".join(one(b) for b in blocks[:8]) + ("; ..." if len(blocks) > 8 else "")
    return (f"no volume cells: the mesh has no 3D cells to split into tetrahedra, only "
            f"surface, line or point cells ({what})")


# ------------------------------------------------------------------ fields
def data_arrays(attrs):
    """Names of an attribute set's arrays that are data, not bookkeeping."""
    return [n for n in attrs.keys()
            if not is_bookkeeping(n) and n not in _OURS]


def bookkeeping_arrays(data) -> list[str]:
    """Names of the point and cell arrays of ``data`` that are bookkeeping."""
    names = list(data.point_data.keys()) + list(data.cell_data.keys())
    return list(dict.fromkeys(n for n in names if is_bookkeeping(n) and
                              not n.startswith("__slicer_")))


def cell_volumes(grid) -> np.ndarray:
    """(c,) float64: unsigned volume of each cell of an unstructured grid (VTK's
    ``vtkCellSizeFilter``; 0 for cells that are not 3D)."""
    sizes = grid.compute_cell_sizes(length=False, area=False, volume=True,
                                    vertex_count=False)
    return np.abs(np.asarray(sizes.cell_data["Volume"], np.float64))


def volume_weighted(grid, names) -> dict:
    """``{name: (n,) float}``: each cell array of ``names`` at the points, the
    average of the cells around each point weighted by their volumes (points
    of no 3D cell get the plain average of their cells). Vectors give their
    magnitude as ``<name>_magnitude``."""
    vol = cell_volumes(grid)
    off = np.asarray(grid.cell_offsets, np.int64)
    conn = np.asarray(grid.cell_connectivity, np.int64)
    owner = np.repeat(np.arange(grid.n_cells), np.diff(off))
    w = vol[owner]
    wsum = np.bincount(conn, w, grid.n_points)
    ones = np.bincount(conn, None, grid.n_points)
    out = {}
    for name in names:
        arr = np.asarray(grid.cell_data[name], np.float64)
        if arr.ndim == 2 and arr.shape[1] in (2, 3):
            arr, name = np.linalg.norm(arr, axis=1), f"{name}_magnitude"
        elif arr.ndim != 1:
            continue
        v = arr[owner]
        by_vol = np.bincount(conn, w * v, grid.n_points)
        plain = np.bincount(conn, v, grid.n_points)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[name] = np.where(wsum > 0, by_vol / np.where(wsum > 0, wsum, 1),
                                 plain / np.maximum(ones, 1))
    return out


# ------------------------------------------------------------------- split
def split_tets(grid, path=None):
    """``(tets, cell types, block ids, rule)``: the (m, 4) int64 tetrahedra of
    an unstructured grid, on its own points, per tet the VTK type and block of
    the cell it came from, and how its higher-order cells were split
    (``"subdivided"``, ``"corners"`` or ``""``: none).

    Higher-order cells become linear cells here first (:mod:`.higher_order`:
    subdivided through all their nodes, or split by their corners; VTK's own
    split of them does not match across faces); every other cell, and those
    linear cells, by VTK's ``triangulate()`` (tets of split cells that repeat
    a vertex, from collapsed cells, are dropped afterwards by
    :func:`drop_collapsed`).
    """
    from .higher_order import BASE_CENTRE, CORNERS, linearise
    types = np.asarray(grid.celltypes)
    blocks = (np.asarray(grid.cell_data[BLOCK_ARRAY]) if BLOCK_ARRAY in grid.cell_data
              else np.zeros(len(types), np.int32))
    centre = (np.asarray(grid.cell_data[BASE_CENTRE]) if BASE_CENTRE in grid.cell_data
              else None)
    ho = np.isin(types, list(CORNERS))
    lin, owner, rule = linearise(types, grid.cell_offsets, grid.cell_connectivity, centre)
    parts = []
    if np.all(types[~ho] == VTK_TETRA):
        if (~ho).any():
            conn, own = _cell_points(grid, np.flatnonzero(~ho))
            parts.append((conn, types[own], blocks[own]))
    elif np.isin(types[~ho], list(VOLUME_CELLS)).any():
        parts.append(_vtk_split(grid, ho, path))
    if VTK_TETRA in lin:
        own = owner.pop(VTK_TETRA)
        parts.append((lin.pop(VTK_TETRA), types[own], blocks[own]))
    if lin:
        parts.append(_vtk_split(_linear_grid(grid, lin, owner, types, blocks),
                                np.zeros(sum(len(v) for v in lin.values()), bool), path))
    if not parts or not sum(len(c) for c, _, _ in parts):
        raise MeshError("mesh has no 3D cells to split into tetrahedra", path=path)
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3)) + (rule,)


def _linear_grid(grid, lin, owner, types, blocks):
    """An unstructured grid on ``grid``'s points of the linear cells ``lin``
    ({type: (k, n) ids}), tagged with the type and block of the cell each came
    from."""
    import pyvista as pv
    stream, ctypes, own = [], [], []
    for t, conn in lin.items():
        stream.append(np.hstack([np.full((len(conn), 1), conn.shape[1]), conn]).ravel())
        ctypes.append(np.full(len(conn), t, np.uint8))
        own.append(owner[t])
    out = pv.UnstructuredGrid(np.concatenate(stream), np.concatenate(ctypes),
                              np.asarray(grid.points))
    own = np.concatenate(own)
    out.cell_data[TYPE_ARRAY] = types[own].astype(np.int32)
    out.cell_data[BLOCK_ARRAY] = blocks[own].astype(np.int32)
    return out


def _vtk_split(grid, skip, path):
    """``(tets, types, blocks)`` of VTK's ``triangulate()`` of the cells of
    ``grid`` but ``skip`` (2D cells give triangles, dropped)."""
    tagged = grid.copy(deep=False)
    if TYPE_ARRAY not in tagged.cell_data:
        tagged.cell_data[TYPE_ARRAY] = np.asarray(grid.celltypes).astype(np.int32)
    if BLOCK_ARRAY not in tagged.cell_data:
        tagged.cell_data[BLOCK_ARRAY] = np.zeros(grid.n_cells, np.int32)
    tagged.point_data[_PID] = np.arange(grid.n_points, dtype=np.int64)  # maps points back
    if skip.any():
        tagged = tagged.extract_cells(np.flatnonzero(~skip), pass_cell_ids=False,
                                      pass_point_ids=False)
    out = tagged.triangulate()
    keep = np.asarray(out.celltypes) == VTK_TETRA
    if not keep.all():  # 2D cells (faces) left by triangulate
        out = out.extract_cells(np.flatnonzero(keep), pass_cell_ids=False,
                                pass_point_ids=False)  # no vtkOriginal*Ids fields
    try:
        conn = np.asarray(out.cells_dict[VTK_TETRA], dtype=np.int64)
    except (ValueError, KeyError) as exc:  # inconsistent cell offsets
        raise MeshError(f"inconsistent cell connectivity: {exc}", path=path) from None
    conn = np.asarray(out.point_data[_PID], np.int64)[conn]
    return conn, np.asarray(out.cell_data[TYPE_ARRAY]), np.asarray(out.cell_data[BLOCK_ARRAY])


_PID = "__slicer_point_id_of_split"


def _cell_points(grid, ids):
    """``(conn, owner)``: the (k, 4) point ids of the tets ``ids`` of ``grid``
    and the cell of each row."""
    off = np.asarray(grid.cell_offsets, np.int64)
    conn = np.asarray(grid.cell_connectivity, np.int64)
    ids = np.asarray(ids, np.int64)
    return conn[off[ids][:, None] + np.arange(4)], ids


def drop_collapsed(conn, t_types):
    """``(conn, t_types, dropped)``: tets split from non-tet cells that repeat a
    vertex removed (a collapsed hexahedron written as a wedge, ...)."""
    s = np.sort(conn, axis=1)
    rep = (s[:, 1:] == s[:, :-1]).any(axis=1) & (t_types != VTK_TETRA)
    if not rep.any():
        return conn, t_types, 0
    return conn[~rep], t_types[~rep], int(rep.sum())


def split_summary(blocks, names, t_types, t_blocks, types, cell_blocks) -> dict:
    """The ``cell_types`` and per-block ``n_tets`` of a split: how many cells
    of each type there were and how many tets they became."""
    types = np.asarray(types)
    vol = np.isin(types, list(VOLUME_CELLS))
    out = {}
    u, c = np.unique(types[vol], return_counts=True)
    tu, tc = np.unique(t_types, return_counts=True)
    tets = dict(zip(tu.tolist(), tc.tolist()))
    for a, b in zip(u.tolist(), c.tolist()):
        out[cell_name(a)] = {"cells": int(b), "tets": int(tets.get(a, 0))}
    for k, b in enumerate(blocks):
        b["n_tets"] = int(np.count_nonzero(t_blocks == k)) if names else int(len(t_types))
    return out


def warn_once(message, stacklevel=3):
    """A :func:`warnings.warn` (the CLI prints each text once)."""
    warnings.warn(message, SlicerWarning, stacklevel=stacklevel)


# ----------------------------------------------------------------- reports
import weakref  # noqa: E402

_REPORTS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def attach_report(mesh, report):
    """Remember what was read for ``mesh`` (:func:`read_report`); returns ``mesh``."""
    if report is not None:
        _REPORTS[mesh] = report
    return mesh


def read_report(mesh):
    """What the reader found for a mesh it returned, or None: a dict with
    ``blocks`` (``[{"name", "cell_types", "n_tets"}]``), ``cell_types``
    (``{name: {"cells", "tets"}}``), ``bookkeeping`` (array names that are not
    fields), ``fields_from`` (``"points"``, ``"cells, volume-weighted"``,
    ``"cells, --cell-to-point"``, ``"none: constant density"``),
    ``higher_order`` (``"subdivided"``, ``"corners"`` or ``""``: how the
    higher-order cells were split, :mod:`.higher_order`) and ``n_collapsed``
    (zero-volume tets of collapsed cells dropped)."""
    return _REPORTS.get(mesh)
