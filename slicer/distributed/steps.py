"""The steps of an animation on Dask workers (``slicer animate --scheduler/--workers``).

The frames are cut into runs of consecutive steps, a few per worker. A task
renders its run with its worker process's own :class:`~slicer.renderers.steps.StepRenderer`
(kept between tasks: a worker slices the stack once and re-interpolates every
later step it gets; a store's steps read only the chunks holding the stack's
points) and writes each frame as a numbered PNG, atomically, into a frames
folder (the output folder itself for PNG output, else ``<movie>.frames/``).
A frame already there is skipped, so a rerun, or a task Dask runs again after
its worker was lost, redoes only what is missing. The client then encodes the
movie from the PNGs in frame order and removes the folder. ``docs/timeseries.md``.
"""

from __future__ import annotations

import os
import shutil
import statistics
import time

__all__ = ["animate_distributed", "frames_folder", "steps_task"]

#: This process's step renderer: (key, StepRenderer).
_RENDERER = {}
#: Runs of steps a worker gets (more balance the load; each run costs a task).
RUNS_PER_WORKER = 2


def frames_folder(out) -> str:
    """Where the frames of ``out`` are written: the folder itself (PNG output) or
    ``<out>.frames`` beside a movie."""
    from ..renderers.movie import movie_kind
    s = os.fspath(out)
    return s if movie_kind(s) == "png" else s + ".frames"


def _renderer(spec):
    key = spec["key"]
    got = _RENDERER.get("current")
    if got is not None and got[0] == key:
        return got[1]
    _RENDERER.clear()
    from ..io import load_series
    from ..renderers.steps import StepRenderer
    series = load_series(spec["source"], spec["field"], data_dir=spec.get("data_dir"),
                         cell_to_point=spec.get("cell_to_point", False))
    kw = dict(spec["kwargs"])
    sr = StepRenderer(series, spec["view"], spec["tf"], spec["regions"], **kw)
    _RENDERER["current"] = (key, sr)
    return sr


def steps_task(spec, run, folder) -> list:
    """Render ``run`` (``(frame, step, view or None)``, consecutive frames) into
    ``folder``; returns ``(frame, seconds or None: skipped, path, bytes_read)`` each."""
    from ..images import save_png
    from ..renderers.movie import FRAME_NAME
    os.makedirs(folder, exist_ok=True)
    sr = _renderer(spec)
    out = []
    for i, k, view in run:
        target = os.path.join(folder, FRAME_NAME.format(i))
        if os.path.exists(target):
            out.append((i, None, "skipped", 0))
            continue
        b0 = sr.bytes_read
        res = sr.render(k, view)
        save_png(target, res.image)
        out.append((i, res.seconds["total"], res.meta["path"], sr.bytes_read - b0))
    return out


def _runs(todo, n):
    """``todo`` cut into at most ``n`` runs of consecutive entries, as even as can be."""
    n = max(1, min(n, len(todo)))
    size, extra = divmod(len(todo), n)
    runs, at = [], 0
    for r in range(n):
        m = size + (r < extra)
        runs.append(todo[at:at + m])
        at += m
    return [r for r in runs if r]


def animate_distributed(spec, frames, out, *, scheduler="local", workers=None, fps=10.0,
                        progress=True, runs=None, task=None) -> dict:
    """Render ``frames`` (``(step, view or None)``) on Dask workers and write ``out``.

    Parameters
    ----------
    spec : dict
        What a worker builds its renderer from: ``source``, ``field``, ``data_dir``,
        ``cell_to_point``, ``view``, ``tf``, ``regions``, ``kwargs`` (the other
        :class:`~slicer.renderers.steps.StepRenderer` arguments) and ``key`` (identifies them).
    scheduler : "local", an address or a ``distributed.Client``
    workers : int, optional
    runs : int, optional
        Tasks (runs of consecutive frames); default :data:`RUNS_PER_WORKER` a worker.
    task : callable, optional
        Instead of :func:`steps_task` (same arguments; for tests).

    Returns
    -------
    dict
        ``frames``, ``rendered``, ``skipped`` (already there), ``seconds``
        (``first``: the median first frame of a worker's renderer, which slices;
        ``per_step``: the median of the others; ``wall``; ``encode``),
        ``bytes_read``, ``workers``, ``out``, ``paths``.
    """
    from ..images import load_png
    from ..renderers.movie import FRAME_NAME, MovieWriter, movie_kind
    from .frame import cluster
    t0 = time.perf_counter()
    kind = movie_kind(out)
    folder = frames_folder(out)
    os.makedirs(folder, exist_ok=True)
    todo = [(i, k, v) for i, (k, v) in enumerate(frames)
            if not os.path.exists(os.path.join(folder, FRAME_NAME.format(i)))]
    skipped = len(frames) - len(todo)
    results = []
    n_workers = 0
    if todo:
        with cluster(scheduler, workers) as client:
            from distributed import as_completed
            n_workers = len(client.scheduler_info(n_workers=-1)["workers"]) or 1
            parts = _runs(todo, runs or RUNS_PER_WORKER * n_workers)
            futs = [client.submit(task or steps_task, spec, part, folder, pure=False,
                                  retries=2)
                    for part in parts]
            from ..progress import bar
            with bar(len(todo), "animate", "frame") as pb:
                for fut in as_completed(futs):
                    got = fut.result()
                    results += got
                    pb.update(len(got))
    results.sort()
    firsts, rest, paths, nbytes = [], [], {}, 0
    for i, sec, path, b in results:
        paths[path] = paths.get(path, 0) + 1
        nbytes += b
        if sec is not None:
            (firsts if path == "slice" else rest).append(sec)
    t_enc = time.perf_counter()
    if kind != "png":
        with MovieWriter(out, fps) as writer:
            for i in range(len(frames)):
                writer.add(load_png(os.path.join(folder, FRAME_NAME.format(i))))
        shutil.rmtree(folder, ignore_errors=True)
    t1 = time.perf_counter()
    return {"frames": len(frames), "rendered": len(todo), "skipped": skipped,
            "seconds": {"first": statistics.median(firsts) if firsts else None,
                        "per_step": statistics.median(rest) if rest else None,
                        "wall": t1 - t0, "encode": t1 - t_enc},
            "bytes_read": int(nbytes), "workers": n_workers, "out": os.fspath(out),
            "paths": paths}
