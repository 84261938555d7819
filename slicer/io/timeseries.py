"""Time series: one tetrahedral mesh, the times of its steps, and each step's
point fields read when asked for, one step in memory at a time.

:func:`slicer.io.load_series` opens ``.pvd``, ``.series``, XDMF, Exodus II,
OpenFOAM and EnSight files (:func:`open_series_file`, :mod:`.series_readers`),
the ``default-series`` dataset, or any single mesh (a series of one step). A step whose points differ from step 0's
is a *deforming* step (:meth:`TimeSeries.moves`): its stack must be re-sliced;
a step with another point count, other cells, a missing field or NaN values
is a :class:`~slicer.errors.MeshError` naming the file and the step.
``docs/timeseries.md`` has the whole story.
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..errors import FieldError, MeshError
from ..model.mesh import TetMesh
from .timeseries_readers import FunctionSteps, open_steps

#: Point array added to step 0 to map the mesh's points back to the file's.
_POINT_ID = "__slicer_point_id"

#: Cached properties of a TetMesh that depend only on its points and tets.
_GEOMETRY_CACHE = ("edge_table", "edge_lengths", "used_points", "bounds", "volumes")


class TimeSeries:
    """A mesh and its time steps.

    Build one with :func:`slicer.io.load_series` or :meth:`from_function`.

    Attributes
    ----------
    source : str
        The series file or dataset name (error messages name it).
    mesh : TetMesh
        Step 0: the geometry every step shares (unless it deforms) and step 0's fields.
    times : (k,) float64
        Time of each step, increasing.
    """

    def __init__(self, source, mesh, times, steps, *, point_ids=None, raw_points=None,
                 cell_to_point=False):
        self.source = str(source)
        self.mesh = mesh
        self.times = np.asarray(times, np.float64)
        self.times.flags.writeable = False
        self._steps = steps
        self._pid = point_ids            # mesh point -> point of the file's dataset
        self._raw_n = raw_points         # (n_points, n_cells, connectivity) of step 0's dataset
        self._cell_to_point = cell_to_point
        self._cache = None               # (k, fields, points): one step in memory
        self._ranges = {}
        self._moves = {0: False}

    # ------------------------------------------------------------ building
    @classmethod
    def from_function(cls, mesh, times, fields, points=None, *, source=None) -> "TimeSeries":
        """A series computed in memory.

        Parameters
        ----------
        mesh : TetMesh
            The geometry (and step 0's fields: its own fields are replaced by ``fields(0)``).
        times : (k,) float
        fields : callable
            ``fields(k)`` -> dict of ``(n,)`` point fields of step ``k``.
        points : callable, optional
            ``points(k)`` -> ``(n, 3)`` positions of step ``k`` (a deforming series).
        """
        name = source or mesh.source
        steps = FunctionSteps(name, times, fields, points)
        _check_times(steps.times, name)
        first = cls(name, mesh, steps.times, steps)
        raw = steps.read(0)
        first.mesh = _with_fields(mesh, first._step_fields(0, raw), name)
        first._load(0, raw)
        return first

    # ------------------------------------------------------------- queries
    @property
    def n_steps(self) -> int:
        return len(self.times)

    def __len__(self):
        return self.n_steps

    @property
    def field_names(self) -> tuple:
        """The point fields of step 0."""
        return tuple(self.mesh.fields)

    def index(self, index=None, *, time=None) -> int:
        """A validated step index: ``index``, or the step at ``time`` (the last
        step whose time is at most ``time``, as ParaView snaps), or 0.

        Raises
        ------
        MeshError
            Out of range, or a time outside the series' times.
        """
        if index is not None and time is not None:
            raise MeshError("give a step index or a time, not both", path=self.source)
        if time is not None:
            t = float(time)
            lo, hi = float(self.times[0]), float(self.times[-1])
            tol = 1e-9 * max(hi - lo, abs(hi), 1e-300)
            if not np.isfinite(t) or t < lo - tol or t > hi + tol:
                raise MeshError(f"time {time:g} is outside the series' times [{lo:g}, {hi:g}] "
                                f"({self.n_steps} steps)", path=self.source)
            return int(np.searchsorted(self.times, t + tol, side="right") - 1)
        if index is None:
            return 0
        if isinstance(index, bool) or not float(index).is_integer():
            raise MeshError(f"step index must be an integer, got {index!r}", path=self.source)
        k = int(index)
        if not 0 <= k < self.n_steps:
            raise MeshError(f"step {k} is out of range: the series has {self.n_steps} steps "
                            f"(0 to {self.n_steps - 1})", path=self.source)
        return k

    def where(self, k) -> str:
        """``step k (time t, file)``: how error messages name a step."""
        name = self._steps.name(k)
        extra = "" if name == self.source else f", {name}"
        return f"step {k} (time {self.times[k]:g}{extra})"

    def fields(self, k) -> dict:
        """The point fields of step ``k`` (read-only ``(n,)`` float64 arrays)."""
        return self._load(k)[1]

    def values(self, k, field=None) -> np.ndarray:
        """``(n,)`` float64: one field of step ``k`` (default: step 0's first field).

        Raises
        ------
        FieldError
            Step ``k`` has no such field (naming the file and the step).
        """
        name = self.mesh.field_name(field)
        f = self.fields(k)
        if name not in f:
            have = ", ".join(repr(n) for n in f) or "none"
            raise FieldError(f"{self.where(k)}: no point field {name!r}; its fields are: "
                             f"{have}", path=self.source)
        return f[name]

    def points(self, k) -> np.ndarray:
        """``(n, 3)`` float64: the positions of step ``k``."""
        return self._load(k)[2]

    def moves(self, k) -> bool:
        """Whether step ``k``'s points differ from step 0's (a deforming step)."""
        k = self.index(k)
        if k not in self._moves:
            self._load(k)
        return self._moves[k]

    def mesh_at(self, k) -> TetMesh:
        """Step ``k`` as a :class:`TetMesh`: step 0's cells with step ``k``'s fields
        (and points, when it deforms; its derived data are shared otherwise)."""
        k = self.index(k)
        _, fields, pts = self._load(k)
        if k == 0 or not self._moves[k]:
            self.mesh.tet_edges, self.mesh.used_points  # derived once, shared by every step
            return _with_fields(self.mesh, fields, self.mesh.source)
        try:
            return TetMesh.from_arrays(pts, self.mesh.tets, fields, source=self.mesh.source)
        except MeshError as exc:
            raise MeshError(f"{self.where(k)}: {exc}", path=None) from None

    def field_range(self, field=None) -> tuple[float, float]:
        """(min, max) of a field over every step (each step read once, in turn)."""
        name = self.mesh.field_name(field)
        if name not in self._ranges:
            used = self.mesh.used_points
            lo, hi = np.inf, -np.inf
            for k in range(self.n_steps):
                v = self.values(k, name)[used]
                lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
            self._ranges[name] = (lo, hi)
        return self._ranges[name]

    def __repr__(self):
        return (f"TimeSeries(source={self.source!r}, n_steps={self.n_steps}, "
                f"n_points={self.mesh.n_points}, n_tets={self.mesh.n_tets}, "
                f"fields={list(self.field_names)})")

    # ------------------------------------------------------------- reading
    def _load(self, k, raw=None):
        """(k, fields, points) of step ``k``, read now unless it is the cached one
        (``raw``: the step, already read)."""
        if self._cache is not None and self._cache[0] == k:
            return self._cache
        self._cache = None  # one step in memory: let the last one go first
        if raw is None:
            raw = self._steps.read(k)
        if not isinstance(raw, dict):
            raw = self._dataset(k, raw)
        fields = self._step_fields(k, raw)
        pts = self._step_points(k, raw)
        self._moves[k] = pts is not self.mesh.points and not np.array_equal(pts,
                                                                             self.mesh.points)
        self._cache = (k, fields, pts)
        return self._cache

    def _step_fields(self, k, raw) -> dict:
        if isinstance(raw, dict):  # computed
            items = raw["fields"].items()
        else:
            items = _point_arrays(raw, self._pid)
        n = self.mesh.n_points
        out = {}
        for name, v in items:
            v = np.array(v, dtype=np.float64)
            if v.shape != (n,):
                raise MeshError(f"{self.where(k)}: field {name!r} has shape {v.shape}, the mesh "
                                f"has {n} points", path=self.source)
            bad = np.count_nonzero(~np.isfinite(v))
            if bad:
                raise MeshError(f"{self.where(k)}: field {name!r} has {bad} NaN or infinite "
                                "values", path=self.source)
            v.flags.writeable = False
            out[str(name)] = v
        return out

    def _step_points(self, k, raw):
        if isinstance(raw, dict):
            if raw["points"] is None:
                return self.mesh.points
            p = np.asarray(raw["points"], np.float64)
            if p.shape != self.mesh.points.shape:
                raise MeshError(f"{self.where(k)}: {len(p)} points, but step 0 has "
                                f"{self.mesh.n_points}", path=self.source)
            return p
        p = np.asarray(raw.points, np.float64)[self._pid]
        return self.mesh.points if np.array_equal(p, self.mesh.points) else p

    def _dataset(self, k, raw):
        """Step ``k``'s dataset as one grid, checked against step 0's."""
        data = _one_dataset(raw)
        n0, c0, conn0 = self._raw_n
        if data.n_points != n0:
            raise MeshError(f"{self.where(k)} has {data.n_points} points but step 0 has {n0}: "
                            "the steps of a series must share their points (a remeshed "
                            "series is not supported)", path=self.source)
        if data.n_cells != c0 or not np.array_equal(_connectivity(data), conn0):
            raise MeshError(f"{self.where(k)} has other cells than step 0 ({data.n_cells} vs "
                            f"{c0}): the steps of a series must share their cells",
                            path=self.source)
        if self._cell_to_point == "weighted":
            data = _weighted(data)
        elif self._cell_to_point and data.cell_data:
            data = data.cell_data_to_point_data(pass_cell_data=False)
        return data


# ------------------------------------------------------------------ loading
def read_series_step(path, *, field=None, time_index=None, time=None, cell_to_point=False):
    """The :class:`TetMesh` of one step of a series file (step 0 by default):
    what :func:`slicer.load_mesh` returns for a series file."""
    series = open_series_file(path, cell_to_point=cell_to_point)
    if field is not None:
        series.mesh.field(field)
    from .cells import attach_report, read_report
    return attach_report(series.mesh_at(series.index(time_index, time=time)),
                         read_report(series.mesh))


def open_series_file(path, *, cell_to_point=False) -> TimeSeries:
    """The :class:`TimeSeries` of a series file (``.pvd``, ``.series``, XDMF,
    Exodus, OpenFOAM, EnSight; :func:`slicer.io.load_series` takes any source)."""
    return _open_file_series(Path(path), cell_to_point)


def _open_file_series(path, cell_to_point) -> TimeSeries:
    steps = open_steps(path)
    _check_times(steps.times, path)
    from .pyvista import from_pyvista
    first = steps.read(0)
    raw = _one_dataset(first)
    from .cells import data_arrays
    if not cell_to_point and not data_arrays(raw.point_data) and data_arrays(raw.cell_data):
        from .cells import warn_once
        raw, cell_to_point = _weighted(raw), "weighted"
        warn_once(f"{path}: the only data is in the cells "
                  f"({', '.join(data_arrays(raw.cell_data)[:6])}): rendering it averaged "
                  "to the points, weighted by cell volume (--cell-to-point: VTK's plain "
                  "average)", stacklevel=4)
    elif cell_to_point and raw.cell_data:
        raw = raw.cell_data_to_point_data(pass_cell_data=False)
    tagged = raw.copy(deep=False)
    tagged.point_data[_POINT_ID] = np.arange(raw.n_points, dtype=np.float64)
    try:
        mesh = from_pyvista(tagged, source=str(path))
    except MeshError as exc:
        if steps.name(0) == str(path):  # one file: the error names it already
            raise
        raise MeshError(f"step 0 ({steps.name(0)}): {exc}", path=None) from None
    pid = np.asarray(mesh.fields[_POINT_ID])
    if not np.array_equal(pid, np.round(pid)):
        raise MeshError("the cells of step 0 could not be split into tetrahedra without new "
                        "points", path=path)
    fields = {k: v for k, v in mesh.fields.items() if k != _POINT_ID}
    from .cells import attach_report, read_report
    report = read_report(mesh)
    if not fields:
        from .cells import warn_once
        ones = np.ones(mesh.n_points)
        ones.flags.writeable = False
        fields = {"density": ones}
        kept = report.get("bookkeeping") if report else None
        warn_once(f"{path}: no point or cell field"
                  + (f" (bookkeeping arrays are not data: {', '.join(kept[:4])})" if kept
                     else "") + ": rendering a constant density ('density' = 1)", stacklevel=3)
        if report is not None:
            report = dict(report, fields_from="none: constant density")
    elif report is not None and cell_to_point:
        report = dict(report, fields_from="cells, volume-weighted" if cell_to_point ==
                      "weighted" else "cells, --cell-to-point")
    mesh = attach_report(TetMesh(mesh.points, mesh.tets, MappingProxyType(fields),
                                 mesh.n_degenerate, mesh.dropped_cells, source=str(path)),
                         report)
    series = TimeSeries(path, mesh, steps.times, steps, point_ids=pid.astype(np.int64),
                        raw_points=(raw.n_points, raw.n_cells, _connectivity(raw)),
                        cell_to_point=cell_to_point)
    series._load(0, first)
    return series


def _check_times(times, source):
    t = np.asarray(times, np.float64)
    if t.size == 0:
        raise MeshError("the series has no steps", path=source)
    if not np.isfinite(t).all() or np.any(np.diff(t) <= 0):
        raise MeshError("the series' times must be finite and increasing", path=source)


def _one_dataset(data):
    """One grid of a step: a MultiBlock's leaves, duplicates dropped (XDMF lists
    a temporal collection's grid and the grid it includes), merged."""
    import pyvista as pv

    from .cells import BLOCK_ARRAY, BLOCK_NAMES
    if not isinstance(data, pv.MultiBlock):
        return data
    named = []
    for name, b in _named_leaves(data):
        if not any(_same_grid(b, o) for _, o in named):
            named.append((name, b))
    if not named:
        raise MeshError("the step has no points")
    if len(named) == 1:  # one block: its name kept for the report
        name, out = named[0]
        out = out.copy(deep=False)
        out.cell_data[BLOCK_ARRAY] = np.zeros(out.n_cells, np.int32)
        out.field_data[BLOCK_NAMES] = np.array([name])
        return out
    blocks = pv.MultiBlock()
    for k, (name, b) in enumerate(named):
        b = b.copy(deep=False)
        b.cell_data[BLOCK_ARRAY] = np.full(b.n_cells, k, np.int32)
        blocks.append(b, name)
    out = blocks.combine(merge_points=True, tolerance=0.0)
    out.field_data[BLOCK_NAMES] = np.array([name for name, _ in named])
    return out


def _named_leaves(data, prefix=""):
    """``[(name, dataset)]`` of a MultiBlock's leaves that have points."""
    import pyvista as pv
    out = []
    for i in range(data.n_blocks):
        b = data[i]
        name = f"{prefix}{data.get_block_name(i) or f'block {i}'}"
        if isinstance(b, pv.MultiBlock):
            out += _named_leaves(b, f"{name}/")
        elif b is not None and b.n_points:
            out.append((name, b))
    return out


def _weighted(data):
    """``data`` with its cell arrays also at the points, volume-weighted
    (:func:`.cells.volume_weighted`)."""
    from .cells import data_arrays, volume_weighted
    grid = data if hasattr(data, "cell_offsets") else data.cast_to_unstructured_grid()
    out = data.copy(deep=False)
    for name, v in volume_weighted(grid, data_arrays(data.cell_data)).items():
        out.point_data[name] = v
    return out


def _same_grid(a, b):
    return a.n_points == b.n_points and a.n_cells == b.n_cells and \
        np.array_equal(a.points, b.points) and np.array_equal(_connectivity(a), _connectivity(b))


def _connectivity(data):
    """The cell connectivity of a dataset (empty for structured grids, whose
    cells follow from their dimensions)."""
    c = getattr(data, "cell_connectivity", None)
    return np.zeros(0, np.int64) if c is None else np.asarray(c)


def _point_arrays(data, pid):
    """``(name, values)`` of a dataset's point arrays on the mesh's points
    (vectors as ``<name>_magnitude``, as :func:`from_pyvista` names them)."""
    from .cells import is_bookkeeping
    for name in data.point_data.keys():
        if name == _POINT_ID or is_bookkeeping(name):
            continue
        arr = np.asarray(data.point_data[name])
        if arr.ndim == 1:
            yield name, arr[pid]
        elif arr.ndim == 2 and arr.shape[1] in (2, 3):
            yield f"{name}_magnitude", np.linalg.norm(arr[pid], axis=1)


def _with_fields(mesh, fields, source) -> TetMesh:
    """``mesh`` with other (validated) fields, sharing its derived geometry."""
    new = TetMesh(mesh.points, mesh.tets, MappingProxyType(dict(fields)), mesh.n_degenerate,
                  mesh.dropped_cells, source, mesh.positive, mesh.grid)
    for key in _GEOMETRY_CACHE:
        if key in mesh.__dict__:
            new.__dict__[key] = mesh.__dict__[key]
    # the bricks (TetMesh.bricks, of the points and tets only): built once for every step
    new.__dict__["_bricks"] = mesh.__dict__.setdefault("_bricks", {})
    return new
