"""Collapse records: clusters, death times and representatives against brute force."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lod.collapse import (cluster_roots, collapse_triangles, death_times, quadric_error,
                          representatives, vertex_quadrics)

SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def random_records(rng, n, c):
    """``c`` collapses of alive vertices into alive vertices, as fast-simplification makes."""
    alive = list(range(n))
    out = []
    for _ in range(min(c, n - 1)):
        i1 = alive.pop(rng.integers(len(alive)))
        i0 = alive[rng.integers(len(alive))]
        out.append((i0, i1))
    return np.array(out, np.int64).reshape(-1, 2)


def brute_labels(n, records, m):
    lab = np.arange(n)
    for i0, i1 in records[:m]:
        lab[lab == i1] = i0
    return lab


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(2, 60), c=st.integers(0, 60))
def test_roots_and_death_times_match_brute_force(seed, n, c):
    rng = np.random.default_rng(seed)
    rec = random_records(rng, n, c)
    tri = rng.integers(0, n, (80, 3))
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    death = death_times(n, rec, tri)
    for m in range(len(rec) + 1):
        lab = brute_labels(n, rec, m)
        roots = cluster_roots(n, rec, np.arange(len(rec)) < m)
        np.testing.assert_array_equal(roots, lab)
        mapped, keep = collapse_triangles(tri, roots)
        np.testing.assert_array_equal(keep, death > m)
        np.testing.assert_array_equal(mapped, lab[tri][keep])


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(2, 40))
def test_any_subset_of_records_is_a_clustering(seed, n):
    rng = np.random.default_rng(seed)
    rec = random_records(rng, n, n)
    active = rng.random(len(rec)) < 0.5
    lab = np.arange(n)
    for (i0, i1), a in zip(rec, active):
        if a:
            lab[lab == i1] = lab[i0]
    np.testing.assert_array_equal(cluster_roots(n, rec, active), lab)


def test_quadrics_measure_distance_to_planes():
    # two triangles of the plane z = x: the quadric of a corner is the squared distance
    pts = np.array([[0, 0, 0], [1, 0, 1], [0, 1, 0], [1, 1, 1]], float)
    q = vertex_quadrics(pts, np.array([[0, 1, 2], [1, 3, 2]]))
    p = np.array([[0.0, 0.0, 1.0]])
    # corner 0 is in one triangle: distance of (0, 0, 1) to z = x is 1 / sqrt(2)
    np.testing.assert_allclose(quadric_error(q[:1], p), 0.5)
    np.testing.assert_allclose(quadric_error(q[1:2], p), 2 * 0.5)   # two triangles
    np.testing.assert_allclose(quadric_error(q, pts), 0.0, atol=1e-15)


def test_representatives_prefer_low_error_then_the_centre():
    # a cluster of three collinear-in-xy vertices; the middle one is central
    pts = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    q = np.zeros((3, 10))
    roots = np.array([0, 0, 0])
    np.testing.assert_array_equal(representatives(roots, q, pts), [1, 1, 1])
    # a quadric that penalises height: the vertex on z = 0 wins although it is not central
    pts2 = np.array([[0, 0, 0], [1, 0, 1], [2, 0, 1]], float)
    q2 = np.zeros((3, 10))
    q2[0, 7] = 1.0      # the z*z coefficient of one member's quadric: error = z**2
    np.testing.assert_array_equal(representatives(roots, q2, pts2), [0, 0, 0])
    # singletons stand for themselves
    np.testing.assert_array_equal(representatives(np.arange(3), q, pts), [0, 1, 2])
