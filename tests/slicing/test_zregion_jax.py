"""The slicing backends give identical stacks, and the z-region kernel's
building blocks (orientation table, SWAR pair codes, draw plan) are exact.

``backend="jax"`` (one jitted pipeline) must reproduce ``backend="numpy"`` bit
for bit (same arithmetic, same order); both are checked against brute force,
whose pair-by-pair kernel shares none of the z-region kernel's shortcuts.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _meshes import box_mesh, delaunay_mesh, random_direction, up_for
from slicer import SlicingError, View, ZRegions, slice_mesh
from slicer.model.mesh import LOCAL_EDGES
from slicer.slicing import (CASE_COUNT, CASE_ORIENTATION, CASE_TRIANGLES, kernel_mesh,
                            slice_projected)
from slicer.slicing.zregion import tet_planes
from slicer.planes.spacing import depth_range

SETTINGS = settings(max_examples=10, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
ARRAYS = ("vertices", "scalars", "edge_ids", "weights", "triangles", "vertex_offsets",
          "triangle_offsets", "plane_depths", "plane_spacing", "plane_ids")


@pytest.fixture(autouse=True, scope="module")
def shared_shapes():
    """Pad every small test mesh and stack to the same sizes, so that the device
    kernels compile once for the module instead of once per drawn mesh."""
    from slicer.slicing import zregion_jax
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(zregion_jax, "MIN_CAPACITY", 2**15)
        yield


def assert_identical(a, b):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.stats == b.stats and a.field == b.field


def canonical_triangles(stack, mesh):
    """Per plane, sorted triangles keyed by their corners' (edge or welded vertex)."""
    e = mesh.edges[stack.edge_ids]
    w = stack.weights
    key = np.where(w == 1, -1 - e[:, 1], np.where(w == 0, -1 - e[:, 0], stack.edge_ids))
    tk = np.sort(key[stack.triangles], axis=1)
    rows = np.column_stack([stack.triangle_planes(), tk])
    return rows[np.lexsort(rows.T[::-1])]


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 300), pts=st.integers(8, 70),
       clip=st.booleans())
def test_jax_equals_numpy_bit_for_bit(seed, n, pts, clip):
    rng = np.random.default_rng(seed)
    mesh = delaunay_mesh(pts, seed=seed)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    kw = {}
    if clip:
        z0, z1 = depth_range(mesh, view)
        kw["clip"] = tuple(np.sort(rng.uniform(z0, z1, 2)))
    a = slice_mesh(mesh, view, n, **kw)
    b = slice_mesh(mesh, view, n, backend="jax", **kw)
    assert_identical(a, b)
    c = slice_mesh(mesh, view, n, method="brute", **kw)
    np.testing.assert_array_equal(canonical_triangles(a, mesh), canonical_triangles(c, mesh))
    assert a.stats.cut_pairs == c.stats.cut_pairs


def test_jax_equals_numpy_on_the_default_mesh(default_mesh):
    for az, el, n in ((0, 0, 32), (33, 12, 130), (70, -20, 300)):
        view = View.default(default_mesh, azimuth=az, elevation=el)
        assert_identical(slice_mesh(default_mesh, view, n),
                         slice_mesh(default_mesh, view, n, backend="jax"))


def test_jax_equals_numpy_with_welds_chunks_and_clip():
    """Planes through vertices run the NumPy general path, the rest the device."""
    n = (4, 3, 4)
    mesh = box_mesh(n, hi=tuple(float(k) for k in n))
    view = View.create((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), focal_point=(0.0, 0.0, 0.0))
    for regions in (ZRegions.uniform_regions(0.0, 4.0, 8), ZRegions.uniform_regions(0.0, 4.0, 5),
                    ZRegions.from_bounds(np.concatenate([[0.0], np.arange(4) + 0.5, [4.0]])),
                    ZRegions.from_bounds(np.concatenate([[0.0], np.arange(4) + 0.5,
                                                         [3.7, 3.9, 4.0]]))):
        for kw in ({}, {"max_pairs": 40}, {"clip": (1.0, 3.0)}):
            assert_identical(slice_mesh(mesh, view, regions, **kw),
                             slice_mesh(mesh, view, regions, backend="jax", **kw))


def test_jax_equals_numpy_with_non_uniform_regions_and_area_orientation(default_mesh):
    """Searched (not arithmetic) regions; triangles oriented by their area's sign
    (``tet_sign=None``); int32 connectivity."""
    view = View.default(default_mesh, azimuth=25, elevation=35)
    z0, z1 = depth_range(default_mesh, view)
    regions = ZRegions.from_bounds(z0 + (z1 - z0) * np.linspace(0, 1, 60) ** 1.5)
    vs = view.project(default_mesh.points)
    km = kernel_mesh(default_mesh, np.int32)
    args = (vs, default_mesh.fields["scalar"], km.tets, km.tet_edges, (km.ea, km.eb), regions)
    assert_identical(slice_projected(*args, field="scalar"),
                     slice_projected(*args, field="scalar", backend="jax"))


def test_many_planes_use_the_generic_code_path():
    mesh = delaunay_mesh(12, seed=4)
    view = View.default(mesh, azimuth=20)
    a = slice_mesh(mesh, view, 40_000, max_pairs=50_000)      # > 32767 planes, chunked
    b = slice_mesh(mesh, view, 40_000, max_pairs=50_000, backend="jax")
    assert_identical(a, b)
    c = slice_mesh(mesh, view, 40_000, method="brute", max_pairs=10_000_000)
    np.testing.assert_array_equal(canonical_triangles(a, mesh), canonical_triangles(c, mesh))


def test_capacity_rounds_up_to_powers_of_two():
    from slicer.slicing.zregion_jax import MIN_CAPACITY, capacity
    assert capacity(0) == capacity(MIN_CAPACITY) == MIN_CAPACITY
    assert capacity(MIN_CAPACITY + 1) == 2 * MIN_CAPACITY
    assert all(capacity(n) >= n and capacity(n) < 2 * max(n, MIN_CAPACITY)
               for n in (1, 5000, 2**20 + 1))


def test_unknown_backend_raises(default_mesh):
    with pytest.raises(SlicingError):
        slice_mesh(default_mesh, View.default(default_mesh), 4, backend="cuda")


# --------------------------------------------------------- building blocks
def test_orientation_table_holds_for_random_positive_tets():
    """The sign of every case triangle's area, for positive tets, is the table's."""
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(3000):
        v = rng.normal(size=(4, 3))
        det = np.linalg.det(v[1:] - v[0])
        if abs(det) < 1e-3:
            continue
        if det < 0:
            v[[2, 3]] = v[[3, 2]]
        p = rng.normal() * 0.5
        code = int(sum(1 << i for i in range(4) if v[i, 2] >= p))
        for i in range(CASE_COUNT[code]):
            x = []
            for j in CASE_TRIANGLES[code, i]:
                a, b = LOCAL_EDGES[j]
                w = (p - v[a, 2]) / (v[b, 2] - v[a, 2])
                x.append(v[a, :2] + w * (v[b, :2] - v[a, :2]))
            d1, d2 = x[1] - x[0], x[2] - x[0]
            area = d1[0] * d2[1] - d1[1] * d2[0]
            assert np.sign(area) == CASE_ORIENTATION[code, i]
            seen.add((code, i))
    assert len(seen) == int(CASE_COUNT.sum())


@pytest.mark.parametrize("nk", [5, 126, 127, 32766, 32767, 40000])
def test_pair_codes_equal_a_direct_comparison(nk):
    """The SWAR above-codes (7- and 15-bit lanes) and the generic path agree
    with ``rank[v] > k`` bit by bit, at the lane-width boundaries."""
    rng = np.random.default_rng(nk)
    rank = rng.integers(0, nk + 1, 500)
    region = np.maximum(rank - rng.integers(0, 2, 500), 0)
    tets = rng.integers(0, 500, (300, 4))
    first, end, span, r0, r1, above = tet_planes(rank, region, tets, nk)
    r = rank[tets]
    np.testing.assert_array_equal(first, r.min(axis=1))
    np.testing.assert_array_equal(end, r.max(axis=1))
    pt = rng.integers(0, 300, 2000)
    pk = rng.integers(0, nk, 2000)
    expect = ((r[pt] > pk[:, None]) * np.array([1, 2, 4, 8])).sum(axis=1)
    np.testing.assert_array_equal(above(pt, pk), expect)


def test_triangles_are_counter_clockwise_without_an_area_test(default_mesh):
    """Case-table orientation (tet_sign) equals the area-sign orientation."""
    view = View.default(default_mesh, azimuth=25, elevation=35)
    a = slice_mesh(default_mesh, view, 48)
    vs = view.project(default_mesh.points)
    km = kernel_mesh(default_mesh)
    assert km.positive  # so slice_mesh orients a from the case table
    regions = ZRegions.uniform_regions(*depth_range(default_mesh, view), 48)
    b = slice_projected(vs, default_mesh.fields["scalar"], km.tets, km.tet_edges,
                        (km.ea, km.eb), regions, field="scalar")  # tet_sign=None: by area
    np.testing.assert_array_equal(a.triangles, b.triangles)
    xy = a.vertices[:, :2][a.triangles]
    d1, d2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    assert np.all(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] > 0)
