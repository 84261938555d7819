"""Memory checks: refuse a planned allocation that cannot fit, with the numbers,
instead of being killed by the operating system half-way through.

Pure Python (psutil); the estimates per slice pair and per pixel are in
:mod:`slicer.constants`.
"""

from __future__ import annotations

import re

import numpy as np

from .constants import FRAME_BYTES_PER_PIXEL, MEMORY_FRACTION, SLICING_PEAK_BYTES_PER_PAIR, \
    STACK_BYTES_PER_PAIR
from .errors import SlicingError


def available_bytes() -> int:
    """Memory this process can still allocate: the system's available memory
    (``psutil.virtual_memory().available``), or less when an address-space
    limit (``RLIMIT_AS``, e.g. ``ulimit -v``) is closer."""
    import psutil
    avail = int(psutil.virtual_memory().available)
    try:
        import resource
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, ValueError, OSError):  # pragma: no cover - not POSIX
        return avail
    if soft != resource.RLIM_INFINITY:
        used = int(psutil.Process().memory_info().vms)
        avail = min(avail, max(int(soft) - used, 0))
    return avail


def release_free_memory():
    """Hand the C heap's free pages back to the operating system (glibc's
    ``malloc_trim``; a no-op elsewhere). NumPy arrays below glibc's (dynamic)
    mmap threshold live on the heap, and after a large temporary is freed the
    resident memory would otherwise stay at its high-water mark; the streamed
    renderer calls this between windows, the mesh builders after their passes."""
    lib = _libc()
    if lib is not None:
        lib.malloc_trim(0)


_LIBC = []


def _libc():
    if not _LIBC:
        try:
            import ctypes
            import ctypes.util
            lib = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            lib.malloc_trim.argtypes = [ctypes.c_size_t]
            _LIBC.append(lib)
        except (OSError, AttributeError):
            _LIBC.append(None)
    return _LIBC[0]


def format_bytes(n) -> str:
    """``1.5 GB``-style text (decimal units)."""
    n = float(n)
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} PB"  # pragma: no cover


def check_fits(nbytes, what, *, error=SlicingError, hint=""):
    """Raise ``error`` when ``nbytes`` exceeds :data:`MEMORY_FRACTION` of
    :func:`available_bytes`.

    Parameters
    ----------
    nbytes : int
        The planned allocation (an estimate).
    what : str
        What needs it, for the message (``"a slice stack of 3e9 pairs"``).
    error : type
        The :class:`~slicer.errors.SlicerError` subclass to raise.
    hint : str
        What the user can do instead, appended to the message.
    """
    avail = available_bytes()
    if nbytes > MEMORY_FRACTION * avail:
        msg = (f"{what} needs about {format_bytes(nbytes)} of memory but only "
               f"{format_bytes(avail)} is available")
        raise error(msg + (f"; {hint}" if hint else ""))


def stack_bytes(n_pairs) -> int:
    """Estimated bytes of a slice stack with ``n_pairs`` cut tet-plane pairs."""
    return int(n_pairs) * STACK_BYTES_PER_PAIR


def check_stack_memory(n_pairs):
    """Refuse to slice when the stack of ``n_pairs`` candidate tet-plane pairs
    (and the parts it is assembled from) cannot fit in memory.

    Raises
    ------
    SlicingError
        Naming the pair count, the estimate and the available memory.
    """
    check_fits(int(n_pairs) * SLICING_PEAK_BYTES_PER_PAIR,
               f"slicing {int(n_pairs):,} tet-plane pairs (a stack of about "
               f"{format_bytes(stack_bytes(n_pairs))})",
               hint="use fewer regions, a larger spacing or --clip")


def frame_bytes(width, height) -> int:
    """Estimated host bytes of one GL frame of ``width`` x ``height`` pixels."""
    return int(width) * int(height) * FRAME_BYTES_PER_PIXEL


_UNITS = {"": 1, "b": 1, "k": 10 ** 3, "kb": 10 ** 3, "m": 10 ** 6, "mb": 10 ** 6,
          "g": 10 ** 9, "gb": 10 ** 9, "t": 10 ** 12, "tb": 10 ** 12, "kib": 2 ** 10,
          "mib": 2 ** 20, "gib": 2 ** 30, "tib": 2 ** 40}


def parse_budget(spec):
    """Bytes of a ``--memory-budget`` value: an int, ``"auto"`` / None (None is
    returned: :func:`slicer.renderers.stream.memory_budget` decides), or a size such as ``"1.5GB"``,
    ``"800MiB"``, ``"2e9"``."""
    if spec is None or (isinstance(spec, str) and spec.strip().lower() == "auto"):
        return None
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool) and spec > 0:
        return int(spec)
    m = re.fullmatch(r"\s*([0-9.]+(?:e[0-9]+)?)\s*([a-z]*)\s*", str(spec).lower())
    if m and m.group(2) in _UNITS:
        try:
            n = float(m.group(1)) * _UNITS[m.group(2)]
        except ValueError:
            n = 0
        if n >= 1:
            return int(n)
    raise SlicingError(f"memory budget must be a positive number of bytes (e.g. 2GB, 800MiB) "
                       f"or auto, got {spec!r}")
