"""Point location (lod.locate) against scipy's Delaunay point location."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay

from lod.locate import barycentric, locate

SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _ccw(pts, tri):
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]) < 0
    tri = tri.copy()
    tri[cw, 1], tri[cw, 2] = tri[cw, 2].copy(), tri[cw, 1].copy()
    return tri


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(4, 300), groups=st.integers(1, 4))
def test_locate_matches_delaunay(seed, n, groups):
    rng = np.random.default_rng(seed)
    verts, tris, tg, offset = [], [], [], 0
    for g in range(groups):
        v = rng.uniform(-1, 1, (n, 2)) * rng.uniform(0.1, 10)
        d = Delaunay(v)
        verts.append(v)
        tris.append(_ccw(v, d.simplices) + offset)
        tg.append(np.full(len(d.simplices), g))
        offset += n
    V = np.concatenate(verts)
    T = np.concatenate(tris)
    TG = np.concatenate(tg)
    # query points: inside, outside, and exactly at vertices, assigned to groups
    q_group = rng.integers(0, groups, 400)
    q = rng.uniform(-1.2, 1.2, (400, 2)) * np.array([np.abs(verts[g]).max() for g in q_group])[:, None]
    tri, bary = locate(q, q_group, V, T, TG)
    for g in range(groups):
        sel = q_group == g
        expect = Delaunay(verts[g]).find_simplex(q[sel])
        got = tri[sel]
        inside = expect >= 0
        # found exactly where Delaunay finds a triangle, and in the right group
        assert np.all((got >= 0) == inside)
        np.testing.assert_array_equal(TG[got[inside]], g)
        # the found triangle contains the point
        lam = bary[sel][inside]
        assert np.all(lam >= -1e-9)
        np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)
        rec = np.einsum("ij,ijk->ik", lam, V[T[got[inside]]])
        np.testing.assert_allclose(rec, q[sel][inside], atol=1e-9 * np.abs(verts[g]).max())
    # every vertex is found, in a triangle using it
    vt, vb = locate(V, np.repeat(np.arange(groups), n), V, T, TG)
    assert np.all(vt >= 0)
    assert np.all(np.nanmax(vb, axis=1) > 1 - 1e-9)


def test_barycentric_of_corners_and_degenerate():
    a, b, c = np.array([[0.0, 0]]), np.array([[1.0, 0]]), np.array([[0.0, 1]])
    np.testing.assert_allclose(barycentric(np.array([[0.25, 0.25]]), a, b, c), [[0.5, 0.25, 0.25]])
    assert np.isnan(barycentric(a, a, a, a)).all()


def test_locate_empty():
    t, b = locate(np.zeros((0, 2)), np.zeros(0, int), np.zeros((3, 2)), np.array([[0, 1, 2]]),
                  np.zeros(1, int))
    assert t.shape == (0,) and b.shape == (0, 3)
    t, b = locate(np.zeros((2, 2)), np.zeros(2, int), np.zeros((0, 2)), np.zeros((0, 3), int),
                  np.zeros(0, int))
    assert np.all(t == -1)
