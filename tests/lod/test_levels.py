"""Levels of detail: outline kept, scalars exact, levels consistent, odd slices handled."""

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lod
from lod.accuracy import scalar_error
from lod.topology import boundary_edges, directed_edges, manifold_defects, signed_areas
from slicer import View, slice_mesh
from slicer.io.structured import structured_tets
from slicer.model.mesh import TetMesh
from slicer.model.stack import SliceMesh

from _meshes import box_mesh, random_direction, single_tet, up_for

SETTINGS = settings(max_examples=12, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def nonlinear(p):
    return np.sin(3.0 * p[:, 0]) * np.cos(2.0 * p[:, 1]) + p[:, 2] ** 2


def linear(p):
    return 2.0 * p[:, 0] - 1.5 * p[:, 1] + 0.5 * p[:, 2] + 3.0


def tilted(mesh, seed=0):
    d = random_direction(np.random.default_rng(seed))
    return View.fit(mesh.bounds, direction=d, view_up=up_for(d))


def assert_valid_slices(stack):
    """Each plane an oriented 2-manifold of CCW triangles using all its vertices."""
    t = stack.triangles
    vp = np.repeat(np.arange(stack.n_planes), np.diff(stack.vertex_offsets))
    tp = stack.triangle_planes()
    assert np.array_equal(vp[t[:, 0]], tp) and np.array_equal(vp[t[:, 1]], tp) \
        and np.array_equal(vp[t[:, 2]], tp), "a triangle crosses planes"
    assert np.unique(t).size == stack.n_vertices, "unused vertices"
    d = manifold_defects(t, stack.n_vertices)
    assert d == {"repeated": 0, "misoriented_edges": 0, "non_manifold_edges": 0}
    assert np.all(signed_areas(stack.vertices[:, :2], t) >= 0)


def assert_original_vertices(full, coarse):
    """Every vertex of ``coarse`` is one of ``full``'s, bit for bit."""
    src = coarse.meta["lod_source_vertices"]
    for name in ("vertices", "scalars", "edge_ids", "weights"):
        np.testing.assert_array_equal(getattr(coarse, name), getattr(full, name)[src])


def assert_outline_kept(full, coarse):
    src = coarse.meta["lod_source_vertices"]
    assert np.array_equal(boundary_edges(full.triangles),
                          boundary_edges(src[coarse.triangles])), "outline changed"
    np.testing.assert_allclose(coarse.plane_areas(), full.plane_areas(), rtol=1e-12,
                               atol=1e-14)


@pytest.fixture(scope="module")
def annulus(default_mesh):
    """Three planes of the embedded mesh: non-convex cross-sections with a hole."""
    view = View.default(default_mesh, azimuth=30, elevation=20)
    stack = slice_mesh(default_mesh, view, 24)
    keep = (8, 9, 10)
    return default_mesh, view, _planes(stack, keep)


def _planes(stack, keep):
    """A stack of only the given planes (via clip on depth)."""
    from dataclasses import replace
    vo, to = stack.vertex_offsets, stack.triangle_offsets
    vs = np.concatenate([np.arange(vo[i], vo[i + 1]) for i in keep])
    ts = np.concatenate([np.arange(to[i], to[i + 1]) for i in keep])
    new = np.full(stack.n_vertices, -1)
    new[vs] = np.arange(len(vs))
    nv = np.array([vo[i + 1] - vo[i] for i in keep])
    nt = np.array([to[i + 1] - to[i] for i in keep])
    return replace(stack, vertices=stack.vertices[vs], scalars=stack.scalars[vs],
                   edge_ids=stack.edge_ids[vs], weights=stack.weights[vs],
                   triangles=new[stack.triangles[ts]],
                   vertex_offsets=np.concatenate([[0], np.cumsum(nv)]),
                   triangle_offsets=np.concatenate([[0], np.cumsum(nt)]),
                   plane_depths=stack.plane_depths[list(keep)],
                   plane_spacing=stack.plane_spacing[list(keep)],
                   plane_ids=stack.plane_ids[list(keep)])


@pytest.fixture(scope="module")
def annulus_levels(annulus):
    return lod.build_levels(annulus[2], (0.0, 0.5, 0.75, 0.9))


# ----------------------------------------------------------------- outline
def test_outline_and_area_kept_at_every_level(annulus, annulus_levels):
    full = annulus[2]
    assert full.n_triangles > 10_000
    for lv in annulus_levels:
        assert_valid_slices(lv.stack)
        assert_original_vertices(full, lv.stack)
        assert_outline_kept(full, lv.stack)
        e = annulus_levels.errors(annulus_levels.levels.index(lv))
        assert e["unlocated"] == 0
        assert abs(e["area_change"]) < 1e-12


def test_levels_hit_their_reductions(annulus, annulus_levels):
    t = annulus[2].n_triangles
    n = annulus_levels.n_triangles
    assert n[0] == t
    assert all(b < a for a, b in zip(n, n[1:])), n       # coarser: fewer triangles
    for lv in annulus_levels.levels[1:3]:                # reachable ones are met
        assert lv.n_triangles <= np.ceil((1 - lv.reduction) * t)
        assert lv.n_triangles >= 0.9 * (1 - lv.reduction) * t


def test_level_zero_is_the_input(annulus, annulus_levels):
    full = annulus[2]
    s = annulus_levels[0].stack
    for name in ("vertices", "scalars", "triangles", "vertex_offsets", "triangle_offsets"):
        np.testing.assert_array_equal(getattr(s, name), getattr(full, name))
    assert lod.apply_lod(full, 0.0) is full
    assert lod.apply_lod(full, "full") is full


def test_decimated_stack_is_a_slicestack_with_offsets(annulus, annulus_levels):
    from slicer.model.stack import SliceStack
    full = annulus[2]
    s = annulus_levels[2].stack
    assert type(s) is SliceStack
    np.testing.assert_array_equal(s.plane_depths, full.plane_depths)
    np.testing.assert_array_equal(s.plane_spacing, full.plane_spacing)
    assert s.vertex_offsets[-1] == s.n_vertices and s.triangle_offsets[-1] == s.n_triangles
    for i in range(s.n_planes):
        p = s.plane(i)
        np.testing.assert_allclose(p.area, full.plane(i).area, rtol=1e-12)
        assert np.all(s.vertices[s.vertex_offsets[i]:s.vertex_offsets[i + 1], 2]
                      == full.plane_depths[i])


def test_fields_reinterpolate_on_a_decimated_stack(annulus, annulus_levels):
    mesh = annulus[0]
    s = annulus_levels[2].stack
    np.testing.assert_allclose(s.interpolate(mesh, "scalar"), s.scalars, rtol=0, atol=1e-12)
    r = s.interpolate(mesh, "radius")
    assert r.shape == (s.n_vertices,) and np.all(np.isfinite(r))


# ----------------------------------------------------------------- scalars
@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 5))
def test_linear_field_decimates_with_zero_error(seed, n):
    # jitter 0.3 can invert Kuhn tets (overlapping cells); 0.2 keeps the mesh valid
    mesh = box_mesh((10, 9, 8), field=linear, jitter=0.2, seed=seed)
    stack = slice_mesh(mesh, tilted(mesh, seed), n)
    assert_valid_slices(stack)
    levels = lod.build_levels(stack, (0.5, 0.8), min_triangles=0)
    scale = np.abs(stack.scalars).max()
    for i, lv in enumerate(levels):
        e = levels.errors(i)
        assert e["unlocated"] == 0
        assert e["max_error"] <= 1e-12 * scale
        assert_outline_kept(stack, lv.stack)
        assert_valid_slices(lv.stack)
    # small slices are mostly outline, which stays; the interior goes
    interior = stack.n_vertices - np.unique(boundary_edges(stack.triangles)).size
    if interior > 10 * n:
        assert levels[-1].n_triangles <= stack.n_triangles - interior // 2


def test_nonlinear_error_decreases_with_lower_reduction(annulus):
    mesh, view, _ = annulus
    m = TetMesh.from_arrays(mesh.points, mesh.tets, {"f": nonlinear(mesh.points)})
    stack = _planes(slice_mesh(m, view, 24), (9, 10))
    levels = lod.build_levels(stack, (0.0, 0.3, 0.6, 0.8, 0.9))
    rms = [levels.errors(i)["rms_error"] for i in range(len(levels))]
    mx = [levels.errors(i)["max_error"] for i in range(len(levels))]
    assert rms[0] == 0.0 and mx[0] == 0.0
    assert all(b > a for a, b in zip(rms, rms[1:])), rms
    assert rms[-1] < 0.1 * np.ptp(stack.scalars)


def test_error_of_identical_stacks_is_zero(annulus):
    e = scalar_error(annulus[2], annulus[2])
    assert e["max_error"] == 0.0 and e["unlocated"] == 0 and e["area_change"] == 0.0


def test_weight_zero_is_blind_but_still_valid(annulus):
    full = annulus[2]
    lv = lod.build_levels(full, (0.75,), weight=0.0)[0]
    assert_valid_slices(lv.stack)
    assert_outline_kept(full, lv.stack)


# -------------------------------------------------------- progressive levels
def test_prefix_equals_direct_fast_simplification_run(annulus):
    """A level cut from the records is what fast-simplification gives when asked
    for that triangle count directly (before fold-over repair, one pass)."""
    import fast_simplification
    from lod.collapse import cluster_roots, collapse_triangles

    full = annulus[2]
    dec = lod.simplify_stack(full, 0.9, max_passes=1)
    assert dec.eligible.all()
    used = np.unique(full.triangles)
    for count in (full.n_triangles * 3 // 4, full.n_triangles // 2, full.n_triangles // 5):
        m = dec.prefix_for(count)
        roots = cluster_roots(full.n_vertices, dec.collapses, np.arange(dec.n_collapses) < m)
        ours, _ = collapse_triangles(full.triangles, roots)
        _, tri, col = fast_simplification.simplify(
            dec.lifted[used], full.triangles.astype(np.int32), target_count=count,
            preserve_border=True, return_collapses=True)
        np.testing.assert_array_equal(col, dec.collapses[:m])
        # fast-simplification keeps the vertices its triangles use, in index order (a
        # vertex whose neighbours all merge loses its triangles without collapsing)
        survivors = np.unique(ours)
        theirs = survivors[tri]
        assert len(theirs) == len(ours) == dec.triangles_after(m)
        key = lambda t: np.unique(np.sort(t, axis=1), axis=0)  # noqa: E731
        np.testing.assert_array_equal(key(theirs), key(ours))


def test_death_times_match_clustering(annulus):
    from lod.collapse import cluster_roots, collapse_triangles
    full = annulus[2]
    dec = lod.simplify_stack(full, 0.9)
    rng = np.random.default_rng(0)
    for m in [0, 1, dec.n_collapses, *rng.integers(0, dec.n_collapses, 6)]:
        roots = cluster_roots(full.n_vertices, dec.collapses, np.arange(dec.n_collapses) < m)
        _, keep = collapse_triangles(full.triangles, roots)
        np.testing.assert_array_equal(keep, dec.death > m)


def test_budget_and_error_bound(annulus, annulus_levels):
    full = annulus[2]
    for budget in (full.n_triangles + 5, full.n_triangles // 2, full.n_triangles // 4):
        lv = annulus_levels.for_budget(budget)
        assert lv.n_triangles <= budget
        assert lv.n_triangles >= 0.9 * min(budget, full.n_triangles)
        assert_outline_kept(full, lv.stack)
    bound = 0.5 * annulus_levels.errors(2)["max_error"]
    lv = annulus_levels.for_error(bound)
    e = scalar_error(full, lv.stack)
    assert np.all(e["plane_max_error"] <= bound)
    assert annulus_levels[2].n_triangles < lv.n_triangles < full.n_triangles
    assert_valid_slices(lv.stack)


def test_slices_with_little_variation_decimate_harder():
    """Two identical boxes side by side, one with a flat field: under one
    budget the flat one loses more triangles (same plane, two components)."""
    a = box_mesh((8, 8, 4), field=nonlinear)
    pts = np.concatenate([a.points, a.points + [2.0, 0.0, 0.0]])
    f = np.concatenate([4 * nonlinear(a.points), 0.01 * a.points[:, 0]])
    m = TetMesh.from_arrays(pts, np.concatenate([a.tets, a.tets + len(a.points)]), {"f": f})
    stack = slice_mesh(m, View.default(m), 2)
    lv = lod.build_levels(stack, (0.6,))[0]
    src = lv.stack.meta["lod_source_vertices"]
    x = stack.vertices[:, 0]
    mid = 0.5 * (x.min() + x.max())
    left = np.count_nonzero(x[src[lv.stack.triangles[:, 0]]] < mid)
    right = lv.stack.n_triangles - left
    assert right < 0.7 * left


# -------------------------------------------------------------- odd slices
def test_tiny_slices_are_kept():
    mesh = single_tet(field=linear)
    stack = slice_mesh(mesh, tilted(mesh, 3), 5)
    assert 1 <= np.diff(stack.triangle_offsets).max() <= 3
    for mt in (0, 8):
        levels = lod.build_levels(stack, (0.5, 0.9), min_triangles=mt)
        for lv in levels:
            np.testing.assert_array_equal(lv.stack.triangles, stack.triangles)
    assert lod.simplify_stack(stack).skipped["small"].sum() == stack.n_planes


def test_empty_stack_and_empty_planes():
    mesh = box_mesh((3, 3, 3))
    view = View.default(mesh)
    empty = slice_mesh(mesh, view, 4, clip=(1e6, 2e6))
    assert empty.n_planes == 0
    assert lod.apply_lod(empty, 0.5).n_triangles == 0
    assert scalar_error(empty, empty)["max_error"] == 0.0


def test_disconnected_pieces_and_holes():
    """Two boxes with a gap, the second with a hole through it."""
    n = 8
    ax = np.linspace(0, 1, n + 1)
    X, Y, Z = np.meshgrid(ax, ax, ax, indexing="ij")
    pts = np.stack([X.ravel(order="F"), Y.ravel(order="F"), Z.ravel(order="F")], axis=1)
    tets = structured_tets((n + 1,) * 3)
    c = pts[tets].mean(axis=1)
    holed = tets[~((np.abs(c[:, 0] - 0.5) < 0.2) & (np.abs(c[:, 1] - 0.5) < 0.2))]
    allp = np.concatenate([pts, pts + [1.5, 0.0, 0.0]])
    m = TetMesh.from_arrays(allp, np.concatenate([tets, holed + len(pts)]),
                            {"f": nonlinear(allp)})
    view = View.default(m)
    stack = slice_mesh(m, view, 3)
    # the holed piece has two outlines per plane: outer and hole
    levels = lod.build_levels(stack, (0.5, 0.8))
    for lv in levels:
        assert_valid_slices(lv.stack)
        assert_outline_kept(stack, lv.stack)
    assert levels[-1].n_triangles < 0.5 * stack.n_triangles


def test_planes_through_vertices():
    """Planes exactly on grid layers: crossings weld into mesh vertices."""
    mesh = box_mesh((6, 6, 4), field=nonlinear)
    view = View.default(mesh)
    stack = slice_mesh(mesh, view, 2)       # region centres at grid layers z = .25, .75
    assert np.any(stack.weights == 1.0) or np.any(stack.weights == 0.0)
    for lv in lod.build_levels(stack, (0.5, 0.8)):
        assert_valid_slices(lv.stack)
        assert_outline_kept(stack, lv.stack)


def test_non_manifold_slice_is_kept_as_is():
    """A duplicated (overlapping) cell gives a plane with a doubled triangle:
    that plane is not decimated, the others are."""
    mesh = box_mesh((6, 6, 6), field=nonlinear)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bad = TetMesh.from_arrays(mesh.points, np.concatenate([mesh.tets, mesh.tets[100:101]]),
                                  dict(mesh.fields))
    view = View.default(bad)
    stack = slice_mesh(bad, view, 6)
    defects = manifold_defects(stack.triangles, stack.n_vertices,
                               np.repeat(np.arange(6), np.diff(stack.vertex_offsets)), 6)
    hit = defects["misoriented_edges"] > 0
    assert hit.sum() >= 1 and (~hit).sum() >= 1
    dec = lod.simplify_stack(stack, 0.7)
    np.testing.assert_array_equal(dec.skipped["non_manifold"], hit)
    lv = lod.build_levels(stack, (0.7,))[0]
    for i in range(6):
        a, b = stack.plane(i), lv.stack.plane(i)
        if hit[i]:
            np.testing.assert_array_equal(a.triangles, b.triangles)
        else:
            assert b.n_triangles < a.n_triangles
        assert b.area == pytest.approx(a.area, rel=1e-12)


def test_decimate_slice_mesh(annulus):
    sm = annulus[2].plane(1)
    out = lod.decimate_slice(sm, 0.6)
    assert isinstance(out, SliceMesh)
    assert out.n_triangles < 0.5 * sm.n_triangles     # 0.6 asked; the outline is long here
    assert out.area == pytest.approx(sm.area, rel=1e-12)
    assert np.all(out.triangle_areas() > 0)
    assert out.depth == sm.depth and out.spacing == sm.spacing
    out2 = lod.decimate_slice(sm, target_count=4000)
    assert 3600 <= out2.n_triangles <= 4000


# ---------------------------------------------------------------- arguments
@pytest.mark.parametrize("level, expected", [("full", 0.0), ("high", 0.5), ("medium", 0.75),
                                             ("low", 0.9), ("lowest", 0.95), (0.3, 0.3),
                                             ("0.6", 0.6), (" LOW ", 0.9)])
def test_resolve_level(level, expected):
    assert lod.resolve_level(level) == expected


@pytest.mark.parametrize("level", [1.0, -0.1, "coarse", True, None, float("nan")])
def test_bad_levels_raise(level):
    with pytest.raises(lod.LodError):
        lod.resolve_level(level)


def test_bad_arguments_raise(annulus):
    stack = annulus[2]
    with pytest.raises(lod.LodError):
        lod.apply_lod("not a stack", 0.5)
    with pytest.raises(lod.LodError):
        lod.build_levels(stack, (0.5,), weight=-1)
    with pytest.raises(lod.LodError):
        lod.build_levels(stack, (0.5,), aggressiveness=float("inf"))
    with pytest.raises(lod.LodError):
        lod.decimate(stack)
    levels = lod.build_levels(stack, (0.5,))
    with pytest.raises(lod.LodError):
        levels.level(0.9)                      # coarser than the records
    with pytest.raises(lod.LodError):
        levels.for_budget(-1)
    with pytest.raises(lod.LodError):
        levels.for_error(-1.0)


# ------------------------------------------------------------- topology, lift
def test_boundary_edges_of_two_triangles():
    t = np.array([[0, 1, 2], [0, 2, 3]])
    b = boundary_edges(t)
    assert {tuple(e) for e in b} == {(0, 1), (1, 2), (2, 3), (3, 0)}
    assert len(directed_edges(t)) == 6


def test_lift_normalises():
    xy = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    p = lod.lift(xy, np.array([5.0, 7.0, 6.0]), weight=0.5)
    np.testing.assert_allclose(p, [[0, 0, 0], [1, 0, 0.5], [0, 0.5, 0.25]])
    flat = lod.lift(xy, np.full(3, 2.0))
    assert np.all(flat[:, 2] == 0)
    with pytest.raises(lod.LodError):
        lod.lift(xy, np.zeros(2))


# ------------------------------------------------------------------ renderer
def test_renderer_draws_a_decimated_stack(annulus, annulus_levels, gl_renderer):
    from slicer.colour.transfer import default_transfer
    r = gl_renderer((64, 64))
    mesh, view, full = annulus
    tf = default_transfer(mesh)
    a = r.render_stack(full, view, tf).rgba
    b = r.render_stack(annulus_levels[0].stack, view, tf).rgba
    c = r.render_stack(annulus_levels[2].stack, view, tf).rgba
    np.testing.assert_array_equal(a, b)
    cover = a[..., 3] > 0
    assert cover.sum() > 100
    # same coverage (the outline is kept); colour close
    np.testing.assert_array_equal(cover, c[..., 3] > 0)
    assert np.abs(a - c).max() < 0.25


# ----------------------------------------------------------------------- CLI
def test_cli_lod_json(capsys, tmp_path):
    import json

    from slicer.cli import main
    rc = main(["lod", "default", "--regions", "2", "--levels", "0,high", "--budget", "9000",
               "--max-error", "0.05", "--out", str(tmp_path), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_planes"] == 2 and out["skipped"] == {"small": 0, "non_manifold": 0}
    rows = out["levels"]
    assert [r["reduction"] for r in rows[:2]] == [0.0, 0.5]
    assert rows[0]["n_triangles"] == out["n_triangles"] and rows[0]["max_error"] == 0.0
    assert rows[2]["selected_by"] == "budget" and rows[2]["n_triangles"] <= 9000
    assert rows[3]["selected_by"] == "max_error" and rows[3]["max_error"] <= 0.05
    for r in rows:
        assert set(r) >= {"reduction", "n_triangles", "achieved_reduction", "max_error",
                          "rms_error", "area_change", "seconds"}
        assert r["unlocated"] == 0
    assert len(list(tmp_path.glob("lod_*.npz"))) == 4


@pytest.mark.parametrize("level", ["1.5", "coarse"])
def test_cli_lod_bad_level_is_a_user_error(capsys, level):
    from slicer.cli import main
    assert main(["lod", "default", "--regions", "2", "--levels", level]) == 1
    assert "slicer: error:" in capsys.readouterr().err


def test_level_from_deep_records_equals_level_decimated_alone(annulus, annulus_levels):
    """Where both runs' first pass covers the level, cutting it from deeper records
    gives exactly the stack a run for that level alone gives."""
    full = annulus[2]
    alone = lod.build_levels(full, (0.5,))
    assert alone.decimation.passes[0][1] < 0.5 * full.n_triangles   # one pass covers it
    a, b = annulus_levels.level(0.5).stack, alone[0].stack
    for name in ("vertices", "scalars", "edge_ids", "triangles", "vertex_offsets",
                 "triangle_offsets"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


# ------------------------------------------------------------ properties
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), r=st.floats(0.1, 0.6), n=st.integers(1, 4))
def test_cut_from_deep_records_equals_decimating_for_it(seed, r, n):
    """Any level the first pass covers, cut from the records of a deeper run, is the
    stack a run for that level alone gives (fast-simplification's run for a coarser
    target starts with the same collapses; the cut is deterministic)."""
    mesh = box_mesh((10, 9, 8), field=nonlinear, jitter=0.2, seed=seed)
    stack = slice_mesh(mesh, tilted(mesh, seed), n)
    deep = lod.build_levels(stack, (r, 0.9), min_triangles=0)
    alone = lod.build_levels(stack, (r,), min_triangles=0)
    if alone.decimation.stop["reason"] != "target":
        return                                    # the shallow run stalled: not a prefix
    a, b = deep.level(r).stack, alone[0].stack
    for name in ("vertices", "scalars", "edge_ids", "weights", "triangles", "vertex_offsets",
                 "triangle_offsets"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), frac=st.floats(0.05, 1.0))
def test_budgets_are_met_and_valid(seed, frac):
    mesh = box_mesh((10, 9, 8), field=nonlinear, jitter=0.2, seed=seed)
    stack = slice_mesh(mesh, tilted(mesh, seed), 3)
    levels = lod.build_levels(stack, (), records_to=0.95)
    budget = int(frac * stack.n_triangles)
    lv = levels.for_budget(budget)
    assert (lv.n_triangles <= budget) == (lv.stop == "reached")
    assert lv.target == budget
    assert_valid_slices(lv.stack)
    assert_outline_kept(stack, lv.stack)
    assert_original_vertices(stack, lv.stack)


def test_for_error_in_delta_e_and_mixed_levels(annulus, annulus_levels):
    from slicer.colour.transfer import default_transfer
    mesh, view, full = annulus
    tf = default_transfer(mesh)
    e2 = annulus_levels.colour_errors(2, tf)
    assert e2["p95"] > 0 and np.all(e2["plane_p95"] <= e2["plane_max"])
    bound = float(np.median(e2["plane_mean"]))
    lv = lod.for_error(annulus_levels, bound, tf=tf)
    assert lv.stop == "mixed" and np.isnan(lv.reduction)
    assert_valid_slices(lv.stack)
    assert_outline_kept(full, lv.stack)
    got = lod.accuracy.colour_error(full, lv.stack, tf)
    assert np.all(got["plane_mean"] <= bound + 1e-9)
    # plane by plane it is one of the stored levels
    for i in range(full.n_planes):
        counts = [lvl.stack.plane(i).n_triangles for lvl in annulus_levels]
        assert lv.stack.plane(i).n_triangles in counts + [full.plane(i).n_triangles]
    with pytest.raises(lod.LodError):
        annulus_levels.for_error(1.0, measure="delta_e")
    with pytest.raises(lod.LodError):
        lod.for_budget(annulus_levels, 1.5)


def test_a_level_says_why_it_stopped():
    """A small slice is mostly outline: with the outline pinned 0.95 is out of reach."""
    mesh = box_mesh((4, 4, 4), field=nonlinear)
    stack = slice_mesh(mesh, View.default(mesh), 1)
    lv = lod.build_levels(stack, (0.95,), min_triangles=0)[0]
    assert lv.stop == "outline" and not lv.reached and "outline" in lv.why
    assert lv.n_triangles > lv.target
    ok = lod.build_levels(stack, (0.3,), min_triangles=0)[0]
    assert ok.reached and ok.stop == "reached"


def test_cli_lod_outline_bound_and_reasons(capsys):
    import json

    from slicer.cli import main
    rc = main(["lod", "spx", "--regions", "4", "--levels", "0.5,0.95", "--json"])
    out = capsys.readouterr()
    if rc != 0:
        pytest.skip(f"spx not available: {out.err.strip()}")
    pinned = json.loads(out.out)
    assert pinned["outline"] is None and pinned["records_stop"]["reason"] in ("outline",
                                                                             "refused")
    assert pinned["levels"][-1]["stop"] != "reached" and pinned["levels"][-1]["why"]
    assert pinned["levels"][-1]["outline_error"] == 0.0
    assert main(["lod", "spx", "--regions", "4", "--levels", "0.5,0.95", "--outline", "1",
                 "--outline-unit", "pixel", "--size", "256", "--json"]) == 0
    free = json.loads(capsys.readouterr().out)
    assert free["outline"]["unit"] == "pixel" and free["outline"]["pixel_size"] > 0
    lv = free["levels"][-1]
    assert lv["n_triangles"] < pinned["levels"][-1]["n_triangles"]
    assert 0 < lv["outline_error"] <= free["outline"]["pixel_size"] * (1 + 1e-12)
    assert lv["volume_change"] < 0 and abs(lv["volume_change"]) < 0.01


@pytest.mark.parametrize("size", ["0", "-3", "1.5"])
def test_cli_lod_size_must_be_a_positive_integer(capsys, size):
    """``--size`` of ``slicer lod`` is checked as it is parsed: one error line, exit 1
    (a size of 0 used to divide by zero in the pixel outline bound)."""
    from slicer.cli import main
    rc = main(["lod", "default", "--regions", "4", "--outline", "1", "--outline-unit", "pixel",
               "--size", size])
    err = capsys.readouterr().err.strip().splitlines()
    if size == "1.5":  # no integer: a usage error
        assert rc == 2 and len(err) == 1 and "--size: an integer expected" in err[0]
    else:
        assert rc == 1 and err == [f"slicer: error: --size must be a positive integer, got {size}"]
