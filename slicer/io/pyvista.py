"""Meshes through pyvista/VTK: every format VTK reads, and conversion to and
from pyvista datasets. Structured grids (ImageData, RectilinearGrid,
StructuredGrid) are split into tets in NumPy (:mod:`.structured`), after a
memory estimate from the file's header."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..errors import MeshError
from ..memory import check_fits
from ..model.mesh import TetMesh
from .interop import dataset_parts, grid, point_fields
from .structured import check_stride, grid_bytes, hex_split, stride_ids, strided_ids
from .vtk_log import raise_errors, vtk_messages


def read_pyvista(path, *, cell_to_point=False, stride=1) -> TetMesh:
    """Read any mesh file VTK reads (``pyvista.read``), validated first where VTK
    would crash on inconsistent counts (:mod:`.vtk_check`); a structured grid
    larger than memory is refused before it is read (``stride`` keeps every
    ``stride``-th point along each axis)."""
    data = read_dataset(path, stride=stride)
    mesh = from_pyvista(data, source=str(path), cell_to_point=cell_to_point, stride=stride)
    return constant_density(mesh, path)


def read_dataset(path, *, stride=1):
    """The pyvista dataset of a file VTK reads, after the structural checks of
    :mod:`.vtk_check` (legacy ``.vtk``) and :mod:`.vtk_xml` (XML formats) and,
    for a structured grid, the memory estimate from its header (with ``stride``);
    VTK's error reports during the read are a :class:`MeshError`."""
    path = Path(path)
    from .vtk_check import check_legacy_vtk
    from .vtk_xml import XML_SUFFIXES, check_vtk_xml
    stride = check_stride(stride, path)
    dims = None
    if path.suffix.lower() == ".vtk":  # VTK's readers crash on inconsistent counts
        info = check_legacy_vtk(path)
        if info["dataset"] in _LEGACY_STRUCTURED:
            dims = info["dims"]
    elif path.suffix.lower() in XML_SUFFIXES:
        check_vtk_xml(path)
        dims = xml_whole_extent(path)
    elif path.suffix.lower() == ".inp":
        from .ucd import check_avs_ucd
        check_avs_ucd(path)
    if dims is not None:
        check_grid_memory(dims, stride, path)
    import pyvista as pv
    try:
        with vtk_messages(path) as caught:
            data = pv.read(str(path))
    except Exception as exc:  # VTK/pyvista raise many types
        raise MeshError(f"cannot read mesh: {exc}", path=path) from None
    # VTK reports a bad file and returns what it got so far
    raise_errors(caught, "VTK could not read the file", path)
    return data


def from_pyvista(data, *, source=None, cell_to_point=False, stride=1) -> TetMesh:
    """Convert a pyvista/VTK dataset to a :class:`TetMesh`.

    Structured grids (ImageData, RectilinearGrid, StructuredGrid) are split 5
    tets per hex in NumPy (:func:`.structured.hex_split`; ``stride`` keeps
    every ``stride``-th point along each axis); other datasets as
    :func:`.interop.dataset_arrays` does (non-tetrahedral cells split by VTK,
    vectors as ``<name>_magnitude``, cell data only with ``cell_to_point``).
    """
    import pyvista as pv

    source = source or "arrays"
    stride = check_stride(stride, None if source == "arrays" else source)
    if isinstance(data, (pv.ImageData, pv.RectilinearGrid, pv.StructuredGrid)):
        return _from_grid(data, source, cell_to_point, stride)
    if stride != 1:
        raise MeshError("stride applies to structured grids (ImageData, RectilinearGrid, "
                        f"StructuredGrid, PLOT3D); this is a {type(data).__name__}",
                        path=None if source == "arrays" else source)
    points, tets, fields, source, report = dataset_parts(data, source=source,
                                                         cell_to_point=cell_to_point)
    from .cells import attach_report
    return attach_report(TetMesh.from_arrays(points, tets, fields, source=source,
                                             units=report.get("units")), report)


#: The field a mesh file without data is rendered with (:func:`constant_density`).
CONSTANT_FIELD = "density"


def constant_density(mesh, path):
    """A mesh read from a file with no field at all gets a constant field
    :data:`CONSTANT_FIELD` (1 everywhere: a uniform absorbing medium, whose
    image shows the volume's depth) and one warning, so that it never renders
    as an all-black image; a mesh with fields is returned as it is."""
    if mesh.fields:
        return mesh
    from .cells import attach_report, read_report, warn_once
    report = read_report(mesh)
    kept = f" (bookkeeping arrays are not data: {', '.join(report['bookkeeping'][:4])})" \
        if report and report.get("bookkeeping") else ""
    warn_once(f"{path}: no point or cell field{kept}: rendering a constant density "
              f"({CONSTANT_FIELD!r} = 1)", stacklevel=4)
    ones = np.ones(mesh.n_points)
    ones.flags.writeable = False
    out = dataclasses.replace(mesh, fields=MappingProxyType({CONSTANT_FIELD: ones}))
    if report is not None:
        report = dict(report, fields_from="none: constant density")
    return attach_report(out, report)


_LEGACY_STRUCTURED = ("STRUCTURED_POINTS", "STRUCTURED_GRID", "RECTILINEAR_GRID")
_EXTENT = re.compile(rb'<(?:ImageData|RectilinearGrid|StructuredGrid)\b[^>]*?WholeExtent\s*=\s*"([^"]*)"')


def xml_whole_extent(path):
    """Points per axis of a VTK XML structured file's ``WholeExtent`` (from its
    header), or None for other files."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    m = _EXTENT.search(head)
    if not m:
        return None
    e = [int(v) for v in m.group(1).split()]
    return [e[2 * i + 1] - e[2 * i] + 1 for i in range(3)]


def check_grid_memory(dims, stride, path):
    """Refuse a structured grid whose mesh cannot fit, before reading it."""
    new_dims = stride_ids(dims, stride)[0]
    n = int(np.prod(dims, dtype=np.int64))
    check_fits(grid_bytes(new_dims) + 16 * n,
               f"the {dims[0]} x {dims[1]} x {dims[2]} grid"
               + (f" (stride {stride}: {new_dims[0]} x {new_dims[1]} x {new_dims[2]})"
                  if stride > 1 else f" ({5 * np.prod([d - 1 for d in dims]):,} tets)"),
               error=MeshError,
               hint=f"load it with --stride {max(2, 2 * stride)} (keeps every "
                    f"{max(2, 2 * stride)}th point per axis; mesh.stride in a scene)")


def _from_grid(data, source, cell_to_point, stride):
    """A structured pyvista grid as a :class:`TetMesh`, split in NumPy."""
    import pyvista as pv
    path = None if source == "arrays" else source
    dims = tuple(int(d) for d in data.dimensions)
    if min(dims) < 2:
        raise MeshError(f"a {dims[0]} x {dims[1]} x {dims[2]} grid has no 3D cells to split "
                        "into tetrahedra", path=path)
    from .cells import data_arrays, warn_once
    from .interop import array_units
    units = array_units(data)
    if cell_to_point and data.cell_data:
        data = data.cell_data_to_point_data(pass_cell_data=False)
    elif not data_arrays(data.point_data) and data_arrays(data.cell_data):
        warn_once(f"{path + ': ' if path else ''}the only data is in the cells "
                  f"({', '.join(data_arrays(data.cell_data)[:6])}): rendering it averaged "
                  "to the points (VTK's cell_data_to_point_data)", stacklevel=4)
        data = data.cell_data_to_point_data(pass_cell_data=False)
    new_dims, axes = stride_ids(dims, stride)
    ids = None if stride == 1 else strided_ids(dims, axes)
    if isinstance(data, pv.StructuredGrid):
        points = np.asarray(data.points)
        points = points if ids is None else points[ids]
    else:
        if isinstance(data, pv.RectilinearGrid):
            coords = [np.asarray(c, np.float64)[a] for c, a in zip((data.x, data.y, data.z), axes)]
            origin, direction = np.zeros(3), np.eye(3)
        else:
            coords = [a * float(s) for a, s in zip(axes, data.spacing)]
            origin = np.asarray(data.origin, np.float64)
            direction = np.asarray(getattr(data, "direction_matrix", np.eye(3)), np.float64)
        points = _grid_points(coords, origin, direction)
    fields = point_fields(data, cell_to_point, path, ids, what="grid")
    tets = hex_split(new_dims, 5)
    ghost = data.cell_data.get("vtkGhostType") if stride == 1 else None
    whole = True
    if ghost is not None and (np.asarray(ghost) & _HIDDEN_CELL).any():
        tets = tets.reshape(-1, 5, 4)[(np.asarray(ghost) & _HIDDEN_CELL) == 0].reshape(-1, 4)
        whole = False
    mesh = TetMesh.from_arrays(points, tets, fields, source=str(source), units=units)
    if whole and mesh.n_degenerate == 0:  # every hex's tets: the edge table follows the grid
        mesh = dataclasses.replace(mesh, grid=(tuple(new_dims), 5))
    return mesh


#: VTK's ghost-array bit of a blanked cell (``vtkDataSetAttributes::HIDDENCELL``).
_HIDDEN_CELL = 32


def _grid_points(coords, origin, direction):
    """(n, 3) float64: ``origin + direction @ (x_i, y_j, z_k)``, i fastest."""
    x, y, z = coords
    out = np.empty((len(z), len(y), len(x), 3))
    identity = np.array_equal(direction, np.eye(3))
    for a in range(3):
        d = direction[a]
        if identity:
            comp = [x, y, z][a]
            shape = [(1, 1, -1), (1, -1, 1), (-1, 1, 1)][a]
            out[..., a] = origin[a] + comp.reshape(shape)
        else:
            out[..., a] = (origin[a] + d[0] * x[None, None, :] + d[1] * y[None, :, None]
                           + d[2] * z[:, None, None])
    return out.reshape(-1, 3)


def to_pyvista(mesh, field=None):
    """A ``pyvista.UnstructuredGrid`` of the mesh (for VTK peers and export)."""
    return grid(mesh, field)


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
