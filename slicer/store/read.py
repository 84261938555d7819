"""Opening a store lazily and reading bricks of it.

:func:`open_store` reads the metadata and the brick table only (boxes, tet
offsets, point ranges: a few bytes a brick). :meth:`Store.read_bricks` reads the
tets, points and field values of the bricks a mask selects, as contiguous
row ranges of the brick-ordered arrays; :meth:`Store.load_mesh` reads
everything back in the source's ids. Every read is counted
(:attr:`Store.bytes_read`, :attr:`Store.bricks_read`). A store that is not
one, unfinished, of a newer format or missing a chunk raises one
:class:`~.format.StoreError` line naming it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..model.bricks import Bricks
from ..errors import FieldError
from ..model.mesh import TetMesh
from .steps import components, derive, store_series_class  # noqa: F401
from .steps import step_index as _step_index
from .format import ATTR, FORMAT_VERSION, StoreError, storage_options

__all__ = ["open_store", "Store", "BrickData", "read_attrs", "read_bricks", "store_series_class",
           "components", "derive"]


def _open_group(location):
    import zarr
    loc = os.fspath(location)
    if "://" not in loc and not os.path.isdir(loc):
        raise StoreError("no store there (not a directory)", path=loc)
    try:
        return zarr.open_group(loc, mode="r", storage_options=storage_options(loc))
    except Exception as exc:  # noqa: BLE001 - zarr raises many kinds: one line
        raise StoreError(f"not a Zarr store ({type(exc).__name__}: {exc})", path=loc) from None


def read_attrs(location):
    """The ``slicer_store`` metadata of a store (None: a Zarr group of something else)."""
    meta = _open_group(location).attrs.asdict().get(ATTR)
    return None if meta is None else dict(meta)


def open_store(location, *, memory_budget=None) -> "Store":
    """Open a store: its metadata and brick table, nothing else.

    Parameters
    ----------
    location : str or path
        A local ``X.zarr`` directory or an fsspec URL (``file:///...``, ``s3://...``).
    memory_budget : int, str or None
        Bytes of bricks one read may hold (``"2GB"``); None: no bound.

    Raises
    ------
    StoreError
        Not a store, a foreign Zarr group, an unfinished convert, a newer format.
    """
    loc = os.fspath(location)
    group = _open_group(loc)
    meta = group.attrs.asdict().get(ATTR)
    if meta is None:
        raise StoreError("a Zarr group, but not a slicer store (no 'slicer_store' metadata)",
                         path=loc)
    fmt = meta.get("format")
    if not isinstance(fmt, int) or fmt > FORMAT_VERSION:
        raise StoreError(f"store format version {fmt} is newer than this slicer reads "
                         f"({FORMAT_VERSION}); upgrade slicer", path=loc)
    if not meta.get("complete"):
        raise StoreError("an unfinished store (its convert was interrupted: rerun "
                         "'slicer convert' to resume it)", path=loc)
    from ..memory import parse_budget
    return Store(loc, group, dict(meta), parse_budget(memory_budget))


@dataclass(frozen=True, eq=False)
class BrickData:
    """The tets, points and fields of some bricks (:meth:`Store.read_bricks`).

    Attributes
    ----------
    bricks : (k,) int64
        The bricks read.
    points : (p, 3) float64
        The points their tets use (in store order).
    tets : (t, 4) int
        Their tets, as indices into ``points``.
    fields : dict of str to (p,) or (p, c) float
        The step's values at ``points``.
    point_ids : (p,) int64
        Store row of every point (:meth:`Store.source_point_ids` maps them to the source's).
    tet_rows : (t,) int64
        Store row of every tet.
    """

    bricks: np.ndarray
    points: np.ndarray
    tets: np.ndarray
    fields: dict
    point_ids: np.ndarray
    tet_rows: np.ndarray

    @property
    def nbytes(self) -> int:
        return int(self.points.nbytes + self.tets.nbytes
                   + sum(v.nbytes for v in self.fields.values()))


#: Fraction of the tets above which a frame reads the whole mesh rather than its
#: bricks (:meth:`Store.frame_mesh`): a structured grid's, and other meshes'.
WHOLE_FRACTION = {"grid": 0.3, "cells": 0.9}


def _runs(starts, ends):
    """Union of half-open ranges as sorted, disjoint ``(start, end)`` pairs."""
    if len(starts) == 0:
        return np.zeros((0, 2), np.int64)
    o = np.argsort(starts, kind="stable")
    s, e = np.asarray(starts)[o], np.asarray(ends)[o]
    reach = np.maximum.accumulate(e)
    new = np.ones(len(s), bool)
    new[1:] = s[1:] > reach[:-1]
    idx = np.flatnonzero(new)
    return np.stack([s[idx], np.maximum.reduceat(e, idx)], axis=1).astype(np.int64)


class Store:
    """An open store (build it with :func:`open_store`).

    Attributes
    ----------
    location : str
    meta : dict
        The ``slicer_store`` metadata (counts, fields, per-step ``ranges``,
        ``bounds``, ``e_min``, ``provenance``, ``format``).
    bricks : Bricks
        The brick table in store order (tets of brick ``i`` are rows
        ``offsets[i]:offsets[i + 1]``; ``order`` and ``point_order`` are empty:
        the store is already in brick order).
    bytes_read : int
        Bytes of array data read since open (decoded).
    bricks_read : int
        Bricks read since open (counted once per read).
    """

    def __init__(self, location, group, meta, memory_budget=None):
        self.location, self._g, self.meta = location, group, meta
        self.memory_budget = memory_budget
        self.bytes_read = 0
        self.bricks_read = 0
        self._arrays = {}
        lo, hi = self._read("bricks/lo"), self._read("bricks/hi")
        offsets = self._read("bricks/offsets")
        ranges = self._read("bricks/point_ranges")
        self.bricks = Bricks(order=np.zeros(0, np.int64), offsets=offsets, lo=lo, hi=hi,
                             point_order=np.zeros(0, np.int64), point_ranges=ranges,
                             tets_per_brick=int(meta["tets_per_brick"]))

    # ------------------------------------------------------------ metadata
    n_points = property(lambda self: int(self.meta["n_points"]))
    n_tets = property(lambda self: int(self.meta["n_tets"]))
    n_bricks = property(lambda self: int(self.meta["n_bricks"]))
    n_steps = property(lambda self: int(self.meta["n_steps"]))
    times = property(lambda self: np.asarray(self.meta["times"], np.float64))
    e_min = property(lambda self: float(self.meta["e_min"]))
    bounds = property(lambda self: np.asarray(self.meta["bounds"], np.float64))

    @property
    def fields(self) -> dict:
        """``{name: components}`` (1: a scalar)."""
        return dict(self.meta.get("fields", {}))

    @property
    def array_bytes(self) -> int:
        """Bytes of the mesh's arrays and every step's values, uncompressed."""
        per = np.dtype(self.meta.get("steps_dtype", "float64")).itemsize
        steps = sum(c for c in self.fields.values()) * self.n_points * self.n_steps * per
        return int(self.meta["mesh_bytes"]) + int(steps)

    def field_range(self, name, step=None) -> tuple[float, float]:
        """(min, max) of a field (``name``, or ``name:magnitude`` / ``name:x`` ... of a
        vector) over the used points, at ``step`` or over every step: from the metadata."""
        key = self._range_key(name)
        r = np.asarray(self.meta["ranges"][key], np.float64)
        if step is not None:
            return float(r[step, 0]), float(r[step, 1])
        return float(r[:, 0].min()), float(r[:, 1].max())

    def field_spec(self, name=None) -> tuple:
        """``(stored, component, mesh_name)`` of a field name: a stored scalar
        (component None), a vector by its magnitude (``velocity`` or
        ``velocity_magnitude``: mesh name ``velocity_magnitude``) or by
        ``velocity:magnitude|x|y|z`` (mesh name as given). None: the first field.

        Raises
        ------
        FieldError
            No such field, a component of a scalar, or a component a vector lacks
            (one line naming what there is).
        """
        fields = self.fields
        if name is None:
            if not fields:
                raise FieldError("the store has no point fields", path=self.location)
            name = next(iter(fields))
        name = str(name)
        if name in fields:
            return (name, None, name) if fields[name] == 1 else \
                (name, "magnitude", f"{name}_magnitude")
        if name.endswith("_magnitude") and fields.get(name[:-len("_magnitude")], 1) > 1:
            return name[:-len("_magnitude")], "magnitude", name
        if ":" in name:
            base, comp = name.rsplit(":", 1)
            if base in fields:
                if fields[base] == 1:
                    raise FieldError(f"field {base!r} is a scalar: it has no component "
                                     f"{comp!r} (use --field {base})", path=self.location)
                comps = components(fields[base])
                if comp not in comps:
                    raise FieldError(f"field {base!r} has no component {comp!r}; its "
                                     f"components are: {', '.join(comps)}",
                                     path=self.location)
                return base, comp, name
        self._range_key(name)  # a FieldError naming the fields
        raise FieldError(f"no point field {name!r}", path=self.location)  # pragma: no cover

    def _range_key(self, name):
        ranges = self.meta.get("ranges", {})
        if name in ranges:
            return name
        if name in self.fields and f"{name}:magnitude" in ranges:
            return f"{name}:magnitude"
        if name.endswith("_magnitude") and f"{name[:-len('_magnitude')]}:magnitude" in ranges:
            return f"{name[:-len('_magnitude')]}:magnitude"
        if ":" in name and name.rsplit(":", 1)[0] in self.fields:
            self.field_spec(name)  # the component's own error
        have = ", ".join(repr(k) for k in ranges) or "none"
        raise FieldError(f"no point field {name!r}; fields are: {have}", path=self.location)

    def _derived(self, raw, names):
        """``{mesh_name: (p,) float64}`` of the field names ``names`` (None: every
        stored field, vectors by magnitude) from ``raw`` (``{stored: values}``)."""
        out = {}
        for n in (list(self.fields) if names is None else names):
            base, comp, mesh_name = self.field_spec(n)
            out[mesh_name] = derive(raw[base], comp, self.fields[base])
        return out

    def _bases(self, names):
        """The stored fields the field names ``names`` read (None: every one)."""
        if names is None:
            return list(self.fields)
        return list(dict.fromkeys(self.field_spec(n)[0] for n in names))

    def __repr__(self):
        return (f"Store({self.location!r}, n_points={self.n_points}, n_tets={self.n_tets}, "
                f"n_bricks={self.n_bricks}, n_steps={self.n_steps}, fields={self.fields})")

    # -------------------------------------------------------------- reading
    def _array(self, name):
        if name in self._arrays:
            return self._arrays[name]
        try:
            arr = self._g[name]
        except KeyError:
            raise StoreError(f"array {name!r} is missing (a truncated store)",
                             path=self.location) from None
        except Exception as exc:  # noqa: BLE001 - unreadable metadata: one line
            raise StoreError(f"array {name!r} could not be opened ({type(exc).__name__}: "
                             f"{exc})", path=self.location) from None
        self._arrays[name] = arr
        return arr

    def _count(self, arr, chunk_ids, axis=0):
        """Add the decoded bytes of the chunks ``chunk_ids`` (along ``axis``) of ``arr``
        (the last chunk holds only the rows the array has)."""
        shape = list(arr.chunks)
        del shape[:axis + 1]
        per_row = int(np.prod(shape, dtype=np.int64)) * arr.dtype.itemsize
        cr, n = int(arr.chunks[axis]), int(arr.shape[axis])
        ids = np.asarray(chunk_ids, np.int64)
        self.bytes_read += per_row * int(np.minimum(cr, n - ids * cr).sum())

    def _read(self, name, sel=slice(None), *, count=True):
        arr = self._array(name)
        try:
            a = np.asarray(arr[sel])
        except Exception as exc:  # noqa: BLE001 - a corrupt chunk: one line
            raise StoreError(f"array {name!r} could not be read ({type(exc).__name__}: "
                             f"{exc})", path=self.location) from None
        if count:
            self.bytes_read += a.nbytes
        self._check(name, a)
        return a

    def _check(self, name, a):
        if not a.size:
            return
        if np.issubdtype(a.dtype, np.floating):
            if np.isnan(a).any():
                self._missing(name)
        elif a.min() < 0:
            self._missing(name)

    def _check_ints(self, name, a):
        if a.size and (a < 0).any():
            self._missing(name)

    def _missing(self, name):
        raise StoreError(f"a chunk of array {name!r} is missing (a truncated store)",
                         path=self.location)

    def _runs_of(self, name, runs):
        """Rows ``runs`` ((k, 2) start, end) of array ``name``, concatenated: each
        stretch of consecutive chunks under them is read in one call, once."""
        arr = self._array(name)
        if not len(runs):
            return np.zeros((0,) + tuple(arr.shape[1:]), arr.dtype)
        cr = arr.chunks[0]
        ids = np.unique(np.concatenate([np.arange(s // cr, -(-e // cr)) for s, e in runs]))
        self._count(arr, ids)
        cut = np.flatnonzero(np.diff(ids) > 1) + 1
        parts = []
        for span in np.split(ids, cut):
            r0, r1 = int(span[0]) * cr, min((int(span[-1]) + 1) * cr, arr.shape[0])
            block = self._read(name, slice(r0, r1), count=False)
            inside = runs[(runs[:, 0] >= r0) & (runs[:, 1] <= r1)]
            parts += [block[s - r0:e - r0] for s, e in inside]
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def _gather(self, name, rows, step=None):
        """Rows ``rows`` (increasing) of array ``name`` (of step ``step``): only the
        chunks holding them are read, each stretch of consecutive ones in one call."""
        arr = self._array(name)
        axis = 0 if step is None else 1
        rows = np.asarray(rows, np.int64)
        cr = arr.chunks[axis]
        ids = np.unique(rows // cr)
        self._count(arr, ids, axis)
        if not len(ids):
            shape = tuple(arr.shape[1:]) if step is None else tuple(arr.shape[2:])
            return np.zeros((0,) + shape, arr.dtype)
        cut = np.flatnonzero(np.diff(ids) > 1) + 1
        parts = []
        for span in np.split(ids, cut):
            r0 = int(span[0]) * cr
            r1 = min((int(span[-1]) + 1) * cr, arr.shape[axis])
            sel = slice(r0, r1) if step is None else (int(step), slice(r0, r1))
            block = self._read(name, sel, count=False)
            i0, i1 = np.searchsorted(rows, [r0, r1])
            parts.append(block[rows[i0:i1] - r0])
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def _step_rows(self, name, rows, step):
        """Rows ``rows`` (increasing) of step ``step`` of array ``name`` (each stretch
        of consecutive chunks read once), checked."""
        out = self._gather(name, rows, step)
        self._check(name, out)
        return out

    def _step(self, step):
        return _step_index(self, step, None, StoreError)

    def brick_bytes(self, mask) -> int:
        """Bytes :meth:`read_bricks` of ``mask`` holds at most (one step of every field)."""
        sel = np.flatnonzero(np.asarray(mask, bool))
        tets = int(np.diff(self.bricks.offsets)[sel].sum())
        pts = min(4 * tets, self.n_points)
        per_point = 24 + 8 * sum(self.fields.values()) + 8
        return tets * 4 * np.dtype(self.meta["index_dtype"]).itemsize + pts * per_point

    def read_bricks(self, mask, *, step=0, fields=None) -> BrickData:
        """The tets, points and one step's fields of the bricks ``mask`` selects.

        Reads the tet rows of those bricks, then only the point rows (and field
        values) their tets use: a chunk is read when it holds one of them.

        Parameters
        ----------
        mask : (b,) bool
        step : int
        fields : list of str, optional
            Default every field.

        Raises
        ------
        StoreError
            The bricks exceed the memory budget, a chunk is missing, a bad step.
        """
        mask = np.asarray(mask, bool)
        if mask.shape != (self.n_bricks,):
            raise StoreError(f"a brick mask must have shape ({self.n_bricks},), got "
                             f"{mask.shape}", path=self.location)
        step = self._step(step)
        names = list(self.fields) if fields is None else list(fields)
        for n in names:
            if n not in self.fields:
                self._range_key(n)  # raises FieldError naming the fields
        need = self.brick_bytes(mask)
        if self.memory_budget is not None and need > self.memory_budget:
            from ..memory import format_bytes
            raise StoreError(f"the {int(mask.sum())} bricks this read needs hold up to "
                             f"{format_bytes(need)}, over the memory budget of "
                             f"{format_bytes(self.memory_budget)} (raise --memory-budget, "
                             "or use fewer planes)", path=self.location)
        sel = np.flatnonzero(mask)
        off = self.bricks.offsets
        truns = _runs(off[sel], off[sel + 1])
        tets = self._runs_of("tets", truns)
        rows = np.unique(tets)
        pts = self._gather("points", rows)
        flds = {n: self._gather(f"steps/{n}", rows, step) for n in names}
        self.bricks_read += len(sel)
        local = np.searchsorted(rows, tets).astype(tets.dtype)
        trow = np.concatenate([np.arange(s, e) for s, e in truns]) if len(truns) else \
            np.zeros(0, np.int64)
        return BrickData(bricks=sel, points=pts, tets=local, fields=flds,
                         point_ids=rows.astype(np.int64), tet_rows=trow)

    def frame_mesh(self, mask, *, step=0, fields=None) -> TetMesh:
        """The mesh a frame of the bricks ``mask`` slices: those bricks
        (:meth:`submesh`), or the whole mesh when they hold most of its tets
        (:data:`WHOLE_FRACTION`: a structured grid's whole mesh has its edge table
        without a sort, a submesh's needs one)."""
        mask = np.asarray(mask, bool)
        frac = float(np.diff(self.bricks.offsets)[mask].sum()) / max(self.n_tets, 1)
        whole = WHOLE_FRACTION["grid" if self.meta.get("grid") is not None else "cells"]
        fits = self.memory_budget is None or \
            self.brick_bytes(np.ones(self.n_bricks, bool)) <= self.memory_budget
        if fits and (mask.all() or frac >= whole):
            return self.load_mesh(step, fields=fields)
        return self.submesh(mask, step=step, fields=fields)

    def submesh(self, mask, *, step=0, fields=None) -> TetMesh:
        """The bricks of ``mask`` as a :class:`TetMesh`: ``fields`` are field names
        (:meth:`field_spec`: vectors by ``<name>_magnitude``, as
        :func:`slicer.load_mesh` names them, or ``<name>:x`` ...); default every field."""
        d = self.read_bricks(mask, step=step, fields=self._bases(fields))
        mesh = self._mesh(d.points, d.tets, self._derived(d.fields, fields), self.location)
        sizes = np.diff(self.bricks.offsets)[d.bricks]
        k, p = len(d.bricks), len(d.points)
        _keep_bricks(mesh, Bricks(order=np.arange(len(d.tets), dtype=np.int64),
                                  offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(
                                      np.int64),
                                  lo=self.bricks.lo[d.bricks], hi=self.bricks.hi[d.bricks],
                                  point_order=np.arange(p, dtype=np.int64),
                                  point_ranges=np.tile(np.array([0, p], np.int64), (k, 1)),
                                  tets_per_brick=self.bricks.tets_per_brick))
        return mesh

    def _mesh(self, points, tets, fields, source):
        flds = {}
        for name, v in fields.items():
            v = np.asarray(v, np.float64)
            v.flags.writeable = False
            flds[name] = v
        points.flags.writeable = False
        tets.flags.writeable = False
        pos = self.meta.get("positive")
        return TetMesh(points, tets, MappingProxyType(flds), int(self.meta.get("n_degenerate", 0)),
                       source=source, positive=True if pos else None)

    # ------------------------------------------------------- whole reads
    def source_point_ids(self) -> np.ndarray:
        """(n,) int64: the source's id of every store point row (read once)."""
        if getattr(self, "_pid", None) is None:
            self._pid = self._read("point_ids")
            self._pid.flags.writeable = False
        return self._pid

    def source_tet_ids(self) -> np.ndarray:
        """(m,) int64: the source's id of every store tet row."""
        return self._read("tet_ids")

    def load_mesh(self, step=0, *, field=None, fields=None) -> TetMesh:
        """The whole mesh of ``step``, in the source's ids (every array read).

        ``fields``: only these field names (:meth:`field_spec`); default every
        stored field, vectors by magnitude, and ``field`` (checked; a component
        such as ``velocity:x`` is added)."""
        step = self._step(step)
        if fields is None and field is not None:
            self.field_spec(field)
            defaults = [self.field_spec(n)[2] for n in self.fields]
            fields = list(self.fields) + ([] if field in defaults else [field])
        from ..memory import check_fits
        isz = np.dtype(self.meta.get("index_dtype", "int64")).itemsize
        names = self._bases(fields)
        need = (self.n_points * (24 + 8 + 8 * sum(self.fields[n] for n in names))
                + self.n_tets * (8 + 2 * 4 * isz))
        check_fits(need, f"the whole mesh of store {self.location} ({self.n_tets:,} tets)",
                   error=StoreError, hint="render it from the store (a frame reads only the "
                   "bricks its planes meet; fewer planes meet fewer)")
        pid, tid = self.source_point_ids(), self.source_tet_ids()
        pts = np.empty((self.n_points, 3))
        pts[pid] = self._read("points")
        st = self._read("tets")
        tets = np.empty_like(st)
        tets[tid] = pid[st].astype(st.dtype)
        del st
        raw = {}
        for name in self._bases(fields):
            v = self._read(f"steps/{name}", int(step))
            out = np.empty(v.shape, dtype=np.float64)
            out[pid] = v
            raw[name] = out
        mesh = self._mesh(pts, tets, self._derived(raw, fields),
                          self.meta.get("source", self.location))
        grid = self.meta.get("grid")
        if grid is not None:
            mesh = TetMesh(mesh.points, mesh.tets, mesh.fields, mesh.n_degenerate,
                           source=mesh.source, positive=mesh.positive,
                           grid=(tuple(grid[0]), int(grid[1])))
        _keep_bricks(mesh, Bricks(order=tid, offsets=self.bricks.offsets, lo=self.bricks.lo,
                                  hi=self.bricks.hi, point_order=pid,
                                  point_ranges=self.bricks.point_ranges,
                                  tets_per_brick=self.bricks.tets_per_brick))
        if field is not None:
            mesh.field(self.field_spec(field)[2])
        return mesh

    def step_fields(self, step, fields=None) -> dict:
        """The fields of ``step`` in the source's point ids (names as
        :meth:`load_mesh` gives them; ``fields``: only these)."""
        step = self._step(step)
        pid = self.source_point_ids()
        raw = {}
        for name in self._bases(fields):
            c = self.fields[name]
            v = np.empty((self.n_points,) + ((c,) if c > 1 else ()))
            v[pid] = self._read(f"steps/{name}", step)
            raw[name] = v
        return self._derived(raw, fields)

    def store_rows(self) -> np.ndarray:
        """(n,) int64: the store row of every source point id (cached)."""
        if getattr(self, "_rank", None) is None:
            pid = self.source_point_ids()
            rank = np.empty(len(pid), np.int64)
            rank[pid] = np.arange(len(pid))
            self._rank = rank
        return self._rank

    def values_at(self, step, field, point_ids) -> np.ndarray:
        """(k,) float64: field ``field`` (a field name, :meth:`field_spec`) of
        ``step`` at the source's points ``point_ids``, reading only the chunks
        that hold them (counted in :attr:`bytes_read`)."""
        step = self._step(step)
        base, comp, _ = self.field_spec(field)
        rows = self.store_rows()[np.asarray(point_ids, np.int64)]
        o = np.argsort(rows, kind="stable")
        v = self._step_rows(f"steps/{base}", rows[o], step)
        out = np.empty(len(rows))
        out[o] = derive(v, comp, self.fields[base])
        return out

    def load_series(self, field=None):
        """The store as a :class:`~slicer.io.TimeSeries` (each step read when asked
        for; the ranges over every step come from the metadata, no pass over steps).

        ``field``: the series holds only it (a field name, :meth:`field_spec`:
        ``velocity:x`` ...); default every stored field, vectors by magnitude.
        The series' :meth:`~StoreSeries.values_at` reads one step at some points only."""
        fields = None if field is None else [field]
        mesh = self.load_mesh(0, fields=fields)
        series = store_series_class().from_function(
            mesh, self.times, lambda k: self.step_fields(k, fields), source=self.location)
        series.store = self
        for name in series.field_names:
            series._ranges[name] = self.field_range(self._range_key_of(name))
        return series

    def _range_key_of(self, name):
        base, comp, _ = self.field_spec(name)
        return base if comp is None else f"{base}:{comp}"


def _keep_bricks(mesh, bricks):
    """Give ``mesh`` the store's bricks (what :func:`slicer.model.bricks.build_bricks` of it
    with the store's ``B`` gives: the store is laid out by them), so slicing it does
    not build them again."""
    mesh.__dict__.setdefault("_bricks", {})[int(bricks.tets_per_brick)] = bricks


def read_bricks(store, mask, *, step=0, fields=None) -> BrickData:
    """:meth:`Store.read_bricks` of a store or a location."""
    if not isinstance(store, Store):
        store = open_store(store)
    return store.read_bricks(mask, step=step, fields=fields)
