"""Mouse to camera: VTK trackball conventions, pan, zoom, reset, bad events."""

import math

import numpy as np
import pytest

from slicer.model.view import View
from slicer.viewer.camera import ORBIT_DEGREES, BadEvent, Camera, check_event

W, H = 400, 300


def ev(kind, x=0.0, y=0.0, **kw):
    e = {"type": kind, "x": x, "y": y, "w": W, "h": H}
    e.update(kw)
    return check_event(e)


@pytest.fixture
def cam():
    return Camera(View.create((0, 0, -1), (0, 1, 0), parallel_scale=2.0), (W, H))


def test_left_drag_orbits_as_vtk_azimuth_then_elevation(cam):
    home = cam.view
    assert not cam.handle(ev("LeftButtonPress", 100, 100, buttonLeft=1))
    assert cam.handle(ev("MouseMove", 140, 115, buttonLeft=1))
    want = home.azimuth(-ORBIT_DEGREES * 40 / W).elevation(-ORBIT_DEGREES * 15 / H)
    np.testing.assert_allclose(cam.view.direction, want.direction, atol=1e-14)
    np.testing.assert_allclose(cam.view.view_up, want.view_up, atol=1e-14)
    assert cam.last_input == (140.0, 115.0)
    # a drag to the right moves the camera to the left (Azimuth < 0), so it now
    # looks a little to the right and the object turns with the mouse (VTK's sign)
    assert np.dot(cam.view.direction, home.right) > 0


def test_moves_without_a_button_do_nothing(cam):
    assert not cam.handle(ev("MouseMove", 10, 10, buttonLeft=0))
    cam.handle(ev("LeftButtonPress", 10, 10, buttonLeft=1))
    cam.handle(ev("LeftButtonRelease", 10, 10))
    assert not cam.handle(ev("MouseMove", 50, 10, buttonLeft=1))


@pytest.mark.parametrize("press,flags", [("LeftButtonPress", {"shiftKey": 1}),
                                         ("RightButtonPress", {}), ("MiddleButtonPress", {})])
def test_pan_keeps_the_point_under_the_cursor(cam, press, flags):
    v0 = cam.view
    cam.handle(ev(press, 200, 150, buttonLeft=1, **flags))
    button = {"LeftButtonPress": "buttonLeft", "RightButtonPress": "buttonRight",
              "MiddleButtonPress": "buttonMiddle"}[press]
    assert cam.handle(ev("MouseMove", 260, 120, **{button: 1}))
    v1 = cam.view
    np.testing.assert_allclose(v1.direction, v0.direction)
    # the world point seen at pixel (200, 150) before is seen at (260, 120) after
    hw, hh = v0.half_extent(W, H)
    def world(v, x, y):
        return v.focal_point + (x / W * 2 * hw - hw) * v.right + (y / H * 2 * hh - hh) * v.view_up
    np.testing.assert_allclose(world(v0, 200, 150), world(v1, 260, 120), atol=1e-12)


def test_wheel_zooms_and_r_resets(cam):
    home = cam.view
    assert cam.handle(ev("MouseWheel", 5, 5, spinY=2))
    assert cam.view.parallel_scale == pytest.approx(2.0 * 1.1 ** 2)
    assert cam.handle(check_event({"type": "KeyPress", "key": "r"}))   # vtk.js's names
    assert cam.view is home
    assert not cam.handle(check_event({"type": "KeyPress", "key": "r"}))
    assert not cam.handle(check_event({"type": "KeyPress", "key": "x"}))
    assert not cam.handle(check_event({"type": "PointerEnter"}))   # ignored, not refused


@pytest.mark.parametrize("bad", [
    None, [], "MouseMove", {"type": "Explode!"}, {"type": 3}, {"type": "x" * 41},
    {"type": "MouseMove", "x": "1", "y": 2}, {"type": "MouseMove", "x": math.nan, "y": 0},
    {"type": "MouseMove", "x": 1e300, "y": 0}, {"type": "MouseMove", "x": True, "y": 0},
    {"type": "LeftButtonPress", "y": 0}, {"type": "MouseMove", "x": 0, "y": 0, "w": 0},
    {"type": "MouseWheel", "spinY": math.inf}, {"type": "keyPress", "key": "r" * 100},
    {"type": "MouseMove", "x": 0, "y": 0, **{f"k{i}": i for i in range(40)}},
])
def test_malformed_events_are_refused(bad):
    with pytest.raises(BadEvent):
        check_event(bad)
