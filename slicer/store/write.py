"""Writing a store from arrays: brick order, chunks, per-step ranges, resumable.

:func:`write_store` lays the mesh out in the order of :func:`slicer.model.bricks.build_bricks`
(tets by brick, points by first use) and keeps both permutations, so reading
the store back gives the source's ids. A local store is written under
``<name>.partial`` and renamed when complete; any store gets its ``complete``
flag last. A rerun with the same fingerprint resumes: finished arrays and
steps are kept. ``docs/store.md`` describes the layout.
"""

from __future__ import annotations

import datetime
import hashlib
import os
import shutil
import time

import numpy as np

from ..model.bricks import build_bricks
from ..constants import BRICK_TETS
from ..model.edge_table import index_dtype
from .format import (ATTR, CHUNK_TETS, FILL_FLOAT, FILL_INT, FORMAT_VERSION, PARTIAL_SUFFIX,
                     StoreError, compressors, local_path, storage_options)

__all__ = ["write_store", "write_series", "fingerprint_arrays", "store_bytes",
           "source_fingerprint", "step_chunk"]

#: About the bytes of a step's chunk (whole point chunks; see :func:`step_chunk`).
STEP_CHUNK_BYTES = 1 << 19


def fingerprint_arrays(points, tets, *extra) -> str:
    """A cheap fingerprint of a mesh (counts, a strided sample of both arrays, ``extra``)."""
    h = hashlib.sha1()
    for a in (points, tets):
        a = np.asarray(a)
        h.update(repr(a.shape).encode())
        step = max(1, len(a) // 4096)
        h.update(np.ascontiguousarray(a[::step]).tobytes())
    h.update(repr(extra).encode())
    return h.hexdigest()


def _steps_callable(fields, n_steps):
    if fields is None:
        return lambda k: {}
    if callable(fields):
        return fields
    if n_steps != 1:
        raise StoreError("a dict of fields is one step; pass a callable for a series")
    return lambda k: fields


def write_store(location, points, tets, *, fields=None, times=None,
                tets_per_brick=BRICK_TETS, chunk_tets=CHUNK_TETS, dtype=np.float64,
                provenance=None, fingerprint=None, overwrite=False, mesh_info=None,
                progress=None, step_chunk_bytes=0) -> dict:
    """Write a mesh (and its steps) to a Zarr v3 store.

    Parameters
    ----------
    location : str or path
        A local directory (``X.zarr``) or an fsspec URL.
    points : (n, 3) float
    tets : (m, 4) int
    fields : dict or callable, optional
        One step's ``{name: (n,) or (n, c)}`` point fields, or ``fields(k)`` giving
        step ``k``'s (every step the same names and shapes).
    times : (s,) float, optional
        The steps' times (default one step at 0).
    tets_per_brick : int
        ``B`` of :func:`slicer.model.bricks.build_bricks`.
    chunk_tets : int
        Tets of a chunk, rounded up to whole bricks (a chunk is read whole: about
        1 MB keeps Zarr's cost a chunk small against its bytes); points and
        steps are chunked alike (about a tet chunk's points).
    dtype : numpy dtype
        Of the steps' values (float64 keeps them exactly).
    step_chunk_bytes : int
        A step's chunks hold whole point chunks, as many as make about this many
        bytes (at least one): small values (float16 vectors) are not cut into
        chunks too small for Zarr's cost a chunk; 0 (the default): one point chunk.
        The generated ``quake`` stores use :data:`STEP_CHUNK_BYTES`.
    provenance : dict, optional
        Recorded as it is (``source``, ...).
    fingerprint : str, optional
        Identifies the source, for resuming (default: :func:`fingerprint_arrays`).
    overwrite : bool
        Replace a complete store of another source.
    mesh_info : dict, optional
        ``n_degenerate``, ``positive``, ``grid``, ``source``: kept so that the
        mesh read back is the source's; ``e_min`` when known (else computed).

    Returns
    -------
    dict
        ``location``, ``bytes`` (on disk, local stores), ``seconds``, ``resumed``,
        the counts, ``array_bytes`` (uncompressed).
    """
    import zarr
    t0 = time.perf_counter()
    points = np.ascontiguousarray(points, np.float64)
    tets = np.asarray(tets)
    times = np.asarray([0.0] if times is None else times, np.float64)
    get = _steps_callable(fields, len(times))
    fp = fingerprint or fingerprint_arrays(points, tets, int(tets_per_brick), str(dtype),
                                           times.tolist())
    final = os.fspath(location)
    local = local_path(final)
    done_already = _complete_fingerprint(final)
    if done_already is not None:
        if done_already == fp:
            return dict(_summary(final, t0), resumed=True, up_to_date=True)
        if not overwrite:
            raise StoreError("a store of another source is there (pass overwrite=True, "
                             "--overwrite, to replace it)", path=final)
    target = local + PARTIAL_SUFFIX if local is not None else final
    group = _open_target(zarr, target, fp)
    resumed = bool(group.attrs.get(ATTR, {}).get("arrays_done"))
    info = dict(mesh_info or {})
    meta = _write_mesh(group, points, tets, int(tets_per_brick), int(chunk_tets), fp,
                       info.get("e_min"))
    _write_steps(group, meta, get, times, np.dtype(dtype), progress, int(step_chunk_bytes))
    meta.update(complete=True, provenance=_provenance(provenance),
                n_degenerate=int(info.get("n_degenerate", 0)),
                positive=info.get("positive"), grid=_grid(info.get("grid")),
                source=str(info.get("source", (provenance or {}).get("source", "arrays"))))
    group.attrs[ATTR] = meta                      # the completion flag, last
    if local is not None:
        if os.path.exists(local):
            shutil.rmtree(local)
        os.replace(target, local)
    return dict(_summary(final, t0), resumed=resumed, up_to_date=False)


def source_fingerprint(source, tets_per_brick, dtype, extra=()) -> str:
    """What identifies a convert: the source (a file's size and mtime), ``B``, dtype."""
    import hashlib
    s = os.fspath(source) if isinstance(source, (str, os.PathLike)) else repr(source)
    parts = [s, int(tets_per_brick), str(np.dtype(dtype)), list(extra)]
    if isinstance(source, (str, os.PathLike)) and os.path.isfile(s):
        st = os.stat(s)
        parts += [st.st_size, st.st_mtime_ns]
    else:                                 # a generated dataset: its generator's version
        parts.append(_generators_digest())
    return hashlib.sha1(repr(parts).encode()).hexdigest()


def _generators_digest() -> str:
    """A digest of this slicer's version and the generators' code (``slicer/io``'s
    dataset modules): a cached store of a generated dataset from other code is
    converted again."""
    import hashlib
    from pathlib import Path
    h = hashlib.sha1()
    root = Path(__file__).resolve().parents[1]          # __init__.py: the version
    for f in [root / "__init__.py"] + [root / "io" / n for n in (
            "datasets.py", "huge.py", "default_mesh.py", "default_series.py", "quake.py",
            "structured.py")]:
        if f.is_file():
            h.update(f.read_bytes())
    return h.hexdigest()


def write_series(series, out, *, tets_per_brick=BRICK_TETS, chunk_tets=CHUNK_TETS,
                 dtype=np.float64, fingerprint=None, overwrite=False) -> dict:
    """Write a :class:`~slicer.io.TimeSeries` (every step) to a store: what
    :func:`.convert.convert` does once the source is read."""
    mesh = series.mesh

    def step(k):
        f = series.fields(k)
        if series.moves(k):
            raise StoreError(f"{series.where(k)} moves the points: a store holds one "
                             "geometry (deforming series are not supported)",
                             path=series.source)
        return f

    info = {"n_degenerate": mesh.n_degenerate, "positive": mesh.positive, "grid": mesh.grid,
            "source": mesh.source, "e_min": float(mesh.e_min)}
    prov = {"source": str(mesh.source), "n_steps": int(series.n_steps)}
    return write_store(out, mesh.points, mesh.tets, fields=step, times=series.times,
                       tets_per_brick=tets_per_brick, chunk_tets=chunk_tets, dtype=dtype,
                       provenance=prov, fingerprint=fingerprint, overwrite=overwrite,
                       mesh_info=info)


def _grid(grid):
    if grid is None:
        return None
    dims, k = grid
    return [[int(d) for d in dims], int(k)]


def _provenance(p):
    from ..constants import VERSION
    out = {"slicer": VERSION,
           "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    out.update(p or {})
    return out


def _complete_fingerprint(location):
    """The fingerprint of a complete store at ``location``, or None."""
    from .read import read_attrs
    try:
        meta = read_attrs(location)
    except StoreError:
        return None
    return meta.get("fingerprint") if meta and meta.get("complete") else None


def _open_target(zarr, target, fp):
    """The group to write: a partial one of the same source (resume), else new."""
    opts = storage_options(target, write=True)
    try:
        g = zarr.open_group(target, mode="r+", storage_options=opts)
        if g.attrs.get(ATTR, {}).get("fingerprint") == fp:
            return g
    except Exception:  # noqa: BLE001 - nothing there, or not a store: start over
        pass
    g = zarr.open_group(target, mode="w", storage_options=opts)
    g.attrs[ATTR] = {"format": FORMAT_VERSION, "complete": False, "fingerprint": fp,
                     "arrays_done": [], "steps_done": 0}
    return g


def _array(group, name, data, chunks):
    """Write ``data`` whole as array ``name`` (chunks along the first axis)."""
    fill = FILL_FLOAT if np.issubdtype(data.dtype, np.floating) else FILL_INT
    chunks = (max(1, int(chunks)),) + tuple(data.shape[1:])
    a = group.create_array(name, shape=data.shape, dtype=data.dtype, chunks=chunks,
                           compressors=compressors(), fill_value=fill, overwrite=True)
    if data.size:
        a[...] = data
    return a


def _mark(group, meta, name):
    meta["arrays_done"] = sorted(set(meta["arrays_done"]) | {name})
    group.attrs[ATTR] = meta


def _write_mesh(group, points, tets, b, chunk_tets, fp, e_min=None):
    """Bricks, points, tets and both permutations (each skipped when done)."""
    meta = dict(group.attrs[ATTR])
    done = set(meta["arrays_done"])
    if "mesh" in done:
        return meta
    br = build_bricks(points, tets, b)
    n, m = len(points), len(tets)
    rank = np.empty(n, np.int64)
    rank[br.point_order] = np.arange(n)
    used = np.zeros(n, bool)
    used[tets.reshape(-1)] = True
    n_used = int(used.sum())
    g = max(1, -(-int(chunk_tets) // b))              # bricks a chunk
    tc = g * b
    pc = _point_chunk(n_used or n, max(1, -(-m // tc)))
    _array(group, "bricks/lo", br.lo, max(br.count, 1))
    _array(group, "bricks/hi", br.hi, max(br.count, 1))
    _array(group, "bricks/offsets", br.offsets, len(br.offsets))
    _array(group, "bricks/point_ranges", br.point_ranges, max(br.count, 1))
    _array(group, "point_ids", br.point_order, pc)
    _array(group, "tet_ids", br.order, tc)
    _array(group, "points", points[br.point_order], pc)
    store_tets = rank[tets[br.order]].astype(index_dtype(n))
    del rank
    _array(group, "tets", store_tets, tc)
    p_used = points[used]
    lo, hi = p_used.min(axis=0), p_used.max(axis=0)
    if e_min is None:
        from ..model.mesh import TetMesh
        e_min = TetMesh(points, tets).e_min if m else 0.0
    meta.update(n_points=n, n_tets=m, n_used_points=n_used, n_bricks=br.count,
                tets_per_brick=b, tet_chunk=tc, point_chunk=pc,
                index_dtype=str(store_tets.dtype),
                bounds=[[float(lo[a]), float(hi[a])] for a in range(3)], e_min=float(e_min),
                mesh_bytes=int(points.nbytes + store_tets.nbytes), fingerprint=fp)
    _mark(group, meta, "mesh")
    return meta


def _point_chunk(n_used, n_chunks):
    """Rows of a point chunk: about one tet chunk's points."""
    return max(1, -(-n_used // n_chunks))


def _field_specs(first, n):
    specs = {}
    for name, v in first.items():
        v = np.asarray(v)
        if v.ndim not in (1, 2) or len(v) != n or (v.ndim == 2 and v.shape[1] < 1):
            raise StoreError(f"field {name!r} must have shape ({n},) or ({n}, c), got {v.shape}")
        specs[str(name)] = 1 if v.ndim == 1 else int(v.shape[1])
    return specs


def step_chunk(pc, c, itemsize, n, target=STEP_CHUNK_BYTES) -> int:
    """Rows of a step's chunk: whole point chunks of ``pc`` rows, about ``target``
    bytes of ``c`` values of ``itemsize`` (at least one point chunk, at most ``n`` rows).

    >>> step_chunk(11410, 3, 2, 193960, 1 << 19), step_chunk(11410, 1, 8, 193960, 0)
    (79870, 11410)
    """
    k = max(1, int(target) // max(1, pc * c * itemsize))
    return max(1, min(pc * k, max(n, 1)))


def _write_steps(group, meta, get, times, dtype, progress, chunk_bytes=0):
    """Every step's fields, by step; ``steps_done`` and the ranges after each."""
    from ..progress import bar
    n, pc = meta["n_points"], meta["point_chunk"]
    pids = np.asarray(group["point_ids"][:])
    specs = meta.get("fields")
    if specs is None:
        specs = _field_specs(get(0), n)
        for name, c in specs.items():
            shape = (len(times), n) + ((c,) if c > 1 else ())
            chunks = (1, step_chunk(pc, c, dtype.itemsize, n, chunk_bytes)) + \
                ((c,) if c > 1 else ())
            group.create_array(f"steps/{name}", shape=shape, dtype=dtype, chunks=chunks,
                               compressors=compressors(), fill_value=FILL_FLOAT,
                               overwrite=True)
        _array(group, "times", times, max(len(times), 1))
        meta.update(fields=specs, n_steps=len(times), times=times.tolist(), ranges={},
                    steps_dtype=str(dtype), steps_done=0)
        group.attrs[ATTR] = meta
    nu = meta["n_used_points"]
    with bar(len(times) - meta["steps_done"], "writing steps", "step") as pb:
        for k in range(meta["steps_done"], len(times)):
            values = get(k)
            for name, c in specs.items():
                v = _checked(values, name, c, n, k)[pids].astype(dtype)
                group[f"steps/{name}"][k] = v
                _add_ranges(meta["ranges"], name, c, v[:nu])
            meta["steps_done"] = k + 1
            group.attrs[ATTR] = meta
            pb.update(1)
            if progress is not None:
                progress(k + 1)


def _checked(values, name, c, n, k):
    if name not in values:
        raise StoreError(f"step {k} has no field {name!r}")
    v = np.asarray(values[name])          # float32 stays float32: its cast is the same
    if not np.issubdtype(v.dtype, np.floating) or v.dtype.itemsize > 8:
        v = v.astype(np.float64)
    want = (n,) if c == 1 else (n, c)
    if v.shape != want:
        raise StoreError(f"step {k}: field {name!r} has shape {v.shape}, not {want}")
    if not np.isfinite(v).all():
        raise StoreError(f"step {k}: field {name!r} has NaN or infinite values")
    return v


def _add_ranges(ranges, name, c, v):
    """Append this step's (min, max) over the used points: ``name`` for a scalar;
    ``name:magnitude``, ``name:x`` ... for a vector."""
    def add(key, a):
        lohi = [float(a.min()), float(a.max())] if a.size else [0.0, 0.0]
        ranges.setdefault(key, []).append(lohi)
    if c == 1:
        add(name, v)
        return
    v64 = v.astype(np.float64)
    add(f"{name}:magnitude", np.linalg.norm(v64, axis=1))
    for i in range(c):
        add(f"{name}:{'xyz'[i] if c <= 3 else i}", v64[:, i])


def _summary(location, t0):
    from .read import open_store
    s = open_store(location)
    return {"location": os.fspath(location), "bytes": store_bytes(location),
            "seconds": time.perf_counter() - t0, "n_points": s.n_points, "n_tets": s.n_tets,
            "n_bricks": s.n_bricks, "n_steps": s.n_steps, "fields": list(s.fields),
            "array_bytes": s.array_bytes}


def store_bytes(location) -> int:
    """Bytes of a store on disk (local stores; fsspec ``du`` otherwise)."""
    local = local_path(location)
    if local is not None:
        total = 0
        for root, _, files in os.walk(local):
            total += sum(os.path.getsize(os.path.join(root, f)) for f in files)
        return total
    import fsspec
    fs, path = fsspec.core.url_to_fs(os.fspath(location))
    return int(fs.du(path))
