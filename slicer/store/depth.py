"""A store's view depth range, exact, reading only the bricks that can hold its ends."""

from __future__ import annotations

import numpy as np

from .read import Store, open_store

__all__ = ["store_depth_range", "store_depth_bricks", "open_any"]

#: Relative widening of brick depth ranges against rounding (the test stays conservative).
_BOX_RTOL = 1e-9


def open_any(store) -> Store:
    """``store`` itself, or the store at that location opened."""
    return store if isinstance(store, Store) else open_store(store)


def store_depth_range(store, view) -> tuple[float, float]:
    """(z_min, z_max): the view depth range of the used points, exact, reading
    only the bricks that could hold either end."""
    return store_depth_bricks(open_any(store), view)[:2]


def store_depth_bricks(store, view):
    """(z_min, z_max, (b,) bool: the bricks read). Bricks are read nearest box first
    (farthest first for z_max) until the next box cannot hold a nearer point."""
    r = store.bricks.depth_ranges(view)
    tol = _BOX_RTOL * max(float(r.max() - r.min()), 1e-300)
    read = np.zeros(store.n_bricks, bool)
    z0 = _extreme(store, view, r[:, 0], r[:, 1].min() + tol, tol, read, 1.0)
    z1 = -_extreme(store, view, -r[:, 1], -r[:, 0].max() + tol, tol, read, -1.0)
    return z0, z1, read


def _extreme(store, view, low, bound, tol, read, sign, batch=8):
    """min over the used points of ``sign * depth``; ``low``: each brick's lower
    bound of it, ``bound``: an upper bound of the minimum."""
    order = np.flatnonzero(low - tol <= bound)
    order = order[np.argsort(low[order], kind="stable")]
    best = np.inf
    for i in range(0, len(order), batch):
        part = order[i:i + batch]
        part = part[low[part] - tol <= best]
        if not len(part):
            break
        mask = np.zeros(store.n_bricks, bool)
        mask[part] = True
        read |= mask
        z = sign * view.depth(store.read_bricks(mask, fields=[]).points)
        best = min(best, float(z.min()))
    return best
