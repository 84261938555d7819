"""The refinement ladder: nested levels, midway planes, regions centred on them."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slicer.viewer.ladder import Ladder, regions_through
from slicer.planes.regions import ZRegions


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 5000), k=st.integers(1, 200))
def test_levels_nest_and_each_adds_the_midway_planes(n, k):
    lad = Ladder.plan(-1.0, 3.0, n, k)
    assert lad.n == n
    assert lad.count(lad.top) <= max(k, 1) or lad.top == 0 and n <= k
    assert lad.top == 0 or lad.count(lad.top - 1) > k     # the finest level within k
    assert np.array_equal(lad.indices(0), np.arange(n))
    for p in range(lad.top, 0, -1):
        cur, new, nxt = lad.indices(p), lad.added(p - 1), lad.indices(p - 1)
        assert len(cur) == lad.count(p)
        assert not set(cur) & set(new)
        assert np.array_equal(np.sort(np.concatenate([cur, new])), nxt)
        if len(new) > 1:                       # evenly spaced: one slicing call
            assert len(set(np.diff(new))) == 1
        # every new plane between two current ones is exactly midway
        inner = new[(new > cur[0]) & (new < cur[-1])]
        pos = np.searchsorted(cur, inner)
        assert np.array_equal(2 * inner, cur[pos - 1] + cur[pos])


def test_level_zero_is_the_uniform_regions_of_slicer_render():
    lad = Ladder.plan(0.25, 7.5, 137, 9)
    a = lad.regions(0)
    b = ZRegions.uniform_regions(0.25, 7.5, 137)
    assert np.array_equal(a.bounds, b.bounds) and a.uniform


@settings(max_examples=100, deadline=None)
@given(n=st.integers(2, 3000), k=st.integers(1, 100))
def test_regions_are_centred_on_the_planes(n, k):
    lad = Ladder.plan(-2.0, 5.0, n, k)
    for p in range(lad.top + 1):
        r = lad.regions(p)
        np.testing.assert_allclose(r.planes, lad.depths(lad.indices(p)), rtol=0, atol=1e-13)
        if p < lad.top and len(lad.added(p)):
            r = lad.added_regions(p)
            np.testing.assert_allclose(r.planes, lad.depths(lad.added(p)), rtol=0, atol=1e-13)


def test_regions_through_an_uneven_last_gap():
    planes = np.array([0.0, 1.0, 2.0, 3.0, 3.1])
    r = regions_through(planes)
    np.testing.assert_allclose(r.planes, planes, atol=1e-15)
    assert np.all(np.diff(r.bounds) > 0)


def test_regions_through_refuses_impossible_gaps():
    with pytest.raises(ValueError):
        regions_through([0.0, 1.0, 1.01, 5.0, 5.01, 9.0])
