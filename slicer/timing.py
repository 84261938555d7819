"""Wall-clock timing of repeated calls (``timeit``): median of ``repeat`` runs
after ``warmup`` runs, keeping the last result."""

from __future__ import annotations

import statistics
import timeit


def timed(fn, repeat=3, warmup=1):
    """``(median seconds, all seconds, last result)`` of ``repeat`` calls of ``fn()``
    after ``warmup`` untimed calls (timeit's default timer, garbage collection
    left on as in real use)."""
    box = [None]

    def call():
        box[0] = fn()
    for _ in range(max(0, int(warmup))):
        call()
    times = timeit.Timer(call, "gc.enable()").repeat(repeat=max(1, int(repeat)), number=1)
    return statistics.median(times), times, box[0]
