"""Using a level of detail where it pays: across frames that keep the view.

A decimated stack keeps every vertex's mesh edge and weight, so it serves any
frame with the same view and planes: a transfer-function edit, a clip range
(its planes are a subset), another field or time step (re-interpolated with
one gather, :class:`FieldGather`). This module holds what the front door
and the viewer call:

* :func:`level_for_render` - the level :func:`slicer.render` draws, from a
  small bounded cache (:class:`LevelCache`) keyed by mesh identity, view,
  regions, field, slicing method and outline bound, so repeated renders with
  another transfer function or clip range neither re-slice nor re-decimate;
* :class:`FieldGather`, :func:`reinterpolate` - a level for another field or
  time step (``slicer.renderers.steps.StepRenderer(..., lod=...)`` decimates once and
  re-interpolates the same way);
* :func:`pays_off` / :func:`break_even_frames` - whether a decimation's
  measured cost is repaid by the frames that will reuse it.

Method and measurements: ``docs/lod.md``.
"""

from __future__ import annotations

import threading
import time
import weakref
from collections import OrderedDict

import numpy as np

from slicer.constants import LOD_CACHE_BYTES, LOD_CACHE_ENTRIES
from slicer.errors import LodError
from slicer.model.stack import SliceStack, StackBuilder

from .levels import LevelSet, build_levels, cut_level
from .spec import LevelSpec


def apply_spec(stack, lod) -> SliceStack:
    """``stack`` at the level ``lod`` (:class:`LevelSpec`, a level, or a dict)."""
    from .levels import apply_lod
    return apply_lod(stack, lod)


# -------------------------------------------------------------- caching
def _freeze(x):
    if isinstance(x, dict):
        return tuple(sorted((k, _freeze(v)) for k, v in x.items()))
    if isinstance(x, (list, tuple)):
        return tuple(_freeze(v) for v in x)
    if isinstance(x, np.ndarray):
        return (x.dtype.str, x.shape, x.tobytes())
    return x


def view_key(view):
    """A hashable key of a view (its type and every parameter)."""
    return (type(view).__qualname__, _freeze(view.to_dict()))


def regions_key(regions):
    return (type(regions).__qualname__, _freeze(np.asarray(regions.bounds, np.float64)),
            bool(getattr(regions, "uniform", False)))


def _nbytes(entry):
    dec, levels = entry
    st = dec.stack
    n = st.nbytes + dec.lifted.nbytes + dec.quadrics.nbytes + dec.collapses.nbytes + \
        dec.death.nbytes
    n += 48 * st.n_triangles + 16 * st.n_vertices          # the cut context (CSR, labels)
    return n + sum(lv.stack.nbytes for lv in levels.values())


class LevelCache:
    """The last few decimations, bounded in entries and bytes (least recently used goes).

    An entry is one stack's decimation run with the levels cut from it, keyed
    by the mesh (held weakly: an entry dies with its mesh) and everything that
    decides the stack and its records. A level another render asks for is cut
    from the cached records when they go deep enough.

    Parameters
    ----------
    max_entries : int
    max_bytes : int
        An entry larger than this is not kept.
    """

    def __init__(self, max_entries=LOD_CACHE_ENTRIES, max_bytes=LOD_CACHE_BYTES):
        self.max_entries = int(max_entries)
        self.max_bytes = int(max_bytes)
        self._entries = OrderedDict()         # key -> (mesh weakref, (dec, {level: Level}), bytes)
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def __len__(self):
        return len(self._entries)

    @property
    def nbytes(self) -> int:
        return sum(e[2] for e in self._entries.values())

    def info(self) -> dict:
        return {"entries": len(self), "nbytes": self.nbytes, "hits": self.hits,
                "misses": self.misses, "max_entries": self.max_entries,
                "max_bytes": self.max_bytes}

    def clear(self):
        with self._lock:
            self._entries.clear()
            self.hits = self.misses = 0

    def _key(self, mesh, rest):
        return (id(mesh),) + tuple(rest)

    def _purge(self):
        for k in [k for k, e in self._entries.items() if e[0]() is None]:
            del self._entries[k]

    def get(self, mesh, rest):
        """``(Decimation, {level: Level})`` or None."""
        k = self._key(mesh, rest)
        with self._lock:
            self._purge()                           # entries whose mesh is gone
            e = self._entries.get(k)
            if e is None or e[0]() is not mesh:
                return None
            self._entries.move_to_end(k)
            return e[1]

    def put(self, mesh, rest, entry):
        k = self._key(mesh, rest)
        size = _nbytes(entry)
        with self._lock:
            self._purge()
            self._entries.pop(k, None)
            if size > self.max_bytes or self.max_entries <= 0:
                return
            self._entries[k] = (weakref.ref(mesh), entry, size)
            while len(self._entries) > self.max_entries or self.nbytes > self.max_bytes:
                self._entries.popitem(last=False)


#: The front door's cache (:func:`level_for_render`).
RENDER_CACHE = LevelCache()


def level_for_render(mesh, view, regions, lod, *, field=None, method="zregion", clip=None,
                     backend="numpy", cache=RENDER_CACHE):
    """The decimated stack :func:`slicer.render` draws for ``lod``, and what it cost.

    The whole stack (every region's plane) is sliced and decimated once per
    mesh, view, regions, field, method and outline bound; a clip range then
    picks its planes, so moving the clip does not change the decimation of
    the planes that stay. Levels are cut from the cached records.

    Returns
    -------
    stack : SliceStack
    info : dict
        ``cache`` ("hit", "level" when only a new level was cut, "miss"),
        ``slice_seconds``, ``lod_seconds`` (this call), ``decimation_seconds``
        and ``cut_seconds`` (measured when they were made), ``level``,
        ``n_triangles``, ``stop``.
    """
    from slicer.slicing import slice_mesh
    from slicer.slicing import plane_range

    spec = LevelSpec.of(lod)
    if spec.level == 0.0:
        return _full(mesh, view, regions, field, method=method, clip=clip, backend=backend)
    rest = (view_key(view), regions_key(regions), field, method, backend, spec.outline)
    entry = cache.get(mesh, rest) if cache is not None else None
    t_slice = t_lod = 0.0
    status = "hit"
    if entry is None or (spec.level not in entry[1]
                         and spec.level > entry[0].max_reduction + 1e-12):
        status = "miss"
        t0 = time.perf_counter()
        stack = slice_mesh(mesh, view, regions, field=field, method=method, backend=backend)
        t_slice = time.perf_counter() - t0
        t0 = time.perf_counter()
        levels = build_levels(stack, (spec.level,), outline=spec.outline)
        t_lod = time.perf_counter() - t0
        entry = (levels.decimation, {spec.level: levels[0]})
        if cache is not None:
            cache.put(mesh, rest, entry)
            cache.misses += 1
    elif spec.level not in entry[1]:
        status = "level"
        t0 = time.perf_counter()
        entry[1][spec.level] = cut_level(entry[0], spec.level)
        t_lod = time.perf_counter() - t0
        cache.hits += 1
    else:
        cache.hits += 1
    dec, cut = entry[0], entry[1][spec.level]
    stack = cut.stack
    if clip is not None:
        stack = sub_stack(stack, *plane_range(regions, clip))
    return stack, {"cache": status, "slice_seconds": t_slice, "lod_seconds": t_lod,
                   "decimation_seconds": dec.seconds, "cut_seconds": cut.seconds,
                   "level": spec.level, "n_triangles": stack.n_triangles, "stop": cut.stop}


def sub_stack(stack, k0, k1) -> SliceStack:
    """Planes ``k0 .. k1 - 1`` of ``stack`` as a stack of their own."""
    k0, k1 = int(k0), int(k1)
    b = StackBuilder(k1 - k0)
    if k1 > k0:
        b.add(stack.planes(k0, k1))
    meta = dict(stack.meta)
    meta.pop("lod_cluster", None)                 # ids of the whole stack's vertices
    src = meta.get("lod_source_vertices")
    if src is not None:
        meta["lod_source_vertices"] = src[stack.vertex_offsets[k0]:stack.vertex_offsets[k1]]
    return b.build(stack.plane_depths[k0:k1], stack.plane_spacing[k0:k1],
                   stack.plane_ids[k0:k1], stack.stats, stack.field, meta)


# ----------------------------------------------------------- time series
class FieldGather:
    """Re-interpolation of a stack's vertices for any point field: one gather a field.

    Every vertex of a (decimated) stack is the crossing of a mesh edge at a
    weight; its value for point values ``f`` is ``(1 - w) f[a] + w f[b]``
    exactly as :meth:`SliceStack.interpolate` computes it (the same
    arithmetic), with the edge ends looked up once.

    Parameters
    ----------
    stack : SliceStack
    mesh : TetMesh
        The mesh the stack was sliced from.
    """

    def __init__(self, stack, mesh):
        self.stack = stack
        self.mesh = mesh
        self.ends = np.ascontiguousarray(mesh.edges[stack.edge_ids])
        self.w = np.asarray(stack.weights, np.float64)

    def __call__(self, values) -> np.ndarray:
        """(v,) float64: ``values`` (a point field or a field name) at the vertices."""
        if isinstance(values, str):
            values = self.mesh.field(values)
        v = np.asarray(values, np.float64)
        if v.shape != (self.mesh.n_points,):
            raise LodError(f"point values must have shape ({self.mesh.n_points},), got "
                           f"{v.shape}")
        g = v[self.ends]
        return (1.0 - self.w) * g[:, 0] + self.w * g[:, 1]

    def stack_for(self, values, field=None) -> SliceStack:
        """The stack carrying ``values`` instead of its scalars."""
        if field is None and isinstance(values, str):
            field = values
        return self.stack.with_scalars(self(values), field)


def reinterpolate(levels: LevelSet, mesh, values, field=None) -> list:
    """Every level's stack re-interpolated for ``values``: one gather on the full stack.

    A level's vertices are full-resolution vertices (``lod_source_vertices``),
    so its scalars are the full stack's, indexed.
    """
    full = FieldGather(levels.stack, mesh)(values)
    name = values if field is None and isinstance(values, str) else field
    return [lv.stack.with_scalars(full[lv.stack.meta["lod_source_vertices"]], name)
            for lv in levels]


def _full(mesh, view, regions, field, **kw):
    from slicer.slicing import slice_mesh
    t0 = time.perf_counter()
    stack = slice_mesh(mesh, view, regions, field=field, **kw)
    return stack, {"cache": "none", "slice_seconds": time.perf_counter() - t0,
                   "lod_seconds": 0.0, "decimation_seconds": 0.0, "cut_seconds": 0.0,
                   "level": 0.0, "n_triangles": stack.n_triangles, "stop": "reached"}


# ------------------------------------------------------------ scheduling
def break_even_frames(decimation_seconds, frame_seconds, level_frame_seconds, *,
                      cut_seconds=0.0) -> float:
    """Frames after which a level has repaid its cost (inf if it never does).

    Making the level costs ``decimation_seconds + cut_seconds`` once and
    saves ``frame_seconds - level_frame_seconds`` on every frame drawn from it.
    """
    saving = float(frame_seconds) - float(level_frame_seconds)
    cost = float(decimation_seconds) + float(cut_seconds)
    if saving <= 0:
        return float("inf")
    return cost / saving


def pays_off(decimation_seconds, frame_seconds, level_frame_seconds, frames, *,
             cut_seconds=0.0) -> bool:
    """Whether ``frames`` frames from a level repay its measured cost.

    The viewer's scheduler asks this with the measured ``Decimation.seconds``
    (or ``0`` when the records exist and only a cut is needed), the
    ``Level.seconds`` of the cut, and the frame times it measured at full
    resolution and at the level, for the frames expected before the view
    changes.
    """
    return frames >= break_even_frames(decimation_seconds, frame_seconds, level_frame_seconds,
                                       cut_seconds=cut_seconds)
