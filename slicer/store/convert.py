"""Converting any mesh, dataset or time series into a store (``slicer convert``).

The source is read with :func:`slicer.io.load_series` (a series, or a single
mesh as a series of one step), then written by :func:`.write.write_store`. A
rerun of a finished convert of the same source returns at once; an
interrupted one resumes. ``docs/store.md``.
"""

from __future__ import annotations

import os
import time

import numpy as np

from ..constants import BRICK_TETS
from .format import CHUNK_TETS, StoreError
from .write import _complete_fingerprint, _summary, write_store

__all__ = ["convert", "source_fingerprint", "open_cached"]


def source_fingerprint(source, tets_per_brick, dtype, extra=()) -> str:
    """What identifies a convert: the source (a file's size and mtime), ``B``, dtype."""
    import hashlib
    s = os.fspath(source) if isinstance(source, (str, os.PathLike)) else repr(source)
    parts = [s, int(tets_per_brick), str(np.dtype(dtype)), list(extra)]
    if isinstance(source, (str, os.PathLike)) and os.path.isfile(s):
        st = os.stat(s)
        parts += [st.st_size, st.st_mtime_ns]
    return hashlib.sha1(repr(parts).encode()).hexdigest()


def convert(source, out, *, tets_per_brick=BRICK_TETS, chunk_tets=CHUNK_TETS,
            dtype=np.float64, data_dir=None, field=None, cell_to_point=False,
            overwrite=False, **kwargs) -> dict:
    """Convert ``source`` (a mesh file, a series file, a dataset name, a
    :class:`~slicer.mesh.TetMesh` or :class:`~slicer.io.TimeSeries`) to a store at ``out``.

    Returns
    -------
    dict
        :func:`.write.write_store`'s summary (``bytes``, ``seconds``, counts,
        ``up_to_date`` when the store was already complete).
    """
    from ..io import load_series
    from ..mesh import TetMesh
    t0 = time.perf_counter()
    from .cache import is_quake
    if is_quake(source):                 # generated straight into the store
        from ..io.quake import write_quake_store
        return write_quake_store(out, source.strip().lower(), tets_per_brick=tets_per_brick,
                                 overwrite=overwrite)
    fp = None
    if isinstance(source, (str, os.PathLike)):
        fp = source_fingerprint(source, tets_per_brick, dtype,
                                [chunk_tets, field, cell_to_point, sorted(kwargs.items())])
        if _complete_fingerprint(out) == fp:
            return dict(_summary(out, t0), resumed=True, up_to_date=True)
    series = load_series(source if not isinstance(source, TetMesh) else source, field,
                         cell_to_point=cell_to_point, data_dir=data_dir, **kwargs)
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
    res = write_store(out, mesh.points, mesh.tets, fields=step, times=series.times,
                      tets_per_brick=tets_per_brick, chunk_tets=chunk_tets, dtype=dtype,
                      provenance=prov,
                      fingerprint=fp, overwrite=overwrite, mesh_info=info)
    res["seconds"] = time.perf_counter() - t0
    return res


def open_cached(name, *, tets_per_brick=None, memory_budget=None, **kwargs):
    """The :class:`~.read.Store` of a generated dataset, converted on first use
    into ``$SLICER_CACHE`` (:mod:`.cache`; ``quake`` and ``quake-small`` are
    generated straight into their store)."""
    from .cache import cached_store_path, is_quake, open_quake
    from .read import open_store
    if is_quake(name):
        return open_quake(name, tets_per_brick=tets_per_brick, memory_budget=memory_budget,
                          **kwargs)
    path = cached_store_path(name, tets_per_brick)
    path.parent.mkdir(parents=True, exist_ok=True)
    convert(name, path, tets_per_brick=tets_per_brick or BRICK_TETS, **kwargs)
    return open_store(path, memory_budget=memory_budget)
