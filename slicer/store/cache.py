"""Generated datasets built once into stores under ``$SLICER_CACHE``.

``$SLICER_CACHE`` (default: the user cache directory, ``platformdirs``'
``user_cache_dir("slicer")``) is never the data directory or inside this
repository: :func:`cache_dir` refuses both; ``SLICER_CACHE=off`` turns the
cache off (the datasets are then generated in each process).

The datasets of :data:`AUTO` (``huge``, ``default-series`` and the scenario's
``quake`` ones once registered) are opened from their store by every entry
point (:func:`slicer.load_mesh`, :func:`slicer.load_series`, the resolver):
:func:`slicer.io.cached_store` builds it on first use (:func:`ensure_cached`: one
process at a time, a lock file next to it) and gives its location.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from pathlib import Path

from .format import StoreError

__all__ = ["cache_dir", "cached_store_path", "auto_location", "cache_enabled",
           "ensure_cached", "AUTO", "open_quake", "is_quake"]

#: The generated datasets a cache holds (``slicer convert NAME --cache``).
GENERATED = ("huge", "default-series", "default", "big", "quake", "quake-small")
#: The generated datasets every entry point opens from their cached store, converted
#: from the generator's mesh or series (``quake`` and ``quake-small`` are generated
#: straight into theirs, step by step: :func:`open_quake`).
AUTO = ("huge", "default-series")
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


def ensure_cached(name, load, *, tets_per_brick=None) -> Path:
    """The cached store of dataset ``name``: written now from ``load(name)`` (its
    :class:`~slicer.io.TimeSeries`) when it is not there or is from other generator
    code (:func:`.write.source_fingerprint`); its location."""
    from ..constants import BRICK_TETS
    from .format import CHUNK_TETS
    from .write import _complete_fingerprint, source_fingerprint, write_series
    b = tets_per_brick or BRICK_TETS
    path = cached_store_path(name, tets_per_brick)
    path.parent.mkdir(parents=True, exist_ok=True)
    fp = source_fingerprint(name, b, "float64", [CHUNK_TETS, None, False, []])
    with _lock(path):
        if _complete_fingerprint(path) != fp:
            token = _building.set(True)     # the generator runs; it does not read the cache
            try:
                series = load(name)
            finally:
                _building.reset(token)
            write_series(series, path, tets_per_brick=b, fingerprint=fp, overwrite=True)
    return path


def auto_location(source, *, stride=1, options=None):
    """The dataset name of ``source`` when it is one of :data:`AUTO` (at stride 1,
    without generator options) and the cache is on; else None
    (:func:`slicer.io.cached_store` builds and opens it, when it is registered)."""
    if _building.get() or not isinstance(source, (str, os.PathLike)) or options \
            or (stride or 1) != 1 or not cache_enabled():
        return None
    name = os.fspath(source).strip().lower()
    if name not in AUTO:
        return None
    return name


