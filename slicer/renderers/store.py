"""A frame from a store, reading only the bricks its planes open.

The planes come from the view's depth range over the mesh's used points: the
bricks whose boxes could hold the nearest or farthest point are read (their
points only) to get it exactly. The bricks whose depth range meets a plane
(:meth:`slicer.model.bricks.Bricks.touched`) are read and sliced as one submesh:
the tets of the other bricks meet no plane, so the slices are the whole
mesh's (in another order; the image is the same). ``docs/store.md``.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..constants import DEFAULT_REGIONS, PLANE_SNAP_RTOL
from ..planes.spacing import nyquist_regions, parse_regions
from ..planes.regions import ZRegions
from ..store.depth import open_any, store_depth_bricks, store_depth_range
from ..store.lazy import is_lazy

__all__ = ["store_depth_range", "store_regions", "slice_store", "render_store", "StoreRenderer"]

def store_regions(store, view, regions=None) -> ZRegions:
    """The frame's :class:`ZRegions` as :func:`slicer.planes.spacing.make_regions` makes them
    for the whole mesh (an int, ``"nyquist"`` from the stored ``e_min``, or given)."""
    return _regions(open_any(store), view, regions)[0]


def _regions(store, view, regions):
    """(ZRegions, (b,) bool: the bricks read for the depth range)."""
    if isinstance(regions, ZRegions):
        return regions, np.zeros(store.n_bricks, bool)
    z0, z1, cand = store_depth_bricks(store, view)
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
    store = open_any(store)
    b0, t0 = store.bytes_read, time.perf_counter()
    reg, depth = _regions(store, view, regions)
    k0, k1 = plane_range(reg, view.clip_range(clip))
    tol = 2 * PLANE_SNAP_RTOL * (reg.z_max - reg.z_min)
    mask = store.bricks.touched(view, reg.planes[k0:k1], tol) if k1 > k0 else \
        np.zeros(store.n_bricks, bool)
    if not mask.any():                   # nothing to slice: one brick keeps the mesh valid
        mask[:min(1, store.n_bricks)] = True
    sub = store.frame_mesh(mask, step=step, fields=store_field_names(store, field))
    t1 = time.perf_counter()
    stack = slice_mesh(sub, view, reg, field=store_mesh_field(store, field), method=method,
                       clip=view.clip_range(clip), backend=backend)
    info = {"bricks": {"count": store.n_bricks, "touched": int(mask.sum()),
                       "depth": int(depth.sum()), "opened": int((mask | depth).sum()),
                       "tets_per_brick": store.bricks.tets_per_brick},
            "touched": mask, "depth_bricks": depth,
            "bytes_read": store.bytes_read - b0, "tets_read": sub.n_tets,
            "seconds": {"read": t1 - t0, "slice": time.perf_counter() - t1}, "regions": reg}
    return stack, info


def store_field_names(store, field):
    """The field name(s) a frame of ``field`` reads (None: the first stored field;
    ``velocity:x`` ...: :meth:`~.read.Store.field_spec`)."""
    if not store.fields:
        return []
    store.field_spec(field)  # a FieldError naming the fields
    return [next(iter(store.fields)) if field is None else field]


def store_mesh_field(store, field):
    """The name of the field in a frame's submesh (None: the store has none)."""
    names = store_field_names(store, field)
    if not names:
        return None
    return store.field_spec(names[0])[2]


def _view_tf(store, view, tf, field, step):
    """The view (default: fitted to the store's bounds) and the transfer function
    (default viridis as :func:`slicer.colour.transfer.default_transfer` makes it; an unset
    range is the field's range at ``step``, from the metadata)."""

    from ..constants import DEFAULT_UNIT_DISTANCE_FRACTION
    from ..colour.transfer import DEFAULT_PRESET, preset
    from ..model.view import View
    view = View.fit(store.bounds) if view is None else view
    name = store_mesh_field(store, field)
    rng = store.field_range(store_field_names(store, field)[0], step) if name else (0.0, 1.0)
    if tf is None or isinstance(tf, str):
        b = store.bounds
        diag = float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0
        tf = replace(preset(tf or DEFAULT_PRESET),
                     unit_distance=DEFAULT_UNIT_DISTANCE_FRACTION * diag)
    return view, tf.resolve(rng)


def prepare_frame(store, view, tf, regions, field, step):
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
    from .protocol import draw_spec, drawer
    store = open_any(store)
    view, tf = _view_tf(store, view, tf, field, step)
    t0 = time.perf_counter()
    stack, info = slice_store(store, view, regions, field=field, step=step, clip=clip)
    t_slice = time.perf_counter() - t0
    spec = draw_spec(view, tf, background=background, opacity_model=opacity_model)
    return drawer(renderer, size).draw_stack(stack, spec).with_slicing(
        t_slice, stack=stack, store=info, tf=tf, view=view, regions=info["regions"])


# -------------------------------------------------------------- rendering
#: Frame settings that need the whole mesh (the frame then reads it).
def _needs_whole(frame) -> str | None:
    if frame.lod is not None:
        return "lod"
    if frame.execution.slicing != "cpu":
        return "slicing"
    if frame.planes.target:
        return "a quality target"
    if frame.image.blending != "composite" or frame.image.lighting is not None:
        return "an optical model (its shading reads the tets)"
    return None


def materialized(frame):
    """``frame`` with its store's whole mesh read (for the renderers that need it)."""
    m = frame.source.mesh
    if not is_lazy(m):
        return frame
    return frame.replace(source=replace(frame.source, mesh=m.whole()))


class StoreRenderer:
    """Draws a frame of a store with the drawer ``d``, reading only the bricks the
    planes meet (:func:`slice_store`); ``meta["store"]`` says which and how
    many bytes. A frame that needs the whole mesh reads it and goes to the
    renderer :func:`slicer.pipeline.frame.renderer_for` (given) picks for it."""

    name = "store"

    def __init__(self, d, renderer_for):
        self.d, self._renderer_for = d, renderer_for

    def render(self, frame):
        if _needs_whole(frame) is not None:
            whole = materialized(frame)
            return self._renderer_for(whole).render(whole)
        mesh = frame.source.mesh
        t0 = time.perf_counter()
        stack, info = slice_store(mesh.store, frame.view, frame.regions,
                                  field=frame.field, step=mesh.step,
                                  clip=frame.clip, method=frame.method,
                                  backend=frame.execution.backend)
        t_slice = time.perf_counter() - t0
        meta = {"tf": frame.tf, "view": frame.view, "regions": frame.regions,
                "scene": frame.scene, "store": info}
        return self.d.draw_stack(stack, frame).with_slicing(t_slice, stack=stack, **meta)
