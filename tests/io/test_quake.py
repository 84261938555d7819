"""The generated earthquake scenario (slicer.io.quake): a conforming, positively oriented,
graded mesh that fills its crust box exactly, with the paper's counts at full scale; a
deterministic wave field whose fronts arrive when P and S waves would."""

import numpy as np
import pytest

from slicer.io.quake import (EXTENT, HYPOCENTRE, PAPER_TETS, QUAKE_SMALL, VP, VS, QuakeField,
                             QuakeSpec, fault_distance, quake_mesh)
from slicer.model.mesh import signed_volumes


@pytest.fixture(scope="module")
def small():
    return quake_mesh(QuakeSpec(surface_points=400, layers=6, seed=3))


def test_fills_the_box_positively_and_conforms(small):
    points, tets = small
    v = signed_volumes(points, tets)
    assert v.min() > 0
    assert v.sum() == pytest.approx(np.prod(EXTENT), rel=1e-12)
    faces = np.sort(np.concatenate([tets[:, [0, 1, 2]], tets[:, [0, 1, 3]], tets[:, [0, 2, 3]],
                                    tets[:, [1, 2, 3]]]), axis=1)
    _, count = np.unique(faces, axis=0, return_counts=True)
    assert set(np.unique(count)) == {1, 2}                 # no crack, no overlap
    # the faces used once are exactly the box's surface
    once = np.unique(faces, axis=0, return_counts=True)
    boundary = once[0][once[1] == 1]
    p = points[boundary]
    on_box = ((np.abs(p[..., 0] - 0) < 1e-9).all(1) | (np.abs(p[..., 0] - EXTENT[0]) < 1e-9).all(1)
              | (np.abs(p[..., 1] - 0) < 1e-9).all(1) | (np.abs(p[..., 1] - EXTENT[1]) < 1e-9).all(1)
              | (np.abs(p[..., 2] - 0) < 1e-9).all(1) | (np.abs(p[..., 2] + EXTENT[2]) < 1e-9).all(1))
    assert on_box.all()


def test_graded_finer_near_the_surface_and_the_fault(small):
    points, tets = small
    v = signed_volumes(points, tets)
    c = points[tets].mean(axis=1)
    shallow, deep = v[c[:, 2] > -5].mean(), v[c[:, 2] < -20].mean()
    assert shallow < 0.5 * deep
    near, far = v[fault_distance(c[:, 0], c[:, 1]) < 5].mean(), v[fault_distance(c[:, 0], c[:, 1]) > 30].mean()
    assert near < 0.6 * far
    # not a grid: the interior levels are jittered in depth
    assert len(np.unique(np.round(points[:, 2], 9))) > 10 * 7


def test_deterministic(small):
    again = quake_mesh(QuakeSpec(surface_points=400, layers=6, seed=3))
    np.testing.assert_array_equal(again[0], small[0])
    np.testing.assert_array_equal(again[1], small[1])


def test_small_is_a_64th_of_the_paper():
    # counts without building the mesh: 3 tets a prism, triangles from the surface
    from scipy.spatial import Delaunay
    from slicer.io.quake import _surface_points
    xy = _surface_points(QUAKE_SMALL, np.random.default_rng(QUAKE_SMALL.seed))
    tets = 3 * len(Delaunay(xy).simplices) * QUAKE_SMALL.layers
    assert tets * 64 == pytest.approx(PAPER_TETS, rel=0.01)


def test_fronts_arrive_at_the_wave_speeds(small):
    points, _ = small
    f = QuakeField(points)
    h = np.array([HYPOCENTRE[0], HYPOCENTRE[1], -HYPOCENTRE[2]])
    r = np.linalg.norm(points - h, axis=1)
    far = np.argmax(r)
    t_p, t_s = 2.0 + r[far] / VP, 2.0 + r[far] / VS
    radial = (points[far] - h) / r[far]
    u_p = f(t_p)[far]
    u_s = f(t_s)[far]
    # at the P arrival the motion is radial, at the S arrival transverse
    assert abs(u_p @ radial) == pytest.approx(np.linalg.norm(u_p), rel=1e-3)
    assert abs(u_s @ radial) < 1e-3 * np.linalg.norm(u_s) + 1e-6
    assert np.linalg.norm(f(0.0)[far]) < 1e-6 * np.linalg.norm(u_s)        # before the source
    assert np.abs(f(t_s)).max() <= f.magnitude_bound()
