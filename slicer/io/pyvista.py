"""Meshes through pyvista/VTK: every format VTK reads, and conversion to and
from pyvista datasets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FieldError, MeshError
from ..mesh import TetMesh

VTK_TETRA = 10


def read_pyvista(path, *, cell_to_point=False) -> TetMesh:
    """Read any mesh file VTK reads (``pyvista.read``), validated first where VTK
    would crash on inconsistent counts (:mod:`.vtk_check`)."""
    data = read_dataset(path)
    return from_pyvista(data, source=str(path), cell_to_point=cell_to_point)


def read_dataset(path):
    """The pyvista dataset of a file VTK reads, after the structural checks of
    :mod:`.vtk_check` (legacy ``.vtk``) and :mod:`.vtk_xml` (XML formats);
    VTK's error reports during the read are a :class:`MeshError`."""
    path = Path(path)
    from .vtk_check import check_legacy_vtk
    from .vtk_xml import XML_SUFFIXES, check_vtk_xml
    if path.suffix.lower() == ".vtk":  # VTK's readers crash on inconsistent counts
        check_legacy_vtk(path)
    elif path.suffix.lower() in XML_SUFFIXES:
        check_vtk_xml(path)
    elif path.suffix.lower() == ".inp":
        from .ucd import check_avs_ucd
        check_avs_ucd(path)
    import pyvista as pv
    try:
        with pv.VtkErrorCatcher(raise_errors=False, send_to_logging=False) as caught:
            data = pv.read(str(path))
    except Exception as exc:  # VTK/pyvista raise many types
        raise MeshError(f"cannot read mesh: {exc}", path=path) from None
    if caught.error_events:  # VTK reports a bad file and returns what it got so far
        why = "; ".join(str(getattr(e, "alert", e)).strip()
                        for e in caught.error_events)[:300]
        raise MeshError(f"VTK could not read the file: {why}", path=path)
    return data


def from_pyvista(data, *, source=None, cell_to_point=False) -> TetMesh:
    """Convert a pyvista/VTK dataset to a :class:`TetMesh`.

    Non-tetrahedral cells are split into tetrahedra with pyvista's
    ``triangulate()`` (VTK's ``vtkDataSetTriangleFilter``); point arrays become
    fields (vectors as ``<name>_magnitude``); cell arrays are not point data
    and are only converted when ``cell_to_point`` is set.
    """
    import pyvista as pv

    source = source or "arrays"
    if isinstance(data, pv.MultiBlock):  # .vtm, .pvd, EnSight, Exodus: one dataset
        data = data.combine()
    if not isinstance(data, pv.DataSet):
        try:
            data = pv.wrap(data)
        except Exception:
            raise MeshError(f"cannot use {type(data).__name__} as a mesh", path=None) from None
        if data is None or not isinstance(data, pv.DataSet):
            raise MeshError("not a pyvista/VTK dataset",
                            path=None if source == "arrays" else source)
    if data.n_points == 0 or data.n_cells == 0:
        raise MeshError("mesh is empty: no points or no cells",
                        path=None if source == "arrays" else source)
    if cell_to_point and data.cell_data:
        data = data.cell_data_to_point_data(pass_cell_data=False)
    grid = data if isinstance(data, pv.UnstructuredGrid) else data.cast_to_unstructured_grid()
    types = np.asarray(grid.celltypes)
    from .vtk_check import cell_problem  # before any VTK filter touches bad cells
    offsets = grid.cell_offsets if hasattr(grid, "cell_offsets") else grid.offset  # pyvista < 0.45
    problem = cell_problem(offsets, grid.cell_connectivity, types, grid.n_points)
    if problem:
        raise MeshError(problem, path=None if source == "arrays" else source)
    if not np.all(types == VTK_TETRA):
        grid = grid.triangulate()
        types = np.asarray(grid.celltypes)
        keep = types == VTK_TETRA
        if not keep.any():
            raise MeshError("mesh has no 3D cells to split into tetrahedra",
                            path=None if source == "arrays" else source)
        if not keep.all():  # 2D cells (faces) left by triangulate
            grid = grid.extract_cells(np.flatnonzero(keep), pass_cell_ids=False,
                                      pass_point_ids=False)  # no vtkOriginal*Ids fields
    try:
        conn = np.asarray(grid.cells_dict[VTK_TETRA], dtype=np.int64)
    except ValueError as exc:  # inconsistent cell offsets
        raise MeshError(f"inconsistent cell connectivity: {exc}",
                        path=None if source == "arrays" else source) from None
    fields = {}
    for name in grid.point_data.keys():
        arr = np.asarray(grid.point_data[name])
        if arr.ndim == 1:
            fields[name] = arr
        elif arr.ndim == 2 and arr.shape[1] in (2, 3):
            fields[f"{name}_magnitude"] = np.linalg.norm(arr, axis=1)
    if not fields and grid.cell_data.keys() and not cell_to_point:
        names = ", ".join(grid.cell_data.keys())
        raise FieldError(f"the mesh has only cell data ({names}), which is not point data; "
                         "convert it with cell_to_point=True (--cell-to-point)",
                         path=None if source == "arrays" else source)
    return TetMesh.from_arrays(np.asarray(grid.points), conn, fields, source=str(source))


def to_pyvista(mesh, field=None):
    """A ``pyvista.UnstructuredGrid`` of the mesh (for VTK peers and export)."""
    import pyvista as pv
    cells = np.hstack([np.full((mesh.n_tets, 1), 4, np.int64), mesh.tets]).ravel()
    grid = pv.UnstructuredGrid(cells, np.full(mesh.n_tets, VTK_TETRA, np.uint8),
                               np.asarray(mesh.points))
    names = list(mesh.fields) if field is None else [field]
    for n in names:
        grid.point_data[n] = np.asarray(mesh.field(n))
    return grid


#: Compressors of :func:`write_vtk_xml` (VTK's XML writers' ``SetCompressorType``).
XML_COMPRESSORS = (None, "zlib", "lz4", "lzma")

#: Data modes of :func:`write_vtk_xml`: inline ASCII, inline base64 ("binary"),
#: appended raw bytes, appended base64.
XML_DATA_MODES = ("ascii", "binary", "appended", "appended-base64")


def write_vtk_xml(mesh, path, *, compressor="zlib", data_mode="appended",
                  header_type="UInt64", block_size=None, field=None):
    """Write a mesh as a ``.vtu`` file with VTK's XML writer, in any of its layouts.

    Parameters
    ----------
    mesh : TetMesh or pyvista.DataSet
    path : str or path
    compressor : {None, "zlib", "lz4", "lzma"}
    data_mode : {"ascii", "binary", "appended", "appended-base64"}
        Inline text, inline base64, appended raw bytes or appended base64.
    header_type : {"UInt32", "UInt64"}
    block_size : int, optional
        Uncompressed bytes per compressed block (VTK's default 32768).
    field : str, optional
        Only this field (default: all).
    """
    import vtk
    if compressor not in XML_COMPRESSORS:
        raise MeshError(f"compressor must be one of {XML_COMPRESSORS}, got {compressor!r}")
    if data_mode not in XML_DATA_MODES:
        raise MeshError(f"data_mode must be one of {', '.join(XML_DATA_MODES)}, "
                        f"got {data_mode!r}")
    grid = to_pyvista(mesh, field) if isinstance(mesh, TetMesh) else mesh
    w = vtk.vtkXMLUnstructuredGridWriter()
    w.SetInputData(grid)
    w.SetFileName(str(path))
    {None: w.SetCompressorTypeToNone, "zlib": w.SetCompressorTypeToZLib,
     "lz4": w.SetCompressorTypeToLZ4, "lzma": w.SetCompressorTypeToLZMA}[compressor]()
    (w.SetHeaderTypeToUInt64 if header_type == "UInt64" else w.SetHeaderTypeToUInt32)()
    if block_size is not None:
        w.SetBlockSize(int(block_size))
    if data_mode == "ascii":
        w.SetDataModeToAscii()
    elif data_mode == "binary":
        w.SetDataModeToBinary()
    else:
        w.SetDataModeToAppended()
        w.SetEncodeAppendedData(data_mode == "appended-base64")
    if not w.Write():
        raise MeshError("VTK could not write the file", path=path)
    return Path(path)
