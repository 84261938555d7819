"""Run independent tasks in-process or on Dask (``dask.distributed``), losing nothing.

:func:`run_tasks` takes :class:`Task` s (an importable function, its arguments,
which may name earlier tasks' results with :class:`Dep`) and returns one
:class:`Outcome` per task, calling ``on_done`` in the calling thread as each one
finishes, so results can be written as they come. ``workers=0`` runs them in
order in this process; ``scheduler="local"`` starts a ``LocalCluster`` of worker
processes with one thread each; an address (``tcp://host:8786``) connects to a
running scheduler. A task that raises is an outcome with its error; a task whose
worker dies is retried on another worker by the scheduler
(``distributed.scheduler.allowed-failures``) and then recorded as failed.
How it is used: ``docs/sweeps.md``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
from dataclasses import dataclass, field

from ..constants import SWEEP_ALLOWED_FAILURES, SWEEP_CONNECT_TIMEOUT
from ..errors import SweepError

__all__ = ["Task", "Dep", "Outcome", "run_tasks", "connect", "LOCAL"]

#: The ``scheduler`` value that starts a LocalCluster.
LOCAL = "local"
#: Thread counts of a local worker's libraries: the cores / the workers.
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                     "LP_NUM_THREADS")


@dataclass(frozen=True)
class Dep:
    """Stands for the result of the task ``key`` in another task's arguments."""

    key: str


@dataclass(frozen=True)
class Task:
    """``fn(*args, **kwargs)`` under a unique ``key``; ``fn`` must be importable
    by the workers (a module-level function of an installed package). With
    ``fn=None`` the task is the value ``args[0]`` (sent to the workers once)."""

    key: str
    fn: object
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Outcome:
    """A finished task: its value, or the error that stopped it."""

    key: str
    ok: bool
    value: object = None
    error: str | None = None


def describe_error(exc) -> str:
    """``Type: message`` on one line."""
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def run_tasks(tasks, *, scheduler=LOCAL, workers=None, on_done=None, progress=True,
              desc="tasks", client=None) -> dict:
    """Run ``tasks``; returns ``{key: Outcome}`` in the order of ``tasks``.

    Parameters
    ----------
    tasks : sequence of Task
        A :class:`Dep` in a task's arguments must name an earlier task.
    scheduler : "local" or str
        ``local``: a LocalCluster of ``workers`` processes (one thread each);
        otherwise the address of a running scheduler.
    workers : int, optional
        ``0``: in this process, in order. With ``local``: the number of worker
        processes (default: the cores, at most one per task). With an address:
        wait for this many workers (default 1).
    on_done : callable, optional
        Called with each :class:`Outcome` in this thread as soon as it is known.
    progress : bool
        A progress bar on stderr (Dask's, or tqdm's in-process).
    client : distributed.Client, optional
        Use this client (and its cluster) instead of connecting.
    """
    tasks = list(tasks)
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise SweepError("task keys must be unique")
    for i, t in enumerate(tasks):
        for d in _deps(t):
            if d.key not in keys[:i]:
                raise SweepError(f"task {t.key} depends on {d.key}, which is not an earlier task")
    on_done = on_done or (lambda outcome: None)
    if not tasks:
        return {}
    if client is None and workers == 0:
        if scheduler not in (None, LOCAL):
            raise SweepError("--workers 0 runs in this process; it cannot be combined with "
                             f"--scheduler {scheduler}")
        return _run_serial(tasks, on_done, progress, desc)
    if client is not None:
        return _run_dask(client, tasks, on_done, progress)
    with connect(scheduler, workers, len(tasks)) as c:
        return _run_dask(c, tasks, on_done, progress)


def _deps(task):
    return [a for a in (*task.args, *task.kwargs.values()) if isinstance(a, Dep)]


def _run_serial(tasks, on_done, progress, desc):
    from tqdm import tqdm
    out = {}
    for t in tqdm(tasks, desc=desc, unit="task", file=sys.stderr, disable=not progress,
                  leave=False):
        failed = [d.key for d in _deps(t) if not out[d.key].ok]
        if failed:
            o = Outcome(t.key, False, error=f"{failed[0]} failed: {out[failed[0]].error}")
        else:
            args = [out[a.key].value if isinstance(a, Dep) else a for a in t.args]
            kwargs = {k: out[v.key].value if isinstance(v, Dep) else v
                      for k, v in t.kwargs.items()}
            try:
                o = Outcome(t.key, True, args[0] if t.fn is None else t.fn(*args, **kwargs))
            except Exception as exc:  # recorded; the other tasks go on
                o = Outcome(t.key, False, error=describe_error(exc))
        out[t.key] = o
        on_done(o)
    return out


def _run_dask(client, tasks, on_done, progress):
    from distributed import as_completed
    futures = {}
    for t in tasks:
        args = [futures[a.key] if isinstance(a, Dep) else a for a in t.args]
        kwargs = {k: futures[v.key] if isinstance(v, Dep) else v for k, v in t.kwargs.items()}
        if t.fn is None:  # a value: sent to a worker once, straight from here
            futures[t.key] = client.scatter([t.args[0]], hash=False)[0]
        else:
            futures[t.key] = client.submit(t.fn, *args, key=t.key, pure=False, **kwargs)
    task_of = {f.key: k for k, f in futures.items()}
    bar = _progress_bar(client, list(futures.values())) if progress else None
    out = {}
    try:
        for fut in as_completed(list(futures.values()), loop=client.loop):
            key = task_of[fut.key]
            if fut.status == "finished":
                o = Outcome(key, True, fut.result())
            else:
                try:
                    exc = fut.exception()
                except BaseException as e:  # cancelled futures raise here
                    exc = e
                o = Outcome(key, False, error=describe_error(exc))
            out[key] = o
            on_done(o)
    except BaseException:
        client.cancel(list(futures.values()))
        raise
    finally:
        if bar is not None:  # it ends when every key is done (futures held till then)
            bar.join(timeout=5.0)
    return {t.key: out[t.key] for t in tasks}


@contextlib.contextmanager
def connect(scheduler=LOCAL, workers=None, n_tasks=None, timeout=None, memory_limit=None):
    """A ``distributed.Client``: of a new LocalCluster (closed on exit) or of the
    scheduler at an address; raises :class:`SweepError` when none answers within
    ``timeout`` seconds (default :data:`~slicer.constants.SWEEP_CONNECT_TIMEOUT`).
    ``memory_limit``: each local worker's (Dask's ``memory_limit``; default "auto")."""
    timeout = SWEEP_CONNECT_TIMEOUT if timeout is None else timeout
    from ..extras import require
    dask = require("dask", "dask", "running on Dask")
    distributed = require("distributed", "dask", "running on Dask")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    if scheduler in (None, LOCAL):
        n = workers if workers is not None else (os.cpu_count() or 1)
        n = max(1, min(n, n_tasks or n))
        with dask.config.set({"distributed.scheduler.allowed-failures": SWEEP_ALLOWED_FAILURES}):
            # no dashboard; its HTTP server (health, metrics) on a free port, not 8787;
            # the cores shared out between the workers' BLAS, OpenMP and llvmpipe
            # threads (Dask's default is one BLAS thread each), unless the user chose
            share = str(max(1, (os.cpu_count() or 1) // n))
            env = {v: share for v in _THREAD_VARIABLES if v not in os.environ}
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   memory_limit="auto" if memory_limit is None
                                   else memory_limit,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   scheduler_kwargs={"dashboard_address": ":0"}, env=env)
        try:
            with Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    try:
        client = Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"no scheduler answers at {scheduler}: {describe_error(exc)}") from None
    try:
        try:
            client.wait_for_workers(workers or 1, timeout=timeout)
        except TimeoutError:
            have = len(client.scheduler_info(n_workers=-1)["workers"])
            raise SweepError(f"the scheduler at {scheduler} has {have} worker(s); waited "
                             f"{timeout:g} s for {workers or 1}") from None
        yield client
    finally:
        client.close()


def _progress_bar(client, futures):
    """Dask's text progress bar, drawn on stderr from a thread of its own."""
    from distributed.diagnostics.progressbar import TextProgressBar

    class StderrBar(TextProgressBar):
        def _draw_bar(self, remaining, all, **kwargs):
            frac = (1 - remaining / all) if all else 1.0
            sys.stderr.write(f"\r[{'#' * int(self.width * frac):<{self.width}}] | "
                             f"{int(100 * frac)}% Completed | {self.elapsed:.1f}s")
            sys.stderr.flush()

        def _draw_stop(self, **kwargs):
            sys.stderr.write("\n")
            sys.stderr.flush()

    def run():
        with contextlib.suppress(Exception):
            StderrBar(futures, scheduler=client.scheduler.address)

    t = threading.Thread(target=run, name="sweep-progress", daemon=True)
    t.start()
    return t
