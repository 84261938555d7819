"""Z-regions and spacing: the issue's conventions, Nyquist counts."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slicer import SlicingError, View, ZRegionIndex, ZRegions, make_regions, nyquist_count
from slicer.planes.spacing import depth_range, nyquist_spacing

from _meshes import box_mesh, delaunay_mesh


@settings(max_examples=50, deadline=None)
@given(z0=st.floats(-100, 100), ext=st.floats(1e-3, 100), n=st.integers(1, 5000),
       u=st.lists(st.floats(0, 1), min_size=1, max_size=50))
def test_uniform_region_lookup_follows_the_convention(z0, ext, n, u):
    r = ZRegions.uniform_regions(z0, z0 + ext, n)
    z = z0 + ext * np.array(u)
    ds = ((z0 + ext) - z0) / n   # the regions' own extent, z_max - z_min, as stored
    expect = np.minimum(np.floor((z - z0) / ds), n - 1)
    np.testing.assert_array_equal(r.region_of(z), expect)
    # planes sit at region centres; each is inside its region
    p = r.planes
    assert np.all((p > r.bounds[:-1]) & (p < r.bounds[1:]))
    # widths are differences of bounds: exact to a few ulps of the depths
    np.testing.assert_allclose(r.spacing, ds, rtol=0, atol=4 * np.spacing(abs(z0) + ext))


def test_nonuniform_regions_and_lookup():
    r = ZRegions.from_bounds([0.0, 0.1, 0.5, 2.0])
    np.testing.assert_array_equal(r.region_of([0.0, 0.05, 0.1, 0.49, 1.9, 2.0, 9.0, -1]),
                                  [0, 0, 1, 1, 2, 2, 2, 0])
    np.testing.assert_allclose(r.planes, [0.05, 0.3, 1.25])
    np.testing.assert_allclose(r.spacing, [0.1, 0.4, 1.5])
    with pytest.raises(SlicingError):
        ZRegions.from_bounds([0.0, 0.0, 1.0])
    with pytest.raises(SlicingError):
        ZRegions.from_bounds([1.0])


def test_index_buckets_every_tet_by_its_first_region():
    mesh = delaunay_mesh(50, seed=7)
    view = View.default(mesh, azimuth=30)
    regions = make_regions(mesh, view, regions=13)
    z = view.depth(mesh.points)[mesh.tets]
    idx = ZRegionIndex.build(z, regions)
    for k in range(13):
        members = idx.order[idx.bucket_offsets[k]:idx.bucket_offsets[k + 1]]
        assert np.all(idx.r0[members] == k)
    assert sorted(idx.order) == list(range(mesh.n_tets))
    assert np.all(idx.r0 <= idx.r1)
    assert idx.avg_slices_per_tet == pytest.approx(np.mean(idx.r1 - idx.r0 + 1))


def test_nyquist_spacing_is_strictly_below_e_min():
    mesh = box_mesh((4, 4, 5), hi=(1.0, 1.0, 1.0))  # e_min = 0.2 along z, extent 1
    view = View.default(mesh)
    assert mesh.e_min == pytest.approx(0.2)
    assert nyquist_count(mesh, view) == 6   # 1 / 0.2 = 5 exactly -> 6 planes
    assert nyquist_spacing(mesh, view) < mesh.e_min
    for az in (0, 17, 45, 90):
        v = View.default(mesh, azimuth=az)
        z0, z1 = depth_range(mesh, v)
        k = nyquist_count(mesh, v)
        assert (z1 - z0) / k < mesh.e_min <= (z1 - z0) / (k - 1)


def test_make_regions_choices():
    mesh = box_mesh((2, 2, 2))
    view = View.default(mesh)
    assert make_regions(mesh, view).num_regions == 32
    assert make_regions(mesh, view, regions=5).num_regions == 5
    assert make_regions(mesh, view, regions="nyquist").num_regions == nyquist_count(mesh,
                                                                                      view)
    assert make_regions(mesh, view, spacing=0.3).num_regions == 4  # ceil(1 / 0.3)
    assert make_regions(mesh, view, spacing=0.25).num_regions == 4
    with pytest.raises(SlicingError):
        make_regions(mesh, view, regions=4, spacing=0.1)
    for bad in (dict(spacing=0), dict(spacing=-1), dict(regions=0), dict(regions="x")):
        with pytest.raises(SlicingError):
            make_regions(mesh, view, **bad)
    # a spacing larger than the mesh gives one plane
    assert make_regions(mesh, view, spacing=100.0).num_regions == 1
