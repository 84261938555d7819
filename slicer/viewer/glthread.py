"""The viewer's GL thread: one thread that owns the EGL context and runs the
frame work of :class:`~.frames.FrameMaker` in order, handing results to the
event loop as futures (an EGL context is current in one thread only)."""

from __future__ import annotations

import logging
import queue
import threading
from concurrent.futures import Future

from ..errors import SlicerError

log = logging.getLogger("slicer.viewer")


class GLThread:
    """One thread that owns the GL context and runs frame work in order.

    ``submit(fn, *args)`` returns a :class:`concurrent.futures.Future`;
    :meth:`stop` runs ``on_stop`` (release GL objects) on the thread, releases
    the thread's context and joins it.
    """

    def __init__(self, name="slicer-gl"):
        self._q = queue.Queue()
        self._thread = threading.Thread(target=self._main, name=name, daemon=True)
        self._stopped = False
        self._thread.start()

    def submit(self, fn, *args) -> Future:
        fut = Future()
        if self._stopped:
            fut.set_exception(RuntimeError("the GL thread has stopped"))
            return fut
        self._q.put((fut, fn, args))
        return fut

    def _main(self):
        from ..renderers.gl import release_context
        try:
            while True:
                item = self._q.get()
                if item is None:
                    break
                fut, fn, args = item
                if not fut.set_running_or_notify_cancel():
                    continue
                try:
                    fut.set_result(fn(*args))
                except BaseException as exc:  # handed to the waiting side
                    fut.set_exception(exc)
        finally:
            try:
                release_context()
            except SlicerError:  # pragma: no cover - nothing was made
                pass

    def stop(self, on_stop=None, timeout=30.0):
        """Run ``on_stop`` on the thread (if given), then end it."""
        if self._stopped:
            return
        if on_stop is not None:
            try:
                self.submit(on_stop).result(timeout)
            except Exception as exc:  # still end the thread
                log.warning("slicer view: releasing GL objects failed: %s", exc)
        self._stopped = True
        self._q.put(None)
        self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()


__all__ = ["GLThread"]
