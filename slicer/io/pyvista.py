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
    path = Path(path)
    from .vtk_check import check_legacy_vtk
    from .vtk_xml import XML_SUFFIXES, check_vtk_xml
    if path.suffix.lower() == ".vtk":  # VTK's readers crash on inconsistent counts
        check_legacy_vtk(path)
    elif path.suffix.lower() in XML_SUFFIXES:
        check_vtk_xml(path)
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
    return from_pyvista(data, source=str(path), cell_to_point=cell_to_point)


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
