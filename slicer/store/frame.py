"""A frame from a store, reading only the bricks its planes open.

The planes come from the view's depth range over the mesh's used points: the
bricks whose boxes could hold the nearest or farthest point are read (their
points only) to get it exactly. The bricks whose depth range meets a plane
(:meth:`slicer.bricks.Bricks.touched`) are read and sliced as one submesh:
the tets of the other bricks meet no plane, so the slices are the whole
mesh's (in another order; the image is the same). ``docs/store.md``.
"""

from __future__ import annotations

import time

import numpy as np

from ..constants import DEFAULT_REGIONS, PLANE_SNAP_RTOL
from ..spacing import nyquist_regions, parse_regions
from ..zregion import ZRegions
from .read import Store, open_store

__all__ = ["store_depth_range", "store_regions", "slice_store", "render_store"]

#: Relative widening of brick depth ranges against rounding (the test stays conservative).
_BOX_RTOL = 1e-9


def _store(store):
    return store if isinstance(store, Store) else open_store(store)


def store_depth_range(store, view) -> tuple[float, float]:
    """(z_min, z_max): the view depth range of the used points, exact, reading
    only the bricks that could hold either end."""
    return _depth_range(_store(store), view)[:2]


def _depth_range(store, view):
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


def store_regions(store, view, regions=None) -> ZRegions:
    """The frame's :class:`ZRegions` as :func:`slicer.spacing.make_regions` makes them
    for the whole mesh (an int, ``"nyquist"`` from the stored ``e_min``, or given)."""
    return _regions(_store(store), view, regions)[0]


def _regions(store, view, regions):
    """(ZRegions, (b,) bool: the bricks read for the depth range)."""
    if isinstance(regions, ZRegions):
        return regions, np.zeros(store.n_bricks, bool)
    z0, z1, cand = _depth_range(store, view)
    regions = parse_regions(regions)
    if isinstance(regions, str):  # "nyquist"
        return ZRegions.uniform_regions(z0, z1, nyquist_regions(z0, z1, store.e_min)), cand
    n = DEFAULT_REGIONS if regions is None else regions
    return ZRegions.uniform_regions(z0, z1, n), cand


def slice_store(store, view, regions=None, *, field=None, step=0, clip=None,
                method="zregion", backend="numpy"):
    """Slice a store's frame, reading only the bricks its planes meet.

    Parameters
    ----------
    store : Store or str
    view : View
    regions : int, "nyquist" or ZRegions, optional
    field : str, optional
        Default the store's first field.
    step : int
    clip : (near, far), optional

    Returns
    -------
    stack : SliceStack
        Edge ids refer to the submesh's edges.
    info : dict
        ``bricks`` (``count``, ``touched``: meeting a plane, ``depth``: read for the
        depth range, ``opened``: either, ``tets_per_brick``), ``touched`` and
        ``depth_bricks`` ((b,) bool), ``bytes_read`` (decoded bytes of the chunks
        read), ``tets_read``, ``seconds`` (``read``, ``slice``), ``regions`` (the ZRegions).
    """
    from ..slicing import slice_mesh
    from ..slicing import plane_range
    store = _store(store)
    b0, t0 = store.bytes_read, time.perf_counter()
    reg, depth = _regions(store, view, regions)
    k0, k1 = plane_range(reg, view.clip_range(clip))
    tol = 2 * PLANE_SNAP_RTOL * (reg.z_max - reg.z_min)
    mask = store.bricks.touched(view, reg.planes[k0:k1], tol) if k1 > k0 else \
        np.zeros(store.n_bricks, bool)
    if not mask.any():                   # nothing to slice: one brick keeps the mesh valid
        mask[:min(1, store.n_bricks)] = True
    sub = store.frame_mesh(mask, step=step, fields=_field_names(store, field))
    t1 = time.perf_counter()
    stack = slice_mesh(sub, view, reg, field=_mesh_field(store, field), method=method,
                       clip=view.clip_range(clip), backend=backend)
    info = {"bricks": {"count": store.n_bricks, "touched": int(mask.sum()),
                       "depth": int(depth.sum()), "opened": int((mask | depth).sum()),
                       "tets_per_brick": store.bricks.tets_per_brick},
            "touched": mask, "depth_bricks": depth,
            "bytes_read": store.bytes_read - b0, "tets_read": sub.n_tets,
            "seconds": {"read": t1 - t0, "slice": time.perf_counter() - t1}, "regions": reg}
    return stack, info


def _field_names(store, field):
    """The field name(s) a frame of ``field`` reads (None: the first stored field;
    ``velocity:x`` ...: :meth:`~.read.Store.field_spec`)."""
    if not store.fields:
        return []
    store.field_spec(field)  # a FieldError naming the fields
    return [next(iter(store.fields)) if field is None else field]


def _mesh_field(store, field):
    names = _field_names(store, field)
    if not names:
        return None
    return store.field_spec(names[0])[2]


def _view_tf(store, view, tf, field, step):
    """The view (default: fitted to the store's bounds) and the transfer function
    (default viridis as :func:`slicer.transfer.default_transfer` makes it; an unset
    range is the field's range at ``step``, from the metadata)."""
    from dataclasses import replace

    from ..constants import DEFAULT_UNIT_DISTANCE_FRACTION
    from ..transfer import DEFAULT_PRESET, preset
    from ..view import View
    view = View.fit(store.bounds) if view is None else view
    name = _mesh_field(store, field)
    rng = store.field_range(_field_names(store, field)[0], step) if name else (0.0, 1.0)
    if tf is None or isinstance(tf, str):
        b = store.bounds
        diag = float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0
        tf = replace(preset(tf or DEFAULT_PRESET),
                     unit_distance=DEFAULT_UNIT_DISTANCE_FRACTION * diag)
    return view, tf.resolve(rng)


def _prepare(store, view, tf, regions, field, step):
    """(view, tf, ZRegions) of a frame (the client's part of a distributed one)."""
    view, tf = _view_tf(store, view, tf, field, step)
    return view, tf, store_regions(store, view, regions)


def render_store(store, view=None, tf=None, *, regions=None, size=None, field=None, step=0,
                 clip=None, renderer="auto", background=(0.0, 0.0, 0.0),
                 opacity_model="exponential"):
    """Render a frame of a store (:func:`slice_store`, then the drawer ``renderer``,
    :func:`slicer.renderers.protocol.drawer`, of its stack). ``tf``: see :func:`_view_tf`.

    Returns
    -------
    RenderResult
        ``meta["store"]``: the :func:`slice_store` info.
    """
    from ..renderers.protocol import draw_spec, drawer
    store = _store(store)
    view, tf = _view_tf(store, view, tf, field, step)
    t0 = time.perf_counter()
    stack, info = slice_store(store, view, regions, field=field, step=step, clip=clip)
    t_slice = time.perf_counter() - t0
    spec = draw_spec(view, tf, background=background, opacity_model=opacity_model)
    return drawer(renderer, size).draw_stack(stack, spec).with_slicing(
        t_slice, stack=stack, store=info, tf=tf, view=view, regions=info["regions"])
