"""Simplified outlines: within their Hausdorff bound (measured exactly), valid, exact scalars."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lod
from lod.outline import (OutlineBound, directed_hausdorff, polyline_hausdorff, resolve_outline,
                         segment_crossings)
from lod.topology import EdgeCensus
from slicer import View, slice_mesh
from slicer.model.mesh import TetMesh

from _meshes import box_mesh, random_direction, up_for
from test_levels import assert_original_vertices, assert_valid_slices, linear

SETTINGS = settings(max_examples=10, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def disc_mesh(n=14, layers=3, field=None, squash=1.0):
    """A cylinder: a box's square cross-section mapped onto a disc (elliptical grid map)."""
    m = box_mesh((n, n, layers), lo=(-1, -1, 0), hi=(1, 1, 1))
    u, v, z = m.points.T
    x = u * np.sqrt(1 - v * v / 2)
    y = squash * v * np.sqrt(1 - u * u / 2)
    p = np.column_stack([x, y, z])
    f = field(p) if field is not None else np.sin(2 * x) * np.cos(3 * y) + z
    return TetMesh.from_arrays(p, m.tets, {"s": f})


def outline_segments(stack, i, source=None):
    """(b, 2, 2) outline segments of plane ``i`` (xy)."""
    p = stack.plane(i)
    b = EdgeCensus(p.triangles, len(p.vertices)).boundary
    return p.vertices[b]


def assert_outline_within(full, coarse, eps, rtol=1e-9):
    """Exact symmetric Hausdorff distance of every plane's outline to the original's."""
    worst = 0.0
    for i in range(full.n_planes):
        a, b = outline_segments(full, i), outline_segments(coarse, i)
        if len(a) == 0:
            assert len(b) == 0
            continue
        h = polyline_hausdorff(a, b)
        bound = eps[i] if np.ndim(eps) else eps
        assert h <= bound * (1 + rtol) + 1e-15, (i, h, bound)
        worst = max(worst, h / bound if bound else 0.0)
    return worst


def assert_simple_outline(full, coarse):
    """No outline edge the decimation made crosses or touches the outline (the
    original may touch itself where a plane grazes the mesh's surface)."""
    b = EdgeCensus(coarse.triangles, coarse.n_vertices).boundary
    src = coarse.meta["lod_source_vertices"]
    orig = EdgeCensus(full.triangles, full.n_vertices).boundary
    n = full.n_vertices
    keys = np.sort(orig[:, 0] * n + orig[:, 1])
    mine = src[b[:, 0]] * n + src[b[:, 1]]
    new = ~np.isin(mine, keys)
    vp = np.repeat(np.arange(coarse.n_planes), np.diff(coarse.vertex_offsets))
    assert len(segment_crossings(coarse.vertices[:, :2], b, vp[b[:, 0]], new)) == 0, \
        "a new outline edge crosses the outline"


# ------------------------------------------------------------ measurement
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), na=st.integers(2, 9), nb=st.integers(2, 9))
def test_hausdorff_is_exact_against_dense_sampling(seed, na, nb):
    """Sampling every 1/k of each segment gives a lower bound within half a step
    (the distance to a set is 1-Lipschitz): the exact value lies in between."""
    rng = np.random.default_rng(seed)
    a, b = rng.random((na, 2)), rng.random((nb, 2))
    A, B = np.stack([a[:-1], a[1:]], 1), np.stack([b[:-1], b[1:]], 1)
    h = directed_hausdorff(A, B)
    k = 4000
    t = np.linspace(0, 1, k + 1)
    pts = (A[:, None, 0] + t[None, :, None] * (A[:, None, 1] - A[:, None, 0])).reshape(-1, 2)
    from lod.outline import _point_segment_distance
    sampled = _point_segment_distance(pts, B).min(axis=1).max()
    step = np.hypot(*(A[:, 1] - A[:, 0]).T).max() / k
    assert sampled - 1e-12 <= h <= sampled + 0.5 * step + 1e-12


def test_hausdorff_known_values():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    A = np.stack([sq, np.roll(sq, -1, axis=0)], 1)
    assert polyline_hausdorff(A, A) == 0.0
    assert polyline_hausdorff(A, A + [0.25, 0.0]) == pytest.approx(0.25)
    # a chord across a notch: the notch's tip is 0.3 from it, the chord is within 0.3
    notch = np.array([[0, 0], [0.5, 0.3], [1, 0]], float)
    N = np.stack([notch[:-1], notch[1:]], 1)
    C = np.array([[[0, 0], [1, 0]]], float)
    assert directed_hausdorff(N, C) == pytest.approx(0.3)
    assert directed_hausdorff(C, N) == pytest.approx(0.3 / np.hypot(0.5, 0.3) * 0.5)
    # the largest distance in the middle of a segment, equidistant to two features
    two = np.array([[[0, 1], [0, 1]], [[2, 1], [2, 1]]], float)   # two points
    seg = np.array([[[0, 0], [2, 0]]], float)
    assert directed_hausdorff(seg, two) == pytest.approx(np.sqrt(2))


def test_segment_crossings():
    xy = np.array([[0, 0], [1, 1], [0, 1], [1, 0], [2, 0], [3, 0], [0.5, 0.5]], float)
    e = np.array([[0, 1], [2, 3], [4, 5], [1, 4]])
    hit = segment_crossings(xy, e, np.zeros(4, int), np.ones(4, bool))
    assert set(hit.tolist()) == {0, 1}                  # the X; shared ends do not count
    assert len(segment_crossings(xy, e, np.array([0, 1, 0, 0]), np.ones(4, bool))) == 0
    touch = np.array([[0, 1], [6, 3]])                  # an end on the other segment
    assert set(segment_crossings(xy, touch, np.zeros(2, int), np.ones(2, bool))) == {0, 1}


def test_outline_bound_arguments():
    assert resolve_outline(None) is None and resolve_outline("pinned") is None
    assert resolve_outline(0.5) == OutlineBound(0.5, "spacing")
    assert resolve_outline((2, "pixel", 0.01)).absolute([1.0, 2.0]).tolist() == [0.02, 0.02]
    assert OutlineBound(0.5).absolute([1.0, 4.0]).tolist() == [0.5, 2.0]
    mesh = box_mesh((2, 2, 2))
    b = OutlineBound.for_image(1.0, View.default(mesh), (200, 100))
    assert b.pixel_size == pytest.approx(2 * View.default(mesh).parallel_scale / 100)
    for bad in (-1, float("nan"), "x", True):
        with pytest.raises(lod.LodError):
            OutlineBound(bad)
    with pytest.raises(lod.LodError):
        OutlineBound(1.0, "mm")
    with pytest.raises(lod.LodError):
        OutlineBound(1.0, "pixel")


# ----------------------------------------------------------- simplified
@pytest.fixture(scope="module")
def disc():
    mesh = disc_mesh()
    view = View.default(mesh)
    return mesh, view, slice_mesh(mesh, view, 4)


def test_pinned_outline_stays_and_a_bound_lets_it_go(disc):
    mesh, view, stack = disc
    pinned = lod.build_levels(stack, (0.95,))
    free = lod.build_levels(stack, (0.95,), outline=0.5)
    assert pinned[0].outline_error == 0.0 and pinned.decimation.outline is None
    assert free[0].n_triangles < 0.6 * pinned[0].n_triangles
    a, b = free.decimation.outline_records
    assert b > a and free[0].outline_error > 0


@pytest.mark.parametrize("bound", [0.05, 0.5, 2.0])
def test_simplified_outline_within_its_bound_at_every_level(disc, bound):
    mesh, view, stack = disc
    levels = lod.build_levels(stack, (0.5, 0.8, 0.95), outline=bound)
    eps = bound * stack.plane_spacing
    for lv in levels:
        worst = assert_outline_within(stack, lv.stack, eps)
        assert lv.outline_error <= bound * stack.plane_spacing.max() * (1 + 1e-12)
        assert worst <= 1.0
        assert_valid_slices(lv.stack)
        assert_original_vertices(stack, lv.stack)
        assert_simple_outline(stack, lv.stack)
    # budgets cut from the same records keep the bound too
    for budget in (stack.n_triangles // 3, stack.n_triangles // 12):
        assert_outline_within(stack, levels.for_budget(budget).stack, eps)


def test_bound_in_pixels(disc):
    mesh, view, stack = disc
    b = OutlineBound.for_image(1.5, view, (64, 64))
    lv = lod.build_levels(stack, (0.9,), outline=b)[0]
    assert_outline_within(stack, lv.stack, np.full(stack.n_planes, 1.5 * b.pixel_size))


def test_area_and_volume_change_within_the_bound(disc):
    """The outline moves by at most eps, so the area changes by at most about
    eps times the perimeter (plus eps^2 terms)."""
    mesh, view, stack = disc
    bound = 0.5
    lv = lod.build_levels(stack, (0.95,), outline=bound)[0]
    for i in range(stack.n_planes):
        seg = outline_segments(stack, i)
        perimeter = np.hypot(*(seg[:, 1] - seg[:, 0]).T).sum()
        eps = bound * stack.plane_spacing[i]
        da = abs(lv.stack.plane(i).area - stack.plane(i).area)
        assert da <= eps * perimeter + np.pi * eps * eps
    assert lv.stack.volume_estimate <= stack.volume_estimate * (1 + 1e-12)  # chords cut in


def test_linear_field_exact_with_a_simplified_outline():
    mesh = disc_mesh(field=linear)
    d = random_direction(np.random.default_rng(4))
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    stack = slice_mesh(mesh, view, 3)
    levels = lod.build_levels(stack, (0.6, 0.9), outline=1.0, min_triangles=0)
    scale = np.abs(stack.scalars).max()
    for i, lv in enumerate(levels):
        # kept vertices carry their exact value; inside the shrunk outline the
        # decimated linear interpolation is exact too
        np.testing.assert_array_equal(lv.stack.scalars,
                                      stack.scalars[lv.stack.meta["lod_source_vertices"]])
        e = levels.errors(i)
        inside = ~np.isnan(e["values"])
        assert np.abs(e["values"][inside] - stack.scalars[inside]).max() <= 1e-12 * scale
        assert_valid_slices(lv.stack)


@SETTINGS
@given(seed=st.integers(0, 10_000), bound=st.floats(0.01, 3.0), n=st.integers(1, 4),
       squash=st.floats(0.2, 1.0))
def test_outline_bound_holds_on_random_views(seed, bound, n, squash):
    mesh = disc_mesh(n=10, layers=3, squash=squash)
    d = random_direction(np.random.default_rng(seed))
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    stack = slice_mesh(mesh, view, n)
    levels = lod.build_levels(stack, (0.7, 0.95), outline=bound, min_triangles=0)
    for lv in levels:
        assert_outline_within(stack, lv.stack, bound * stack.plane_spacing)
        assert_valid_slices(lv.stack)
        assert_simple_outline(stack, lv.stack)


def test_skipped_planes_keep_their_outline_and_do_not_stall_repair():
    """Planes too small to decimate are not simplified; their outline edges are
    original ones, not new edges to check (a repair that cannot undo anything there
    must not loop)."""
    mesh = disc_mesh(n=8, layers=2)
    d = random_direction(np.random.default_rng(11))
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    stack = slice_mesh(mesh, view, 12)
    per = np.diff(stack.triangle_offsets)
    cut = int(np.median(per))                     # the end planes are the smaller ones
    small = per < cut
    assert small.any() and (~small).any()
    levels = lod.build_levels(stack, (0.9,), outline=2.0, min_triangles=cut)
    lv = levels[0]
    for i in np.flatnonzero(small):
        np.testing.assert_array_equal(lv.stack.plane(i).triangles, stack.plane(i).triangles)
    assert_outline_within(stack, lv.stack, 2.0 * stack.plane_spacing)
    assert_simple_outline(stack, lv.stack)
