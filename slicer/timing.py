"""Wall-clock timing of repeated calls through :mod:`timeit` (median of ``repeat``
runs after ``warmup`` runs, one result alive at a time)."""

from __future__ import annotations

import gc
import statistics
import time
import timeit
from dataclasses import dataclass


@dataclass(frozen=True)
class Timing:
    """Wall times of repeated calls (warm-ups excluded) and the last call's result."""

    times: list
    result: object

    @property
    def median(self) -> float:
        return float(statistics.median(self.times))

    @property
    def min(self) -> float:
        return min(self.times)

    @property
    def max(self) -> float:
        return max(self.times)


def timed(fn, repeat=5, *, warmup=1, slow_s=None) -> Timing:
    """Time ``fn()`` with :class:`timeit.Timer`: ``warmup`` untimed calls, then
    ``repeat`` timed ones (one call each; at most 3 when the last warm-up took
    ``slow_s`` seconds or more).

    Only one result is alive at a time: the previous one is dropped and garbage
    collected before each call, outside the timed region (timeit turns the
    collector off while it times).
    """
    last = []

    def setup():
        last.clear()
        gc.collect()

    timer = timeit.Timer(lambda: last.append(fn()), setup=setup, timer=time.perf_counter)
    warm = timer.repeat(repeat=warmup, number=1) if warmup > 0 else []
    n = max(1, int(repeat))
    if slow_s is not None and warm and warm[-1] >= slow_s:
        n = min(n, 3)
    return Timing(timer.repeat(repeat=n, number=1), last[0])
