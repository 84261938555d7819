"""Progress bars for long steps: tqdm on stderr, shown only for a step that
takes longer than :data:`~slicer.constants.PROGRESS_DELAY_S` and only when
stderr is a terminal (``SLICER_PROGRESS=1``: always), silenced by
:func:`set_quiet` (the CLI's ``--quiet``) or ``SLICER_QUIET=1``. JSON on
stdout is never touched."""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager

from .constants import PROGRESS_DELAY_S

_QUIET = [os.environ.get("SLICER_QUIET", "") not in ("", "0")]
_FORCE = os.environ.get("SLICER_PROGRESS", "") not in ("", "0")


def set_quiet(quiet=True):
    """Silence (or restore) every progress bar of this process."""
    _QUIET[0] = bool(quiet)


def quiet() -> bool:
    return _QUIET[0]


@contextmanager
def bar(total, desc, unit="it"):
    """A progress bar of ``total`` steps (a tqdm; ``update(n)`` advances it)."""
    from tqdm.auto import tqdm
    b = tqdm(total=total, desc=desc, unit=unit, unit_scale=True, delay=PROGRESS_DELAY_S,
             leave=False, file=sys.stderr, dynamic_ncols=True,
             disable=True if _QUIET[0] else (False if _FORCE else None))
    try:
        yield b
    finally:
        b.close()
