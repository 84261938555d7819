"""The I/O edge: meshes in, by name or file. The only package (with
:mod:`slicer.render.peers`) that imports pyvista or VTK.

``load_mesh`` accepts a path in any format pyvista reads, an in-memory
pyvista/VTK dataset, the name ``"default"`` (the embedded mesh) or a dataset
name from :mod:`slicer.datasets` (this package's :mod:`.datasets`).
One module per format: :mod:`.off`, :mod:`.plot3d`, :mod:`.pyvista` (every
format VTK reads), with :mod:`.vtk_check` validating VTK files before VTK
sees them.
"""

from __future__ import annotations

import inspect
import os
from pathlib import Path

from ..errors import MeshError
from ..mesh import TetMesh
from . import datasets
from .pyvista import from_pyvista, read_pyvista, to_pyvista

__all__ = ["load_mesh", "load_file", "from_pyvista", "to_pyvista", "reader_for", "datasets"]


def load_mesh(source, field=None, *, cell_to_point=False, data_dir=None, stride=1,
              **kwargs) -> TetMesh:
    """Load a tetrahedral mesh.

    Parameters
    ----------
    source : str, path, pyvista.DataSet or TetMesh
        A file path, ``"default"``, a registered dataset name, or a dataset.
    field : str, optional
        A field that must exist (checked early so that errors name it).
    cell_to_point : bool
        Convert cell data to point data (VTK's ``cell_data_to_point_data``).
    data_dir : str, optional
        Data directory for dataset names (default: ``$SLICER_DATA``).
    stride : int
        Structured grids (ImageData, RectilinearGrid, StructuredGrid, PLOT3D,
        the ``huge`` dataset): keep every ``stride``-th point along each axis.
    **kwargs
        Passed to the format's reader (e.g. ``tets_per_hex=6`` for PLOT3D).
    """
    from .structured import check_stride
    stride = check_stride(stride)
    if stride != 1:
        kwargs["stride"] = stride
    if isinstance(source, TetMesh):
        if stride != 1:
            raise MeshError("stride applies to structured grids, not to a TetMesh")
        mesh = source
    elif isinstance(source, (str, os.PathLike)) and not _looks_like_path(source):
        mesh = datasets.load_dataset(str(source), data_dir=data_dir, field=field, **kwargs)
    elif isinstance(source, (str, os.PathLike)):
        mesh = load_file(source, cell_to_point=cell_to_point, field=field, **kwargs)
    else:
        mesh = from_pyvista(source, cell_to_point=cell_to_point, stride=stride)
    if field is not None:
        mesh.field(field)
    return mesh


def _looks_like_path(source) -> bool:
    """A dataset name (``default``, ``spx``, ...) wins over a folder of that name."""
    s = os.fspath(source)
    if os.sep in s or "." in os.path.basename(s):
        return True
    if s in datasets.names():
        return False
    return os.path.exists(s)


def load_file(path, *, cell_to_point=False, field=None, **kwargs) -> TetMesh:
    """Load a mesh file: its format's reader (:func:`reader_for`), else pyvista's
    (which receive ``field`` when they take one, e.g. PLOT3D's derived fields)."""
    path = Path(path)
    if not path.exists():
        raise MeshError("no such file", path=path)
    if path.is_dir():
        raise MeshError("is a directory, not a mesh file", path=path)
    reader = reader_for(path)
    if reader is None:
        return read_pyvista(path, cell_to_point=cell_to_point, **kwargs)
    if field is not None and "field" in inspect.signature(reader).parameters:
        kwargs["field"] = field
    return reader(path, **kwargs)


def reader_for(path):
    """The reader of a file pyvista does not read this way, or None.

    ``.off`` -> :func:`.off.read_off`; ``*xyz.bin`` / ``*.xyz`` ->
    :func:`.plot3d.read_plot3d` (its Q file found next to it); a PLOT3D Q file
    given instead of its grid -> a reader that raises a :class:`MeshError`
    naming the grid file to pass. Everything else (``.vtk``, ``.vtu``, ...) ->
    None: :func:`.pyvista.read_pyvista`.
    """
    from .off import read_off
    from .plot3d import read_plot3d
    p = Path(path)
    name = p.name.lower()
    if p.suffix.lower() == ".off":
        return read_off
    if name.endswith("xyz.bin") or p.suffix.lower() == ".xyz":
        return read_plot3d
    if name.endswith("q.bin") or p.suffix.lower() == ".q":
        grid = p.with_name(p.name[:-5] + "xyz.bin") if name.endswith("q.bin") \
            else p.with_suffix(".xyz")

        def _q_given(path, **_):
            raise MeshError(f"this is a PLOT3D solution (Q) file; load its grid file "
                            f"{grid.name} instead", path=path)
        return _q_given
    return None
