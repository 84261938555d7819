"""The projection toggle and the time slider: checked values, the camera's
dolly in perspective, and stills that ``slicer render`` of their scene reproduces."""

from dataclasses import replace

import numpy as np
import pytest

import slicer
from slicer.errors import ViewerError
from slicer.images import to_uint8
from slicer.model.view import View
from slicer.viewer import open_viewer
from slicer.viewer.camera import ZOOM_LIMIT, ZOOM_STEP, Camera, check_event
from slicer.viewer.controls import check_projection, check_step
from slicer.viewer.frames import FrameMaker
from slicer.viewer.scheduler import Job
from slicer.viewer.session import scene_for

from .test_frames import _refine_to_still

W, H = 400, 300


# ------------------------------------------------------------ the checks
@pytest.mark.parametrize("good", ["parallel", "perspective"])
def test_a_projection_is_one_of_the_two(good):
    assert check_projection(good) == good


@pytest.mark.parametrize("bad", ["Perspective", "ortho", "", None, 1, ["parallel"], "x" * 500])
def test_a_bad_projection_is_refused(bad):
    with pytest.raises(ViewerError, match="projection must be one of parallel, perspective"):
        check_projection(bad)


@pytest.mark.parametrize("good,want", [(0, 0), (49, 49), (3.0, 3), ("7", 7)])
def test_a_step_is_an_integer_in_the_series(good, want):
    assert check_step(good, 50) == want


@pytest.mark.parametrize("bad", [-1, 50, 2.5, "two", None, True, float("nan"), 1e300, [1]])
def test_a_bad_step_is_refused(bad):
    with pytest.raises(ViewerError, match="time step"):
        check_step(bad, 50)


class FakeState(dict):
    """trame's state as ``_on_controls`` uses it (items and attributes)."""

    def __getattr__(self, k):
        return self[k]

    def __setattr__(self, k, v):
        self[k] = v


def test_a_refused_control_goes_back_and_a_good_one_is_taken():
    v = open_viewer("default-series", size=(64, 64))
    try:
        state = FakeState(v.controls, error="")
        for key, bad in (("projection", "fisheye"), ("time", 99), ("time", -1), ("time", "x")):
            state[key] = bad
            v._on_controls(state, {key: bad})
            assert state[key] == v.controls[key] and state.error, (key, state)
        assert v.request.step == 0 and not v.request.view.perspective
        state.time = 12
        v._on_controls(state, {"time": 12})
        assert state.error == "" and v.request.step == 12 and v.controls["time"] == 12
        view_v, look_v = v.planner.view_v, v.planner.look_v
        state.projection = "perspective"
        v._on_controls(state, {"projection": "perspective"})
        assert v.request.view.perspective and v.camera.home.perspective
        assert v.planner.view_v == view_v + 1       # the camera moved: new slices
        state.time = 13                              # a fixed mesh: an edit, not a new view
        v._on_controls(state, {"time": 13})
        assert (v.planner.view_v, v.planner.look_v) == (view_v + 1, look_v + 1)
        scene = v.scene
        assert scene.time_index == 13 and scene.projection == "perspective"
    finally:
        v.close()


def test_a_mesh_has_no_time_control():
    v = open_viewer("default", size=(64, 64))
    try:
        assert "time" not in v.controls and v.request.step is None
        assert v.controls["projection"] == "parallel"
        assert v.scene.time_index is None
    finally:
        v.close()


# ------------------------------------------------------------ the camera
@pytest.fixture
def cam():
    return Camera(View.create((0, 0, -1), (0, 1, 0), parallel_scale=2.0), (W, H))


def test_the_toggle_keeps_the_focal_plane_framed_and_r_keeps_the_projection(cam):
    assert cam.set_projection("perspective") and not cam.set_projection("perspective")
    v = cam.view
    assert v.perspective and v.parallel_scale == 2.0
    np.testing.assert_allclose(v.half_extent(W, H), (2.0 * W / H, 2.0))
    cam.handle(check_event({"type": "MouseWheel", "spinY": 3}))
    cam.handle(check_event({"type": "KeyPress", "key": "r"}))
    assert cam.view.perspective and cam.view.distance == v.distance
    assert cam.set_projection("parallel")
    assert not cam.view.perspective and not cam.home.perspective


def test_the_wheel_dollies_in_perspective_as_vtk(cam):
    cam.set_projection("perspective")
    v0 = cam.view
    assert cam.handle(check_event({"type": "MouseWheel", "x": 5, "y": 5, "spinY": 2}))
    v1 = cam.view
    # VTK's Dolly: the eye moves along the view axis, the focal point stays,
    # the parallel scale is untouched (ParallelScale is the parallel zoom)
    assert v1.distance == pytest.approx(v0.distance * ZOOM_STEP ** 2)
    np.testing.assert_array_equal(v1.focal_point, v0.focal_point)
    np.testing.assert_array_equal(v1.direction, v0.direction)
    assert v1.parallel_scale == v0.parallel_scale
    np.testing.assert_allclose(v1.camera_position(), v0.focal_point
                               - v0.distance * ZOOM_STEP ** 2 * v0.direction)
    # the image's half height on the focal plane grows as the distance
    assert v1.half_extent(W, H)[1] == pytest.approx(v0.half_extent(W, H)[1] * ZOOM_STEP ** 2)
    cam.handle(check_event({"type": "MouseWheel", "spinY": -2}))
    assert cam.view.distance == pytest.approx(v0.distance)
    for _ in range(400):                           # clamped, as the parallel scale is
        cam.handle(check_event({"type": "MouseWheel", "spinY": -100}))
    assert cam.view.distance == pytest.approx(v0.distance / ZOOM_LIMIT)
    # and the parallel zoom is unchanged by any of it
    cam.set_projection("parallel")
    assert cam.view.parallel_scale == 2.0
    cam.handle(check_event({"type": "MouseWheel", "spinY": 1}))
    assert cam.view.parallel_scale == pytest.approx(2.0 * ZOOM_STEP)


def test_pan_in_perspective_keeps_the_focal_plane_point_under_the_cursor(cam):
    cam.set_projection("perspective")
    v0 = cam.view
    cam.handle(check_event({"type": "RightButtonPress", "x": 200, "y": 150, "w": W, "h": H}))
    cam.handle(check_event({"type": "MouseMove", "x": 260, "y": 120, "w": W, "h": H,
                            "buttonRight": 1}))
    v1 = cam.view
    hw, hh = v0.half_extent(W, H)

    def world(v, x, y):
        return v.focal_point + (x / W * 2 * hw - hw) * v.right + (y / H * 2 * hh - hh) * v.view_up
    np.testing.assert_allclose(world(v0, 200, 150), world(v1, 260, 120), atol=1e-12)
    assert v1.distance == v0.distance


# ---------------------------------------------------- frames = slicer render


def _same(a, b):
    d = np.abs(a.astype(int) - b.astype(int))
    return d.max() <= 1 and np.count_nonzero(d) <= 1e-3 * d.size


@pytest.mark.usefixtures("gl_context")
@pytest.mark.parametrize("dolly", [1.0, 0.12])
def test_a_perspective_still_is_slicer_render_of_its_scene(dolly):
    """0.12: the eye inside the mesh's depth range (the near plane cuts planes)."""
    v = open_viewer("default", size=(128, 128), azimuth=30.0, elevation=20.0)
    maker = FrameMaker(v.mesh)
    try:
        view = v.camera.view.with_projection("perspective")
        view = replace(view, distance=view.distance * dolly)
        request = replace(v.request, quality=61, view=view)
        frames = _refine_to_still(maker, request)
        scene = scene_for(v.base_scene, request, frames[-1].ladder)
        assert scene.projection == "perspective" and scene.distance == view.distance
        s2 = slicer.Scene.from_dict(scene.to_dict())      # through the scene file
        ref = slicer.render(s2, renderer="gl")
        assert ref.meta["view"].perspective
        assert ref.n_planes == frames[-1].result.planes
        if dolly < 1:
            assert ref.n_planes < 61                       # the near plane did cut
        assert _same(frames[-1].image, to_uint8(ref.image))
    finally:
        maker.release()
        v.close()


@pytest.mark.usefixtures("gl_context")
def test_another_step_reinterpolates_the_slices_and_is_slicer_render_of_its_scene():
    v = open_viewer("default-series", size=(128, 128))
    maker = FrameMaker(v.mesh, series=v.series, step=0)
    try:
        request = replace(v.request, quality=48)
        frames = _refine_to_still(maker, request)
        stack0 = maker.stack
        r5 = replace(request, step=37)
        frame = maker.run(Job(90, "still", 1, 1, "still", "png"), r5, lambda j: True)
        assert frame.result.sliced == 0 and maker.step == 37          # no slicing
        assert np.array_equal(maker.stack.triangles, stack0.triangles)
        assert not np.array_equal(maker.stack.scalars, stack0.scalars)
        scene = scene_for(v.base_scene, r5, frame.ladder)
        assert scene.time_index == 37 and scene.regions == 48
        ref = slicer.render(slicer.Scene.from_dict(scene.to_dict()), renderer="gl")
        assert _same(frame.image, to_uint8(ref.image))
        # and the re-interpolated slices are those of slicing step 37 itself
        fresh = slicer.slice_mesh(v.series.mesh_at(37), request.view, maker.ladder.regions(0),
                                  field=request.field)
        np.testing.assert_allclose(np.sort(maker.stack.scalars), np.sort(fresh.scalars),
                                   atol=1e-12)
        assert frames[-1].result.planes == frame.result.planes
    finally:
        maker.release()
        v.close()


def test_the_blending_control_is_an_edit_that_the_scene_keeps():
    """The drawer's blending select: a bad mode goes back with a message; a good one
    is an edit (the slices made are redrawn) and the still's scene carries it."""
    v = open_viewer("default", size=(48, 48))
    try:
        state = FakeState(v.controls, error="")
        assert state.blending == "composite"
        state.blending = "maximal"
        v._on_controls(state, {"blending": "maximal"})
        assert state.blending == "composite" and "blending must be one of" in state.error
        view_v, look_v = v.planner.view_v, v.planner.look_v
        state.blending = "maximum"
        v._on_controls(state, {"blending": "maximum"})
        assert state.error == "" and v.request.blending == "maximum"
        assert (v.planner.view_v, v.planner.look_v) == (view_v, look_v + 1)
        assert v.scene.blending == "maximum"
    finally:
        v.close()
    w = open_viewer("default", size=(48, 48), blending="minimum")   # slicer.show(blending=)
    try:
        assert w.controls["blending"] == "minimum" and w.request.blending == "minimum"
    finally:
        w.close()
