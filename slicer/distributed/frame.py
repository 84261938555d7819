"""One frame on many workers: slabs rendered apart, composited with ``over``.

:func:`render_distributed` splits a frame's planes into contiguous slabs of
about equal cost (:mod:`.slabs`), renders each on a Dask worker
(:func:`.tasks.slab_task`) and composites the partial images front over back
as a tree on the workers (:func:`.tasks.combine` of neighbours, level by
level), so that only the final image comes back to the client. The z-regions
order the slabs in depth, so no visibility sort is needed. ``docs/distributed.md``.
"""

from __future__ import annotations

import contextlib
import time
import uuid

import numpy as np

from ..constants import DISTRIBUTED_CONNECT_TIMEOUT
from ..errors import RenderError
from ..renderers.result import RenderResult
from .slabs import check_slabs, plane_costs, split_slabs
from .tasks import combine, fingerprint, slab_task

__all__ = ["render_distributed", "render_frame", "DistributedRenderer", "cluster", "mesh_source"]


@contextlib.contextmanager
def cluster(scheduler="local", workers=None, memory_limit=None):
    """A ``distributed.Client``: ``scheduler`` itself when it is one, else
    :func:`slicer.sweep.runner.connect` (a LocalCluster of ``workers``
    processes, or a running scheduler's address; a short connect timeout)."""
    if scheduler is not None and not isinstance(scheduler, str):
        yield scheduler
        return
    from ..sweep.runner import LOCAL, connect
    if scheduler not in (None, LOCAL):
        check_address(scheduler)
    with connect(scheduler or LOCAL, workers, timeout=DISTRIBUTED_CONNECT_TIMEOUT,
                 memory_limit=memory_limit) as client:
        yield client


def check_address(address, timeout=DISTRIBUTED_CONNECT_TIMEOUT):
    """Refuse at once a ``tcp://host:port`` where nothing listens (Dask itself
    retries until its timeout) or an address that is not one."""
    import socket
    from urllib.parse import urlsplit

    from ..errors import SweepError
    text = str(address)
    u = urlsplit(text if "://" in text else f"tcp://{text}")
    try:
        host, port = u.hostname, u.port
    except ValueError:
        host = port = None
    if u.scheme not in ("tcp", "tls", "ucx", "inproc", "ws", "wss") or not host:
        raise SweepError(f"not a scheduler address: {text!r} (e.g. tcp://host:8786)")
    if u.scheme != "tcp":
        return
    port = port or 8786
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise SweepError(f"no scheduler answers at {text}: {exc.strerror or exc}") from None


def mesh_source(mesh, scene=None, *, data_dir=None, cell_to_point=False):
    """What a worker loads a mesh from: the scene's layout (or the mesh's own
    ``source`` when it names a dataset or a file), with the mesh's
    :func:`~.tasks.fingerprint`; None for a mesh of arrays (scatter it)."""
    from ..pipeline.scene import Scene
    src = scene.source if scene is not None else getattr(mesh, "source", "arrays")
    if not src or src == "arrays":
        return None
    if scene is None:
        scene = Scene(source=src)
    return {"scene": scene.to_dict(), "data_dir": data_dir, "cell_to_point": cell_to_point,
            "fingerprint": fingerprint(mesh)}


def render_distributed(mesh, view, tf, regions, *, scheduler="local", workers=None,
                       slabs=None, size=None, field=None, clip=None, method="zregion",
                       backend="numpy", renderer="gl", background=(0.0, 0.0, 0.0),
                       opacity_model="exponential", corrected_lut=False, memory_budget=None,
                       source=None, slab_fn=slab_task, blending="composite",
                       lighting=None) -> RenderResult:
    """Render one frame with its slabs on Dask workers (or here, ``workers=0``).

    Parameters
    ----------
    mesh, view, tf, regions : TetMesh, View, TransferFunction, ZRegions
        As :func:`slicer.render` resolved them (``tf`` with its range set).
    scheduler : "local", str or distributed.Client
        ``local``: a LocalCluster of ``workers`` processes for this frame; an
        address (``tcp://host:8786``); or a client to use (its cluster stays).
    workers : int, optional
        ``0``: every slab in this process, one after the other (the same
        arithmetic; for checks). Else as :func:`slicer.sweep.runner.connect`.
    slabs : int or list of (int, int), optional
        How many slabs (default: the workers), or their plane ranges.
    source : dict, optional
        :func:`mesh_source`'s (default: from ``mesh``); None and a mesh of
        arrays: the mesh is scattered to every worker.
    renderer : {"gl", "software", "auto"} or Renderer
        What the workers render with (a Renderer: ``workers=0`` only).
    slab_fn : callable
        The slab task (:func:`.tasks.slab_task`'s signature).

    Returns
    -------
    RenderResult
        ``rgba`` float32 premultiplied; ``seconds``: ``load``, ``slice``,
        ``draw``, ``upload``, ``readback`` (the slowest slab's), ``composite``
        (the reduction: from the last slab's end to the last ``over``'s),
        ``total`` (here); ``meta``: ``distributed``, ``workers``, ``slabs``
        (plane ranges), ``slab_info`` (per slab), ``bytes_moved`` (partial
        images sent between workers), ``bytes_to_client``, ``composite_work``
        (seconds of ``over`` summed), ``renderer``.
    """
    from ..constants import DEFAULT_IMAGE_SIZE
    from ..images import check_size
    from ..slicing import plane_range
    from ..slicing.bricked import current_bricks
    t_start = time.perf_counter()
    size = check_size(size or DEFAULT_IMAGE_SIZE)
    k0, k1 = plane_range(regions, clip)
    spec = {"view": view, "tf": tf, "regions": regions, "field": field, "clip": clip,
            "method": method, "backend": backend, "budget": memory_budget,
            "renderer": renderer if isinstance(renderer, str) else "gl", "size": size,
            "opacity_model": opacity_model, "corrected_lut": corrected_lut,
            "bricks": current_bricks(), "blending": blending, "lighting": lighting}
    if source is None:
        source = mesh_source(mesh)
    if workers == 0:
        if scheduler not in (None, "local"):
            raise RenderError("workers=0 renders in this process; it cannot be combined with "
                              f"scheduler {scheduler!r}")
        bounds = _slabs(mesh, view, regions, k0, k1, slabs, 1)
        from ..renderers.protocol import drawer
        gl = drawer(renderer, size)
        parts = [slab_fn(dict(spec, slab=s, index=i), mesh, gl) for i, s in enumerate(bounds)]
        out, n_workers = _reduce_here(parts, size, blending), 0
    else:
        if not isinstance(renderer, str):
            raise RenderError("a Renderer object draws in this process: give renderer='gl' "
                              "or 'software' to render on workers")
        with cluster(scheduler, workers) as client:
            n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
            bounds = _slabs(mesh, view, regions, k0, k1, slabs, n_workers)
            src = source if source is not None else client.scatter(mesh, broadcast=True,
                                                                   hash=False)
            out = _reduce_on(client, spec, bounds, src, size, slab_fn)
    if blending != "composite":   # the slabs' combined state, resolved once
        from ..renderers.blending import resolve_image
        out["rgba"] = resolve_image(blending, out["rgba"], tf, size)
    return _result(out, bounds, n_workers, k1 - k0, background, t_start)


def _slabs(mesh, view, regions, k0, k1, slabs, n_workers):
    if slabs is not None and not isinstance(slabs, (int, np.integer)):
        return check_slabs(slabs, k0, k1)
    n = int(slabs) if slabs is not None else max(1, n_workers)
    if n < 1:
        raise RenderError(f"slabs must be at least 1, got {n}")
    return split_slabs(plane_costs(mesh, view, regions, k0, k1), n, k0)


def _reduce_here(parts, size, blending="composite"):
    from .tasks import empty_image
    if not parts:
        return {"rgba": empty_image(size, blending), "slabs": [], "bytes_moved": 0, "composite": 0.0,
                "composite_end": time.time()}
    while len(parts) > 1:
        parts = [combine(*parts[i:i + 2]) if i + 1 < len(parts) else parts[i]
                 for i in range(0, len(parts), 2)]
    return parts[0]


def _reduce_on(client, spec, bounds, source, size, slab_fn):
    """Submit the slabs and the tree of ``over`` s; only the last comes back."""
    if not bounds:
        return _reduce_here([], size, spec["blending"])
    tag = uuid.uuid4().hex[:12]
    level = [client.submit(slab_fn, dict(spec, slab=s, index=i), source, key=f"slab-{tag}-{i}",
                           pure=False) for i, s in enumerate(bounds)]
    depth = 0
    while len(level) > 1:
        depth += 1
        level = [client.submit(combine, level[i], level[i + 1], key=f"over-{tag}-{depth}-{i}",
                               pure=False) if i + 1 < len(level) else level[i]
                 for i in range(0, len(level), 2)]
    try:
        out = level[0].result()
    except BaseException as exc:
        client.cancel(level)
        if isinstance(exc, (KeyboardInterrupt, RenderError)):
            raise
        from ..sweep.runner import describe_error
        raise RenderError(f"a slab failed on the workers: {describe_error(exc)}") from None
    out["bytes_to_client"] = int(out["rgba"].nbytes)
    return out


def _result(out, bounds, n_workers, n_planes, background, t_start):
    info = sorted(out["slabs"], key=lambda d: d["index"])
    sec = {k: max((d[k] for d in info), default=0.0)
           for k in ("load", "slice", "draw", "upload", "readback")}
    last_slab = max((d["end"] for d in info), default=out["composite_end"])
    sec["composite"] = max(0.0, out["composite_end"] - last_slab) if len(info) > 1 else 0.0
    sec["total"] = time.perf_counter() - t_start
    used = sorted({d["renderer"] for d in info if d["renderer"]})
    meta = {"distributed": True, "workers": n_workers, "slabs": [list(b) for b in bounds],
            "slab_info": info, "bytes_moved": int(out["bytes_moved"]),
            "bytes_to_client": int(out.get("bytes_to_client", 0)),
            "composite_work": float(out["composite"]),
            "renderer": used[0] if len(used) == 1 else ",".join(used) or None}
    bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
    n_tri = sum(d["n_triangles"] for d in info)
    return RenderResult(out["rgba"], bg, sec, n_planes, int(n_tri), meta)


class DistributedRenderer:
    """The renderer of a frame with ``scheduler``, ``workers`` or ``slabs``
    (:class:`slicer.renderers.protocol.Renderer`)."""

    name = "distributed"

    def render(self, frame) -> RenderResult:
        return render_frame(frame)


def render_frame(frame) -> RenderResult:
    """A :class:`~slicer.pipeline.frame.Frame` with ``scheduler``, ``workers`` or ``slabs``:
    checked, then rendered by :func:`render_distributed`."""
    scene, ex, p = frame.scene, frame.execution, frame.planes
    from_scene = scene is not None and (scene.quality is not None
                                        or scene.quality_p95 is not None)
    for bad, what in ((frame.source.stack is not None, "a SliceStack (it is sliced already)"),
                      (frame.lod is not None, "lod"), (ex.slicing != "cpu", "slicing='gpu'"),
                      (p.target and not (from_scene and p.quality == scene.quality
                                         and p.quality_p95 == scene.quality_p95
                                         and not p.adaptive), "a quality target"),
                      (p.target, "a scene's quality target")):
        if bad:
            raise RenderError(f"a distributed frame (scheduler, workers, slabs) cannot be "
                              f"combined with {what}")
    workers = 0 if ex.scheduler is None and ex.workers is None else ex.workers
    src = mesh_source(frame.mesh, scene, data_dir=frame.source.data_dir)
    res = render_distributed(frame.mesh, frame.view, frame.tf, frame.regions,
                             scheduler=ex.scheduler or "local", workers=workers,
                             slabs=ex.slabs, size=frame.image.size, field=frame.field,
                             clip=frame.view.clip_range(frame.clip), method=frame.method,
                             backend=ex.backend, renderer=ex.renderer,
                             background=frame.image.background,
                             opacity_model=frame.image.opacity_model,
                             corrected_lut=ex.corrected_lut, memory_budget=ex.memory_budget,
                             source=src, blending=frame.image.blending,
                             lighting=frame.image.lighting)
    return res.with_meta(tf=frame.tf, view=frame.view, regions=frame.regions, scene=scene)
