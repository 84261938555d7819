"""Slicing in a geometry shader gives the CPU slicer's triangles and images.

The GPU path classifies vertices with the CPU kernel's exact integer plane
ranks, so triangle counts (a GL primitives query) must be *equal*; positions
and scalars are float32 there, so images agree to float32 rounding except
where a pixel centre lies within rounding of a cross-section's outline.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _meshes import box_mesh, delaunay_mesh, random_direction, up_for
from slicer.errors import RenderError
from slicer.slicing import draw_plan, slice_mesh
from slicer.planes.spacing import depth_range, make_regions
from slicer.colour.transfer import TransferFunction
from slicer.model.view import View
from slicer.planes.regions import ZRegions

#: Per-channel difference allowed between the two paths on pixels away from
#: outlines (float32 vertex positions and scalars: about 1e-7 relative).
PIXEL_ATOL = 1e-5
#: Fraction of pixels allowed to differ more (a pixel centre within float32
#: rounding of a cross-section's outline is covered by one path only).
EDGE_PIXEL_FRACTION = 2e-3


@pytest.fixture
def renderer(gl_renderer):
    """A 96 x 96 GL renderer that can slice on the GPU (skips when the context
    lacks OpenGL 4.3: GPU slicing's own requirement, with the reason)."""
    r = gl_renderer((96, 96))
    try:
        r.gpu_slicer()
    except RenderError as exc:
        pytest.skip(str(exc))
    return r


def tf_for(mesh):
    lo, hi = mesh.field_range()
    return TransferFunction(colors=[(0.0, "#2040ff"), (0.5, "#20ff40"), (1.0, "#ff2020")],
                            opacity=[(0.0, 0.3), (1.0, 2.0)], range=(lo, hi),
                            unit_distance=max(mesh.diagonal, 1e-9))


def compare(renderer, mesh, view, regions, clip=None):
    tf = tf_for(mesh)
    cpu = renderer.render(mesh, view, tf, regions, clip=clip)
    gpu = renderer.render(mesh, view, tf, regions, clip=clip, slicing="gpu")
    assert gpu.n_triangles == cpu.n_triangles
    assert gpu.n_planes == cpu.n_planes
    d = np.abs(gpu.rgba - cpu.rgba).max(axis=2)
    assert np.mean(d > PIXEL_ATOL) <= EDGE_PIXEL_FRACTION, d.max()
    return cpu, gpu


def test_default_mesh_several_views(renderer, default_mesh):
    for az, el, n in ((0, 0, 32), (30, 20, 17), (70, -40, 64)):
        view = View.default(default_mesh, azimuth=az, elevation=el)
        cpu, _ = compare(renderer, default_mesh, view, n)
        assert cpu.n_triangles > 1000 and cpu.alpha.max() > 0.05


def test_clip_draws_only_the_kept_planes(renderer, default_mesh):
    view = View.default(default_mesh, azimuth=10)
    regions = make_regions(default_mesh, view, regions=24)
    near, far = regions.planes[6], regions.planes[15]
    cpu, gpu = compare(renderer, default_mesh, view, regions, clip=(near, far))
    full = slice_mesh(default_mesh, view, regions)
    assert 0 < gpu.n_triangles < full.n_triangles and gpu.n_planes == 10


def test_planes_through_vertices_are_welded_like_the_cpu(renderer):
    """Grid vertices exactly on planes: welded crossings, zero-area triangles dropped."""
    n = (4, 3, 4)
    mesh = box_mesh(n, hi=tuple(float(k) for k in n))
    view = View.create((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), focal_point=(0.0, 0.0, 0.0),
                       parallel_scale=5.0)  # depth = z: planes at 1, 2, 3 hit the grid
    regions = ZRegions.from_bounds(np.concatenate([[0.0], np.arange(n[2]) + 0.5, [4.0]]))
    stack = slice_mesh(mesh, view, regions)
    assert ((stack.weights == 0) | (stack.weights == 1)).sum() == 3 * 5 * 4
    compare(renderer, mesh, view, regions)
    # planes exactly at the faces too (uniform regions over twice the layers)
    compare(renderer, mesh, view, ZRegions.uniform_regions(0.0, 4.0, 8))


@settings(max_examples=8, deadline=None,  # one renderer for all examples: frames are independent
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), n=st.integers(1, 40))
def test_random_meshes_and_views(renderer, seed, n):
    rng = np.random.default_rng(seed)
    mesh = delaunay_mesh(int(rng.integers(10, 60)), seed=seed)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    compare(renderer, mesh, view, n)


def test_non_uniform_regions(renderer):
    mesh = box_mesh((3, 3, 3), jitter=0.25, seed=3)
    view = View.default(mesh, azimuth=25, elevation=15)
    z0, z1 = depth_range(mesh, view)
    bounds = z0 + (z1 - z0) * np.array([0.0, 0.05, 0.1, 0.3, 0.32, 0.7, 1.0])
    compare(renderer, mesh, view, ZRegions.from_bounds(bounds))


def test_draw_plan_lists_exactly_the_cut_pairs(default_mesh):
    """Commands run back to front and cover each cut tet-plane pair once."""
    view = View.default(default_mesh, azimuth=40, elevation=10)
    regions = make_regions(default_mesh, view, regions=20)
    plan = draw_plan(default_mesh, view, regions)
    pairs = set()
    for count, first, plane in plan.commands:
        for t in plan.tet_order[first:first + count]:
            pairs.add((int(t), int(plane)))
    assert len(pairs) == plan.n_pairs == plan.commands[:, 0].sum()
    z = view.depth(default_mesh.points)[default_mesh.tets]
    p = regions.planes
    cut = (z.min(axis=1)[:, None] < p) & (z.max(axis=1)[:, None] >= p)
    assert pairs == {(int(t), int(k)) for t, k in zip(*np.nonzero(cut))}
    assert np.all(np.diff(plan.commands[:, 2]) <= 0)  # far to near


def test_gpu_slicing_reuses_the_uploaded_mesh(renderer, default_mesh):
    tf = tf_for(default_mesh)
    view = View.default(default_mesh)
    renderer.render(default_mesh, view, tf, 8, slicing="gpu")
    tets = renderer.gpu_slicer().buffers["tets"]
    renderer.render(default_mesh, view.azimuth(30), tf, 8, slicing="gpu")
    assert renderer.gpu_slicer().buffers["tets"] is tets
    with pytest.raises(RenderError, match="z-region"):
        renderer.render(default_mesh, view, tf, 8, slicing="gpu", method="brute")
    with pytest.raises(RenderError, match="slicing must be one of"):
        renderer.render(default_mesh, view, tf, 8, slicing="shader")


# --------------------------------------------------- frame optimisations
#: Stated tolerance of the corrected LUT (opacity correction folded into the LUT).
CORRECTED_LUT_ATOL = 2e-5


def test_corrected_lut_is_within_its_tolerance(renderer, default_mesh):
    tf = tf_for(default_mesh)
    view = View.default(default_mesh, azimuth=15)
    exact = renderer.render(default_mesh, view, tf, 24)
    fast = renderer.render(default_mesh, view, tf, 24, corrected_lut=True)
    d = np.abs(fast.rgba - exact.rgba).max()
    assert 0 < d <= CORRECTED_LUT_ATOL   # really the other shader, and close
    # non-uniform spacing: the option does not apply, the image is the exact one
    z0, z1 = depth_range(default_mesh, view)
    regions = ZRegions.from_bounds(z0 + (z1 - z0) * np.array([0, 0.2, 0.25, 0.6, 1.0]))
    a = renderer.render(default_mesh, view, tf, regions)
    b = renderer.render(default_mesh, view, tf, regions, corrected_lut=True)
    np.testing.assert_array_equal(a.rgba, b.rgba)
