"""The store's format: version, array names, codecs, locations and its error.

A store is a Zarr v3 group (``docs/store.md``). Its attribute ``slicer_store``
holds the metadata; ``complete`` is written last, so a store a convert did not
finish never opens as complete. Locations are local paths or fsspec URLs
(``file://``, ``s3://``, ``memory://`` ...).
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import MeshError

#: The format this code writes; a store of a newer format is refused.
FORMAT_VERSION = 1
#: The group attribute holding the metadata.
ATTR = "slicer_store"
#: Suffix of the temporary directory a local convert writes before its rename.
PARTIAL_SUFFIX = ".partial"
#: Blosc settings of every array (zstd level 1, byte shuffle: fast, about 2x on meshes).
BLOSC = {"cname": "zstd", "clevel": 1, "shuffle": "shuffle"}
#: Tets of a chunk (rounded up to whole bricks): about 1 MB of int32 tets.
CHUNK_TETS = 65536
#: Fill values: a chunk that is missing reads as these and is reported.
FILL_FLOAT = np.nan
FILL_INT = -1


class StoreError(MeshError):
    """A store that cannot be used: not a store, unfinished, of a newer format,
    a missing or unreadable chunk. The message names the store."""


def compressors():
    """The Blosc codec every array is written with."""
    from zarr.codecs import BloscCodec, BloscShuffle
    return BloscCodec(cname=BLOSC["cname"], clevel=BLOSC["clevel"],
                      shuffle=BloscShuffle(BLOSC["shuffle"]))


def is_url(location) -> bool:
    """Whether ``location`` is an fsspec URL (``protocol://...``)."""
    return "://" in os.fspath(location)


def looks_like_store(source) -> bool:
    """A ``.zarr`` path or URL (with or without a trailing slash)."""
    if not isinstance(source, (str, os.PathLike)):
        return False
    return os.fspath(source).rstrip("/").lower().endswith(".zarr")


def storage_options(location, write=False):
    """fsspec options for a URL (local ``file://`` directories are made as needed)."""
    if not is_url(location):
        return None
    return {"auto_mkdir": True} if write and os.fspath(location).startswith("file://") else {}


def local_path(location):
    """The local directory of a path or ``file://`` URL, else None (object stores)."""
    s = os.fspath(location)
    if s.startswith("file://"):
        return s[len("file://"):]
    return None if is_url(s) else s
