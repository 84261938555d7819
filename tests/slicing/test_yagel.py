"""Yagel et al.'s sweep: the same slice stacks as z-regions and brute force,
exact counts, and bounded drift of the incremental intersection points."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slicer import SlicingError, View, ZRegions, slice_mesh
from slicer.cli import main
from slicer.constants import PLANE_SNAP_RTOL

from _tolerances import YAGEL_DRIFT_ULPS_PER_PLANE
from slicer.slicing import slice_projected, snap_depths
from slicer.slicing.yagel import CUT_COUNT, CUT_ORIENTED, CUT_TRIANGLES, slice_mesh_yagel
from slicer.planes.spacing import depth_range

from _meshes import box_mesh, delaunay_mesh, random_direction, up_for

SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
EPS = np.finfo(np.float64).eps


def canonical(stack, mesh, view, regions):
    """Combinatorial identity of every vertex and triangle, plus vertex values.

    A slice vertex is keyed by (plane, mesh edge) for a crossing, or by
    (plane, -1 - mesh vertex) when the crossing lands exactly on the edge's
    upper vertex (welded: then several edges give the same vertex). The key
    is computed from the mesh alone, so it does not depend on the rounding
    of positions or weights. Returns sorted vertex keys, the vertex values in
    that order, and the sorted triangle keys.
    """
    z = snap_depths(view.depth(mesh.points), regions.planes,
                    PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
    e = mesh.edges[stack.edge_ids]
    vplane = np.repeat(np.arange(stack.n_planes), np.diff(stack.vertex_offsets))
    p = stack.plane_depths[vplane]
    za, zb = z[e[:, 0]], z[e[:, 1]]
    top = np.where(za >= zb, e[:, 0], e[:, 1])
    key = np.where(np.maximum(za, zb) == p, -1 - top, stack.edge_ids)
    order = np.lexsort((key, vplane))
    vkeys = np.stack([vplane, key], axis=1)[order]
    values = np.column_stack([stack.vertices, stack.scalars, stack.weights])[order]
    tk = np.column_stack([stack.triangle_planes(), np.sort(key[stack.triangles], axis=1)])
    tk = tk[np.lexsort(tk.T[::-1])]
    return vkeys, values, tk


def assert_same_stack(a, b, mesh, view, regions, atol=1e-9):
    """Same planes, same triangles (as sets of vertex keys), same values."""
    np.testing.assert_array_equal(a.plane_depths, b.plane_depths)
    np.testing.assert_array_equal(a.triangle_offsets, b.triangle_offsets)
    np.testing.assert_array_equal(a.vertex_offsets, b.vertex_offsets)
    ka, va, ta = canonical(a, mesh, view, regions)
    kb, vb, tb = canonical(b, mesh, view, regions)
    np.testing.assert_array_equal(ka, kb)
    np.testing.assert_array_equal(ta, tb)
    np.testing.assert_allclose(va, vb, rtol=0, atol=atol)
    # both orient every triangle counter-clockwise
    for s in (a, b):
        xy = s.vertices[:, :2][s.triangles]
        d1, d2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
        area = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        assert np.all(area >= 0)


def regions_for(mesh, view, n):
    return ZRegions.uniform_regions(*depth_range(mesh, view), n)


# ----------------------------------------------------------- the table
def test_cut_table_covers_the_cut_cases():
    """Index ``2 * mask + above0``: each 3- or 4-edge active mask of a tet has
    one or two triangles on exactly its active edges; other masks none."""
    for index in range(128):
        mask = index >> 1
        edges = {j for j in range(6) if mask >> j & 1}
        n = CUT_COUNT[index]
        if n:
            assert len(edges) in (3, 4) and n == len(edges) - 2
            for table in (CUT_TRIANGLES, CUT_ORIENTED[0], CUT_ORIENTED[1]):
                tris = table[2 * index:2 * index + n]
                assert set(tris.ravel()) == edges
    # 14 cut cases: 8 with a lone vertex (3 edges), 6 two-two splits (4 edges)
    assert np.count_nonzero(CUT_COUNT == 1) == 8
    assert np.count_nonzero(CUT_COUNT == 2) == 6
    # the two orientations are mirror images
    assert np.array_equal(np.sort(CUT_ORIENTED[0], axis=1), np.sort(CUT_ORIENTED[1], axis=1))
    assert not np.array_equal(CUT_ORIENTED[0], CUT_ORIENTED[1])


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 40))
def test_orientation_from_the_table_equals_orientation_by_area(seed, n):
    """Triangles oriented from the case table and the tets' sign (exact) are
    the ones orienting by the sign of their area gives."""
    rng = np.random.default_rng(seed)
    mesh = delaunay_mesh(40, seed=seed)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    regions = regions_for(mesh, view, n)
    vs = view.project(mesh.points)
    sign = int(np.sign(np.linalg.det(view.basis)))
    args = (vs, mesh.field("s"), mesh.tets, mesh.tet_edges, mesh.edges, regions)
    exact = slice_projected(*args, method="yagel", tet_sign=sign)
    by_area = slice_projected(*args, method="yagel", tet_sign=None)
    np.testing.assert_array_equal(exact.triangles, by_area.triangles)
    np.testing.assert_array_equal(exact.vertices, by_area.vertices)


# ------------------------------------------------ same stacks, 3 methods
@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 60), pts=st.integers(8, 60))
def test_yagel_equals_zregion_and_brute_force(seed, n, pts):
    rng = np.random.default_rng(seed)
    mesh = delaunay_mesh(pts, seed=seed)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    regions = regions_for(mesh, view, n)
    y = slice_mesh(mesh, view, regions, method="yagel")
    for method in ("zregion", "brute"):
        other = slice_mesh(mesh, view, regions, method=method)
        assert_same_stack(y, other, mesh, view, regions)
        assert y.stats.cut_pairs == other.stats.cut_pairs
        assert y.stats.cut_planes_per_tet == other.stats.cut_planes_per_tet
        assert y.stats.missed_tets == other.stats.missed_tets
        assert y.stats.avg_slices_per_tet == other.stats.avg_slices_per_tet


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 30))
def test_yagel_equals_zregion_on_non_uniform_regions(seed, n):
    rng = np.random.default_rng(seed)
    mesh = box_mesh((3, 2, 3), jitter=0.3, seed=seed)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    z0, z1 = depth_range(mesh, view)
    inner = np.sort(rng.uniform(z0, z1, n))
    regions = ZRegions.from_bounds(np.unique(np.concatenate([[z0], inner, [z1]])))
    a = slice_mesh(mesh, view, regions, method="yagel")
    b = slice_mesh(mesh, view, regions, method="zregion")
    assert_same_stack(a, b, mesh, view, regions)


def test_planes_through_vertices_edges_and_faces_are_welded_alike():
    """Grid vertices lie exactly on the planes: crossings are welded into them."""
    n = (4, 3, 4)
    mesh = box_mesh(n, hi=tuple(float(k) for k in n))
    view = View.create((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), focal_point=(0.0, 0.0, 0.0))
    regions = ZRegions.from_bounds(np.concatenate([[0.0], np.arange(n[2]) + 0.5, [4.0]]))
    assert set(regions.planes[1:-1]) == {1.0, 2.0, 3.0}
    y = slice_mesh(mesh, view, regions, method="yagel")
    for method in ("zregion", "brute"):
        assert_same_stack(y, slice_mesh(mesh, view, regions, method=method), mesh, view,
                          regions)
    np.testing.assert_allclose(y.plane_areas(), 12.0, rtol=1e-12)
    welded = (y.weights == 0) | (y.weights == 1)
    assert welded.sum() == 3 * 5 * 4  # the 5 x 4 grid vertices of each inner plane
    # welded vertices sit exactly on their mesh vertex, and are not duplicated
    e = mesh.edges[y.edge_ids[welded]]
    v = np.where(y.weights[welded] == 1, e[:, 1], e[:, 0])
    np.testing.assert_array_equal(y.vertices[welded, :2], view.project(mesh.points)[v, :2])
    for i in range(y.n_planes):
        sm = y.plane(i)
        assert len(np.unique(sm.vertices, axis=0)) == len(sm.vertices)
        # a conforming mesh: every undirected edge in at most two triangles
        t = sm.triangles
        und = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        assert np.unique(und, axis=0, return_counts=True)[1].max() <= 2


# (planes through one vertex of a tet: tests/slicing/test_slicing.py, for every method)


# ------------------------------------------------------------- counts
def test_examined_pairs_are_the_cut_candidates_and_lists_are_exact():
    """The ACL holds exactly the cells with zmin < p <= zmax; the AEL exactly
    the edges with lo < p <= hi (checked by brute force over all planes)."""
    mesh = delaunay_mesh(50, seed=11)
    view = View.default(mesh, azimuth=40)
    regions = regions_for(mesh, view, 23)
    y = slice_mesh_yagel(mesh, view, regions)
    z = view.depth(mesh.points)
    p = regions.planes
    tz = z[mesh.tets]
    cand = (tz.min(axis=1)[:, None] < p) & (tz.max(axis=1)[:, None] >= p)
    assert y.stats.examined_pairs == cand.sum()
    ez = z[mesh.edges]
    act = (ez.min(axis=1)[:, None] < p) & (ez.max(axis=1)[:, None] >= p)
    meta = y.meta["yagel"]
    assert meta["peak_active_edges"] == act.sum(axis=0).max()
    assert meta["peak_active_cells"] == cand.sum(axis=0).max()
    # z-regions examine more pairs (whole regions), never fewer
    zr = slice_mesh(mesh, view, regions)
    assert zr.stats.examined_pairs >= y.stats.examined_pairs >= y.stats.cut_pairs
    # every slice vertex is one active edge's crossing: per plane, at most the AEL
    assert np.diff(y.vertex_offsets).max() <= meta["peak_active_edges"]


def test_clip_sweeps_only_the_kept_planes():
    mesh = box_mesh((2, 2, 4), jitter=0.2, seed=4)
    view = View.default(mesh, elevation=20)
    full = slice_mesh_yagel(mesh, view, 20)
    near, far = full.plane_depths[5], full.plane_depths[11]
    clipped = slice_mesh_yagel(mesh, view, 20, clip=(near, far))
    np.testing.assert_array_equal(clipped.plane_ids, np.arange(5, 12))
    regions = regions_for(mesh, view, 20)
    ref = slice_mesh(mesh, view, regions, clip=(near, far))
    assert_same_stack(clipped, ref, mesh, view, regions)
    # the first kept plane is reached directly, so its values are not incremental
    np.testing.assert_allclose(clipped.plane_areas(), full.plane_areas()[5:12], rtol=1e-12)
    empty = slice_mesh_yagel(mesh, view, 20, clip=(10.0, 11.0))
    assert empty.n_planes == 0 and empty.n_triangles == 0


def test_fields_and_errors():
    mesh = delaunay_mesh(20, seed=2)
    view = View.default(mesh)
    with pytest.raises(SlicingError):
        slice_mesh(mesh, view, 0, method="yagel")
    with pytest.raises(SlicingError):
        slice_mesh(mesh, view, 4, method="yagel", clip=(1.0, 0.0))
    from slicer import FieldError
    with pytest.raises(FieldError):
        slice_mesh(mesh, view, 4, method="yagel", field="nope")
    s = slice_mesh(mesh, view, "nyquist", method="yagel")
    assert s.field == "s" and s.n_planes == slice_mesh(mesh, view, "nyquist").n_planes


# -------------------------------------------------------------- drift
def test_incremental_drift_is_bounded_over_many_planes():
    """Incremental x, y, scalar and weight stay within the stated bound of a
    direct recomputation: after ``n`` increments,
    ``|incremental - direct| <= YAGEL_DRIFT_ULPS_PER_PLANE * (n + 4) * eps * scale``
    (``scale`` the largest magnitude of the quantity), over 4,000 planes."""
    mesh = delaunay_mesh(10, seed=7)  # few, long tets: edges span ~1,000s of planes
    rng = np.random.default_rng(3)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    regions = regions_for(mesh, view, 4000)
    inc = slice_mesh_yagel(mesh, view, regions)
    direct = slice_mesh_yagel(mesh, view, regions, incremental=False)
    # identical combinatorics and vertex order: only the values differ
    for name in ("triangles", "edge_ids", "vertex_offsets", "triangle_offsets"):
        np.testing.assert_array_equal(getattr(inc, name), getattr(direct, name))
    # increments applied to each vertex: planes since its edge entered the AEL
    z = view.depth(mesh.points)
    lo = z[mesh.edges].min(axis=1)[inc.edge_ids]
    first = np.searchsorted(regions.planes, lo, side="right")
    plane = np.repeat(np.arange(inc.n_planes), np.diff(inc.vertex_offsets))
    steps = plane - first
    assert steps.min() >= 0 and steps.max() > 1000
    vs = view.project(mesh.points)
    s = mesh.field("s")
    bound = YAGEL_DRIFT_ULPS_PER_PLANE * (steps + 4) * EPS
    err_xy = np.abs(inc.vertices[:, :2] - direct.vertices[:, :2]).max(axis=1)
    err_s = np.abs(inc.scalars - direct.scalars)
    err_w = np.abs(inc.weights - direct.weights)
    assert np.all(err_xy <= bound * np.abs(vs[:, :2]).max())
    assert np.all(err_s <= bound * np.abs(s).max())
    assert np.all(err_w <= bound)
    # ... and the values really are incremental (they differ in the last bits)
    assert err_xy.max() > 0 and err_s.max() > 0
    # the depth of a vertex is its plane's, exactly
    np.testing.assert_array_equal(inc.vertices[:, 2], regions.planes[plane])


def test_incremental_and_direct_give_the_same_stack_up_to_rounding(default_mesh):
    """On the default mesh at its Nyquist count (246 planes) the incremental
    stack equals the z-region stack within the drift bound."""
    view = View.default(default_mesh)
    regions = ZRegions.uniform_regions(*depth_range(default_mesh, view), 246)
    y = slice_mesh_yagel(default_mesh, view, regions)
    z = slice_mesh(default_mesh, view, regions)
    scale = np.abs(view.project(default_mesh.points)).max()
    assert_same_stack(y, z, default_mesh, view, regions,
                      atol=YAGEL_DRIFT_ULPS_PER_PLANE * 250 * EPS * max(scale, 1.0))
    assert y.stats.missed_tets == 0


# ---------------------------------------------------------------- CLI
def test_cli_slice_method_yagel(capsys):
    code = main(["slice", "default", "--regions", "16", "--method", "yagel", "--json",
                 "--repeat", "1"])
    out, _ = capsys.readouterr()
    assert code == 0
    d = json.loads(out)
    assert d["method"] == "yagel" and d["n_planes"] == 16
    code = main(["slice", "default", "--regions", "16", "--json", "--repeat", "1"])
    ref = json.loads(capsys.readouterr()[0])
    for key in ("n_triangles", "n_vertices", "avg_slices_per_tet", "cut_planes_per_tet"):
        assert d[key] == ref[key]
    assert d["volume_estimate"] == pytest.approx(ref["volume_estimate"], rel=1e-12)
