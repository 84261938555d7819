"""Streamed rendering (slicer.renderers.stream): windows of planes sliced, composited
and freed back to front give the whole-stack image bit for bit, and the whole
stack's statistics."""

import json
import resource

import numpy as np
import pytest

from _isolated import run_isolated
from _meshes import box_mesh
import slicer
from slicer import View
from slicer.errors import SlicingError
from slicer.renderers import stream
from slicer.memory import parse_budget
from slicer.renderers.stream import plan_stream, render_streamed
from slicer.planes.regions import ZRegions


def _scene(mesh, view=None, regions=32):
    _, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts(mesh, view=view, regions=regions)
    return mesh, view, tf, regions


def _check_same(mesh, view, tf, regions, renderer, size, *, clip=None, windows=(1, 3, 7),
                method="zregion"):
    """Streamed in several window sizes == the whole stack: image, stats, volume."""
    whole = slicer.slice_mesh(mesh, view, regions, clip=view.clip_range(clip), method=method)
    gl = slicer.renderers.gl.shared_renderer(size) if renderer == "gl" else None
    ref = (gl.render_stack(whole, view, tf) if gl is not None else
           slicer.renderers.software.composite_stack(whole, view, tf, size))
    for w in windows:
        plan = plan_stream(mesh, view, regions, clip=view.clip_range(clip), window_planes=w,
                           method=method)
        assert plan.n_windows == -(-whole.n_planes // w) or whole.n_planes == 0
        res = render_streamed(plan, renderer, tf, size, volume=True)
        assert res.meta["streamed"] and res.meta["windows"] == plan.n_windows
        np.testing.assert_array_equal(res.rgba, ref.rgba)
        assert res.meta["stats"] == whole.stats
        assert res.meta["volume_estimate"] == whole.volume_estimate
        assert res.n_triangles == whole.n_triangles and res.n_planes == whole.n_planes
    return whole


@pytest.mark.parametrize("renderer, size", [("gl", (128, 112)), ("software", (48, 40))])
def test_streamed_equals_whole_stack(default_mesh, renderer, size, gl_context):
    mesh, view, tf, regions = _scene(default_mesh, regions=40)
    _check_same(mesh, view, tf, regions, renderer, size)


@pytest.mark.parametrize("renderer, size", [("gl", (96, 96)), ("software", (40, 40))])
def test_streamed_equals_whole_stack_non_uniform_regions_and_clip(default_mesh, renderer,
                                                                  size, gl_context):
    view = View.default(default_mesh, azimuth=35, elevation=15)
    z = view.depth(default_mesh.points)
    lo, hi = float(z.min()), float(z.max())
    t = np.linspace(0.0, 1.0, 30) ** 1.7          # graded: thin slabs in front
    regions = ZRegions(lo + (hi - lo) * t)
    mesh, view, tf, regions = _scene(default_mesh, view=view, regions=regions)
    assert not regions.uniform
    _check_same(mesh, view, tf, regions, renderer, size, windows=(1, 4))
    mid = 0.5 * (lo + hi)
    _check_same(mesh, view, tf, regions, renderer, size, clip=(mid - 0.2 * (hi - lo), mid),
                windows=(1, 2, 5))


def test_streamed_equals_whole_stack_in_perspective(default_mesh, gl_context):
    view = View.default(default_mesh, azimuth=20, elevation=-30, projection="perspective")
    mesh, view, tf, regions = _scene(default_mesh, view=view, regions=24)
    _check_same(mesh, view, tf, regions, "gl", (96, 80), windows=(1, 5))
    _check_same(mesh, view, tf, regions, "software", (40, 32), windows=(3,))


@pytest.mark.parametrize("method", ["yagel", "brute"])
def test_streamed_equals_whole_stack_for_every_method(default_mesh, method, gl_context):
    mesh, view, tf, regions = _scene(default_mesh, regions=12)
    _check_same(mesh, view, tf, regions, "gl", (64, 64), windows=(1, 5), method=method)


def test_welded_planes_many_windows_same_stats():
    """Planes through grid vertices (welds, zero-area sections dropped, tets only
    touched at an edge or vertex are missed): the streamed stack's counts are the
    whole stack's in any windowing."""
    for n, k, jitter in (((4, 4, 4), 2, 0.0), ((4, 4, 4), 6, 0.0), ((3, 5, 4), 6, 0.2),
                         ((6, 6, 6), 12, 0.0)):
        m = box_mesh(n, jitter=jitter)
        mesh, view, tf, regions = _scene(m, view=View.default(m, direction=(0, 0, -1)),
                                         regions=k)
        whole = _check_same(mesh, view, tf, regions, "software", (24, 24), windows=(1, 2, 5))
        if k == 2:
            assert whole.stats.missed_tets > 0  # the weld rule is exercised


def test_front_door_streams_when_the_stack_exceeds_the_budget(default_mesh, gl_context):
    mesh, view, tf, regions = _scene(default_mesh, regions=48)
    whole = slicer.render(mesh, view, tf, regions=regions, size=(64, 64), stream=False)
    res = slicer.render(mesh, view, tf, regions=regions, size=(64, 64), memory_budget="3MB")
    assert "streamed" not in whole.meta and whole.meta["stack"] is not None
    assert res.meta["streamed"] and res.meta["windows"] > 4 and res.meta["stack"] is None
    assert res.meta["memory_budget"] == 3_000_000
    np.testing.assert_array_equal(res.rgba, whole.rgba)
    assert res.meta["stats"] == whole.meta["stack"].stats
    # the default budget renders this small stack whole
    assert "streamed" not in slicer.render(mesh, view, tf, regions=regions,
                                           size=(64, 64)).meta


@pytest.mark.parametrize("ratio", [0, 10 ** 9])
def test_both_ways_of_renumbering_a_window(default_mesh, ratio, monkeypatch, gl_context):
    """Window-local ids by a mark-and-map of the id range, or by np.unique."""
    monkeypatch.setattr(stream._Localiser, "ratio", ratio)
    mesh, view, tf, regions = _scene(default_mesh, regions=10)
    _check_same(mesh, view, tf, regions, "gl", (64, 64), windows=(1, 4))


@pytest.mark.parametrize("renderer, size", [("gl", (96, 96)), ("software", (40, 40))])
def test_a_plane_larger_than_the_budget_is_split_by_tets(default_mesh, renderer, size,
                                                         gl_context):
    """Below one plane's cost, a plane is sliced and drawn in parts of its tets
    (the last first): the same image, triangles and volume estimate."""
    mesh, view, tf, regions = _scene(default_mesh, regions=6)
    whole = slicer.slice_mesh(mesh, view, regions)
    plan = plan_stream(mesh, view, regions, budget="1MB")
    assert plan.n_windows == 6
    gl = slicer.renderers.gl.shared_renderer(size) if renderer == "gl" else None
    ref = (gl.render_stack(whole, view, tf) if gl is not None else
           slicer.renderers.software.composite_stack(whole, view, tf, size))
    res = render_streamed(plan, renderer, tf, size, volume=True)
    assert res.meta["windows"] > 12
    np.testing.assert_array_equal(res.rgba, ref.rgba)
    assert res.meta["stats"] == whole.stats and res.n_triangles == whole.n_triangles
    assert res.meta["volume_estimate"] == whole.volume_estimate


def test_windows_fit_the_budget(default_mesh):
    mesh, view, tf, regions = _scene(default_mesh, regions=64)
    plan = plan_stream(mesh, view, regions, budget=4_000_000)
    assert plan.streamed and plan.n_windows > 3
    bounds = [k for w in plan.windows for k in w]
    assert bounds[0] == 0 and bounds[-1] == 64 and all(
        a[1] == b[0] for a, b in zip(plan.windows, plan.windows[1:]))
    whole = slicer.slice_mesh(mesh, view, regions)
    from slicer.constants import STREAM_BYTES_PER_PAIR, STREAM_BYTES_PER_TET
    for k0, k1 in plan.windows:
        st = stream.slice_window(plan, k0, k1)
        sub = whole.planes(k0, k1)
        np.testing.assert_array_equal(st.triangles, sub.triangles)
        np.testing.assert_array_equal(st.edge_ids, sub.edge_ids)
        cost = (STREAM_BYTES_PER_PAIR * st.stats.cut_pairs
                + STREAM_BYTES_PER_TET * st.stats.n_tets)
        assert cost <= 4_000_000 or k1 - k0 == 1
    # bricked (auto on this mesh): the pairs of the bricks' z-regions bound the cut pairs
    assert plan.bricks is not None and plan.pairs >= whole.stats.cut_pairs
    with slicer.slicing.bricks_setting(0):
        flat = plan_stream(mesh, view, regions, budget=4_000_000)
    assert flat.bricks is None and flat.pairs == whole.stats.cut_pairs


def test_gl_limits_split_windows_further(default_mesh, gl_context, monkeypatch):
    """A window with more vertices than GL can index is drawn in parts of planes."""
    mesh, view, tf, regions = _scene(default_mesh, regions=16)
    r = slicer.renderers.gl.Renderer((80, 80))
    try:
        assert r.limits["max_element_index"] >= 2 ** 24 - 1   # queried from the context
        whole = slicer.slice_mesh(mesh, view, regions)
        ref = r.render_stack(whole, view, tf)
        plan = plan_stream(mesh, view, regions, window_planes=8)
        limit = int(np.diff(whole.vertex_offsets).max()) + 1
        monkeypatch.setitem(r.limits, "max_element_index", limit)
        parts = stream.gl_parts(whole, limit + 1)
        assert len(parts) > 4
        res = render_streamed(plan, r, tf, (80, 80))
        np.testing.assert_array_equal(res.rgba, ref.rgba)
        with pytest.raises(slicer.RenderError, match="largest index"):
            r.upload(whole, tf, view)
    finally:
        r.release()


def test_window_images_composite_over(default_mesh, gl_context):
    """What a worker computes: one window alone, float32 premultiplied; ``over``
    of the windows (front over back) is the streamed image to float32 rounding."""
    mesh, view, tf, regions = _scene(default_mesh, regions=20)
    plan = plan_stream(mesh, view, regions, window_planes=5)
    r = slicer.renderers.gl.shared_renderer((64, 64))
    full = render_streamed(plan, r, tf, (64, 64)).rgba
    acc = np.zeros((64, 64, 4), np.float32)
    for k0, k1 in reversed(plan.windows):
        img = stream.window_image(plan, k0, k1, r, tf)
        assert img.dtype == np.float32 and img.shape == (64, 64, 4)
        acc = stream.over(img, acc)
    np.testing.assert_allclose(acc, full, atol=2e-6)
    sw = [stream.window_image(plan, k0, k1, "software", tf, (24, 24)) for k0, k1 in plan.windows]
    assert all(a.dtype == np.float32 for a in sw)


def test_parse_budget():
    assert parse_budget(None) is None and parse_budget("auto") is None
    assert parse_budget("2GB") == 2_000_000_000 and parse_budget("800MiB") == 800 * 2 ** 20
    assert parse_budget(12345) == 12345 and parse_budget("1.5e9") == 1_500_000_000
    for bad in ("abc", "-3GB", 0, "0", "2XB", True):
        with pytest.raises(SlicingError, match="memory budget"):
            parse_budget(bad)


def test_auto_budget_is_bounded_by_the_mesh_and_available_memory(default_mesh, monkeypatch):
    from slicer.constants import STREAM_AUTO_FLOOR
    monkeypatch.setattr(stream, "available_bytes", lambda: 10 ** 12)
    assert stream.memory_budget(None, default_mesh) == STREAM_AUTO_FLOOR
    monkeypatch.setattr(stream, "available_bytes", lambda: 100_000_000)
    assert stream.memory_budget("auto", default_mesh) == 25_000_000


def test_cli_json_says_streamed(tmp_path, capsys, gl_context):
    from slicer.cli import main
    args = ["render", "default", "--json", "--repeat", "1", "--size", "64x48", "--regions",
            "40"]
    assert main(args + ["--memory-budget", "2MB", "--out", str(tmp_path / "a.png")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["streamed"] is True and d["windows"] > 1
    assert main(args + ["--out", str(tmp_path / "b.png")]) == 0
    d2 = json.loads(capsys.readouterr().out)
    assert "streamed" not in d2 and "windows" not in d2
    assert d2["n_triangles"] == d["n_triangles"]
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert main(args + ["--memory-budget", "lots"]) == 1
    assert "memory budget" in capsys.readouterr().err


def test_absurd_plane_count_is_refused_before_any_big_allocation():
    """10^7 planes of the default mesh (3e10 pairs, 2 TB of slices): refused in
    seconds with the estimate, the memory available and the ways out, the
    process never growing by more than the plan's per-plane arrays."""
    def child():
        import time

        import slicer
        from experiments._util import proc_status_bytes
        m = slicer.load_mesh("default")
        v = slicer.View.default(m)
        m.edge_table
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # VmHWM from now on
        base = proc_status_bytes("VmRSS")
        t0 = time.perf_counter()
        try:
            slicer.render(m, v, "viridis", regions=10 ** 7, renderer="software", size=(8, 8))
        except slicer.SlicingError as exc:
            return str(exc), time.perf_counter() - t0, proc_status_bytes("VmHWM") - base
        return "rendered", time.perf_counter() - t0, 0
    out = run_isolated(child, timeout=300)
    assert out.kind == "ok", out
    msg, seconds, grew = out.value
    assert "tet-plane pairs" in msg and "available" in msg and "fewer planes" in msg
    assert "--stride" in msg
    assert seconds < 60 and grew < 1.5e9


def test_a_mesh_larger_than_memory_is_refused_before_loading():
    """``huge`` under a 600 MB address-space headroom: refused at once (the
    estimate, what is available, --stride), not killed half-way."""
    def child():
        import time

        import psutil

        import slicer
        from experiments._util import proc_status_bytes
        vms = psutil.Process().memory_info().vms
        resource.setrlimit(resource.RLIMIT_AS, (vms + 600_000_000, resource.RLIM_INFINITY))
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # VmHWM from now on
        base = proc_status_bytes("VmRSS")
        t0 = time.perf_counter()
        try:
            slicer.load_mesh("huge")
        except slicer.SlicerError as exc:
            return str(exc), time.perf_counter() - t0, proc_status_bytes("VmHWM") - base
        return "loaded", time.perf_counter() - t0, 0
    out = run_isolated(child, timeout=120)
    assert out.kind == "ok", out
    msg, seconds, grew = out.value
    assert "needs about" in msg and "available" in msg and "--stride" in msg, msg
    assert seconds < 10 and grew < 100e6
