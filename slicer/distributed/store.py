"""A frame of a store on Dask workers, each reading only the bricks of its slab.

The client opens the store (metadata and brick table) and fixes the planes;
each worker opens the same store by its location, reads the bricks whose
depth range meets its slab's planes (:meth:`Store.read_bricks`), slices and
composites them into a premultiplied image, and returns it with its
``bytes_read``; the client composites the slabs front over back
(:func:`slicer.renderers.stream.over`). A worker lost mid-slab is replaced by
Dask's nanny and the slab run again (``distributed.scheduler.allowed-failures``).
"""

from __future__ import annotations

import time

import numpy as np

from ..constants import PLANE_SNAP_RTOL
from ..store.read import open_store

__all__ = ["store_slab", "render_store_distributed", "StoreDistributedRenderer"]


#: Bytes a tet of a window costs a worker: its share of the store's arrays read, the
#: submesh's edge table and the slicing kernel's arrays (measured: about 220).
WINDOW_BYTES_PER_TET = 300


def window_budget():
    """Bytes a window of planes may hold on this worker: half of what its Dask
    ``memory_limit`` leaves above its present RSS; None outside a limited worker."""
    try:
        from distributed import get_worker
        limit = get_worker().memory_manager.memory_limit
    except (ImportError, ValueError, AttributeError):
        return None
    if not limit:
        return None
    import psutil
    return max(int(0.5 * (limit - psutil.Process().memory_info().rss)), 1 << 24)


def plane_windows(store, view, planes, tol, budget):
    """Cut ``planes`` (a slab's, in depth order) into windows ``(p, q)`` whose bricks'
    tets cost at most ``budget`` bytes (:data:`WINDOW_BYTES_PER_TET`); a window holds
    at least one plane. None: one window."""
    n = len(planes)
    if budget is None or n <= 1:
        return [(0, n)]
    sizes = np.diff(store.bricks.offsets)
    cap = max(1, int(budget // WINDOW_BYTES_PER_TET))
    out, p, mask = [], 0, np.zeros(store.n_bricks, bool)
    for k in range(n):
        m = store.bricks.touched(view, planes[k:k + 1], tol)
        if k > p and int(sizes[mask | m].sum()) > cap:
            out.append((p, k))
            p, mask = k, m
        else:
            mask |= m
    out.append((p, n))
    return out


def store_slab(location, view, tf, regions, slab, size, field=None, step=0,
               opacity_model="exponential", budget="auto") -> dict:
    """One slab ``(a, b)`` of planes of a store's frame, on this worker.

    The slab's planes are drawn in windows (:func:`plane_windows`) whose bricks fit
    ``budget`` bytes ("auto": :func:`window_budget`, from the worker's memory limit;
    None: one window), composited front over back: the same image, and a worker
    never holds more than a window's bricks.

    Returns
    -------
    dict
        ``rgba`` ((h, w, 4) float32, premultiplied over transparent black),
        ``bytes_read``, ``touched`` (bricks, of every window), ``planes``, ``windows``,
        ``tets_read``, ``n_triangles``, ``seconds``, ``worker``.
    """
    import os

    from ..renderers.software import composite_stack
    from ..renderers.stream import over
    from ..slicing import slice_mesh
    from ..renderers.store import store_field_names, store_mesh_field
    t0 = time.perf_counter()
    store = open_store(location)
    a, b = slab
    planes = regions.planes[a:b]
    tol = 2 * PLANE_SNAP_RTOL * (regions.z_max - regions.z_min)
    w, h = size
    budget = window_budget() if budget == "auto" else budget
    windows = plane_windows(store, view, planes, tol, budget)
    out = {"planes": [int(a), int(b)], "touched": 0, "worker": os.getpid(),
           "tets_read": 0, "n_triangles": 0, "windows": len(windows)}
    rgba = None
    names = store_field_names(store, field)
    for p, q in windows:
        mask = store.bricks.touched(view, planes[p:q], tol)
        out["touched"] += int(mask.sum())
        if not mask.any():
            continue
        sub = store.frame_mesh(mask, step=step, fields=names)
        stack = slice_mesh(sub, view, regions, field=store_mesh_field(store, field),
                           clip=(float(planes[p]), float(planes[q - 1])))
        out["tets_read"] += int(sub.n_tets)
        out["n_triangles"] += int(stack.n_triangles)
        del sub
        part = np.asarray(composite_stack(stack, view, tf, size,
                                          opacity_model=opacity_model).rgba, np.float32)
        del stack
        rgba = part if rgba is None else over(rgba, part)     # nearer windows first
    if rgba is None:
        rgba = np.zeros((h, w, 4), np.float32)
    out.update(rgba=np.asarray(rgba, np.float32), bytes_read=store.bytes_read,
               seconds=time.perf_counter() - t0)
    return out


def render_store_distributed(location, view=None, tf=None, *, regions=None, size=(256, 256),
                             field=None, step=0, workers=2, slabs=None, worker_memory=None,
                             client=None, scheduler=None, background=(0.0, 0.0, 0.0),
                             opacity_model="exponential", clip=None, slab_fn=None):
    """Render a store's frame on ``workers`` local Dask worker processes (or on
    ``client``'s cluster, or a ``scheduler``'s address; ``workers=0``: the slabs in
    this process), one slab of planes each (the software compositor).

    Parameters
    ----------
    worker_memory : int or str, optional
        Each local worker's Dask ``memory_limit`` (``"1.8GB"``).
    slabs : int, optional
        Default the workers.
    slab_fn : callable, optional
        Instead of :func:`store_slab` (same arguments; tests).

    Returns
    -------
    RenderResult
        ``meta["distributed"]``: ``bytes_read`` (all workers), ``bytes_read_max_worker``,
        ``slabs`` (planes, touched bricks, bytes read, worker, seconds each), ``workers``,
        ``bytes_to_client`` (the slab images sent back).
    """
    from ..renderers.result import RenderResult
    from ..renderers.stream import over
    from ..slicing import plane_range
    from ..renderers.store import prepare_frame
    t0 = time.perf_counter()
    store = open_store(location)
    view, tf, reg = prepare_frame(store, view, tf, regions, field, step)
    k0, k1 = plane_range(reg, view.clip_range(clip))
    n = max(1, min(int(slabs or workers or 1), k1 - k0))
    cuts = np.linspace(k0, k1, n + 1).round().astype(int)
    parts = [(int(cuts[i]), int(cuts[i + 1])) for i in range(n) if cuts[i + 1] > cuts[i]]
    fn = slab_fn or store_slab
    args = (view, tf, reg)
    t_client = time.perf_counter() - t0
    if client is None and workers == 0:
        results = [fn(location, *args, p, size, field, step, opacity_model) for p in parts]
    elif client is not None:
        results = _on(client, location, fn, args, parts, size, field, step, opacity_model)
    else:
        from .frame import cluster
        with cluster(scheduler or "local", workers, memory_limit=worker_memory) as c:
            results = _on(c, location, fn, args, parts, size, field, step, opacity_model)
    t1 = time.perf_counter()
    rgba = results[0]["rgba"]
    for r in results[1:]:                     # plane 0 is nearest: front over back
        rgba = over(rgba, r["rgba"])
    t_comp = time.perf_counter() - t1
    per_worker = {}
    for r in results:
        per_worker[r["worker"]] = per_worker.get(r["worker"], 0) + int(r["bytes_read"])
    meta = {"distributed": {"bytes_read": int(sum(r["bytes_read"] for r in results)),
                            "bytes_read_max_worker": max(per_worker.values()),
                            "workers": len(per_worker),
                            "bytes_to_client": int(sum(r["rgba"].nbytes for r in results)),
                            "slabs": [{k: v for k, v in r.items() if k != "rgba"}
                                      for r in results]},
            "tf": tf, "view": view, "regions": reg}
    total = time.perf_counter() - t0
    seconds = {"total": total, "client": t_client, "composite": t_comp,
               "load": max(r["seconds"] for r in results)}
    return RenderResult(rgba, tuple(background), seconds, k1 - k0,
                        int(sum(r.get("n_triangles", 0) for r in results)), meta)


def _on(client, location, fn, args, parts, size, field, step, opacity_model):
    from distributed import KilledWorker

    from ..errors import RenderError
    view, tf, reg = args
    futs = [client.submit(fn, location, view, tf, reg, p, size, field, step, opacity_model,
                          pure=False) for p in parts]
    try:
        return client.gather(futs)
    except KilledWorker:
        raise RenderError(f"{location}: the workers rendering a slab died each time it was "
                          "tried (out of memory? raise --worker-memory, or use more workers "
                          "or --slabs)") from None


class StoreDistributedRenderer:
    """The renderer of a store's frame with ``scheduler``, ``workers`` or ``slabs``:
    each worker opens the store and reads only the bricks of its slab."""

    name = "distributed"

    def render(self, frame):
        from ..errors import RenderError
        from ..renderers.protocol import optics
        ex, p = frame.execution, frame.planes
        blending, lighting = optics(frame)
        for bad, what in ((frame.lod is not None, "lod"), (ex.slicing != "cpu", "slicing='gpu'"),
                          (p.target, "a quality target"),
                          (blending != "composite" or lighting is not None,
                           "an optical model other than compositing (of a store)")):
            if bad:
                raise RenderError(f"a distributed frame (scheduler, workers, slabs) cannot be "
                                  f"combined with {what}")
        mesh = frame.source.mesh
        workers = 0 if ex.scheduler is None and ex.workers is None else ex.workers
        sched = ex.scheduler if isinstance(ex.scheduler, (str, type(None))) else None
        client = None if sched is not None or ex.scheduler is None else ex.scheduler
        res = render_store_distributed(
            mesh.store.location, frame.view, frame.tf, regions=frame.regions,
            size=frame.image.size, field=frame.field, step=mesh.step, workers=workers,
            slabs=ex.slabs if isinstance(ex.slabs, int) else None,
            worker_memory=ex.worker_memory, client=client, scheduler=sched,
            background=frame.image.background, opacity_model=frame.image.opacity_model,
            clip=frame.clip)
        return res.with_meta(scene=frame.scene)
