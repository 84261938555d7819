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
