"""``--scheduler``, ``--workers``, ``--slabs`` of ``slicer render``: one frame's
slabs on Dask workers (:mod:`slicer.distributed`, ``docs/distributed.md``)."""

from __future__ import annotations

import statistics

from ..errors import RenderError

#: What a distributed frame's JSON adds to ``seconds``.
STAGES = ("load", "composite")


def add_distributed(p):
    g = p.add_argument_group("one frame on Dask workers (docs/distributed.md)")
    g.add_argument("--scheduler", default=None, metavar="local|ADDRESS",
                   help="render the frame's slabs of planes on Dask workers: 'local' (a "
                        "LocalCluster of --workers processes) or a running scheduler, e.g. "
                        "tcp://host:8786; the partial images are composited with 'over' on "
                        "the workers (the same image to float32 rounding)")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="with local (the default scheduler when --workers is given): N "
                        "worker processes; 0: the slabs in this process; with an address: "
                        "wait for N workers")
    g.add_argument("--slabs", type=int, default=None, metavar="N",
                   help="slabs of planes (default: one per worker), balanced by the tets "
                        "of their z-regions")
    g.add_argument("--worker-memory", default=None, metavar="BYTES",
                   help="each local worker's memory limit (Dask's memory_limit, e.g. 1.8GB); "
                        "of a store (X.zarr) each worker reads only the bricks of its slab")


def wanted(args) -> bool:
    return any(getattr(args, k, None) is not None for k in ("scheduler", "workers", "slabs"))


def check(args, scene):
    """One clear line for what a distributed frame cannot do (before loading)."""
    if getattr(args, "worker_memory", None) is not None:
        from ..errors import SlicingError
        from ..memory import parse_budget
        try:
            parse_budget(args.worker_memory)         # a bad value fails now
        except SlicingError:
            raise RenderError(f"--worker-memory must be a positive number of bytes (e.g. "
                              f"1.8GB, 800MiB) or auto, got {args.worker_memory!r}") from None
        if args.scheduler not in (None, "local"):
            raise RenderError("--worker-memory sets local workers' memory limit; the workers "
                              f"of --scheduler {args.scheduler} have their own")
    if args.workers is not None and args.workers < 0:
        raise RenderError(f"--workers must be 0 or more, got {args.workers}")
    if args.slabs is not None and args.slabs < 1:
        raise RenderError(f"--slabs must be at least 1, got {args.slabs}")
    if args.workers == 0 and args.scheduler not in (None, "local"):
        raise RenderError("--workers 0 renders in this process; it cannot be combined with "
                          f"--scheduler {args.scheduler}")
    for bad, opt in ((args.lod is not None or scene.lod is not None, "--lod"),
                     (args.slicing != "cpu", "--slicing gpu"),
                     (scene.quality is not None or scene.quality_p95 is not None,
                      "a quality target")):
        if bad:
            raise RenderError(f"--scheduler/--workers/--slabs cannot be combined with {opt}")
    if args.scheduler not in (None, "local"):
        from ..distributed.frame import check_address
        check_address(args.scheduler)


def frames(args, frame, stages, n_frames):
    """``(last frame, seconds, json extras)`` of ``n_frames`` distributed frames
    (with more than one, the first, the warm-up, is when the workers load the
    mesh; ``load`` is its)."""
    from ..distributed import cluster, mesh_source, render_distributed
    workers = 0 if args.workers == 0 or (args.scheduler is None and args.workers is None) \
        else args.workers
    if getattr(frame.mesh, "lazy_store", False):
        return _store_frames(args, frame, stages, n_frames, workers)
    scene, view = frame.scene, frame.view
    src = mesh_source(frame.mesh, scene, data_dir=args.data_dir,
                      cell_to_point=getattr(args, "cell_to_point", False))
    with cluster(args.scheduler or "local", workers, memory_limit=_limit(args)) \
            if workers != 0 else _here() as client:
        def one():
            return render_distributed(
                frame.mesh, view, frame.tf, frame.regions, scheduler=client or "local",
                workers=workers, slabs=args.slabs, size=frame.image.size, field=scene.field,
                clip=view.clip_range(scene.clip), method=scene.method or "zregion",
                backend=frame.execution.backend, renderer=frame.execution.renderer,
                background=frame.image.background, opacity_model=frame.image.opacity_model,
                memory_budget=args.memory_budget, source=src,
                blending=frame.image.blending, lighting=frame.image.lighting)
        done = [one() for _ in range(n_frames)]
    timed = done[1:] or done
    seconds = {k: statistics.median(f.seconds[k] for f in timed) for k in stages}
    seconds["composite"] = statistics.median(f.seconds["composite"] for f in timed)
    seconds["load"] = done[0].seconds["load"]
    m = timed[-1].meta
    extra = {"workers": m["workers"], "slabs": len(m["slabs"]), "slab_planes": m["slabs"],
             "bytes_moved": m["bytes_moved"], "bytes_to_client": m["bytes_to_client"]}
    return timed[-1], seconds, extra


def _limit(args):
    from ..memory import parse_budget
    wm = getattr(args, "worker_memory", None)
    return None if wm is None else parse_budget(wm)


def _store_frames(args, frame, stages, n_frames, workers):
    """The same for a store: each worker opens it and reads only its slab's bricks
    (``bytes_read``: all workers together, ``bytes_read_max_worker``)."""
    from ..distributed.store import render_store_distributed
    mesh = frame.mesh
    with cluster_for(args, workers) as client:
        def one():
            return render_store_distributed(
                mesh.store.location, frame.view, frame.tf, regions=frame.regions,
                size=frame.image.size, field=frame.field, step=mesh.step, workers=workers,
                slabs=args.slabs, client=client, background=frame.image.background,
                opacity_model=frame.image.opacity_model, clip=frame.clip)
        done = [one() for _ in range(n_frames)]
    timed = done[1:] or done
    seconds = {k: 0.0 for k in stages}
    seconds["total"] = statistics.median(f.seconds["total"] for f in timed)
    seconds["composite"] = statistics.median(f.seconds["composite"] for f in timed)
    seconds["load"] = done[0].seconds["load"]
    d = timed[-1].meta["distributed"]
    extra = {"workers": d["workers"], "slabs": len(d["slabs"]),
             "slab_planes": [s["planes"] for s in d["slabs"]],
             "bytes_moved": 0, "bytes_to_client": d["bytes_to_client"],
             "bytes_read": d["bytes_read"], "bytes_read_max_worker": d["bytes_read_max_worker"]}
    return timed[-1], seconds, extra


def cluster_for(args, workers):
    """The Dask client of the command line (None: ``--workers 0``, here)."""
    from ..distributed import cluster
    return cluster(args.scheduler or "local", workers, memory_limit=_limit(args)) \
        if workers != 0 else _here()


class _here:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False
