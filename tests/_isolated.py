"""Run a function in a forked child, so a segfault, an abort or a hang in a C
library (VTK) is an outcome the caller can inspect instead of the end of the run.

Shared by the robustness tests and ``experiments/fuzz_readers.py``.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import time
import traceback
import warnings
from dataclasses import dataclass


@dataclass(frozen=True)
class Outcome:
    """What happened in the child.

    Attributes
    ----------
    kind : str
        ``"ok"`` (returned ``value``), ``"raised"`` (an exception: ``exc_type``,
        ``message``, ``is_slicer``: a :class:`slicer.errors.SlicerError`),
        ``"signal"`` (killed by signal ``signal``: segfault, abort) or
        ``"timeout"`` (still running after the limit; killed).
    """

    kind: str
    value: object = None
    exc_type: str = ""
    message: str = ""
    mro: tuple = ()
    signal: int = 0
    traceback: str = ""

    @property
    def crashed(self) -> bool:
        return self.kind in ("signal", "timeout")

    def __str__(self):
        if self.kind == "ok":
            return f"ok: {self.value!r}"
        if self.kind == "raised":
            return f"{self.exc_type}: {self.message}"
        if self.kind == "signal":
            return f"killed by signal {self.signal} ({signal.Signals(self.signal).name})"
        return "timeout"


def run_isolated(fn, *args, timeout=60.0, **kwargs) -> Outcome:
    """Call ``fn(*args, **kwargs)`` in a forked child and report the :class:`Outcome`.

    The return value must be picklable (keep it small: counts, not meshes).
    The child's stderr is silenced (VTK prints its errors there).
    """
    r, w = os.pipe()
    with warnings.catch_warnings():
        # JAX (imported by other tests) warns that forking a multithreaded process may
        # deadlock; the child only reads files, and a deadlock would be a timeout here
        warnings.simplefilter("ignore", RuntimeWarning)
        pid = os.fork()
    if pid == 0:  # child
        code = 0
        try:
            os.close(r)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
            try:
                res = ("ok", fn(*args, **kwargs))
            except BaseException as exc:  # noqa: BLE001 - everything is an outcome
                res = ("raised", (type(exc).__name__, str(exc),
                                  tuple(c.__name__ for c in type(exc).__mro__),
                                  traceback.format_exc(limit=8)))
            data = pickle.dumps(res)
            with os.fdopen(w, "wb") as f:
                f.write(data)
        except BaseException:  # noqa: BLE001
            code = 3
        finally:
            os._exit(code)
    os.close(w)
    chunks, deadline = [], time.monotonic() + timeout
    with os.fdopen(r, "rb") as f:
        fd = f.fileno()
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return Outcome("timeout")
            ready, _, _ = select.select([fd], [], [], min(left, 1.0))
            if ready:
                b = os.read(fd, 1 << 20)
                if not b:
                    break
                chunks.append(b)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return Outcome("signal", signal=os.WTERMSIG(status))
    if not chunks:
        return Outcome("signal", signal=int(signal.SIGABRT), message="child wrote nothing")
    kind, payload = pickle.loads(b"".join(chunks))
    if kind == "ok":
        return Outcome("ok", value=payload)
    name, msg, mro, tb = payload
    return Outcome("raised", exc_type=name, message=msg, mro=mro, traceback=tb)
