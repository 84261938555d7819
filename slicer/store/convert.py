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
from .cache import _lock, cached_store_path
from .format import CHUNK_TETS
from .write import _complete_fingerprint, _summary, source_fingerprint, write_series

__all__ = ["convert", "source_fingerprint", "open_cached"]


def convert(source, out, *, tets_per_brick=BRICK_TETS, chunk_tets=CHUNK_TETS,
            dtype=np.float64, data_dir=None, field=None, cell_to_point=False,
            overwrite=False, **kwargs) -> dict:
    """Convert ``source`` (a mesh file, a series file, a dataset name, a
    :class:`~slicer.model.mesh.TetMesh` or :class:`~slicer.io.TimeSeries`) to a store at ``out``.

    Returns
    -------
    dict
        :func:`.write.write_store`'s summary (``bytes``, ``seconds``, counts,
        ``up_to_date`` when the store was already complete).
    """
    from ..io import load_series
    from ..model.mesh import TetMesh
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
    res = write_series(series, out, tets_per_brick=tets_per_brick, chunk_tets=chunk_tets,
                       dtype=dtype, fingerprint=fp, overwrite=overwrite)
    res["seconds"] = time.perf_counter() - t0
    return res


def open_cached(name, *, tets_per_brick=None, memory_budget=None, **kwargs):
    """The :class:`~.read.Store` of a generated dataset (any, with options),
    converted into the cache on first use (:mod:`.cache`; ``quake`` and
    ``quake-small`` are generated straight into their store)."""
    from .cache import is_quake, open_quake
    from .read import open_store
    if is_quake(name):
        return open_quake(name, tets_per_brick=tets_per_brick, memory_budget=memory_budget,
                          **kwargs)
    path = cached_store_path(name, tets_per_brick)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _lock(path):
        convert(name, path, tets_per_brick=tets_per_brick or BRICK_TETS, overwrite=True,
                **kwargs)
    return open_store(path, memory_budget=memory_budget)
