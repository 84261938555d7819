"""The I/O edge: meshes in, by name or file. The only package (with
:mod:`slicer.renderers.peers`) that imports pyvista or VTK.

``load_mesh`` accepts a path in any format pyvista reads, an in-memory
pyvista/VTK dataset, the name ``"default"`` (the embedded mesh) or a dataset
name from :mod:`slicer.datasets` (this package's :mod:`.datasets`).
One module per format: :mod:`.off`, :mod:`.plot3d`, :mod:`.pyvista` (every
format VTK reads), :mod:`.meshio_formats` (gmsh and the other volume formats
meshio reads), with :mod:`.vtk_check` / :mod:`.vtk_xml` validating VTK files
before VTK sees them. Time series (``.pvd``, ``.series``, XDMF, Exodus,
OpenFOAM, EnSight, ``default-series``): :func:`load_series` and
:class:`TimeSeries` (:mod:`.timeseries`); ``load_mesh`` of a series gives one
step (``time_index=`` or ``time=``, default the first).
"""

from __future__ import annotations

import inspect
import os
from pathlib import Path
from typing import Any

from ..errors import MeshError
from ..model.mesh import TetMesh
from ..types import PathLike
from . import datasets
from .pyvista import from_pyvista, read_pyvista, to_pyvista
from .cells import read_report
from .timeseries_readers import is_series_file
from .timeseries import TimeSeries, open_series_file

__all__ = ["cached_store", "load_mesh", "load_file", "from_pyvista", "to_pyvista", "reader_for", "datasets",
           "load_series", "TimeSeries", "is_series", "VTK_SUFFIXES", "mesh_formats",
           "read_report"]

#: Volume-mesh formats read through pyvista/VTK. Other suffixes are refused before
#: VTK sees them: several of VTK's readers crash on files they do not expect
#: (.dem, .neu, .nek5000, .pts, .res, .segy segfault or abort on an empty file).
VTK_SUFFIXES = (".vtk", ".vtu", ".vts", ".vtr", ".vti", ".vtm", ".vtmb", ".pvtu", ".pvtr",
                ".pvti", ".pvd", ".vtkhdf", ".inp", ".case", ".cas", ".cgns", ".exo", ".e",
                ".ex2", ".exii", ".g", ".foam", ".xdmf")


def mesh_formats() -> str:
    """The mesh formats :func:`load_file` reads, for messages."""
    from .meshio_formats import MESHIO_SUFFIXES
    from .timeseries_readers import SERIES_SUFFIXES
    vtk = list(dict.fromkeys(VTK_SUFFIXES + SERIES_SUFFIXES))
    return ("mesh formats: .off, PLOT3D (*xyz.bin with *q.bin, .xyz with .q), "
            + ", ".join(vtk) + "; through meshio " + ", ".join(MESHIO_SUFFIXES))


def load_mesh(source: PathLike | TetMesh | Any, field: str | None = None, *,
              cell_to_point: bool = False, data_dir: PathLike | None = None, stride: int = 1,
              **kwargs: Any) -> TetMesh:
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
    if _is_store(source):
        return _load_store(source, field, stride, kwargs)
    cached = _cached(source, stride, kwargs, ("time_index", "time"))
    if cached is not None:     # a generated dataset: from its store under $SLICER_CACHE
        return _load_store(cached, field, 1, kwargs)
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


def _is_store(source) -> bool:
    """A Zarr store (``X.zarr``, a path or an fsspec URL): :mod:`slicer.store`."""
    from ..store.format import looks_like_store
    return looks_like_store(source)


def cached_store(source, stride=1, options=None):
    """The location of the store of a generated dataset under ``$SLICER_CACHE``
    (``huge``, ``default-series``, ...: :data:`slicer.store.cache.AUTO`, registered,
    at stride 1, without generator options), written on first use; else None."""
    from ..store.cache import auto_location, ensure_cached
    if isinstance(source, TetMesh) or not isinstance(source, (str, os.PathLike)):
        return None
    name = auto_location(source, stride=stride, options=options)
    if name is None or name not in datasets.names():
        return None
    return ensure_cached(name, load_series)


def _cached(source, stride, kwargs, allowed=()):
    return cached_store(source, stride, {k: v for k, v in kwargs.items() if k not in allowed})


def _load_store(source, field, stride, kwargs):
    """The whole mesh of a store (``time_index=`` or ``time=`` picks a step; default 0)."""
    from ..store.read import _step_index, open_store
    if stride != 1:
        raise MeshError("stride applies to structured grids, not to a store", path=source)
    index, time = kwargs.pop("time_index", None), kwargs.pop("time", None)
    if kwargs:
        raise MeshError(f"options {sorted(kwargs)} do not apply to a store", path=source)
    store = open_store(source)
    return store.load_mesh(_step_index(store, index, time), field=field)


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
    from ..files import input_problem
    path = Path(path)
    problem = input_problem(path, "a mesh file")
    if problem:
        raise MeshError(f"{problem}; {mesh_formats()}" if "not a regular file" in problem
                        else problem, path=path)
    reader = reader_for(path)
    if reader is None:
        suffix = path.suffix.lower()
        if suffix not in VTK_SUFFIXES:
            raise MeshError(f"not a mesh file: {_why_unknown(suffix)}; {mesh_formats()}",
                            path=path)
        return read_pyvista(path, cell_to_point=cell_to_point, **kwargs)
    params = inspect.signature(reader).parameters
    if field is not None and "field" in params:
        kwargs["field"] = field
    if cell_to_point and "cell_to_point" in params:
        kwargs["cell_to_point"] = True
    return reader(path, **kwargs)


def _why_unknown(suffix) -> str:
    if not suffix:
        return "no file extension to tell its format"
    if suffix == ".toml":
        return "a scene file (slicer render and slicer reference read scene files)"
    return f"unknown format {suffix!r}"


def reader_for(path):
    """The reader of a file pyvista does not read this way, or None.

    ``.off`` -> :func:`.off.read_off`; ``*xyz.bin`` / ``*.xyz`` ->
    :func:`.plot3d.read_plot3d` (its Q file found next to it); a PLOT3D Q file
    given instead of its grid -> a reader that raises a :class:`MeshError`
    naming the grid file to pass; gmsh ``.msh`` and the other
    :data:`~.meshio_formats.MESHIO_SUFFIXES` -> :func:`.meshio_formats.read_meshio`;
    a time series -> :func:`.timeseries.read_series_step` (one step).
    Everything else (``.vtk``, ``.vtu``, ...) -> None: :func:`.pyvista.read_pyvista`.
    """
    from .meshio_formats import is_meshio_file, read_meshio
    from .off import read_off
    from .plot3d import read_plot3d
    from .timeseries_readers import is_series_file
    from .timeseries import read_series_step
    p = Path(path)
    name = p.name.lower()
    if is_series_file(p):
        return read_series_step
    if is_meshio_file(p):
        return read_meshio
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


def is_series(source) -> bool:
    """Whether ``source`` is a time series: a :class:`TimeSeries`, a series file
    (``.pvd``, ``.series``, ``.xdmf``, ``.e``, ``.foam``, ``.case``, ...) or the
    ``default-series`` dataset."""
    if isinstance(source, TimeSeries):
        return True
    if not isinstance(source, (str, os.PathLike)):
        return False
    s = os.fspath(source)
    if _is_store(s):
        from ..store.read import read_attrs
        try:
            return int((read_attrs(s) or {}).get("n_steps", 1)) > 1
        except MeshError:
            return False
    return is_series_file(s) or s.strip().lower() in ("default-series",) + datasets.QUAKE_NAMES


def load_series(source: PathLike | TimeSeries, field: str | None = None, *,
                cell_to_point: bool = False, data_dir: PathLike | None = None,
                **kwargs: Any) -> TimeSeries:
    """Open a time series: the mesh once, the times, each step read when asked for.

    Parameters
    ----------
    source : str, path or TimeSeries
        A series file (``.pvd``, ``.series``, ``.xdmf``/``.xmf``,
        ``.e``/``.exo``/``.ex2``, ``.foam``, ``.case``), ``"default-series"``,
        or any mesh :func:`load_mesh` reads (a series of one step at time 0).
    field : str, optional
        A field step 0 must have.
    cell_to_point : bool
        Convert cell data to point data (every step).
    data_dir : str, optional
        For dataset names.
    **kwargs
        ``default-series`` options (``n_steps``, ``dt``), or the mesh reader's.
    """
    cached = None if isinstance(source, TimeSeries) or cell_to_point else \
        _cached(source, 1, kwargs)
    if isinstance(source, TimeSeries):
        series = source
    elif _is_store(source) or cached is not None:
        from ..store.read import open_store
        series = open_store(cached or source).load_series(field)
    elif isinstance(source, (str, os.PathLike)) and \
            os.fspath(source).strip().lower() in datasets.QUAKE_NAMES:
        from ..store.cache import open_quake as open_cached
        series = open_cached(os.fspath(source).strip().lower()).load_series(field)
    elif isinstance(source, (str, os.PathLike)) and \
            os.fspath(source).strip().lower() == "default-series":
        from .default_series import default_series
        series = default_series(**kwargs)
    elif isinstance(source, (str, os.PathLike)) and is_series_file(source):
        if kwargs:
            raise MeshError(f"options {sorted(kwargs)} do not apply to a series file",
                            path=source)
        series = open_series_file(source, cell_to_point=cell_to_point)
    else:
        mesh = load_mesh(source, field=field, cell_to_point=cell_to_point, data_dir=data_dir,
                         **kwargs)
        fields = dict(mesh.fields)
        series = TimeSeries.from_function(mesh, [0.0], lambda k: fields, source=mesh.source)
    if field is not None:
        series.mesh.field(field)
    return series
