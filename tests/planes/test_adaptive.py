"""Adaptive slicing (the paper's section 5) and missed cells."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slicer.planes.adaptive import _spread, adaptive_regions, importance_profile
from slicer.io.structured import structured_tets
from slicer.errors import SlicingError
from slicer.model.mesh import TetMesh
from slicer.slicing import slice_mesh
from slicer.planes.spacing import depth_range, nyquist_count
from slicer.colour.transfer import TransferFunction
from slicer.model.view import View


def _graded(nz_fine=12, field=None):
    """A slab whose cells are 10x thinner in depth in its middle third."""
    x = np.linspace(-1, 1, 7)
    zc = np.linspace(-1, -1 / 3, 5)
    zf = np.linspace(-1 / 3, 1 / 3, nz_fine + 1)
    zz = np.concatenate([zc, zf[1:], -zc[::-1][1:]])
    g = np.stack(np.meshgrid(x, x, zz, indexing="ij"), -1)
    pts = g.transpose(2, 1, 0, 3).reshape(-1, 3)
    f = pts[:, 0] * 0.0 + 0.5 if field is None else field(pts)
    return TetMesh.from_arrays(pts, structured_tets((7, 7, len(zz))), {"s": f})


def _tf(opacity):
    return TransferFunction(((0, "#0000ff"), (1, "#ff0000")), opacity, range=(0, 1))


def test_spread_conserves_mass():
    rng = np.random.default_rng(0)
    edges = np.linspace(0, 1, 33)
    lo = rng.random(500) * 0.9
    hi = lo + rng.random(500) * 0.3 * (rng.random(500) > 0.2)
    hi = np.minimum(hi, 1.0)
    m = rng.random(500)
    out = _spread(edges, lo, hi, m)
    assert out.sum() == pytest.approx(m.sum(), rel=1e-12)
    assert np.all(out >= -1e-12)
    # one item over [0.25, 0.5]: a quarter of the edges' span, uniformly
    one = _spread(edges, np.array([0.25]), np.array([0.5]), np.array([8.0]))
    np.testing.assert_allclose(one[8:16], 1.0)
    assert one[:8].sum() == 0 and one[16:].sum() == 0


@pytest.mark.parametrize("use_tf", [False, True])
def test_budget_bounds_and_limits(use_tf):
    mesh = _graded(field=lambda p: 0.5 + 0.4 * p[:, 2])
    view = View.default(mesh)
    nyq = nyquist_count(mesh, view)
    z0, z1 = depth_range(mesh, view)
    tf = _tf(((0, 0.5), (1, 2.0))) if use_tf else None
    for budget in (12, 20, nyq - 1):
        r = adaptive_regions(mesh, view, budget, tf=tf, relaxed=8)
        assert r.num_regions == budget and not r.uniform
        assert r.bounds[0] == z0 and r.bounds[-1] == z1
        sp = r.spacing
        assert sp.min() >= (z1 - z0) / nyq * (1 - 1e-9)
        assert sp.max() <= (z1 - z0) / 8 * (1 + 1e-9)
    u = adaptive_regions(mesh, view, nyq + 3, tf=tf)
    assert u.uniform and u.num_regions == nyq + 3


def test_fine_where_cells_are_thin_along_depth():
    mesh = _graded()
    view = View.default(mesh)          # looking down -z: depth = -z
    r = adaptive_regions(mesh, view, 30, relaxed=6)
    mid = np.abs(r.planes) < 1 / 3
    assert r.spacing[mid].max() < r.spacing[~mid].min()
    # seen from the side (depth = x) the cells are uniform: so is the spacing
    side = View.default(mesh, azimuth=90)
    rs = adaptive_regions(mesh, side, 30, relaxed=6)
    assert rs.spacing.max() / rs.spacing.min() < 1.2


def test_fine_where_the_tf_varies_along_depth_and_coarse_where_transparent():
    # scalar = depth position; the TF is transparent for s < 0.5 and ramps above it
    mesh = _graded(nz_fine=12, field=lambda p: 0.5 + 0.5 * p[:, 2])
    view = View.default(mesh)          # depth = -z: s < 0.5 is the far half
    tf = _tf(((0, 0.0), (0.5, 0.0), (0.75, 4.0), (1, 0.5)))
    r = adaptive_regions(mesh, view, 20, tf=tf, relaxed=6)
    far = r.planes > 0.05
    near = r.planes < -0.05
    assert r.spacing[near].mean() < 0.5 * r.spacing[far].mean()
    assert r.spacing[far].max() == pytest.approx((r.z_max - r.z_min) / 6, rel=1e-6)
    # more planes than the model can use: the spare ones tighten the transparent part,
    # never going below the Nyquist spacing
    r2 = adaptive_regions(mesh, view, 30, tf=tf, relaxed=6)
    nyq = nyquist_count(mesh, view)
    assert r2.num_regions == 30
    assert r2.spacing.min() >= (r2.z_max - r2.z_min) / nyq * (1 - 1e-9)
    assert r2.spacing[r2.planes > 0.05].max() < r.spacing[far].max()


def test_min_spacing_below_nyquist():
    """Without the Nyquist floor the important depths may go finer than Nyquist."""
    mesh = _graded(field=lambda p: 0.5 + 0.4 * p[:, 2])
    view = View.default(mesh)
    nyq = nyquist_count(mesh, view)
    z0, z1 = depth_range(mesh, view)
    ds_o = (z1 - z0) / nyq
    tf = _tf(((0, 0.0), (0.5, 0.0), (0.75, 4.0), (1, 0.5)))
    r = adaptive_regions(mesh, view, nyq - 2, tf=tf, relaxed=6, min_spacing=ds_o / 4)
    assert r.num_regions == nyq - 2
    assert r.spacing.min() < ds_o and r.spacing.min() >= ds_o / 4 * (1 - 1e-9)
    with pytest.raises(SlicingError):
        adaptive_regions(mesh, view, 10, min_spacing=0.0)


def test_model_error_below_uniform():
    mesh = _graded(field=lambda p: 0.5 + 0.45 * np.sin(3 * p[:, 2]) * np.cos(p[:, 0]))
    view = View.default(mesh, elevation=10)
    tf = _tf(((0, 0.2), (0.5, 3.0), (1, 0.4)))
    prof = importance_profile(mesh, view, tf=tf)
    z0, z1 = depth_range(mesh, view)
    for budget in (16, 24, 40):
        ad = adaptive_regions(mesh, view, budget, tf=tf, relaxed=8, profile=prof)
        centres = 0.5 * (prof.edges[1:] + prof.edges[:-1])
        sp_ad = ad.spacing[np.clip(np.searchsorted(ad.bounds, centres) - 1, 0, budget - 1)]
        sp_un = np.full(len(centres), (z1 - z0) / budget)
        assert prof.error(sp_ad) < prof.error(sp_un)


def test_adaptive_regions_render_constant_slab_exactly():
    """Per-plane spacing: a constant slab composites to 1 - exp(-alpha L / unit) whatever the
    non-uniform spacing (the software compositor, the renderer's oracle)."""
    from slicer.renderers.software import composite_stack
    mesh = _graded()
    view = View.default(mesh)
    tf = TransferFunction(((0, "#ffffff"), (1, "#ffffff")), ((0, 0.7), (1, 0.7)), range=(0, 1))
    r = adaptive_regions(mesh, view, 20, relaxed=5)
    img = composite_stack(slice_mesh(mesh, view, r), view, tf, (16, 16))
    xy = view.pixel_centers(16, 16)
    inside = (np.abs(xy[..., 0]) < 0.99) & (np.abs(xy[..., 1]) < 0.99)
    a = float(np.float32(0.7))  # the LUT's float32 value
    np.testing.assert_allclose(img.rgba[..., 3][inside], 1 - np.exp(-a * 2.0), rtol=1e-9)


def test_bad_budget():
    mesh = _graded()
    view = View.default(mesh)
    for bad in (0, -3, 2.5, "10", True):
        with pytest.raises(SlicingError):
            adaptive_regions(mesh, view, bad)
    with pytest.raises(SlicingError):
        adaptive_regions(mesh, view, 10, relaxed=0)


# ------------------------------------------------------------------ missed cells
def _brute_missed(mesh, view, regions):
    """Tets with no plane strictly inside their depth range (and, for a plane through a
    vertex exactly, none with three vertices on it: these give a face-sized triangle).
    Depths within PLANE_SNAP_RTOL * extent of a plane count as on it, as the slicer's."""
    from slicer.constants import PLANE_SNAP_RTOL
    z = view.depth(mesh.points)
    p = regions.planes
    near = p[np.clip(np.searchsorted(p, z), 0, len(p) - 1)]
    near2 = p[np.clip(np.searchsorted(p, z) - 1, 0, len(p) - 1)]
    tol = PLANE_SNAP_RTOL * (regions.z_max - regions.z_min)
    z = np.where(np.abs(z - near) <= tol, near, np.where(np.abs(z - near2) <= tol, near2, z))
    tz = z[mesh.tets]
    zmin, zmax = tz.min(1), tz.max(1)
    p = regions.planes
    inside = (p[None, :] > zmin[:, None]) & (p[None, :] < zmax[:, None])
    on_face = ((tz[:, :, None] == p[None, None, :]).sum(1) >= 3) & (p[None, :] > zmin[:, None])
    return int(np.count_nonzero(~(inside | on_face).any(1)))


@settings(max_examples=15, deadline=None)
@given(az=st.floats(-180, 180), el=st.floats(-85, 85), k=st.integers(3, 60),
       adaptive=st.booleans())
def test_missed_tets_equal_brute_force(az, el, k, adaptive):
    mesh = _graded(nz_fine=8, field=lambda p: 0.5 + 0.3 * p[:, 0])
    view = View.default(mesh, azimuth=az, elevation=el)
    if adaptive and k < nyquist_count(mesh, view):
        regions = adaptive_regions(mesh, view, k, relaxed=min(3, k))
    else:
        regions = slice_mesh.__globals__["make_regions"](mesh, view, regions=k)
    stack = slice_mesh(mesh, view, regions)
    assert stack.stats.missed_tets == _brute_missed(mesh, view, regions)


def test_nyquist_can_miss_cells():
    """A tet's depth extent can be below its shortest edge (Kuhn tets of a cube grid: down
    to edge / sqrt(2)), so even Nyquist spacing misses cells in some oblique views; the
    counts equal brute force. Face-on, every cell is cut."""
    n = 9
    x = np.linspace(0, 1, n)
    g = np.stack(np.meshgrid(x, x, x, indexing="ij"), -1).transpose(2, 1, 0, 3).reshape(-1, 3)
    mesh = TetMesh.from_arrays(g, structured_tets((n, n, n)), {"s": g[:, 0]})
    make = slice_mesh.__globals__["make_regions"]
    counts = {}
    for az, el in [(0, 0), (-30.1, -12.3), (7.9, -75.6), (-31.5, -7.4)]:
        view = View.default(mesh, azimuth=az, elevation=el)
        regions = make(mesh, view, nyquist=True)
        counts[az, el] = slice_mesh(mesh, view, regions).stats.missed_tets
        assert counts[az, el] == _brute_missed(mesh, view, regions)
    assert counts[0, 0] == 0
    assert counts[-30.1, -12.3] > 0 and counts[-31.5, -7.4] > 0
