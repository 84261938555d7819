"""Views: basis, VTK camera semantics, pixel conventions."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slicer import View, ViewError


def test_default_view_looks_down_minus_z():
    v = View.fit([[0, 2], [0, 4], [0, 6]])
    np.testing.assert_allclose(v.basis, [[1, 0, 0], [0, 1, 0], [0, 0, -1]])
    np.testing.assert_allclose(v.focal_point, [1, 2, 3])
    assert v.parallel_scale == pytest.approx(0.5 * np.sqrt(4 + 16 + 36))
    xyz = v.project([[2, 2, 3], [1, 4, 3], [1, 2, 0]])
    np.testing.assert_allclose(xyz, [[1, 0, 0], [0, 2, 0], [0, 0, 3]])  # z=0 is far


@settings(max_examples=30, deadline=None)
@given(az=st.floats(-180, 180), el=st.floats(-80, 80))
def test_azimuth_elevation_match_vtk_camera(az, el):
    import vtk
    cam = vtk.vtkCamera()
    cam.SetFocalPoint(0, 0, 0)
    cam.SetPosition(0, 0, 1)  # looking down -z
    cam.SetViewUp(0, 1, 0)
    cam.Azimuth(az)
    cam.Elevation(el)
    cam.OrthogonalizeViewUp()
    v = View.create((0, 0, -1), (0, 1, 0), azimuth=az, elevation=el)
    np.testing.assert_allclose(v.direction, cam.GetDirectionOfProjection(), atol=1e-9)
    np.testing.assert_allclose(v.view_up, cam.GetViewUp(), atol=1e-9)


def test_basis_is_orthonormal_and_right_handed():
    v = View.create((1, 2, 3), (0, 0, 1), azimuth=20, elevation=-10)
    b = v.basis
    np.testing.assert_allclose(b @ b.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(b) == pytest.approx(-1.0)  # right, up, direction (into screen)


def test_pixel_centres_row_zero_is_top():
    v = View.create(parallel_scale=2.0)
    c = v.pixel_centers(4, 2)
    assert c.shape == (2, 4, 2)
    np.testing.assert_allclose(c[0, 0], [-3.0, 1.0])
    np.testing.assert_allclose(c[1, 3], [3.0, -1.0])


@pytest.mark.parametrize("kw", [dict(direction=(0, 0, 0)), dict(view_up=(0, 0, -2)),
                                dict(direction=(np.nan, 0, 1)), dict(parallel_scale=0)])
def test_bad_views_raise(kw):
    with pytest.raises(ViewError):
        View.create(**kw)


# --------------------------------------------------------------- perspective
def _vtk_camera(view):
    import vtk
    cam = vtk.vtkCamera()
    cam.SetFocalPoint(*view.focal_point)
    cam.SetPosition(*view.camera_position())
    cam.SetViewUp(*view.view_up)
    if view.perspective:
        cam.ParallelProjectionOff()
        cam.SetViewAngle(view.view_angle)
    else:
        cam.ParallelProjectionOn()
        cam.SetParallelScale(view.parallel_scale)
    return cam


def _ndc(view, points, size):
    """Normalised device x, y of world points: ours."""
    vs = view.project(points)
    hw, hh = view.half_extent(*size)
    xy = view.image_xy(vs[:, :2], vs[:, 2])
    return xy / [hw, hh]


@settings(max_examples=25, deadline=None)
@given(az=st.floats(-180, 180), el=st.floats(-80, 80), angle=st.floats(5, 120),
       aspect=st.sampled_from([(64, 64), (80, 40), (30, 60)]), perspective=st.booleans())
def test_projection_matches_vtk_camera(az, el, angle, aspect, perspective):
    """Where world points land in the image (and so +x right, +y up, foreshortening):
    VTK's composite projection matrix of the same camera."""
    v = View.fit([[-1, 2], [0, 3], [-2, 1]], (0.3, -1, -0.5), (0, 0, 1), azimuth=az,
                 elevation=el, projection="perspective" if perspective else "parallel",
                 view_angle=angle)
    cam = _vtk_camera(v)
    w, h = aspect
    m = cam.GetCompositeProjectionTransformMatrix(w / h, -1, 1)
    M = np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)])
    pts = np.random.default_rng(0).uniform(-2, 3, (50, 3))
    pts = pts[v.eye_depth(v.depth(pts)) > 0.1] if perspective else pts
    hom = np.c_[pts, np.ones(len(pts))] @ M.T
    np.testing.assert_allclose(_ndc(v, pts, aspect), hom[:, :2] / hom[:, 3:], atol=1e-9)


def test_from_camera_is_vtks_camera():
    import vtk
    cam = vtk.vtkCamera()
    cam.SetPosition(3.0, -2.0, 5.0)
    cam.SetFocalPoint(0.5, 0.25, -1.0)
    cam.SetViewUp(0.0, 0.0, 1.0)
    cam.SetViewAngle(42.0)
    cam.OrthogonalizeViewUp()
    v = View.from_camera(cam.GetPosition(), cam.GetFocalPoint(), (0.0, 0.0, 1.0), view_angle=42.0)
    np.testing.assert_allclose(v.direction, cam.GetDirectionOfProjection(), atol=1e-12)
    np.testing.assert_allclose(v.view_up, cam.GetViewUp(), atol=1e-12)
    np.testing.assert_allclose(v.camera_position(), cam.GetPosition(), atol=1e-12)
    assert v.distance == pytest.approx(cam.GetDistance(), rel=1e-14)
    assert v.perspective and v.view_angle == 42.0
    assert v.parallel_scale == pytest.approx(cam.GetDistance() * np.tan(np.radians(21)))
    # azimuth and elevation rotate the eye about the focal point, as VTK's
    cam.Azimuth(25.0)
    cam.Elevation(-15.0)
    cam.OrthogonalizeViewUp()
    w = v.azimuth(25.0).elevation(-15.0)
    np.testing.assert_allclose(w.camera_position(), cam.GetPosition(), atol=1e-12)
    np.testing.assert_allclose(w.view_up, cam.GetViewUp(), atol=1e-12)


def test_fit_distance_is_vtks_reset_camera():
    import vtk
    bounds = [[0, 2], [0, 4], [0, 6]]
    ren = vtk.vtkRenderer()   # (ResetCamera sets the view angle to 30 degrees first)
    cam = ren.GetActiveCamera()
    ren.ResetCamera(np.ravel(bounds).tolist())
    v = View.fit(bounds, projection="perspective")
    assert v.distance == pytest.approx(cam.GetDistance(), rel=1e-14)
    np.testing.assert_allclose(v.camera_position(), cam.GetPosition(), atol=1e-12)
    assert v.parallel_scale == pytest.approx(cam.GetParallelScale(), rel=1e-14)
    # another angle: VTK's formula, radius / sin(angle / 2)
    r = 0.5 * np.sqrt(4 + 16 + 36)
    assert View.fit(bounds, projection="perspective", view_angle=50).distance == \
        pytest.approx(r / np.sin(np.radians(25)), rel=1e-14)
    assert View.fit(bounds, projection="perspective", distance=7.5).distance == 7.5


def test_perspective_image_plane_and_ray_angle():
    v = View.create(projection="perspective", view_angle=90.0, distance=2.0)
    assert v.half_extent(4, 2) == pytest.approx((4.0, 2.0))      # tan(45) * 2
    c = v.pixel_centers(4, 2)
    np.testing.assert_allclose(c[0, 0], [-3.0, 1.0])
    # a point at depth 2 (eye depth 4) appears at half its offset on the focal plane
    np.testing.assert_allclose(v.image_xy([[1.0, -2.0]], [2.0]), [[0.5, -1.0]])
    np.testing.assert_allclose(v.ray_secant([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]),
                               [1.0, np.sqrt(2), np.sqrt(3)])
    assert v.near_distance == pytest.approx(2e-3)
    assert v.clip_range() == (pytest.approx(-2 + 2e-3), np.inf)
    assert v.clip_range((-5.0, 1.0)) == (pytest.approx(-2 + 2e-3), 1.0)
    p = View.create()
    assert p.clip_range() is None and p.clip_range((0.0, 1.0)) == (0.0, 1.0)
    np.testing.assert_array_equal(p.ray_secant(np.zeros((3, 2))), 1.0)


def test_projection_toggle_keeps_the_camera():
    p = View.fit([[0, 1], [0, 1], [0, 1]], azimuth=30)
    q = p.with_projection("perspective")
    assert q.perspective and q.distance == pytest.approx(p.parallel_scale / np.tan(np.radians(15)))
    assert q.half_extent(10, 10) == pytest.approx(p.half_extent(10, 10))  # same framing
    back = q.with_projection("parallel")
    assert back.to_dict() == p.to_dict() and back.distance == q.distance
    assert back.with_projection("perspective").to_dict() == q.to_dict()
    d = q.to_dict()
    assert (d["projection"], d["view_angle"], d["distance"]) == ("perspective", 30.0, q.distance)


@pytest.mark.parametrize("kw", [dict(view_angle=0.0), dict(view_angle=180.0),
                                dict(view_angle=np.nan), dict(distance=-1.0),
                                dict(distance=0.0), dict(projection="fisheye")])
def test_bad_perspective_views_raise(kw):
    with pytest.raises(ViewError):
        View.create(**dict(dict(projection="perspective"), **kw))


def test_from_camera_refuses_a_camera_on_its_focal_point():
    with pytest.raises(ViewError, match="coincide"):
        View.from_camera((1, 2, 3), (1, 2, 3))
