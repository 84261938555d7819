"""A bricked, chunked mesh store on Zarr v3.

A store holds a mesh laid out in brick order (:mod:`slicer.model.bricks`: tets by
brick, points by first use), both permutations (reading it back gives the
source's ids), the brick table (boxes, tet offsets, point ranges), every time
step's point fields chunked by brick, and metadata (counts, per-step field
ranges, bounds, ``e_min``, provenance, format version). It opens lazily: the
metadata and the brick table only; a frame reads the bricks its planes meet.

* :func:`convert` (``slicer convert``): any mesh, dataset or series to a store;
  :func:`write_store`: arrays to a store (resumable, never left half-complete).
* :func:`open_store` -> :class:`Store`: :meth:`Store.read_bricks`,
  :meth:`Store.load_mesh`, :meth:`Store.load_series`, per-step ranges.
* :func:`store_depth_range`: a view's exact depth range, from a few bricks.
* Frames from a store, reading only their bricks: :mod:`slicer.renderers.store`
  (:func:`~slicer.renderers.store.slice_store`, ``render_store``), and on Dask
  workers, each slab reading its bricks, :mod:`slicer.distributed.store`.
* :func:`open_cached`: generated datasets built once under ``$SLICER_CACHE``.

``docs/store.md`` has the format and the figures.
"""

from __future__ import annotations

from .cache import cache_dir
from .convert import convert, open_cached
from .format import FORMAT_VERSION, StoreError, looks_like_store
from .depth import store_depth_range
from .read import BrickData, Store, open_store, read_bricks
from .write import store_bytes, write_store

__all__ = ["convert", "write_store", "open_store", "Store", "BrickData", "read_bricks",
           "store_depth_range", "open_cached", "cache_dir", "store_bytes", "StoreError",
           "FORMAT_VERSION", "looks_like_store"]
