"""Failing early, with the numbers, when something cannot fit in memory.

:mod:`slicer.memory` estimates a slice stack from its candidate pairs and a GL
frame from its pixels, and refuses what exceeds the memory available (psutil,
or ``RLIMIT_AS`` when set). The big mesh's measured peak is in
``docs/robustness.md`` (``python -m experiments.memory_probe``).
"""

import resource

import numpy as np
import pytest

from _isolated import run_isolated
from slicer import memory
from slicer.constants import SLICING_PEAK_BYTES_PER_PAIR, STACK_BYTES_PER_PAIR
from slicer.errors import RenderError, SlicingError


def test_available_bytes_respects_an_address_space_limit():
    def child():
        import psutil
        vms = psutil.Process().memory_info().vms
        resource.setrlimit(resource.RLIMIT_AS, (vms + 300_000_000, resource.RLIM_INFINITY))
        return memory.available_bytes()
    out = run_isolated(child, timeout=60)
    assert out.kind == "ok", out
    assert 0 < out.value <= 300_000_000
    assert memory.available_bytes() > out.value  # the parent is not limited


def test_check_fits_names_the_estimate_and_what_is_available(monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 2_000_000_000)
    memory.check_fits(1_500_000_000, "x")  # 75 % of what is available: fine
    with pytest.raises(SlicingError, match=r"^a thing needs about 1\.7 GB of memory but only "
                                           r"2\.0 GB is available; do less$"):
        memory.check_fits(1_700_000_000, "a thing", hint="do less")
    with pytest.raises(RenderError):
        memory.check_fits(10 ** 12, "a frame", error=RenderError)


def test_stack_estimate_matches_real_stacks(default_mesh):
    """The per-pair constants hold on real stacks: the stack's bytes within 5 %
    of the estimate, and the estimate of the peak above the stack."""
    from slicer import View, slice_mesh
    for az, n in ((0, 16), (40, 120)):
        s = slice_mesh(default_mesh, View.default(default_mesh, azimuth=az, elevation=20), n)
        est = memory.stack_bytes(s.stats.cut_pairs)
        assert abs(s.nbytes - est) <= 0.05 * s.nbytes
    assert SLICING_PEAK_BYTES_PER_PAIR >= 2 * STACK_BYTES_PER_PAIR * 0.95


def test_check_stack_memory_message(monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 8_000_000_000)
    memory.check_stack_memory(10_000_000)  # 1.3 GB of 8 GB
    with pytest.raises(SlicingError) as exc:
        memory.check_stack_memory(3_000_000_000)
    msg = str(exc.value)
    assert "3,000,000,000 tet-plane pairs" in msg and "390.0 GB" in msg and "8.0 GB" in msg
    assert "fewer regions" in msg


def test_a_stack_too_large_for_memory_fails_early():
    """10^6 regions of the default mesh: ~3e9 pairs, ~400 GB. Under a 4 GB
    address-space limit the slicer must refuse at once with a SlicingError,
    not run for minutes into a MemoryError (or be killed without a limit)."""
    def child():
        import time

        import psutil

        import slicer
        m = slicer.load_mesh("default")
        v = slicer.View.default(m)
        m.tet_edges
        vms = psutil.Process().memory_info().vms
        resource.setrlimit(resource.RLIMIT_AS, (vms + 4_000_000_000, resource.RLIM_INFINITY))
        t0 = time.perf_counter()
        try:
            slicer.slice_mesh(m, v, 10 ** 6)
        except slicer.SlicingError as exc:
            return ("SlicingError", str(exc), time.perf_counter() - t0)
        except MemoryError:
            return ("MemoryError", "", time.perf_counter() - t0)
        return ("sliced", "", time.perf_counter() - t0)
    out = run_isolated(child, timeout=300)
    assert out.kind == "ok", out
    kind, msg, seconds = out.value
    assert kind == "SlicingError", (kind, seconds)
    assert "memory" in msg and "GB" in msg
    assert seconds < 10


def test_a_frame_too_large_for_memory_is_refused(monkeypatch, gl_context):
    from slicer.renderers.gl import Renderer
    monkeypatch.setattr(memory, "available_bytes", lambda: 100_000_000)
    with pytest.raises(RenderError, match="4096x4096 frame needs about 805.3 MB"):
        Renderer((4096, 4096))
    assert memory.frame_bytes(4096, 4096) == 4096 * 4096 * 48
    np.testing.assert_equal(memory.format_bytes(999), "999 B")
