"""Meshes through pyvista/VTK: every format VTK reads, and conversion to and
from pyvista datasets."""

from __future__ import annotations

from pathlib import Path

from ..errors import MeshError
from ..mesh import TetMesh
from .interop import dataset_arrays, grid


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
    """Convert a pyvista/VTK dataset to a :class:`TetMesh` (:func:`.interop.dataset_arrays`:
    non-tetrahedral cells split by VTK, vectors as ``<name>_magnitude``, cell data
    only with ``cell_to_point``)."""
    points, tets, fields, source = dataset_arrays(data, source=source,
                                                  cell_to_point=cell_to_point)
    return TetMesh.from_arrays(points, tets, fields, source=source)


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
