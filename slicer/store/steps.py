"""A store's steps: vector fields by magnitude or component, a step picked by
index or time, and the :class:`~slicer.io.TimeSeries` of a store."""

from __future__ import annotations

import numpy as np


def components(c) -> list:
    """The component names of a ``c``-vector: ``magnitude``, then ``x``, ``y``,
    ``z`` (``0``, ``1`` ... past three)."""
    return ["magnitude"] + [("xyz"[i] if c <= 3 else str(i)) for i in range(c)]


def derive(v, comp, c=None) -> np.ndarray:
    """(p,) float64 of stored values ``v``: as they are (``comp`` None), their
    norm (``"magnitude"``) or one component (``"x"`` ...)."""
    v = np.asarray(v)
    if comp is None:
        return v.astype(np.float64)
    if comp == "magnitude":
        return np.linalg.norm(v.astype(np.float64), axis=1)
    names = components(v.shape[1] if c is None else c)
    return v[:, names.index(comp) - 1].astype(np.float64)


_STORE_SERIES = []


def store_series_class():
    """:class:`StoreSeries`, built on first use (:mod:`slicer.io` loads only then)."""
    if _STORE_SERIES:
        return _STORE_SERIES[0]
    from ..io.timeseries import TimeSeries

    class StoreSeries(TimeSeries):
        """A :class:`~slicer.io.TimeSeries` of a store: one geometry (a step never
        moves), and :meth:`values_at` reads a step at some points only."""

        store = None

        def moves(self, k) -> bool:
            self.index(k)
            return False

        def values_at(self, k, field, point_ids) -> np.ndarray:
            """(len(point_ids),) float64: ``field`` of step ``k`` at those source
            points (only the chunks holding them are read)."""
            return self.store.values_at(self.index(k), self.mesh.field_name(field),
                                        point_ids)

    _STORE_SERIES.append(StoreSeries)
    return StoreSeries


def step_index(store, index, time_value, error=None):
    """A validated step: ``index``, or the last step whose time is at most
    ``time_value`` (as :meth:`slicer.io.TimeSeries.index`), or 0; else ``error``
    (default :class:`~slicer.errors.MeshError`) naming the store."""
    from ..errors import MeshError
    error = error or MeshError
    if index is not None and time_value is not None:
        raise error("give a step index or a time, not both", path=store.location)
    if time_value is not None:
        times = store.times
        t, lo, hi = float(time_value), float(times[0]), float(times[-1])
        tol = 1e-9 * max(hi - lo, abs(hi), 1e-300)
        if not np.isfinite(t) or t < lo - tol or t > hi + tol:
            raise error(f"time {t:g} is outside the series' times [{lo:g}, {hi:g}] "
                        f"({store.n_steps} steps)", path=store.location)
        return int(np.searchsorted(times, t + tol, side="right") - 1)
    if index is None:
        return 0
    if isinstance(index, bool) or not float(index).is_integer() \
            or not 0 <= int(index) < store.n_steps:
        raise error(f"step {index!r} is out of range: the store has {store.n_steps} "
                    f"steps (0 to {store.n_steps - 1})", path=store.location)
    return int(index)
