"""Slabs of a frame (slicer.distributed.slabs): the z-region counts per plane are
a brute-force count, and the split is contiguous, complete and balanced."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import slicer
from slicer.distributed.slabs import check_slabs, plane_costs, split_slabs
from slicer.errors import RenderError


def test_plane_costs_count_the_tets_each_plane_may_cut(default_mesh):
    _, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts(default_mesh, regions=17)
    region = regions.region_of(view.depth(mesh.points))[mesh.tets]
    lo, hi = region.min(axis=1), region.max(axis=1)
    brute = np.array([np.count_nonzero((lo <= k) & (k <= hi)) for k in range(17)])
    np.testing.assert_array_equal(plane_costs(mesh, view, regions, 0, 17), brute)
    np.testing.assert_array_equal(plane_costs(mesh, view, regions, 5, 12), brute[5:12])
    assert plane_costs(mesh, view, regions, 3, 3).size == 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 1000), min_size=1, max_size=60), st.integers(1, 12),
       st.integers(0, 5))
def test_split_is_contiguous_complete_and_balanced(costs, n, k0):
    slabs = split_slabs(costs, n, k0)
    assert len(slabs) == min(n, len(costs))
    assert check_slabs(slabs, k0, k0 + len(costs)) == slabs
    c = np.asarray(costs) + 1
    sums = [int(c[a - k0:b - k0].sum()) for a, b in slabs]
    # each slab within one plane's cost of its fair share (or a single plane)
    fair = c.sum() / len(slabs)
    assert max(sums) <= fair + c.max() + 1e-9 or len(slabs) == len(costs)


def test_split_of_no_planes_and_bad_slabs():
    assert split_slabs([], 4) == []
    for bad in ([(0, 3), (4, 8)], [(0, 8), (8, 8)], [(1, 8)], []):
        with pytest.raises(RenderError, match="contiguous"):
            check_slabs(bad, 0, 8)
