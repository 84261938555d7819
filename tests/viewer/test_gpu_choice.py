"""Where the viewer slices a new view: the CPU until its frames are known, the GPU once
to measure it, then the device whose measured costs fit more planes in the budget
(injected costs on a fake clock; no timing). And a GPU-sliced view frame is the CPU's
frame, its refinement the CPU's slices."""

from dataclasses import replace

import numpy as np
import pytest

from slicer.errors import RenderError
from slicer.viewer.costs import CostModel
from slicer.viewer.scheduler import Job, Planner

from ._fake import FakeCosts, FakeWorld
from .test_scheduler import BUDGET, drag, frames_of


def _known_cpu(m, slice_per=0.002, draw_per=0.001):
    for k in (4, 8, 16):
        m.slice.add(k, 0.01 + slice_per * k)
        m.draw.add(k * 1000, k, 0.004 + draw_per * k)
    m.triangles_per_plane = 1000
    return m


def test_slicing_for_tries_the_gpu_once_the_cpu_is_known_then_takes_the_faster():
    m = CostModel()
    assert m.slicing_for(0.1) == ("cpu", None)            # nothing measured: the CPU
    _known_cpu(m)
    cpu = m.planes_within(0.1)
    assert m.slicing_for(0.1) == ("gpu", cpu)             # the trial, at the CPU's planes
    m.gpu.add(16, 16 * 0.0005)                            # cheaper per plane
    device, k = m.slicing_for(0.1)
    assert device == "gpu" and k == pytest.approx(0.1 / 0.0005) and k > cpu
    slow = _known_cpu(CostModel())
    slow.gpu.add(16, 16 * 0.01)                           # dearer per plane
    assert slow.slicing_for(0.1) == ("cpu", slow.planes_within(0.1))
    slow.gpu_available = False                            # and never where it cannot
    m.gpu_available = False
    assert m.slicing_for(0.1) == ("cpu", cpu)


def test_the_gpu_fit_counts_the_encoding():
    m = _known_cpu(CostModel())
    m.gpu.add(10, 0.01)
    m.encode["jpeg"].add(1000, 0.02)
    assert m.gpu_planes_within(0.05, pixels=1000) == pytest.approx(30)
    assert m.gpu_planes_within(0.05, encoder="png", pixels=1000) == pytest.approx(50)


class GpuWorld(FakeWorld):
    """The fake GL thread, slicing views on a fake GPU when the job says so."""

    def __init__(self, planner, costs=None, target=400, gpu_per_plane=0.0005,
                 gpu_fixed=0.002, available=True):
        super().__init__(planner, costs, target)
        self.gpu_per_plane, self.gpu_fixed, self.available = gpu_per_plane, gpu_fixed, available

    def frame_seconds(self, job, result):
        return super().frame_seconds(job, result) + result.seconds.get("gpu", 0.0)

    def run_job(self, job):
        res = super().run_job(job)
        if job.kind == "view" and job.slicing == "gpu":
            if not self.available:      # the GL thread sliced it on the CPU instead
                res.seconds["gpu_unavailable"] = 1.0
                return res
            return replace(res, sliced=0, seconds={
                "gpu": self.gpu_fixed + self.gpu_per_plane * res.planes,
                "encode": res.seconds["encode"]})
        return res


def _views(world):
    return frames_of(world, kind="view")


def test_a_faster_gpu_takes_over_the_views_and_buys_planes():
    cpu_only = FakeWorld(Planner(BUDGET), FakeCosts(slice_fixed=0.05), target=1000)
    cpu_only.run_until(4.0, inputs=drag(0.0, 4.0))
    w = GpuWorld(Planner(BUDGET, slicing="auto"), FakeCosts(slice_fixed=0.05), target=1000)
    w.run_until(4.0, inputs=drag(0.0, 4.0))
    views = _views(w)
    devices = [j.slicing for j, _ in views]
    first = devices.index("gpu")
    assert set(devices[:first]) == {"cpu"} and set(devices[first:]) == {"gpu"}
    assert all(w.frame_seconds(j, r) <= BUDGET for j, r in views[first + 1:])
    assert min(r.planes for _, r in views[-5:]) > max(r.planes for _, r in _views(cpu_only)[-5:])
    assert w.p.costs.gpu_available is True


def test_a_slower_gpu_is_tried_once_and_the_cpu_kept():
    w = GpuWorld(Planner(BUDGET, slicing="auto"), target=1000, gpu_per_plane=0.02)
    w.run_until(3.0, inputs=drag(0.0, 3.0))
    devices = [j.slicing for j, _ in _views(w)]
    assert devices.count("gpu") == 1 and devices[-1] == "cpu"


def test_a_context_that_cannot_slice_on_the_gpu_is_never_asked_again():
    w = GpuWorld(Planner(BUDGET, slicing="auto"), target=1000, available=False)
    w.run_until(3.0, inputs=drag(0.0, 3.0))
    devices = [j.slicing for j, _ in _views(w)]
    assert devices.count("gpu") == 1 and w.p.costs.gpu_available is False
    assert len(w.p.costs.gpu) == 0


def test_the_default_planner_slices_on_the_cpu_only():
    w = GpuWorld(Planner(BUDGET), target=1000)
    w.run_until(2.0, inputs=drag(0.0, 2.0))
    assert {j.slicing for j, _ in _views(w)} == {"cpu"}
    with pytest.raises(ValueError, match="slicing"):
        Planner(BUDGET, slicing="gpu")


# ------------------------------------------------------------ the GL thread
@pytest.mark.usefixtures("gl_context")
def test_a_gpu_view_frame_is_the_cpu_frame_and_refines_from_cpu_slices():
    from slicer.viewer import open_viewer
    from slicer.viewer.frames import FrameMaker
    v = open_viewer("default", size=(96, 96), azimuth=30.0, elevation=20.0)
    request = replace(v.request, quality=33)
    makers = {d: FrameMaker(v.mesh) for d in ("cpu", "gpu")}
    try:
        try:
            makers["gpu"]._renderer(request.size).gpu_slicer()
        except RenderError as exc:
            pytest.skip(str(exc))
        frames = {d: m.run(Job(1, "view", 1, 0, "interactive", max_planes=5, slicing=d),
                           request, lambda j: True) for d, m in makers.items()}
        cpu, gpu = frames["cpu"], frames["gpu"]
        assert "gpu" in gpu.result.seconds and "slice" not in gpu.result.seconds
        assert makers["gpu"].stack is None and makers["gpu"].gpu_view
        assert (gpu.result.level, gpu.result.top, gpu.result.n) == \
            (cpu.result.level, cpu.result.top, cpu.result.n)
        assert gpu.result.planes == cpu.result.planes
        assert gpu.result.triangles == cpu.result.triangles
        d = np.abs(gpu.image.astype(int) - cpu.image.astype(int))
        assert d.max() <= 1 and np.count_nonzero(d) <= 2e-3 * d.size
        # the next pass slices the view's level on the CPU first, then refines it
        level = cpu.ladder.top - 1
        refined = {d: m.run(Job(2, "refine", 1, 0, "refining", level=level), request,
                            lambda j: True) for d, m in makers.items()}
        assert np.array_equal(refined["gpu"].image, refined["cpu"].image)
        assert np.array_equal(makers["gpu"].stack.triangles, makers["cpu"].stack.triangles)
    finally:
        for m in makers.values():
            m.release()
