"""Two-level z-regions (slicer.slicing.bricked): bricked slicing equals flat slicing bit
for bit (stacks and statistics), images too; ``tets_examined`` against a brute count."""

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import slicer
from slicer.constants import PLANE_SNAP_RTOL
from slicer.errors import SlicingError
from slicer.slicing import bricks_setting, slice_mesh
from slicer.planes.spacing import make_regions
from slicer.model.view import View
from slicer.planes.regions import ZRegions

from _meshes import box_mesh, delaunay_mesh

ARRAYS = ("vertices", "scalars", "edge_ids", "weights", "triangles", "vertex_offsets",
          "triangle_offsets", "plane_depths", "plane_spacing", "plane_ids")


def assert_same(a, b):
    for f in ARRAYS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), f
    assert a.stats == b.stats


def _view(mesh, az, el, perspective):
    return View.default(mesh, azimuth=az, elevation=el,
                        projection="perspective" if perspective else "parallel")


def _regions(mesh, view, k, kind, seed):
    if kind == "uniform":
        return make_regions(mesh, view, regions=k)
    z = view.depth(mesh.points)
    lo, hi = float(z.min()), float(z.max())
    rng = np.random.default_rng(seed)
    if kind == "random":  # non-uniform widths
        inner = np.sort(rng.uniform(lo, hi, k - 1)) if k > 1 else np.zeros(0)
        b = np.unique(np.concatenate([[lo], inner, [hi]]))
        return ZRegions.from_bounds(b)
    # welded: every plane through a mesh vertex (a region centred on its depth)
    zs = np.unique(z)[1:-1]
    pick = np.sort(rng.choice(zs, size=min(k, len(zs)), replace=False))
    half = 0.25 * np.diff(np.concatenate([[lo], pick, [hi]])).min()
    b = np.unique(np.concatenate([[lo], (pick - half), (pick + half), [hi]]))
    return ZRegions.from_bounds(b)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(10, 70), b=st.integers(1, 64),
       az=st.floats(-180, 180), el=st.floats(-80, 80), k=st.integers(1, 24),
       perspective=st.booleans(), kind=st.sampled_from(["uniform", "random", "welded"]),
       clip=st.one_of(st.none(), st.tuples(st.floats(0, 1), st.floats(0, 1))))
def test_bricked_equals_flat(seed, n, b, az, el, k, perspective, kind, clip):
    mesh = delaunay_mesh(n, seed)
    view = _view(mesh, az, el, perspective)
    regions = _regions(mesh, view, k, kind, seed)
    if clip is not None:  # a window of the depth range
        z0, z1 = regions.z_min, regions.z_max
        a, c = sorted(clip)
        clip = (z0 + a * (z1 - z0), z0 + c * (z1 - z0))
    flat = slice_mesh(mesh, view, regions, clip=clip, bricks=0)
    bricked = slice_mesh(mesh, view, regions, clip=clip, bricks=b)
    assert_same(flat, bricked)
    assert flat.meta["bricks"]["tets_examined"] == mesh.n_tets
    assert bricked.meta["bricks"]["tets_per_brick"] == b


@pytest.mark.parametrize("kind", ["uniform", "welded"])
def test_bricked_equals_flat_jax(kind):
    mesh = delaunay_mesh(150, 3)
    view = _view(mesh, 30, 20, False)
    for k in (1, 5, 24):
        regions = _regions(mesh, view, k, kind, 1)
        assert_same(slice_mesh(mesh, view, regions, backend="jax", bricks=0),
                    slice_mesh(mesh, view, regions, backend="jax", bricks=16))


def test_structured_grid_with_planes_on_its_layers():
    """Planes through whole layers of grid points (welds everywhere), jittered or not."""
    for jitter in (0.0, 0.3):
        mesh = box_mesh((6, 5, 4), jitter=jitter, seed=2)
        view = View.default(mesh)                      # looks along an axis
        regions = ZRegions.from_bounds(np.linspace(-0.625, 0.625, 6))  # planes at z layers
        for clip in (None, (-0.2, 0.3)):
            assert_same(slice_mesh(mesh, view, regions, clip=clip, bricks=0),
                        slice_mesh(mesh, view, regions, clip=clip, bricks=7))


def _brute_examined(mesh, b, view, regions):
    """Tets of the bricks whose points' depth range (widened by the snap tolerance) holds
    a plane: from the points of each brick's tets, not from the stored boxes."""
    br = mesh.bricks(b)
    tol = PLANE_SNAP_RTOL * (regions.z_max - regions.z_min)
    z = view.depth(mesh.points)
    count = 0
    for i in range(br.count):
        zt = z[mesh.tets[br.order[br.offsets[i]:br.offsets[i + 1]]]]
        lo, hi = zt.min() - tol, zt.max() + tol
        if np.any((regions.planes >= lo) & (regions.planes <= hi)):
            count += br.offsets[i + 1] - br.offsets[i]
    return count


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 1000), b=st.integers(4, 64), k=st.integers(1, 8),
       az=st.floats(-180, 180))
def test_tets_examined_against_a_brute_count(seed, b, k, az):
    mesh = delaunay_mesh(150, seed)
    view = _view(mesh, az, 10, False)
    regions = make_regions(mesh, view, regions=k)
    st_ = slice_mesh(mesh, view, regions, bricks=b)
    info = st_.meta["bricks"]
    # the stored boxes contain the tets' points, so they may open a few bricks more
    brute = _brute_examined(mesh, b, view, regions)
    assert brute <= info["tets_examined"] <= mesh.n_tets
    assert info["count"] == mesh.bricks(b).count
    # at most the bricks whose stored box meets a plane with a wider margin
    br = mesh.bricks(b)
    wide = br.touched(view, regions.planes, tol=1e-6 * (regions.z_max - regions.z_min))
    assert info["tets_examined"] <= int(br.sizes[wide].sum())
    assert info["touched"] <= int(wide.sum())
    cut = mesh.n_tets - st_.stats.missed_tets
    assert cut <= info["tets_examined"]


def test_few_planes_open_few_bricks():
    """One plane through a 20x20x20 box opens a part of it (culling really culls; a
    brick's box spans about 4 cells, so its depth range about a fifth of the box's)."""
    mesh = box_mesh((20, 20, 20))
    view = View.default(mesh, azimuth=20, elevation=15)
    st_ = slice_mesh(mesh, view, 1, bricks=64)
    assert st_.meta["bricks"]["tets_examined"] < 0.4 * mesh.n_tets
    assert_same(st_, slice_mesh(mesh, view, 1, bricks=0))


def test_auto_is_flat_for_small_meshes_and_yagel_is_always_flat():
    mesh = delaunay_mesh(60, 1)
    view = View.default(mesh)
    assert slice_mesh(mesh, view, 4).meta["bricks"]["count"] == 0
    with bricks_setting(8):
        assert slice_mesh(mesh, view, 4).meta["bricks"]["tets_per_brick"] == 8
        assert slice_mesh(mesh, view, 4, method="yagel").meta["bricks"]["count"] == 0
    assert slice_mesh(mesh, view, 4).meta["bricks"]["count"] == 0


@pytest.mark.parametrize("bad", [-1, 1.5, "x", True])
def test_bad_bricks_is_one_error(bad):
    mesh = delaunay_mesh(30, 1)
    with pytest.raises(SlicingError, match="bricks must be"):
        slice_mesh(mesh, View.default(mesh), 4, bricks=bad)


def test_mesh_bricks_are_built_once():
    mesh = delaunay_mesh(50, 2)
    assert mesh.bricks(16) is mesh.bricks(16) and mesh.bricks(16) is not mesh.bricks(8)


@pytest.mark.parametrize("renderer", ["software", "gl"])
def test_render_images_equal(renderer, request):
    if renderer == "gl":
        request.getfixturevalue("gl_context")
    mesh = delaunay_mesh(200, 5)
    view = View.default(mesh, azimuth=40, elevation=30)
    imgs = [slicer.render(mesh, view, "viridis", regions=9, size=(48, 48), renderer=renderer,
                          bricks=b).rgba for b in (0, 12)]
    np.testing.assert_array_equal(imgs[0], imgs[1])


def test_cli_bricks_json(capsys):
    from slicer.cli import main
    out = {}
    for b in ("0", "32"):
        code = main(["render", "default", "--regions", "3", "--size", "32x32", "--repeat", "1",
                     "--renderer", "software", "--json", "--bricks", b])
        assert code == 0
        out[b] = json.loads(capsys.readouterr().out)
    assert out["0"]["bricks"] == {"count": 0, "touched": 0, "tets_per_brick": 0}
    assert out["0"]["tets_examined"] == 110_592
    br = out["32"]["bricks"]
    assert br["tets_per_brick"] == 32 and 0 < br["touched"] <= br["count"]
    assert out["32"]["tets_examined"] <= 110_592
    assert out["32"]["n_triangles"] == out["0"]["n_triangles"]
    code = main(["render", "default", "--bricks", "-3", "--json"])
    err = capsys.readouterr().err
    assert code != 0 and err.startswith("slicer: error:") and err.count("\n") == 1


def test_scene_key(tmp_path):
    from slicer.pipeline.scene import Scene
    p = tmp_path / "s.toml"
    p.write_text('[mesh]\nsource = "default"\n[slicing]\nregions = 4\nbricks = 64\n')
    s = Scene.load(p)
    assert s.bricks == 64 and s.to_dict()["slicing"]["bricks"] == 64
    p.write_text('[mesh]\nsource = "default"\n[slicing]\nbricks = "auto"\n')
    assert Scene.load(p).bricks is None
    p.write_text('[mesh]\nsource = "default"\n[slicing]\nbricks = -2\n')
    with pytest.raises(slicer.errors.SceneError):
        Scene.load(p)


# ------------------------------------------------------------------ streamed windows
@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(12, 60), b=st.integers(1, 48),
       az=st.floats(-180, 180), el=st.floats(-80, 80), k=st.integers(1, 16),
       w=st.integers(1, 6), perspective=st.booleans(),
       kind=st.sampled_from(["uniform", "random", "welded"]), tiny=st.booleans(),
       clip=st.one_of(st.none(), st.tuples(st.floats(0, 1), st.floats(0, 1))))
def test_streamed_bricked_equals_flat(seed, n, b, az, el, k, w, perspective, kind, tiny, clip):
    """Bricked windows (each opens only the bricks whose z-regions meet it, no pass
    over every tet) give the flat whole stack's image bit for bit, and its stats."""
    from slicer.renderers import software
    from slicer.renderers.stream import plan_stream, render_streamed
    mesh = delaunay_mesh(n, seed)
    view = _view(mesh, az, el, perspective)
    regions = _regions(mesh, view, k, kind, seed)
    _, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts(mesh, view=view, regions=regions)
    if clip is not None:
        z0, z1 = regions.z_min, regions.z_max
        a, c = sorted(clip)
        clip = (z0 + a * (z1 - z0), z0 + c * (z1 - z0))
    whole = slice_mesh(mesh, view, regions, clip=clip, bricks=0)
    ref = software.composite_stack(whole, view, tf, (24, 20))
    # tiny: a budget below one plane's cost (planes drawn in parts of their tets)
    kw = {"budget": 2_000, "stream": True} if tiny else {"window_planes": w}
    with bricks_setting(b):
        plan = plan_stream(mesh, view, regions, clip=clip, **kw)
        res = render_streamed(plan, "software", tf, (24, 20), volume=True)
    assert plan.bricks is not None and plan.pairs >= whole.stats.cut_pairs
    np.testing.assert_array_equal(res.rgba, ref.rgba)
    assert res.meta["stats"] == whole.stats
    assert res.meta["volume_estimate"] == whole.volume_estimate
    assert res.n_triangles == whole.n_triangles


def test_streamed_windows_open_only_their_bricks():
    """A window of one plane of many opens a part of the mesh: its tets are those of
    the bricks whose z-regions meet it (counted from the bricks), not every tet."""
    from slicer.renderers import stream
    mesh = box_mesh((16, 16, 16))
    view = View.default(mesh, azimuth=20, elevation=15)
    regions = make_regions(mesh, view, regions=40)
    with bricks_setting(32):
        plan = stream.plan_stream(mesh, view, regions, window_planes=1)
    bp = plan.bricks
    whole = slice_mesh(mesh, view, regions, bricks=0)
    for k0, k1 in plan.windows[::7]:
        opened = bp.opened(k0, k1)
        assert int(bp.bricks.sizes[opened].sum()) < 0.3 * mesh.n_tets
        st_ = stream.slice_window(plan, k0, k1)
        sub = whole.planes(k0, k1)
        np.testing.assert_array_equal(st_.triangles, sub.triangles)
        np.testing.assert_array_equal(st_.edge_ids, sub.edge_ids)


# ------------------------------------------------------------------ distributed slabs
@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), b=st.integers(2, 40), az=st.floats(-180, 180),
       k=st.integers(2, 14), cuts=st.lists(st.floats(0, 1), min_size=0, max_size=3),
       kind=st.sampled_from(["uniform", "random", "welded"]), perspective=st.booleans())
def test_distributed_slabs_bricked_equal_flat(seed, b, az, k, cuts, kind, perspective):
    """A slab's worker plans from the bricks and opens only the bricks whose z-regions
    meet its slab (no per-tet pass over the mesh): the same image bit for bit as the
    flat worker's, for the same slabs."""
    from unittest import mock

    from slicer.distributed.frame import render_distributed
    from slicer.renderers import stream
    mesh = delaunay_mesh(50, seed)
    view = _view(mesh, az, 20, perspective)
    regions = _regions(mesh, view, k, kind, seed)
    _, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts(mesh, view=view, regions=regions)
    n = regions.num_regions
    inner = sorted({int(c * n) for c in cuts} - {0, n})
    slabs = list(zip([0] + inner, inner + [n]))
    kw = dict(workers=0, slabs=slabs, size=(24, 20), renderer="software")
    with bricks_setting(0):
        flat = render_distributed(mesh, view, tf, regions, **kw)
    opened = []
    real = stream._BrickPlan.opened

    def spy(self, k0, k1, regions=False):
        ids = real(self, k0, k1, regions)
        opened.append((k0, k1, regions, ids))
        return ids
    with bricks_setting(b), mock.patch.object(stream, "_per_tet", side_effect=AssertionError), \
            mock.patch.object(stream._BrickPlan, "opened", spy):
        bricked = render_distributed(mesh, view, tf, regions, **kw)
    np.testing.assert_array_equal(flat.rgba, bricked.rgba)
    assert flat.n_triangles == bricked.n_triangles
    # each window of a slab opened only the bricks whose depth range meets its planes
    br = mesh.bricks(b)
    wide = 1e-6 * (regions.z_max - regions.z_min)
    for k0, k1, by_regions, ids in opened:
        assert not by_regions and any(a <= k0 and k1 <= c for a, c in slabs)
        mask = np.zeros(br.count, bool)
        mask[ids] = True
        assert not np.any(mask & ~br.touched(view, regions.planes[k0:k1], tol=wide))


# ------------------------------------------------------------ quality pilots, time steps
@pytest.mark.parametrize("b", [7, 64])
def test_quality_pilots_bricked_equal_flat(b):
    """A quality target's pilots and final render sliced bricked: the same stacks bit
    for bit, the same image and plane count as flat; the setting is kept for the
    refinements (made by the nested stack after its making)."""
    from slicer.io.default_mesh import default_mesh
    from slicer.planes.quality import NestedStack, PlaneLattice, render_to_target
    from slicer.renderers.software import composite_stack
    mesh = default_mesh(6, 10, 5)
    view = View.default(mesh, azimuth=30, elevation=20)
    _, mesh, view, tf, _ = slicer.pipeline.front.resolve_parts(mesh, view=view)
    out = {}
    for bb in (0, b):
        stacks = []

        def draw(s):
            stacks.append(s)
            return composite_stack(s, view, tf, (32, 32))
        res, rep = render_to_target(mesh, view, tf, draw, quality=2.0, bricks=bb, start=5)
        out[bb] = res, rep, stacks
    (r0, p0, s0), (r1, p1, s1) = out[0], out[b]
    np.testing.assert_array_equal(r0.rgba, r1.rgba)
    assert p0.n_planes == p1.n_planes and len(s0) == len(s1)
    for x, y in zip(s0, s1):
        assert_same(x, y)
    assert s1[0].meta["bricks"]["tets_per_brick"] == b      # (merged stacks keep no meta)
    z = view.depth(mesh.points)
    with bricks_setting(b):
        nested = NestedStack(mesh, view, PlaneLattice.uniform(z.min(), z.max()), 4)
    nested.refine(3)                                  # outside the setting's block
    assert nested.kw["bricks"] == b
    flat = NestedStack(mesh, view, PlaneLattice.uniform(z.min(), z.max()), 4, bricks=0)
    flat.refine(3)
    assert_same(nested.stack, flat.stack)


def test_time_steps_bricked_equal_flat_and_share_the_bricks():
    """Every step of a series sliced bricked equals the flat step; the steps of one
    geometry build the bricks once."""
    from slicer.io import TimeSeries
    from slicer.io.default_mesh import default_mesh
    from slicer.renderers.steps import StepRenderer
    mesh = default_mesh(6, 10, 5)
    times = np.linspace(0.0, 1.0, 4)
    series = TimeSeries.from_function(
        mesh, times, lambda k: {"w": np.sin(4 * mesh.points[:, 0] - 3 * times[k])})
    view = View.default(mesh, azimuth=-25, elevation=30)
    _, _, view, tf, _ = slicer.pipeline.front.resolve_parts(mesh, view=view)
    tf = tf.with_range(-1.0, 1.0)
    flat = StepRenderer(series, view, tf, 9, renderer="software", size=(32, 24), bricks=0)
    with bricks_setting(5):
        bricked = StepRenderer(series, view, tf, 9, renderer="software", size=(32, 24))
    for k in range(len(times)):
        a, c = flat.reslice(k), bricked.reslice(k)
        np.testing.assert_array_equal(a.rgba, c.rgba)
        assert_same(a.meta["stack"], c.meta["stack"])
        assert c.meta["stack"].meta["bricks"]["tets_per_brick"] == 5
    first = series.mesh_at(0).bricks(5)
    assert all(series.mesh_at(k).bricks(5) is first for k in range(len(times)))


# ------------------------------------------------------------------ the exact reference
@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 1000), b=st.integers(2, 30), az=st.floats(-180, 180),
       zoom=st.floats(0.5, 4.0), clip=st.one_of(st.none(), st.tuples(st.floats(0, 1),
                                                                    st.floats(0, 1))))
def test_reference_bricked_equals_flat(seed, b, az, zoom, clip):
    """The exact reference with bricks opens only the bricks whose box meets the
    image's rays and the clip range: the same image bit for bit, no more pairs."""
    from dataclasses import replace as dc_replace

    from slicer.renderers.reference import render_reference
    mesh = delaunay_mesh(40, seed)
    view = _view(mesh, az, 25, False)
    view = dc_replace(view, parallel_scale=view.parallel_scale / zoom)   # zoomed in: off-image
    _, mesh, view, tf, _ = slicer.pipeline.front.resolve_parts(mesh, view=view)
    if clip is not None:
        z = view.depth(mesh.points)
        a, c = sorted(clip)
        clip = (z.min() + a * np.ptp(z), z.min() + c * np.ptp(z))
    flat = render_reference(mesh, view, tf, (20, 16), clip=clip)
    with bricks_setting(b):
        bricked = render_reference(mesh, view, tf, (20, 16), clip=clip)
    np.testing.assert_array_equal(flat.rgba, bricked.rgba)
    assert bricked.meta["stats"]["pairs"] <= flat.meta["stats"]["pairs"]
    assert bricked.meta["stats"]["segments"] == flat.meta["stats"]["segments"]


def test_reference_leaves_closed_the_bricks_off_the_image_and_the_clip():
    from dataclasses import replace as dc_replace

    from slicer.renderers.reference import render_reference
    mesh = box_mesh((8, 8, 8), jitter=0.2, seed=1)
    view = View.default(mesh, azimuth=30, elevation=20)
    view = dc_replace(view, parallel_scale=view.parallel_scale / 3)
    _, mesh, view, tf, _ = slicer.pipeline.front.resolve_parts(mesh, view=view)
    z = view.depth(mesh.points)
    clip = (z.min() + 0.4 * np.ptp(z), z.min() + 0.6 * np.ptp(z))
    flat = render_reference(mesh, view, tf, (16, 16), clip=clip)
    with bricks_setting(16):
        bricked = render_reference(mesh, view, tf, (16, 16), clip=clip)
    np.testing.assert_array_equal(flat.rgba, bricked.rgba)
    assert bricked.meta["stats"]["pairs"] < 0.8 * flat.meta["stats"]["pairs"]
    assert flat.rgba[..., 3].max() > 0.1            # something was drawn
