"""Generated datasets built once into stores under ``$SLICER_CACHE``.

``$SLICER_CACHE`` (default: the user cache directory, ``platformdirs``'
``user_cache_dir("slicer")``) is never the data directory or inside this
repository: :func:`cache_dir` refuses both.
"""

from __future__ import annotations

import os
from pathlib import Path

from .format import StoreError

__all__ = ["cache_dir", "cached_store_path", "open_quake", "is_quake"]

#: The generated datasets a cache holds.
GENERATED = ("huge", "default-series", "default", "big", "quake", "quake-small")


def _inside(path, root) -> bool:
    try:
        Path(path).resolve().relative_to(Path(root).resolve())
        return True
    except ValueError:
        return False


def cache_dir() -> Path:
    """The store cache: ``$SLICER_CACHE``, else the user cache directory."""
    env = os.environ.get("SLICER_CACHE")
    if env:
        path = Path(env).expanduser()
    else:
        import platformdirs
        path = Path(platformdirs.user_cache_dir("slicer")) / "stores"
    repo = Path(__file__).resolve().parents[2]
    data = os.environ.get("SLICER_DATA")
    if (repo / "pyproject.toml").exists() and _inside(path, repo):
        raise StoreError(f"the store cache {path} is inside the repository {repo}: set "
                         "SLICER_CACHE elsewhere")
    if data and _inside(path, data):
        raise StoreError(f"the store cache {path} is inside the data directory {data}: set "
                         "SLICER_CACHE elsewhere")
    return path


def cached_store_path(name, tets_per_brick=None) -> Path:
    """Where the store of dataset ``name`` lives in the cache (``quake`` and
    ``quake-small`` with fewer steps than 800: ``quake-small-s6.zarr``)."""
    from ..io.quake import SPECS, store_name
    tail = "" if tets_per_brick is None else f"-b{int(tets_per_brick)}"
    key = str(name).strip().lower()
    if key in SPECS:
        name = store_name(key)
    return cache_dir() / f"{name}{tail}.zarr"


def is_quake(name) -> bool:
    """Whether ``name`` is one of the generated quake datasets."""
    from ..io.quake import SPECS
    return isinstance(name, str) and name.strip().lower() in SPECS


def open_quake(name, *, tets_per_brick=None, memory_budget=None, **kwargs):
    """The :class:`~.read.Store` of ``quake`` or ``quake-small``, generated on first use
    (:func:`slicer.io.quake.write_quake_store`; a cached store of an older generator is
    replaced)."""
    from ..io.quake import write_quake_store
    from .read import open_store
    path = cached_store_path(name, tets_per_brick)
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs.setdefault("overwrite", True)
    write_quake_store(path, name.strip().lower(), tets_per_brick=tets_per_brick, **kwargs)
    return open_store(path, memory_budget=memory_budget)
