"""A bricked, chunked mesh store on Zarr v3.

A store holds a mesh laid out in brick order (:mod:`slicer.bricks`: tets by
brick, points by first use), both permutations (reading it back gives the
source's ids), the brick table (boxes, tet offsets, point ranges), every time
step's point fields chunked by brick, and metadata (counts, per-step field
ranges, bounds, ``e_min``, provenance, format version). It opens lazily: the
metadata and the brick table only; a frame reads the bricks its planes meet.

* :func:`convert` (``slicer convert``): any mesh, dataset or series to a store;
  :func:`write_store`: arrays to a store (resumable, never left half-complete).
* :func:`open_store` -> :class:`Store`: :meth:`Store.read_bricks`,
  :meth:`Store.load_mesh`, :meth:`Store.load_series`, per-step ranges.
* :func:`slice_store` / :func:`render_store`: a frame reading only its bricks;
  :func:`render_store_distributed`: its slabs on Dask workers, each reading its bricks.
* :func:`open_cached`: generated datasets built once under ``$SLICER_CACHE``.

``docs/store.md`` has the format and the figures.
"""

from __future__ import annotations

from .cache import cache_dir
from .convert import convert, open_cached
from .distributed import render_store_distributed
from .format import FORMAT_VERSION, StoreError, looks_like_store
from .frame import render_store, slice_store, store_depth_range, store_regions
from .read import BrickData, Store, open_store, read_bricks
from .write import store_bytes, write_store

__all__ = ["convert", "write_store", "open_store", "Store", "BrickData", "read_bricks",
           "slice_store", "render_store", "render_store_distributed", "store_depth_range",
           "store_regions", "open_cached", "cache_dir", "store_bytes", "StoreError",
           "FORMAT_VERSION", "looks_like_store"]
