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

__all__ = ["convert", "source_fingerprint"]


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

    from .. import __version__
    h = hashlib.sha1(__version__.encode())
    here = Path(__file__).resolve().parents[1] / "io"
    for name in ("datasets.py", "huge.py", "default_mesh.py", "default_series.py",
                 "quake.py", "structured.py"):
        f = here / name
        if f.is_file():
            h.update(f.read_bytes())
    return h.hexdigest()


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
