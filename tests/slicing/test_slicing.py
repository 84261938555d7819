"""Slicing: exact areas, interpolation, welding, z-region == brute force."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slicer import SlicingError, View, ZRegions, slice_mesh
from slicer.model.mesh import LOCAL_EDGES
from slicer.planes.spacing import depth_range

from _checks import canonical, check_manifold
from _meshes import (BOX_EDGES, box_corners, box_mesh, convex_section_area, delaunay_mesh,
                     random_direction, single_tet, up_for)

SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def world_positions(stack, view):
    """World coordinates of slice vertices, from view-space x, y, depth."""
    return stack.vertices @ view.basis + view.focal_point


# ------------------------------------------------------------------ areas
@pytest.mark.parametrize("n", [1, 7, 32])
def test_box_axis_aligned_area_is_exact(n):
    mesh = box_mesh((3, 4, 2), hi=(2.0, 1.5, 1.0))
    view = View.default(mesh)
    stack = slice_mesh(mesh, view, n)
    np.testing.assert_allclose(stack.plane_areas(), 3.0, rtol=1e-12)
    np.testing.assert_allclose(stack.volume_estimate, mesh.volume, rtol=1e-12)
    check_manifold(stack)


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 40))
def test_box_tilted_area_matches_independent_section(seed, n):
    rng = np.random.default_rng(seed)
    lo, hi = (0.0, 0.0, 0.0), (1.3, 0.7, 1.0)
    mesh = box_mesh((3, 2, 3), lo=lo, hi=hi, jitter=0.3, seed=seed)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    stack = slice_mesh(mesh, view, n)
    corners = box_corners(lo, hi)
    for i, p in enumerate(stack.plane_depths):
        exact = convex_section_area(corners, BOX_EDGES, view.direction, p, view.focal_point)
        assert stack.plane_areas()[i] == pytest.approx(exact, rel=1e-9, abs=1e-12)
    check_manifold(stack)


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 12))
def test_single_random_tet_area(seed, n):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, (4, 3))
    mesh = single_tet(pts)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    stack = slice_mesh(mesh, view, n)
    for i, p in enumerate(stack.plane_depths):
        exact = convex_section_area(mesh.points, LOCAL_EDGES, view.direction, p,
                                    view.focal_point)
        assert stack.plane_areas()[i] == pytest.approx(exact, rel=1e-9, abs=1e-13)


def test_volume_converges_with_plane_count():
    mesh = delaunay_mesh(60, seed=3)
    rng = np.random.default_rng(1)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    errors = [abs(slice_mesh(mesh, view, n).volume_estimate - mesh.volume) / mesh.volume
              for n in (8, 32, 128, 512)]
    assert errors[-1] < 1e-4
    assert all(b < a for a, b in zip(errors, errors[1:]))


# ----------------------------------------------------------- interpolation
@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 30))
def test_linear_field_is_exact_and_vertices_lie_on_their_edges(seed, n):
    rng = np.random.default_rng(seed)
    a, c = rng.normal(size=3), rng.normal()
    mesh = delaunay_mesh(30, seed=seed, field=lambda p: p @ a + c)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    stack = slice_mesh(mesh, view, n)
    if stack.n_vertices == 0:
        return
    world = world_positions(stack, view)
    np.testing.assert_allclose(stack.scalars, world @ a + c, atol=1e-10)
    e = mesh.edges[stack.edge_ids]
    w = stack.weights
    assert np.all((w >= 0) & (w <= 1))
    on_edge = (1 - w)[:, None] * mesh.points[e[:, 0]] + w[:, None] * mesh.points[e[:, 1]]
    np.testing.assert_allclose(world, on_edge, atol=1e-10)
    # vertex depth is its plane's depth
    plane_of_vertex = np.repeat(np.arange(stack.n_planes), np.diff(stack.vertex_offsets))
    np.testing.assert_allclose(stack.vertices[:, 2], stack.plane_depths[plane_of_vertex])
    # re-interpolation of the field through (edge, weight) gives the same scalars
    np.testing.assert_allclose(stack.interpolate(mesh, "s"), stack.scalars, atol=1e-12)


def test_triangles_lie_inside_the_mesh():
    """Every triangle centroid lies inside some tet (barycentric test, brute force)."""
    mesh = delaunay_mesh(25, seed=5)
    view = View.default(mesh, azimuth=30, elevation=20)
    stack = slice_mesh(mesh, view, 9)
    world = world_positions(stack, view)
    cent = world[stack.triangles].mean(axis=1)
    p = mesh.points[mesh.tets]
    T = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]], axis=2)
    Tinv = np.linalg.inv(T)
    lam = np.einsum("mij,cmj->cmi", Tinv, cent[:, None, :] - p[None, :, 0])
    inside = (lam >= -1e-9).all(axis=2) & (lam.sum(axis=2) <= 1 + 1e-9)
    assert inside.any(axis=1).all()


# ----------------------------------------------------- z-region == brute
@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 60), pts=st.integers(8, 60))
def test_zregion_equals_brute_force(seed, n, pts):
    rng = np.random.default_rng(seed)
    mesh = delaunay_mesh(pts, seed=seed)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    a = slice_mesh(mesh, view, n, method="zregion")
    b = slice_mesh(mesh, view, n, method="brute")
    assert a.n_triangles == b.n_triangles and a.n_vertices == b.n_vertices
    assert canonical(a, mesh) == canonical(b, mesh)
    np.testing.assert_array_equal(a.triangle_offsets, b.triangle_offsets)
    assert a.stats.cut_pairs == b.stats.cut_pairs
    assert a.stats.missed_tets == b.stats.missed_tets
    assert a.stats.cut_planes_per_tet == b.stats.cut_planes_per_tet
    # z-region examines exactly the spanned regions; brute force all planes
    assert a.stats.examined_pairs == round(a.stats.avg_slices_per_tet * mesh.n_tets)
    assert b.stats.examined_pairs == n * mesh.n_tets


def test_stats_against_brute_force_counts():
    mesh = delaunay_mesh(50, seed=11)
    view = View.default(mesh, azimuth=40)
    regions = ZRegions.uniform_regions(*depth_range(mesh, view), 17)
    stack = slice_mesh(mesh, view, regions)
    z = view.depth(mesh.points)[mesh.tets]
    zmin, zmax = z.min(axis=1), z.max(axis=1)
    ds = (regions.z_max - regions.z_min) / 17
    r = lambda x: np.minimum(np.floor((x - regions.z_min) / ds), 16)
    assert stack.stats.avg_slices_per_tet == pytest.approx(np.mean(r(zmax) - r(zmin) + 1))
    p = regions.planes
    cuts = ((zmin[:, None] < p[None]) & (zmax[:, None] > p[None])).sum(axis=1)
    assert stack.stats.cut_planes_per_tet == pytest.approx(cuts.mean())
    assert stack.stats.missed_tets == int((cuts == 0).sum())


def test_chunking_gives_identical_stacks():
    mesh = delaunay_mesh(60, seed=2)
    view = View.default(mesh, elevation=35)
    a = slice_mesh(mesh, view, 40)
    b = slice_mesh(mesh, view, 40, max_pairs=7)
    for name in ("vertices", "scalars", "edge_ids", "weights", "triangles",
                 "vertex_offsets", "triangle_offsets"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.stats == b.stats


# ------------------------------------------------------ degenerate planes
def exact_grid_setup(n=(4, 4, 4)):
    """A grid whose vertex depths are integers and planes sit exactly on them."""
    mesh = box_mesh(n, hi=tuple(float(k) for k in n))
    view = View.create((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), focal_point=(0.0, 0.0, 0.0))
    bounds = np.concatenate([[0.0], np.arange(n[2]) + 0.5, [float(n[2])]])
    return mesh, view, ZRegions.from_bounds(bounds)


def test_planes_through_vertices_and_along_edges():
    mesh, view, regions = exact_grid_setup()
    # planes 1..3 pass exactly through grid vertices, edges and faces
    assert set(regions.planes[1:-1]) == {1.0, 2.0, 3.0}
    for method in ("zregion", "brute"):
        stack = slice_mesh(mesh, view, regions, method=method)
        np.testing.assert_allclose(stack.plane_areas(), 16.0, rtol=1e-12)
        check_manifold(stack)
        on_plane = (stack.weights == 0) | (stack.weights == 1)
        assert on_plane.sum() == 3 * 25  # the 5x5 grid vertices of 3 planes
    # a plane through the top face: the closed-below convention keeps its area
    top = ZRegions.from_bounds([0.0, 8.0])  # single plane at depth 4 = zmax
    s = slice_mesh(mesh, view, top)
    assert s.plane_areas()[0] == pytest.approx(16.0)
    check_manifold(s)


@pytest.mark.parametrize("method", ["zregion", "brute", "yagel"])
def test_plane_through_one_vertex_of_a_tet(method):
    mesh = single_tet()
    up = View.create((0.0, 0.0, 1.0), (0.0, 1.0, 0.0))     # depth = z
    down = View.create((0.0, 0.0, -1.0), (0.0, 1.0, 0.0))  # depth = -z
    # vertices with depth >= p count as above: a face at the tet's max depth is
    # cut (area 1/2), one at its min depth is not, a lone apex gives nothing
    for view, p, area in ((up, 0.0, 0.0), (down, 0.0, 0.5), (up, 1.0, 0.0),
                          (down, -1.0, 0.0), (up, 0.5, 0.125), (down, -0.5, 0.125)):
        stack = slice_mesh(mesh, view, ZRegions.from_bounds([p - 0.25, p + 0.25]),
                           method=method)
        assert stack.plane_areas()[0] == pytest.approx(area)
        assert stack.n_triangles == (1 if area else 0)


def test_clip_keeps_planes_in_range():
    mesh = box_mesh((2, 2, 4))
    view = View.default(mesh)
    full = slice_mesh(mesh, view, 20)
    near, far = full.plane_depths[5], full.plane_depths[11]
    clipped = slice_mesh(mesh, view, 20, clip=(near, far))
    assert clipped.n_planes == 7
    np.testing.assert_array_equal(clipped.plane_ids, np.arange(5, 12))
    np.testing.assert_allclose(clipped.plane_areas(), full.plane_areas()[5:12])
    empty = slice_mesh(mesh, view, 20, clip=(10.0, 11.0))
    assert empty.n_planes == 0 and empty.n_triangles == 0


def test_bad_parameters_raise():
    mesh = box_mesh((1, 1, 1))
    view = View.default(mesh)
    for bad in (0, -3, 2.5, "many"):
        with pytest.raises(SlicingError):
            slice_mesh(mesh, view, bad)
    with pytest.raises(SlicingError):
        slice_mesh(mesh, view, 4, method="magic")
    with pytest.raises(SlicingError):
        slice_mesh(mesh, view, 4, clip=(1.0, 0.0))


def test_stack_round_trips_through_npz(tmp_path):
    mesh = delaunay_mesh(20, seed=1)
    stack = slice_mesh(mesh, View.default(mesh), 6)
    path = tmp_path / "s.npz"
    stack.save(path)
    back = type(stack).load(path)
    np.testing.assert_array_equal(back.triangles, stack.triangles)
    np.testing.assert_array_equal(back.vertices, stack.vertices)
    assert back.stats == stack.stats and back.field == stack.field


def test_default_mesh_nyquist_slices_cover_every_tet(default_mesh):
    view = View.default(default_mesh)
    stack = slice_mesh(default_mesh, view, "nyquist")
    assert stack.stats.missed_tets == 0
    assert stack.volume_estimate == pytest.approx(default_mesh.volume, rel=1e-3)


@pytest.mark.parametrize("max_pairs", [1, 50, 10_000])
def test_chunked_welded_planes_equal_one_chunk(max_pairs):
    """Chunks with and without vertices on their planes, in any mix, give the
    one-chunk stack exactly (counts included)."""
    mesh, view, _ = exact_grid_setup()
    bounds = np.concatenate([[0.0], np.arange(4) + 0.5, [3.7, 3.9, 4.0]])
    regions = ZRegions.from_bounds(bounds)
    a = slice_mesh(mesh, view, regions)
    b = slice_mesh(mesh, view, regions, max_pairs=max_pairs)
    for name in ("vertices", "scalars", "edge_ids", "weights", "triangles",
                 "vertex_offsets", "triangle_offsets"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.stats == b.stats
    check_manifold(b)


def test_kernel_mesh_is_the_meshs_connectivity_cached_per_index_type(default_mesh):
    """``kernel_mesh`` (the kernels' connectivity): the mesh's tets, flat tet edges and
    edge ends, made once per mesh and index type."""
    from slicer.model.mesh import signed_volumes
    from slicer.slicing import kernel_mesh
    a = kernel_mesh(default_mesh)
    assert kernel_mesh(default_mesh) is a
    b = kernel_mesh(default_mesh, np.int32)
    assert b is not a and kernel_mesh(default_mesh, np.int32) is b
    assert a.tets.dtype == np.int64 and b.tets.dtype == b.ea.dtype == np.int32
    for km in (a, b):
        np.testing.assert_array_equal(km.tets, default_mesh.tets)
        np.testing.assert_array_equal(km.tet_edges, np.asarray(default_mesh.tet_edges).ravel())
        np.testing.assert_array_equal(np.c_[km.ea, km.eb], default_mesh.edges)
        np.testing.assert_array_equal(km.tets_t, default_mesh.tets.T)
        assert km.tets_t.flags.c_contiguous and km.tets_t.dtype == km.tets.dtype
        assert km.nbytes == km.ea.nbytes + km.eb.nbytes + km.tets_t.nbytes
    assert a.positive == b.positive == bool(
        np.all(signed_volumes(default_mesh.points, default_mesh.tets) > 0))
