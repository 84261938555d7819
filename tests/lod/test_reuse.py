"""Reusing a level: re-interpolation for other fields and time steps, the front door's
cache, levels named with an outline bound, and the scheduler's arithmetic."""

import gc

import numpy as np
import pytest

import lod
import slicer
from lod.reuse import (FieldGather, LevelCache, LevelSpec, break_even_frames,
                       level_for_render, pays_off, reinterpolate, sub_stack)
from slicer import View, slice_mesh
from slicer.model.mesh import TetMesh
from slicer.planes.spacing import make_regions

from _meshes import box_mesh


def field_a(p):
    return np.sin(3 * p[:, 0]) * np.cos(2 * p[:, 1]) + p[:, 2] ** 2


def linear_t(p, t):
    return (1 + t) * p[:, 0] - 2 * t * p[:, 1] + 0.5 * p[:, 2] + t


@pytest.fixture(scope="module")
def case():
    mesh = box_mesh((12, 10, 8), field=field_a, jitter=0.2, seed=3)
    view = View.default(mesh, azimuth=25, elevation=15)
    stack = slice_mesh(mesh, view, 6)
    levels = lod.build_levels(stack, (0.5, 0.9))
    return mesh, view, stack, levels


def crossing_points(mesh, stack):
    """World position of every vertex's edge crossing."""
    e = mesh.edges[stack.edge_ids]
    w = stack.weights[:, None]
    return (1 - w) * mesh.points[e[:, 0]] + w * mesh.points[e[:, 1]]


# ------------------------------------------------------- re-interpolation
def test_decimated_stack_reinterpolates_exactly_at_every_kept_vertex(case):
    """For another field and for time steps, every kept vertex holds exactly that
    field's value at its edge crossing (a linear field: its value at the point)."""
    mesh, view, stack, levels = case
    for lv in levels:
        st = lv.stack
        src = st.meta["lod_source_vertices"]
        p = crossing_points(mesh, st)
        # the crossing is the vertex (view space), so the vertex is where the value is
        np.testing.assert_allclose(view.project(p)[:, :2], st.vertices[:, :2], rtol=0,
                                   atol=1e-12 * np.abs(st.vertices).max())
        for t in (0.0, 0.5, 3.0):
            values = linear_t(mesh.points, t)
            got = st.interpolate(mesh, values)
            scale = np.abs(values).max()
            assert np.abs(got - linear_t(p, t)).max() <= 1e-12 * scale
            # the same as re-interpolating the full stack and keeping these vertices
            np.testing.assert_array_equal(got, stack.interpolate(mesh, values)[src])
            np.testing.assert_array_equal(FieldGather(st, mesh)(values), got)
        # the slicer's own scalars (its arithmetic differs by an ulp)
        np.testing.assert_allclose(FieldGather(st, mesh)("s"), st.scalars, rtol=0,
                                   atol=1e-12 * np.abs(st.scalars).max())


def test_all_levels_reinterpolated_with_one_gather(case):
    mesh, view, stack, levels = case
    values = linear_t(mesh.points, 2.0)
    out = reinterpolate(levels, mesh, values, field="t2")
    assert len(out) == len(levels)
    for lv, st in zip(levels, out):
        np.testing.assert_array_equal(st.scalars, lv.stack.interpolate(mesh, values))
        np.testing.assert_array_equal(st.triangles, lv.stack.triangles)
        assert st.field == "t2"


def test_field_gather_checks_its_input(case):
    mesh, view, stack, levels = case
    with pytest.raises(lod.LodError):
        FieldGather(stack, mesh)(np.zeros(3))


# ------------------------------------------------------------ the cache
@pytest.fixture()
def fresh_cache():
    return LevelCache()


def test_render_reuses_the_level_for_another_tf_and_clip(case, fresh_cache, monkeypatch):
    mesh, view, stack, _ = case
    regions = make_regions(mesh, view, regions=6)
    a, info = level_for_render(mesh, view, regions, 0.75, cache=fresh_cache)
    assert info["cache"] == "miss" and info["slice_seconds"] > 0
    b, info = level_for_render(mesh, view, regions, 0.75, cache=fresh_cache)
    assert info["cache"] == "hit" and b is a and info["lod_seconds"] == 0.0
    # the same stack as decimating it directly
    direct = lod.build_levels(stack, (0.75,))[0].stack
    np.testing.assert_array_equal(a.triangles, direct.triangles)
    np.testing.assert_array_equal(a.vertices, direct.vertices)
    # a clip range takes its planes from the cached level
    near, far = stack.plane_depths[1], stack.plane_depths[3]
    c, info = level_for_render(mesh, view, regions, 0.75, clip=(near, far), cache=fresh_cache)
    assert info["cache"] == "hit" and c.n_planes == 3
    for i in range(3):
        np.testing.assert_array_equal(c.plane(i).triangles, a.plane(i + 1).triangles)
        np.testing.assert_array_equal(c.plane(i).vertices, a.plane(i + 1).vertices)
    np.testing.assert_array_equal(c.meta["lod_source_vertices"],
                                  a.meta["lod_source_vertices"][
                                      a.vertex_offsets[1]:a.vertex_offsets[4]])
    # a finer level is cut from the cached records; a different view is a miss
    d, info = level_for_render(mesh, view, regions, 0.5, cache=fresh_cache)
    assert info["cache"] == "level"
    other = View.default(mesh, azimuth=60)
    _, info = level_for_render(mesh, other, make_regions(mesh, other, regions=6), 0.5,
                               cache=fresh_cache)
    assert info["cache"] == "miss" and len(fresh_cache) == 2
    assert fresh_cache.info()["hits"] == 3 and fresh_cache.info()["misses"] == 2


def test_cache_is_bounded_and_dies_with_its_mesh(case):
    mesh, view, _, _ = case
    regions = make_regions(mesh, view, regions=3)
    cache = LevelCache(max_entries=1)
    level_for_render(mesh, view, regions, 0.5, cache=cache)
    other = TetMesh.from_arrays(mesh.points, mesh.tets, {"s": mesh.field("s") * 2})
    level_for_render(other, view, regions, 0.5, cache=cache)
    assert len(cache) == 1                                    # the first went
    _, info = level_for_render(mesh, view, regions, 0.5, cache=cache)
    assert info["cache"] == "miss"
    assert cache.nbytes <= cache.max_bytes
    tiny = LevelCache(max_bytes=1000)
    level_for_render(mesh, view, regions, 0.5, cache=tiny)
    assert len(tiny) == 0                                     # too large to keep
    del other
    gc.collect()
    keep = LevelCache()
    m2 = TetMesh.from_arrays(mesh.points, mesh.tets, {"s": mesh.field("s") + 1})
    level_for_render(m2, view, regions, 0.5, cache=keep)
    assert len(keep) == 1
    del m2
    gc.collect()
    level_for_render(mesh, view, regions, 0.5, cache=keep)  # purges the dead entry
    assert len(keep) == 1


def test_front_door_reports_the_cache(case):
    mesh, view, stack, _ = case
    lod.reuse.RENDER_CACHE.clear()
    kw = dict(regions=6, size=(40, 40), renderer="software")
    a = slicer.render(mesh, view, "viridis", lod=0.75, **kw)
    b = slicer.render(mesh, view, "coolwarm", lod=0.75, **kw)
    assert a.meta["lod"]["cache"] == "miss" and b.meta["lod"]["cache"] == "hit"
    assert b.seconds["slice"] == 0.0 and b.seconds["lod"] == 0.0
    assert b.meta["stack"] is a.meta["stack"]
    assert not np.array_equal(a.rgba, b.rgba)
    c = slicer.render(mesh, view, "viridis", lod=0.75, **kw)
    np.testing.assert_array_equal(c.rgba, a.rgba)
    d = slicer.render(mesh, view, "viridis", lod={"level": 0.75, "outline": 0.5}, **kw)
    assert d.meta["lod"]["cache"] == "miss"                   # another outline: another key
    with pytest.raises(lod.LodError):
        slicer.render(mesh, view, "viridis", lod={"levle": 0.5}, **kw)


def test_sub_stack_of_no_planes(case):
    _, _, stack, _ = case
    s = sub_stack(stack, 2, 2)
    assert s.n_planes == 0 and s.n_triangles == 0


def test_level_spec():
    assert LevelSpec.of("low") == LevelSpec(0.9, None)
    spec = LevelSpec.of({"level": 0.5, "outline": 0.25})
    assert spec.level == 0.5 and spec.outline.value == 0.25
    with pytest.raises(lod.LodError):
        LevelSpec.of("coarse")


# -------------------------------------------------------- apply a spec
def test_apply_lod_takes_a_spec(case):
    mesh, view, stack, _ = case
    a = lod.apply_lod(stack, {"level": 0.9, "outline": 1.0})
    b = lod.apply_lod(stack, LevelSpec(0.9, 1.0))
    c = lod.apply_lod(stack, 0.9, outline=1.0)
    np.testing.assert_array_equal(a.triangles, c.triangles)
    np.testing.assert_array_equal(b.triangles, c.triangles)


# ------------------------------------------------------------ scheduling
def test_break_even_and_pays_off():
    assert break_even_frames(1.0, 0.1, 0.05) == pytest.approx(20.0)
    assert break_even_frames(1.0, 0.1, 0.05, cut_seconds=0.5) == pytest.approx(30.0)
    assert break_even_frames(1.0, 0.05, 0.05) == float("inf")
    assert pays_off(1.0, 0.1, 0.05, 20) and not pays_off(1.0, 0.1, 0.05, 19)
    assert not pays_off(0.0, 0.05, 0.06, 1000)
