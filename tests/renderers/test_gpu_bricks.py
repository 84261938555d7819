"""GPU slicing over bricks: the same image as the flat GPU plan bit for bit, the CPU
slicer's triangle counts, and a truthful ``"bricks"`` record.

Exact pairs (the default) rank only the touched bricks' tets: the flat plan, array
for array. Brick ranges (``GpuSlicer.draw_ranges``, slicer.slicing.brick_draw_plan)
draw, per plane, every tet of every brick whose depth range meets the plane; the shader emits nothing for a tet the plane does not cut, so each plane
gets the flat plan's triangles. Within a plane they come in brick order instead of
by tet id: the sections of one plane do not overlap, so the blend is the same.
"""

import json
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _meshes import box_mesh, delaunay_mesh
from slicer.errors import RenderError
from slicer.slicing import brick_draw_plan, bricks_setting, draw_plan, slice_mesh
from slicer.slicing._cases import plane_range
from slicer.slicing.plan import brick_runs
from slicer.planes.spacing import make_regions
from slicer.colour.transfer import TransferFunction
from slicer.model.view import View
from slicer.planes.regions import ZRegions

#: As tests/renderers/test_gpu_slicing.py: GPU against CPU slicing (float32 positions).
PIXEL_ATOL = 1e-5
EDGE_PIXEL_FRACTION = 2e-3


@pytest.fixture
def renderer(gl_renderer):
    """A 64 x 64 GL renderer that can slice on the GPU (skips, with the reason, when
    the context lacks OpenGL 4.3)."""
    r = gl_renderer((64, 64))
    try:
        r.gpu_slicer()
    except RenderError as exc:
        pytest.skip(str(exc))
    return r


@contextmanager
def drawing_ranges(renderer, on=True):
    """Brick ranges instead of exact pairs inside the block (restored after)."""
    g = renderer.gpu_slicer()
    before, g.draw_ranges = g.draw_ranges, on
    try:
        yield
    finally:
        g.draw_ranges = before


def tf_for(mesh):
    lo, hi = mesh.field_range()
    return TransferFunction(colors=[(0.0, "#2040ff"), (0.5, "#20ff40"), (1.0, "#ff2020")],
                            opacity=[(0.0, 0.3), (1.0, 2.0)], range=(lo, hi),
                            unit_distance=max(mesh.diagonal, 1e-9))


def _regions(mesh, view, k, kind, seed):
    if kind == "uniform":
        return make_regions(mesh, view, regions=k)
    z = view.depth(mesh.points)
    lo, hi = float(z.min()), float(z.max())
    rng = np.random.default_rng(seed)
    if kind == "random":
        inner = np.sort(rng.uniform(lo, hi, k - 1)) if k > 1 else np.zeros(0)
        return ZRegions.from_bounds(np.unique(np.concatenate([[lo], inner, [hi]])))
    zs = np.unique(z)[1:-1]   # welded: planes through mesh vertices
    pick = np.sort(rng.choice(zs, size=min(k, len(zs)), replace=False))
    half = 0.25 * np.diff(np.concatenate([[lo], pick, [hi]])).min()
    return ZRegions.from_bounds(np.unique(np.concatenate([[lo], pick - half, pick + half,
                                                         [hi]])))


def _clip(regions, clip):
    if clip is None:
        return None
    z0, z1 = regions.z_min, regions.z_max
    a, c = sorted(clip)
    return z0 + a * (z1 - z0), z0 + c * (z1 - z0)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), n=st.integers(10, 80), b=st.integers(1, 48),
       az=st.floats(-180, 180), el=st.floats(-80, 80), k=st.integers(1, 20),
       perspective=st.booleans(), kind=st.sampled_from(["uniform", "random", "welded"]),
       clip=st.one_of(st.none(), st.tuples(st.floats(0, 1), st.floats(0, 1))),
       ranges=st.booleans())
def test_bricked_gpu_equals_flat_gpu_and_cpu(renderer, seed, n, b, az, el, k, perspective,
                                             kind, clip, ranges):
    mesh = delaunay_mesh(n, seed)
    view = View.default(mesh, azimuth=az, elevation=el,
                        projection="perspective" if perspective else "parallel")
    regions = _regions(mesh, view, k, kind, seed)
    clip = _clip(regions, clip)
    tf = tf_for(mesh)
    flat = renderer.render(mesh, view, tf, regions, clip=clip, slicing="gpu", bricks=0)
    with drawing_ranges(renderer, ranges):
        bricked = renderer.render(mesh, view, tf, regions, clip=clip, slicing="gpu", bricks=b)
    np.testing.assert_array_equal(bricked.rgba, flat.rgba)
    assert bricked.n_triangles == flat.n_triangles and bricked.n_planes == flat.n_planes
    assert flat.meta["bricks"]["tets_examined"] == mesh.n_tets
    assert bricked.meta["bricks"]["tets_per_brick"] == b
    cpu = renderer.render(mesh, view, tf, regions, clip=clip, bricks=b)
    assert cpu.n_triangles == bricked.n_triangles
    d = np.abs(bricked.rgba - cpu.rgba).max(axis=2)
    assert np.mean(d > PIXEL_ATOL) <= EDGE_PIXEL_FRACTION, d.max()
    # the CPU opens the same bricks: the same record
    assert cpu.meta["stack"].meta["bricks"] == bricked.meta["bricks"]


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 1000), b=st.integers(1, 40), k=st.integers(1, 12),
       az=st.floats(-180, 180), perspective=st.booleans(),
       clip=st.one_of(st.none(), st.tuples(st.floats(0, 1), st.floats(0, 1))))
def test_plan_of_the_touched_tets_is_the_flat_plan(seed, b, k, az, perspective, clip):
    from slicer.slicing.bricked import open_bricks
    mesh = delaunay_mesh(100, seed)
    view = View.default(mesh, azimuth=az, elevation=20,
                        projection="perspective" if perspective else "parallel")
    regions = make_regions(mesh, view, regions=k)
    clip = _clip(regions, clip)
    opened = open_bricks(mesh.bricks(b), view, regions, *plane_range(regions, clip))
    flat = draw_plan(mesh, view, regions, clip=clip)
    sub = draw_plan(mesh, view, regions, clip=clip, tets=opened.tets)
    for f in ("vertex_ranks", "tet_order", "commands"):
        a, c = getattr(flat, f), getattr(sub, f)
        assert a.dtype == c.dtype and np.array_equal(a, c), f
    assert flat.n_pairs == sub.n_pairs


@pytest.mark.parametrize("blending", ["maximum", "average"])
@pytest.mark.parametrize("ranges", [False, True])
def test_bricked_blending_modes_equal_flat(renderer, blending, ranges):
    mesh = box_mesh((7, 6, 5), jitter=0.3, seed=4)
    view = View.default(mesh, azimuth=25, elevation=35)
    tf = tf_for(mesh)
    with bricks_setting(0):
        flat = renderer.render_gpu_variant(mesh, view, 5, tf, blending=blending)
    with bricks_setting(10), drawing_ranges(renderer, ranges):
        bricked = renderer.render_gpu_variant(mesh, view, 5, tf, blending=blending)
    assert bricked.meta["bricks"]["tets_per_brick"] == 10
    assert bricked.n_triangles == flat.n_triangles > 0
    np.testing.assert_array_equal(bricked.rgba, flat.rgba)


def _pairs_flat(plan):
    """The (tet, plane) pairs of a flat draw plan."""
    out = set()
    for count, first, k in plan.commands:
        out.update((int(t), int(k)) for t in plan.tet_order[first:first + count])
    return out


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), b=st.integers(1, 40), k=st.integers(1, 12),
       az=st.floats(-180, 180), el=st.floats(-80, 80), perspective=st.booleans(),
       clip=st.one_of(st.none(), st.tuples(st.floats(0, 1), st.floats(0, 1))))
def test_brick_plan_covers_every_cut_pair_once(seed, b, k, az, el, perspective, clip):
    """Every pair of the flat plan is drawn, no pair twice, each command a whole run of
    bricks that meet its plane, far to near; ``tets_examined`` counts the drawn tets."""
    mesh = delaunay_mesh(120, seed)
    view = View.default(mesh, azimuth=az, elevation=el,
                        projection="perspective" if perspective else "parallel")
    regions = make_regions(mesh, view, regions=k)
    clip = _clip(regions, clip)
    br = mesh.bricks(b)
    flat = draw_plan(mesh, view, regions, clip=clip)
    plan = brick_draw_plan(mesh, view, regions, br, clip=clip)
    np.testing.assert_array_equal(plan.vertex_ranks, flat.vertex_ranks)
    pairs = [(int(t), int(kk)) for count, first, kk in plan.commands
             for t in br.order[first:first + count]]
    assert len(pairs) == len(set(pairs)) == plan.n_pairs
    assert _pairs_flat(flat) <= set(pairs)
    planes = plan.commands[:, 2]
    assert np.all(np.diff(planes) <= 0)
    k0, k1 = plane_range(regions, clip)
    assert np.all((planes >= k0) & (planes < k1))
    starts = np.searchsorted(br.offsets, plan.commands[:, 1])
    assert np.array_equal(br.offsets[starts], plan.commands[:, 1])   # whole bricks
    drawn = np.zeros(br.count, bool)
    for (count, first, kk), s in zip(plan.commands, starts):
        e = int(np.searchsorted(br.offsets, first + count))
        assert br.offsets[e] == first + count
        drawn[s:e] = True
    info = plan.info
    assert info["touched"] == int(drawn.sum()) and info["count"] == br.count
    assert info["tets_examined"] == int(br.sizes[drawn].sum())


@settings(max_examples=200, deadline=None)
@given(data=st.data(), nb=st.integers(0, 12), nk=st.integers(1, 9))
def test_brick_runs_against_a_brute_scan(data, nb, nk):
    f = np.array(data.draw(st.lists(st.integers(-1, nk + 1), min_size=nb, max_size=nb)), int)
    ln = np.array(data.draw(st.lists(st.integers(-1, 5), min_size=nb, max_size=nb)), int)
    k0 = data.draw(st.integers(0, nk - 1))
    k1 = data.draw(st.integers(k0, nk))
    last = f + ln
    k, s, e = brick_runs(f, last, k0, k1)
    expect = []
    for kk in range(k1 - 1, k0 - 1, -1):
        hold = [bool(f[i] <= kk < last[i]) for i in range(nb)] + [False]
        i = 0
        while i < nb:
            if hold[i]:
                j = i
                while hold[j + 1]:
                    j += 1
                expect.append((kk, i, j))
                i = j
            i += 1
    assert list(zip(k.tolist(), s.tolist(), e.tolist())) == expect


def test_auto_draws_bricks_only_where_few_are_touched(renderer, default_mesh):
    """``auto`` on a mesh of >= BRICK_AUTO_MIN_TETS tets: bricks at one plane (few
    touched), the flat plan at many (``tets_examined`` every tet); the image the same,
    the record the CPU's."""
    mesh = default_mesh                    # 110,592 tets
    view = View.default(mesh, azimuth=90)
    tf = tf_for(mesh)
    one = renderer.render(mesh, view, tf, 1, slicing="gpu")
    assert one.meta["bricks"]["count"] > 0
    assert one.meta["bricks"]["tets_examined"] < 0.25 * mesh.n_tets
    assert one.meta["bricks"] == slice_mesh(mesh, view, 1).meta["bricks"]
    np.testing.assert_array_equal(
        one.rgba, renderer.render(mesh, view, tf, 1, slicing="gpu", bricks=0).rgba)
    many = renderer.render(mesh, view, tf, 40, slicing="gpu")
    assert many.meta["bricks"]["tets_examined"] == mesh.n_tets


def test_cli_json_of_gpu_slicing(capsys, renderer):
    """``--slicing gpu --json`` reports the bricks the GPU drew: the CPU's record."""
    from slicer.cli import main
    out = {}
    for slicing in ("cpu", "gpu"):
        for b in ("0", "48"):
            code = main(["render", "default", "--regions", "3", "--size", "32x32",
                         "--repeat", "1", "--json", "--slicing", slicing, "--bricks", b])
            assert code == 0
            out[slicing, b] = json.loads(capsys.readouterr().out)
    for b in ("0", "48"):
        for key in ("bricks", "tets_examined", "n_triangles"):
            assert out["gpu", b][key] == out["cpu", b][key], key
    assert out["gpu", "0"]["tets_examined"] == 110_592
    assert 0 < out["gpu", "48"]["tets_examined"] < 110_592


def test_slicing_a_mesh_and_then_another_reuploads_the_brick_order(renderer):
    a, c = delaunay_mesh(60, 1), delaunay_mesh(70, 2)
    for mesh in (a, c, a, c):
        view = View.default(mesh, azimuth=30)
        tf = tf_for(mesh)
        with drawing_ranges(renderer):
            got = renderer.render(mesh, view, tf, 6, slicing="gpu", bricks=8)
        ref = slice_mesh(mesh, view, 6, bricks=0)
        assert got.n_triangles == ref.n_triangles


def test_release_frees_every_buffer_and_vertex_array_of_the_bricks(gl_context):
    from slicer.renderers.gl import Renderer, live_objects
    before = live_objects()
    r = Renderer((16, 16))
    try:
        r.gpu_slicer()
    except RenderError as exc:
        r.release()
        pytest.skip(str(exc))
    mesh = delaunay_mesh(50, 3)
    view, tf = View.default(mesh), tf_for(mesh)
    for ranges in (True, False):
        with drawing_ranges(r, ranges):
            r.render(mesh, view, tf, 4, slicing="gpu", bricks=8)
            with bricks_setting(8):
                r.render_gpu_variant(mesh, view, 4, tf, blending="maximum")
    r.release()
    assert live_objects() == before
