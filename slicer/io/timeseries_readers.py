"""Where the steps of a time series come from (``docs/timeseries.md``).

* :class:`FileSteps`: one dataset file per step, listed by a ParaView
  ``.pvd`` collection or a ``.series`` JSON file (parsed by pyvista's
  readers); each step file gets the structural checks of
  :mod:`.vtk_check` / :mod:`.vtk_xml` before VTK reads it.
* :class:`ReaderSteps`: pyvista's time readers for the formats that hold every
  step in one file or case: XDMF, Exodus II, OpenFOAM, EnSight.
* :class:`FunctionSteps`: steps computed in memory (``default-series``,
  :meth:`TimeSeries.from_function`).

Each has ``times`` (a list of floats), ``n_steps``, ``name(k)`` (the file
holding step ``k``, for error messages) and ``read(k)``, which returns a
pyvista dataset (file sources) or a dict with ``fields`` and ``points``
(function sources).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MeshError
from .vtk_log import raise_errors, vtk_messages

#: Series given by a list of files, one per step.
FILE_LIST_SUFFIXES = (".pvd", ".series")

#: Formats pyvista reads with a time reader: every step in one file or case.
TIME_READER_SUFFIXES = (".xdmf", ".xmf", ".e", ".exo", ".ex2", ".foam", ".case")

#: Every time-series suffix :func:`slicer.io.timeseries.load_series` knows.
SERIES_SUFFIXES = FILE_LIST_SUFFIXES + TIME_READER_SUFFIXES


def is_series_file(path) -> bool:
    """Whether ``path`` names a time-series file (by its suffix)."""
    return Path(path).name.lower().endswith(SERIES_SUFFIXES)


def open_steps(path):
    """The step source of a series file (:class:`FileSteps` or :class:`ReaderSteps`)."""
    import pyvista as pv

    from ._files import stat_file
    path = Path(path)
    stat_file(path)
    name = path.name.lower()
    try:
        with vtk_messages(path) as caught:
            reader = _static_xdmf(path) or pv.get_reader(str(path))
            times = [float(t) for t in reader.time_values]
    except MeshError:
        raise
    except Exception as exc:  # XML/JSON parse errors, missing entries, VTK's errors
        raise MeshError(f"cannot read the series: {type(exc).__name__}: {str(exc)[:200]}",
                        path=path) from None
    raise_errors(caught, "VTK could not read the series", path)
    if name.endswith(FILE_LIST_SUFFIXES):
        if name.endswith(".pvd"):
            entries = [(float(d.time), d.path) for d in reader.datasets]
        else:
            entries = [(float(d.time), d.name) for d in reader.datasets]
        return FileSteps(path, entries)
    if not times:  # a file without time steps is a series of one
        times = [0.0]
    return ReaderSteps(path, reader, times)


class _StaticXdmf:
    """VTK's XDMF reader for a file without times, which pyvista's reader
    refuses (``TypeError: 'NoneType' object is not iterable``): one step."""

    time_values: list = []
    number_time_points = 0

    def __init__(self, path):
        import vtk
        self._reader = vtk.vtkXdmfReader()
        self._reader.SetFileName(str(path))

    def read(self):
        import pyvista as pv
        self._reader.Update()
        return pv.wrap(self._reader.GetOutputDataObject(0))


def _static_xdmf(path):
    """A :class:`_StaticXdmf` for an XDMF file VTK finds no time steps in, else None."""
    if not Path(path).name.lower().endswith((".xdmf", ".xmf")):
        return None
    import vtk
    r = vtk.vtkXdmfReader()
    r.SetFileName(str(path))
    r.UpdateInformation()
    info = r.GetOutputInformation(0)
    if info.Has(vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS()):
        return None
    return _StaticXdmf(path)


class StepSource:
    """What every step source shares: ``n_steps`` from ``times``, and ``name(k)``
    the source's ``path`` (a source of one file per step names the step's files)."""

    path: object
    times: list

    @property
    def n_steps(self) -> int:
        return len(self.times)

    def name(self, k) -> str:
        return str(self.path)


class FileSteps(StepSource):
    """Steps listed in a ``.pvd`` or ``.series`` file: ``(time, file)`` entries
    (several files at one time are the parts of that step)."""

    def __init__(self, path, entries):
        self.path = Path(path)
        by_time = {}
        for t, f in entries:
            if not np.isfinite(t):
                raise MeshError(f"a step has a time of {t}", path=path)
            by_time.setdefault(t, []).append(self.path.parent / f)
        if not by_time:
            raise MeshError("the series lists no steps", path=path)
        self.times = sorted(by_time)
        self.files = [by_time[t] for t in self.times]

    def name(self, k) -> str:
        return ", ".join(str(f) for f in self.files[k])

    def read(self, k):
        """The dataset of step ``k`` (a MultiBlock when the step has several parts)."""
        import pyvista as pv

        from .pyvista import read_dataset
        parts = []
        for f in self.files[k]:
            if not f.is_file():
                raise MeshError(f"step {k} (time {self.times[k]:g}): no such file {f}",
                                path=self.path)
            parts.append(read_dataset(f))
        return parts[0] if len(parts) == 1 else pv.MultiBlock(parts)


class ReaderSteps(StepSource):
    """Steps of a pyvista time reader (XDMF, Exodus II, OpenFOAM, EnSight)."""

    def __init__(self, path, reader, times):
        self.path = Path(path)
        self.reader = reader
        self.times = list(times)
        if type(reader).__name__ in ("OpenFOAMReader", "POpenFOAMReader"):
            reader.disable_all_patch_arrays()  # the volume only, not the boundary patches
            reader.enable_patch_array("internalMesh")

    def read(self, k):
        try:
            with vtk_messages(self.path) as caught:
                if getattr(self.reader, "number_time_points", 0):
                    self.reader.set_active_time_point(k)
                data = self.reader.read()
        except Exception as exc:  # VTK/pyvista raise many types
            raise MeshError(f"step {k} (time {self.times[k]:g}): cannot read: "
                            f"{type(exc).__name__}: {str(exc)[:200]}", path=self.path) from None
        raise_errors(caught, f"step {k} (time {self.times[k]:g}): VTK could not read it",
                     self.path)
        return data


class FunctionSteps(StepSource):
    """Steps computed by ``fields(k)`` (a dict of ``(n,)`` point fields) and,
    for a deforming series, ``points(k)`` (``(n, 3)``)."""

    def __init__(self, name, times, fields, points=None):
        self.path = name
        self.times = [float(t) for t in times]
        self._fields, self._points = fields, points

    def read(self, k):
        return {"fields": self._fields(k),
                "points": None if self._points is None else self._points(k)}
