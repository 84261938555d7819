"""Generated datasets built once into stores under ``$SLICER_CACHE``.

``$SLICER_CACHE`` (default: the user cache directory, ``platformdirs``'
``user_cache_dir("slicer")``) is never the data directory or inside this
repository: :func:`cache_dir` refuses both; ``SLICER_CACHE=off`` turns the
cache off (the datasets are then generated in each process).

The datasets of :data:`AUTO` (``huge``, ``default-series`` and the scenario's
``quake`` ones once registered) are opened from their store by every entry
point (:func:`slicer.load_mesh`, :func:`slicer.load_series`, the resolver):
:func:`auto_store` builds it on first use (one process at a time: a lock file
next to it) and gives its location.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from pathlib import Path

from .format import StoreError

__all__ = ["cache_dir", "cached_store_path", "open_cached", "auto_store", "cache_enabled",
           "ensure_cached", "AUTO"]

#: The generated datasets a cache holds (``slicer convert NAME --cache``).
GENERATED = ("huge", "default-series", "default", "big")
#: The generated datasets every entry point opens from their cached store (those of
#: them registered: ``quake`` and ``quake-small`` once the scenario registers them).
AUTO = ("huge", "default-series", "quake", "quake-small")
#: Values of ``$SLICER_CACHE`` that turn the cache off.
OFF = ("off", "none", "0", "false", "no")

_building = contextvars.ContextVar("slicer_store_building", default=False)


def _inside(path, root) -> bool:
    try:
        Path(path).resolve().relative_to(Path(root).resolve())
        return True
    except ValueError:
        return False


def cache_dir() -> Path:
    """The store cache: ``$SLICER_CACHE``, else the user cache directory."""
    env = os.environ.get("SLICER_CACHE")
    if env and env.strip().lower() in OFF:
        raise StoreError("the store cache is off (SLICER_CACHE=off): set SLICER_CACHE to a "
                         "directory, or unset it for the user cache directory")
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
    """Where the store of dataset ``name`` lives in the cache."""
    tail = "" if tets_per_brick is None else f"-b{int(tets_per_brick)}"
    return cache_dir() / f"{name}{tail}.zarr"


def cache_enabled() -> bool:
    """Whether generated datasets are opened from the cache (not ``SLICER_CACHE=off``)."""
    return os.environ.get("SLICER_CACHE", "").strip().lower() not in OFF


@contextlib.contextmanager
def _lock(path):
    """An exclusive lock on ``<path>.lock`` (one convert of a store at a time)."""
    import fcntl
    with open(f"{path}.lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def ensure_cached(name, *, tets_per_brick=None, **kwargs) -> Path:
    """The cached store of ``name``, converted now when it is not there (or from
    another version of the generator): its location."""
    from ..constants import BRICK_TETS
    from .convert import convert
    path = cached_store_path(name, tets_per_brick)
    path.parent.mkdir(parents=True, exist_ok=True)
    token = _building.set(True)            # the convert generates; it does not read the cache
    try:
        with _lock(path):
            convert(name, path, tets_per_brick=tets_per_brick or BRICK_TETS, overwrite=True,
                    **kwargs)
    finally:
        _building.reset(token)
    return path


def auto_store(source, *, stride=1, options=None):
    """The location of the cached store of ``source`` when it is one of :data:`AUTO`
    (registered, at stride 1, without generator options) and the cache is on (built
    now on first use); else None."""
    if _building.get() or not isinstance(source, (str, os.PathLike)) or options \
            or (stride or 1) != 1 or not cache_enabled():
        return None
    name = os.fspath(source).strip().lower()
    if name not in AUTO:
        return None
    from ..io import datasets
    if name not in datasets.names():
        return None
    return ensure_cached(name)


def open_cached(name, *, tets_per_brick=None, memory_budget=None, **kwargs):
    """The :class:`~.read.Store` of a generated dataset, converted on first use."""
    from .read import open_store
    path = ensure_cached(name, tets_per_brick=tets_per_brick, **kwargs)
    return open_store(path, memory_budget=memory_budget)
