"""Progressive refinement reuses the coarse slices and keeps the slabs tiling depth."""

import numpy as np
import pytest

from _meshes import box_mesh
from slicer import View, ZRegions, slice_mesh
from slicer.planes.progressive import merge_stacks, progressive_stacks, refine, voronoi_spacing
from slicer.planes.spacing import make_regions


def test_doubling_region_counts_shares_no_plane(default_mesh):
    view = View.default(default_mesh)
    a = make_regions(default_mesh, view, regions=16).planes
    b = make_regions(default_mesh, view, regions=32).planes
    assert not np.intersect1d(a, b).size  # why refine() adds midpoints instead


def test_refine_reuses_old_slices_and_adds_midpoints(default_mesh):
    view = View.default(default_mesh, azimuth=20)
    regions = make_regions(default_mesh, view, regions=8)
    coarse = slice_mesh(default_mesh, view, regions)
    fine = refine(default_mesh, view, coarse, regions.z_min, regions.z_max)
    assert fine.n_planes == 15
    np.testing.assert_array_equal(fine.plane_depths[::2], coarse.plane_depths)
    mids = 0.5 * (coarse.plane_depths[1:] + coarse.plane_depths[:-1])
    np.testing.assert_allclose(fine.plane_depths[1::2], mids, rtol=0, atol=1e-12)
    for i in range(coarse.n_planes):  # the old planes' slices, unchanged
        a, b = coarse.plane(i), fine.plane(2 * i)
        np.testing.assert_array_equal(a.triangles, b.triangles)
        np.testing.assert_array_equal(a.vertices, b.vertices)
    direct = slice_mesh(default_mesh, view, ZRegions.from_bounds(coarse.plane_depths))
    np.testing.assert_allclose(fine.plane_areas()[1::2], direct.plane_areas(), rtol=1e-12)
    assert fine.plane_spacing.sum() == pytest.approx(regions.z_max - regions.z_min, rel=1e-12)


def test_progressive_volume_of_a_box_is_exact_at_every_level():
    mesh = box_mesh((2, 2, 3), hi=(1.0, 2.0, 1.5))
    view = View.default(mesh, azimuth=0)
    levels = list(progressive_stacks(mesh, view, start=4, max_planes=40))
    assert [s.n_planes for s in levels] == [4, 7, 13, 25]
    for s in levels:
        assert s.volume_estimate == pytest.approx(mesh.volume, rel=1e-12)


def test_voronoi_spacing_and_merge_errors(default_mesh):
    np.testing.assert_allclose(voronoi_spacing([1.0, 2.0, 4.0], 0.0, 5.0), [1.5, 1.5, 2.0])
    view = View.default(default_mesh)
    s = slice_mesh(default_mesh, view, 4)
    with pytest.raises(ValueError):
        merge_stacks(s, s, 0.0, 1.0)
