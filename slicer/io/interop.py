"""pyvista objects from and to the toolkit's arrays, for ``TetMesh.from_pyvista`` /
``to_pyvista``, ``SliceStack.to_pyvista`` and ``RenderResult.to_pyvista_texture``.

This module knows the toolkit's types only by their attributes (it imports
neither :mod:`slicer.model.mesh` nor :mod:`slicer.model.stack`, which import it lazily), so
the import graph stays acyclic. See ``docs/pyvista.md``.
"""

from __future__ import annotations

import numpy as np

from ..errors import FieldError, MeshError

VTK_TETRA = 10


def dataset_arrays(data, *, source=None, cell_to_point=False):
    """``(points, tets, fields, source)`` of a pyvista/VTK dataset
    (:func:`dataset_parts` without its report)."""
    points, tets, fields, source, _ = dataset_parts(data, source=source,
                                                    cell_to_point=cell_to_point)
    return points, tets, fields, source


def dataset_parts(data, *, source=None, cell_to_point=False):
    """``(points, tets, fields, source, report)`` of a pyvista/VTK dataset.

    Non-tetrahedral cells are split into tetrahedra by VTK (:mod:`.cells`);
    point arrays become fields (vectors as ``<name>_magnitude``), bookkeeping
    arrays (ids, gmsh's tags, ...) never do; a dataset whose only data is in
    its cells gets it at the points, volume-weighted (one warning), or VTK's
    ``cell_data_to_point_data`` with ``cell_to_point``. ``report`` is what
    :func:`.cells.read_report` gives.
    """
    import pyvista as pv

    from . import cells

    source = source or "arrays"
    path = None if source == "arrays" else source
    if isinstance(data, pv.MultiBlock):  # .vtm, .pvd, EnSight, Exodus: one dataset
        data, names = cells.tag_blocks(data)
    else:
        names = []
    if not isinstance(data, pv.DataSet):
        try:
            data = pv.wrap(data)
        except Exception:
            raise MeshError(f"cannot use {type(data).__name__} as a mesh", path=None) from None
        if isinstance(data, pv.MultiBlock):
            data, names = cells.tag_blocks(data)
        if data is None or not isinstance(data, pv.DataSet):
            raise MeshError("not a pyvista/VTK dataset", path=path)
    if data.n_points == 0 or data.n_cells == 0:
        raise MeshError("mesh is empty: no points or no cells", path=path)
    if not names and cells.BLOCK_NAMES in data.field_data:  # meshio's cell sets
        names = [str(n) for n in data.field_data[cells.BLOCK_NAMES]]
    grid = data if isinstance(data, pv.UnstructuredGrid) else data.cast_to_unstructured_grid()
    types = np.asarray(grid.celltypes)
    from .vtk_check import cell_problem  # before any VTK filter touches bad cells
    offsets = grid.cell_offsets if hasattr(grid, "cell_offsets") else grid.offset  # pyvista < 0.45
    problem = cell_problem(offsets, grid.cell_connectivity, types, grid.n_points)
    if problem:
        raise MeshError(problem, path=path)
    cell_blocks = (np.asarray(grid.cell_data[cells.BLOCK_ARRAY]) if cells.BLOCK_ARRAY
                   in grid.cell_data else np.zeros(len(types), np.int32))
    blocks = cells.block_summary(types, cell_blocks, names)
    if not np.isin(types, list(cells.VOLUME_CELLS)).any():
        raise MeshError(cells.no_volume_message(blocks), path=path)
    report = {"blocks": blocks, "bookkeeping": cells.bookkeeping_arrays(grid),
              "units": array_units(grid)}
    from .vtk_log import vtk_messages
    with vtk_messages(path):
        grid, report["fields_from"] = _point_data(grid, cell_to_point, path)
        conn, t_types, t_blocks, report["higher_order"] = cells.split_tets(grid, path)
    conn, t_types, report["n_collapsed"] = cells.drop_collapsed(conn, t_types)
    report["cell_types"] = cells.split_summary(blocks, names, t_types, t_blocks, types,
                                               cell_blocks)
    _name_pyramid14(grid, types, report)
    from .higher_order import CORNERS_ONLY
    if CORNERS_ONLY in grid.field_data:  # orders VTK has no type for, by their corners
        report["higher_order"] = "corners"
    fields = point_fields(grid, True, path)
    return np.asarray(grid.points), conn, fields, str(source), report


def _name_pyramid14(grid, types, report):
    """gmsh's 14-node pyramids (type-27 cells with a base centre) named so."""
    from .higher_order import BASE_CENTRE
    if BASE_CENTRE not in grid.cell_data:
        return
    centre = np.asarray(grid.cell_data[BASE_CENTRE])
    if not (centre[np.asarray(types) == 27] >= 0).all():
        return
    old, new = "QuadraticPyramid", "QuadraticPyramid14"
    for table in [report["cell_types"]] + [b["cell_types"] for b in report["blocks"]]:
        if old in table:
            table[new] = table.pop(old)


def _point_data(grid, cell_to_point, path):
    """``(grid, fields_from)``: the grid with its data at the points: its point
    arrays when it has data there; else its cell arrays, volume-weighted (one
    warning) or by VTK's ``cell_data_to_point_data`` (``cell_to_point``)."""
    from . import cells
    point = cells.data_arrays(grid.point_data)
    cell = [n for n in cells.data_arrays(grid.cell_data)
            if np.asarray(grid.cell_data[n]).ndim == 1
            or np.asarray(grid.cell_data[n]).shape[1] in (2, 3)]
    if point and not cell_to_point:
        return grid, "points"
    if not cell:
        return grid, "points" if point else "none"
    if cell_to_point:
        src = grid.copy(deep=False)
        for n in list(src.cell_data.keys()):
            if n not in cell:
                del src.cell_data[n]
        conv = src.cell_data_to_point_data(pass_cell_data=False)
        out = grid.copy(deep=False)
        for n in conv.point_data.keys():
            out.point_data[n] = conv.point_data[n]
        return out, "cells, --cell-to-point"
    out = grid.copy(deep=False)
    for n, v in cells.volume_weighted(grid, cell).items():
        out.point_data[n] = v
    where = f"{path}: " if path else ""
    cells.warn_once(f"{where}the only data is in the cells ({', '.join(cell[:6])}"
                    f"{', ...' if len(cell) > 6 else ''}): rendering it averaged to the "
                    "points, weighted by cell volume (--cell-to-point: VTK's plain average)",
                    stacklevel=5)
    return out, "cells, volume-weighted"


def point_fields(data, cell_to_point, path, ids=None, what="mesh") -> dict:
    """``{name: (n,) float}`` of a dataset's point arrays (at points ``ids`` when
    given): scalars as they are, 2- and 3-vectors as ``<name>_magnitude``,
    bookkeeping arrays (:func:`.cells.is_bookkeeping`) left out; a dataset
    with only cell data is a :class:`FieldError` offering ``cell_to_point``."""
    from .cells import data_arrays
    fields = {}
    for name in data_arrays(data.point_data):
        arr = np.asarray(data.point_data[name])
        arr = arr if ids is None else arr[ids]
        if arr.ndim == 1:
            fields[name] = arr
        elif arr.ndim == 2 and arr.shape[1] in (2, 3):
            fields[f"{name}_magnitude"] = np.linalg.norm(arr, axis=1)
    cell = data_arrays(data.cell_data)
    if not fields and cell and not cell_to_point:
        raise FieldError(f"the {what} has only cell data ({', '.join(cell)}), which is not "
                         "point data; convert it with cell_to_point=True (--cell-to-point)",
                         path=path)
    return fields


def array_units(data) -> dict:
    """``{field: units}`` of a dataset's point and cell arrays that carry VTK's
    ``UNITS_LABEL`` (written by ParaView and VTK's XML writers), under the names
    :func:`point_fields` gives them (a vector's ``<name>_magnitude`` too)."""
    from vtkmodules.vtkCommonCore import vtkDataArray
    key = vtkDataArray.UNITS_LABEL()
    out = {}
    for attrs in (data.GetCellData(), data.GetPointData()):   # point data wins
        for i in range(attrs.GetNumberOfArrays()):
            arr = attrs.GetAbstractArray(i)
            info = arr.GetInformation() if arr is not None and arr.HasInformation() else None
            label = info.Get(key) if info is not None and info.Has(key) else None
            if label and str(label).strip():
                name = arr.GetName()
                out[name] = str(label).strip()
                if arr.GetNumberOfComponents() in (2, 3):
                    out[f"{name}_magnitude"] = out[name]
    return out


def set_array_units(data, units) -> None:
    """Write ``{name: units}`` on ``data``'s point arrays as VTK's ``UNITS_LABEL``."""
    from vtkmodules.vtkCommonCore import vtkDataArray
    key = vtkDataArray.UNITS_LABEL()
    for name, label in units.items():
        arr = data.GetPointData().GetAbstractArray(name)
        if arr is not None:
            arr.GetInformation().Set(key, str(label))


def grid(mesh, field=None):
    """A ``pyvista.UnstructuredGrid`` of a mesh's tetrahedra and point fields
    (all, or ``field``), the first field active."""
    import pyvista as pv
    cells = np.hstack([np.full((mesh.n_tets, 1), 4, np.int64), mesh.tets]).ravel()
    out = pv.UnstructuredGrid(cells, np.full(mesh.n_tets, VTK_TETRA, np.uint8),
                              np.asarray(mesh.points))
    names = list(mesh.fields) if field is None else [mesh.field_name(field)]
    for n in names:
        out.point_data[n] = np.asarray(mesh.field(n))
    set_array_units(out, {n: u for n, u in getattr(mesh, "units", {}).items() if n in names})
    if names:
        out.set_active_scalars(names[0])
    return out


def stack_blocks(stack, view=None):
    """A ``pyvista.MultiBlock`` with one ``PolyData`` per plane of a slice stack.

    Each block holds the plane's triangles with point arrays ``<field>`` (the
    scalar; ``"scalar"`` when the stack has no field name, active), ``edge_ids``
    and ``weights``, and field data ``depth``, ``spacing`` and ``plane_id``.
    Points are world coordinates when ``view`` (the view the stack was sliced
    with) is given, else view space (x, y, depth).
    """
    import pyvista as pv
    pts = np.asarray(stack.vertices, np.float64)
    if view is not None:
        pts = view.focal_point + pts @ view.basis  # rows right, up, direction
    name = stack.field or "scalar"
    blocks = pv.MultiBlock()
    vo, to = stack.vertex_offsets, stack.triangle_offsets
    for k in range(stack.n_planes):
        v0, v1, t0, t1 = int(vo[k]), int(vo[k + 1]), int(to[k]), int(to[k + 1])
        tris = np.asarray(stack.triangles[t0:t1], np.int64) - v0
        faces = np.hstack([np.full((len(tris), 1), 3, np.int64), tris]).ravel()
        poly = pv.PolyData(pts[v0:v1].copy(), faces=faces if len(tris) else None)
        poly.point_data[name] = np.asarray(stack.scalars[v0:v1], np.float64)
        poly.point_data["edge_ids"] = np.asarray(stack.edge_ids[v0:v1], np.int64)
        poly.point_data["weights"] = np.asarray(stack.weights[v0:v1], np.float64)
        poly.set_active_scalars(name)
        poly.field_data["depth"] = [float(stack.plane_depths[k])]
        poly.field_data["spacing"] = [float(stack.plane_spacing[k])]
        poly.field_data["plane_id"] = [int(stack.plane_ids[k])]
        blocks.append(poly, f"plane {k}")
    return blocks


def texture(image):
    """A ``pyvista.Texture`` of an (h, w, 3) image in [0, 1] (row 0 at the top)."""
    import pyvista as pv
    from ..images import to_uint8
    return pv.Texture(np.ascontiguousarray(to_uint8(image)))


def image_plane(view, size):
    """A ``pyvista.PolyData`` rectangle on the view's focal plane covering the
    image (``size`` (w, h)), with texture coordinates, so a pyvista scene can
    show a rendered image where the volume is."""
    import pyvista as pv
    w, h = view.half_extent(*size)
    c = view.focal_point
    right, up = view.right, view.view_up
    corners = np.array([c - w * right - h * up, c + w * right - h * up,
                        c + w * right + h * up, c - w * right + h * up])
    plane = pv.PolyData(corners, faces=[4, 0, 1, 2, 3])
    plane.active_texture_coordinates = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float64)
    return plane
