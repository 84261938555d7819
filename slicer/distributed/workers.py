"""What every Dask worker of slicer keeps: one GL renderer per task thread.

A GL context is current in one thread only, and a worker's tasks run on its
executor thread (not the event loop's, where plugins run), so the renderer is
made lazily in the thread that runs the first task, once, and reused by the
later tasks of that thread (``docs/sweeps.md``, ``docs/distributed.md``).
"""

from __future__ import annotations

import os
import socket
import threading

from ..errors import RenderError

__all__ = ["thread_renderer", "release_renderer", "renderer_info", "worker_name"]

_LOCAL = threading.local()
_OWNER = {}     # the thread that made this process's first renderer


def thread_renderer(size):
    """This thread's GL :class:`~slicer.renderers.gl.Renderer`, made on first use.

    Raises
    ------
    RenderError
        No OpenGL context, or GL tasks in a second thread of one process (the
        process's context lives in its first task thread: start Dask workers
        with ``--nthreads 1``).
    """
    r = getattr(_LOCAL, "renderer", None)
    if r is not None and not r._released:
        r.resize(size)
        return r
    me = threading.get_ident()
    owner = _OWNER.setdefault("thread", me)
    if owner != me:
        raise RenderError("OpenGL tasks ran in a second thread of this worker process; "
                          "its context belongs to the first one: start Dask workers with "
                          "--nthreads 1 (or sweep with --renderer software)")
    from ..renderers.gl import Renderer
    r = _LOCAL.renderer = Renderer(size)
    _OWNER["made"] = _OWNER.get("made", 0) + 1
    _OWNER["thread_name"] = threading.current_thread().name
    return r


def renderer_info() -> dict:
    """How many renderers this process made, and in which thread (for checks:
    ``client.run(renderer_info)``)."""
    return {"made": _OWNER.get("made", 0), "thread": _OWNER.get("thread"),
            "thread_name": _OWNER.get("thread_name"), "pid": os.getpid()}


def release_renderer():
    """Free this thread's renderer (the process's context stays)."""
    r = getattr(_LOCAL, "renderer", None)
    if r is not None:
        r.release()
        _LOCAL.renderer = None


def worker_name() -> str:
    """The Dask worker's address, else ``host:pid``."""
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"
