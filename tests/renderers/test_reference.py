"""The exact reference: closed forms, watertight ray-tet geometry, convergence of slicing."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import quad

from slicer.constants import REFERENCE_GAUSS_TIERS, REFERENCE_THIN
from slicer.io.structured import structured_tets
from slicer.model.mesh import TetMesh
from slicer.renderers.reference import gauss_error_bound, piece_emission, ray_segments, \
    render_reference, transmittance_integral
from slicer.colour.transfer import TransferFunction
from slicer.model.view import View


def _g_quad(A, B):
    return quad(lambda x: np.exp(-(A * x + B * x * x)), 0.0, 1.0, epsabs=0, epsrel=1e-13,
                limit=200)[0]


def _box(n=(5, 5, 3), lo=(-1, -1, 0), hi=(1, 1, 0.7), field=None, jitter=0.0, seed=0):
    axes = [np.linspace(a, b, k) for a, b, k in zip(lo, hi, n)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    pts = g.transpose(2, 1, 0, 3).reshape(-1, 3)   # i fastest, as structured_tets
    if jitter:
        rng = np.random.default_rng(seed)
        inner = np.all((pts > np.array(lo) + 1e-9) & (pts < np.array(hi) - 1e-9), axis=1)
        step = (np.array(hi) - np.array(lo)) / (np.array(n) - 1)
        pts[inner] += jitter * step * rng.uniform(-1, 1, (inner.sum(), 3))
    f = np.full(len(pts), 0.5) if field is None else field(pts)
    return TetMesh.from_arrays(pts, structured_tets(n), {"s": f})


# ------------------------------------------------------------ 1-D integrals
GRID = [0.0, 1e-9, 1e-4, 0.004, 0.0049, 0.0051, 0.02, 0.049, 0.051, 0.3, 0.99, 1.01, 2.0, 7.0,
        40.0, 300.0]


@pytest.mark.parametrize("A", GRID)
def test_transmittance_integral_against_quadrature(A):
    """g(A, B) against adaptive quadrature on both sides of every tier boundary, for
    increasing and decreasing extinction (B from -A/2, tau1 = 0, to large)."""
    for frac in (-0.5, -0.3, -1e-6, 0.0, 1e-6, 0.2, 1.0, 3.0):
        B = frac * A
        ref = _g_quad(A, B)
        assert transmittance_integral(A, B) == pytest.approx(ref, rel=2e-13, abs=1e-300)
    for B in (0.001, 0.0049, 0.051, 0.9, 1.2, 10.0, 1e3):     # extinction from 0
        assert transmittance_integral(A, B) == pytest.approx(_g_quad(A, B), rel=2e-13)


def test_gauss_tiers_are_negligible_and_agree_with_closed_form():
    for emax, nodes in REFERENCE_GAUSS_TIERS:
        assert gauss_error_bound(nodes, emax) < 1e-18
    assert REFERENCE_GAUSS_TIERS[-1][0] == REFERENCE_THIN
    # just above the thin threshold the closed form runs; just below, quadrature:
    for A, B in [(0.6, 0.4), (0.8, -0.2), (1.0, 0.0), (0.5, 0.5)]:
        below = transmittance_integral(A * (1 - 1e-9), B * (1 - 1e-9))
        above = transmittance_integral(A * (1 + 1e-9), B * (1 + 1e-9))
        assert below == pytest.approx(above, rel=1e-8)


def test_piece_emission_closed_forms():
    c = np.array([[0.2, 0.5, 0.9]])
    # constant extinction and colour: c (1 - exp(-tau L))
    e, d = piece_emission(c, c, np.array([3.0]), np.array([3.0]), np.array([0.4]))
    np.testing.assert_allclose(e, c * (1 - np.exp(-1.2)), rtol=1e-14)
    assert d[0] == pytest.approx(1.2)
    # linear extinction, constant colour: c (1 - exp(-(tau0 + tau1) L / 2))
    e, d = piece_emission(c, c, np.array([0.5]), np.array([7.5]), np.array([0.3]))
    np.testing.assert_allclose(e, c * (1 - np.exp(-1.2)), rtol=1e-13)
    # linear colour and extinction: the emission integral by quadrature
    for t0, t1, L in [(0.5, 7.5, 0.3), (6.0, 0.0, 1.0), (0.01, 0.02, 1.0), (40.0, 2.0, 0.5)]:
        c0, c1 = np.array([[1.0, 0.0, 0.3]]), np.array([[0.0, 1.0, 0.3]])
        e, _ = piece_emission(c0, c1, np.array([t0]), np.array([t1]), np.array([L]))
        for ch in range(2):
            def f(t, ch=ch):
                tau = t0 + (t1 - t0) * t / L
                col = c0[0, ch] + (c1[0, ch] - c0[0, ch]) * t / L
                return col * tau * np.exp(-(t0 * t + 0.5 * (t1 - t0) * t * t / L))
            ref = quad(f, 0, L, epsabs=0, epsrel=1e-13, limit=200)[0]
            assert e[0, ch] == pytest.approx(ref, rel=1e-12)


# ------------------------------------------------------------ slabs and tets
def _flat_tf(opacity=2.0, color="#ff8000", unit=0.5):
    return TransferFunction(((0, color), (1, color)), ((0, opacity), (1, opacity)),
                            range=(0, 1), unit_distance=unit)


@pytest.mark.parametrize("size", [(16, 16), (17, 13)])
def test_constant_slab_analytic(size):
    """A slab of constant scalar and thickness L: alpha = 1 - exp(-alpha L / unit) in every
    covered pixel, colour = TF colour * alpha; pixel centres here fall exactly on mesh edges
    and vertices for the 16 x 16 image (watertight)."""
    L = 0.7
    mesh = _box(n=(9, 9, 4), hi=(1, 1, L))
    tf = _flat_tf(2.0, "#ff8000", 0.5)
    w, h = size
    view = View.create(focal_point=(0, 0, 0.3), parallel_scale=1.0 * max(1.0, w / h) * h / h)
    r = render_reference(mesh, view, tf, size)
    assert r.meta["stats"]["anomalies"] == 0
    xy = view.pixel_centers(w, h)
    inside = (np.abs(xy[..., 0]) < 1) & (np.abs(xy[..., 1]) < 1)
    expected = 1 - np.exp(-2.0 * L / 0.5)
    np.testing.assert_allclose(r.rgba[..., 3][inside], expected, rtol=1e-13)
    np.testing.assert_allclose(r.rgba[..., 0][inside], expected, rtol=1e-13)
    # the LUT holds float32 values
    np.testing.assert_allclose(r.rgba[..., 1][inside], float(np.float32(128 / 255)) * expected,
                               rtol=1e-13)
    assert np.all(r.rgba[..., 3][np.abs(xy[..., 0]) > 1] == 0)


def _chord(origin_xy, view, lo, hi):
    """Length of the view ray through pixel centre ``origin_xy`` inside the box [lo, hi]."""
    o = view.focal_point + origin_xy[0] * view.right + origin_xy[1] * view.view_up
    d = view.direction
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t0 = (np.array(lo) - o) / d
        t1 = (np.array(hi) - o) / d
    tmin = np.nanmax(np.minimum(t0, t1))
    tmax = np.nanmin(np.maximum(t0, t1))
    return max(tmax - tmin, 0.0)


@settings(max_examples=12, deadline=None)
@given(az=st.floats(-180, 180), el=st.floats(-80, 80), jitter=st.sampled_from([0.0, 0.3]))
def test_watertight_chords_any_view(az, el, jitter):
    """Total ray length inside a tetrahedralised box equals the analytic chord of the box,
    for any view: no ray is lost or counted twice at shared faces, edges and vertices."""
    lo, hi = (-1, -0.5, 0), (1, 0.5, 0.6)
    mesh = _box(n=(5, 4, 3), lo=lo, hi=hi, jitter=jitter, seed=int(abs(az) * 10))
    view = View.fit(mesh.bounds, azimuth=az, elevation=el)
    w = h = 20
    seg = ray_segments(mesh, view, (w, h))
    lengths = seg.path_lengths(w * h).reshape(h, w)
    xy = view.pixel_centers(w, h)
    chords = np.array([[_chord(xy[j, i], view, lo, hi) for i in range(w)] for j in range(h)])
    np.testing.assert_allclose(lengths, chords, atol=1e-12)


def test_axis_aligned_rays_through_vertices_and_edges():
    """Pixel centres exactly on grid vertices, edges and faces of the Kuhn split."""
    mesh = _box(n=(9, 9, 5), lo=(-1, -1, 0), hi=(1, 1, 1))
    for az, el in [(0, 0), (90, 0), (0, 90), (45, 0), (0, 45)]:
        view = View.fit(mesh.bounds, azimuth=az, elevation=el, parallel_scale=2.0)
        seg = ray_segments(mesh, view, (32, 32))
        xy = view.pixel_centers(32, 32)
        lengths = seg.path_lengths(32 * 32).reshape(32, 32)
        chords = np.array([[_chord(xy[j, i], view, (-1, -1, 0), (1, 1, 1)) for i in range(32)]
                           for j in range(32)])
        np.testing.assert_allclose(lengths, chords, atol=1e-12)


def test_segments_are_contiguous_along_a_ray():
    """Exit depth and scalar of one segment equal, bit for bit, the entry of the next."""
    mesh = _box(n=(6, 6, 6), jitter=0.3, field=lambda p: np.sin(3 * p[:, 0]) + p[:, 2])
    view = View.fit(mesh.bounds, azimuth=25, elevation=35)
    seg = ray_segments(mesh, view, (24, 24))
    same = seg.pixel[1:] == seg.pixel[:-1]
    assert same.sum() > 1000
    np.testing.assert_array_equal(seg.z1[:-1][same], seg.z0[1:][same])
    np.testing.assert_array_equal(seg.s1[:-1][same], seg.s0[1:][same])


def _single_tet():
    pts = np.array([[0.1, -0.2, 0.0], [1.0, 0.1, 0.2], [0.2, 0.9, 0.4], [0.3, 0.2, 1.1]])
    s = pts @ np.array([1.0, 2.0, 3.0])
    return TetMesh.from_arrays(pts, np.array([[0, 1, 2, 3]]), {"s": s}), s


def _exact_interval(mesh, view, xy):
    """Depth interval of the ray through ``xy`` inside the single tet, by barycentric
    coordinates along the ray (independent of the face tests)."""
    q = view.project(mesh.points)
    M = np.vstack([q.T, np.ones(4)])                # lambda -> (x, y, z, 1)
    Minv = np.linalg.inv(M)
    a = Minv @ np.array([xy[0], xy[1], 0.0, 1.0])   # lambda(z) = a + b z
    b = Minv @ np.array([0.0, 0.0, 1.0, 0.0])
    lo, hi = -np.inf, np.inf
    for ai, bi in zip(a, b):
        if bi > 0:
            lo = max(lo, -ai / bi)
        elif bi < 0:
            hi = min(hi, -ai / bi)
        elif ai < 0:
            return None
    return (lo, hi) if hi > lo else None


def test_single_tet_linear_field_linear_tf_closed_form():
    """One tet, s = x + 2y + 3z, linear opacity and constant colour: alpha and colour are
    1 - exp(-(tau_in + tau_out) L / 2) with the entry/exit found independently."""
    mesh, s = _single_tet()
    lo, hi = float(s.min()), float(s.max())
    tf = TransferFunction(((0, "#3366cc"), (1, "#3366cc")), ((0, 0.5), (1, 4.0)),
                          range=(lo, hi), unit_distance=0.25)
    view = View.fit(mesh.bounds, azimuth=20, elevation=30)
    w = h = 24
    r = render_reference(mesh, view, tf, (w, h), lut_size=2)
    xy = view.pixel_centers(w, h)
    grad = np.linalg.lstsq(np.c_[view.project(mesh.points), np.ones(4)], s, rcond=None)[0]
    n_hit = 0
    for j in range(h):
        for i in range(w):
            iv = _exact_interval(mesh, view, xy[j, i])
            if iv is None:
                assert r.rgba[j, i, 3] == 0
                continue
            n_hit += 1
            sv = [grad[0] * xy[j, i, 0] + grad[1] * xy[j, i, 1] + grad[2] * z + grad[3]
                  for z in iv]
            tau = [(0.5 + 3.5 * (x - lo) / (hi - lo)) / 0.25 for x in sv]
            alpha = 1 - np.exp(-(tau[0] + tau[1]) / 2 * (iv[1] - iv[0]))
            assert r.rgba[j, i, 3] == pytest.approx(alpha, rel=1e-11, abs=1e-14)
            blue = float(np.float32(0xcc / 255))  # the LUT's float32 value
            assert r.rgba[j, i, 2] == pytest.approx(blue * alpha, rel=1e-11, abs=1e-14)
    assert n_hit > 50


def test_single_tet_linear_colour_against_quadrature():
    """Linear colour and opacity across the scalar range: the emission integral along each
    ray by adaptive quadrature, with the default 1024-node LUT (exact to its float32 values)."""
    mesh, s = _single_tet()
    lo, hi = float(s.min()), float(s.max())
    tf = TransferFunction(((0, "#ff0000"), (1, "#0000ff")), ((0, 6.0), (1, 0.5)),
                          range=(lo, hi), unit_distance=0.5)
    view = View.fit(mesh.bounds, azimuth=-35, elevation=15)
    w = h = 12
    r = render_reference(mesh, view, tf, (w, h))
    xy = view.pixel_centers(w, h)
    grad = np.linalg.lstsq(np.c_[view.project(mesh.points), np.ones(4)], s, rcond=None)[0]
    checked = 0
    for j in range(h):
        for i in range(w):
            iv = _exact_interval(mesh, view, xy[j, i])
            if iv is None:
                continue

            def scal(z):
                return grad[0] * xy[j, i, 0] + grad[1] * xy[j, i, 1] + grad[2] * z + grad[3]

            def tau(z):
                return (6.0 + (0.5 - 6.0) * (scal(z) - lo) / (hi - lo)) / 0.5

            def red(z):
                return 1.0 - (scal(z) - lo) / (hi - lo)

            def opt(z):
                return quad(tau, iv[0], z, epsabs=0, epsrel=1e-12)[0]

            em = quad(lambda z: red(z) * tau(z) * np.exp(-opt(z)), iv[0], iv[1],
                      epsabs=0, epsrel=1e-11)[0]
            alpha = 1 - np.exp(-opt(iv[1]))
            # the LUT holds float32 values: 6e-8 relative
            assert r.rgba[j, i, 0] == pytest.approx(em, rel=2e-7, abs=1e-9)
            assert r.rgba[j, i, 3] == pytest.approx(alpha, rel=2e-7, abs=1e-9)
            checked += 1
    assert checked > 15


def test_clip_truncates_rays():
    L = 0.8
    mesh = _box(n=(4, 4, 5), hi=(1, 1, L))
    view = View.create(focal_point=(0, 0, 0.4), parallel_scale=1.0)
    near, far = -0.1, 0.25   # depth = 0.4 - z (looking down -z)
    r = render_reference(mesh, view, _flat_tf(1.5, "#ffffff", 1.0), (8, 8), clip=(near, far))
    np.testing.assert_allclose(r.rgba[..., 3], 1 - np.exp(-1.5 * (far - near)), rtol=1e-13)


def test_orientation_matches_view_conventions():
    """A mesh off-centre in +x appears right of centre, +y above (row 0 is the top)."""
    mesh = _box(n=(2, 2, 2), lo=(0.5, 0.4, -0.1), hi=(0.9, 0.8, 0.1))
    view = View.create(parallel_scale=1.0)
    r = render_reference(mesh, view, _flat_tf(), (20, 20))
    rows, cols = np.nonzero(r.rgba[..., 3] > 0)
    assert cols.min() >= 10 and rows.max() < 10


def test_unset_range_and_bad_size():
    from slicer.errors import RenderError
    mesh = _box(field=lambda p: p[:, 0])
    tf = TransferFunction(((0, "#000000"), (1, "#ffffff")), ((0, 1.0), (1, 1.0)))
    r = render_reference(mesh, View.fit(mesh.bounds), tf, (8, 8))
    assert r.meta["range"] == [-1.0, 1.0]
    with pytest.raises(RenderError):
        render_reference(mesh, View.fit(mesh.bounds), tf, (0, 8))


# ---------------------------------------------------------- slicing converges
def test_slicing_converges_to_reference():
    """The software compositor of the slice stack approaches the reference as the spacing
    shrinks: mean Delta E decreases from 1/4 Nyquist to 4x Nyquist and is small there."""
    from slicer.colour.metrics import compare
    from slicer.renderers.software import composite_stack
    from slicer.slicing import slice_mesh
    from slicer.planes.spacing import nyquist_count

    mesh = _box(n=(6, 6, 6), lo=(-1, -1, -1), hi=(1, 1, 1), jitter=0.25, seed=3,
                field=lambda p: 0.5 + 0.5 * np.sin(2.0 * p[:, 0] + p[:, 1]) * np.cos(p[:, 2]))
    tf = TransferFunction(((0, "#2040ff"), (0.5, "#20ff40"), (1, "#ff3010")),
                          ((0, 0.2), (0.6, 3.0), (1, 1.0)), range=(0, 1), unit_distance=1.0)
    view = View.fit(mesh.bounds, azimuth=30, elevation=20)
    size = (40, 40)
    ref = render_reference(mesh, view, tf, size)
    nyq = nyquist_count(mesh, view)
    errors = []
    for k in (max(2, nyq // 4), max(3, nyq // 2), nyq, 2 * nyq, 4 * nyq):
        img = composite_stack(slice_mesh(mesh, view, k), view, tf, size)
        errors.append(compare(ref.rgba, img.rgba, mask="foreground").delta_e_mean)
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    # first order (the slab of a plane straddles the mesh boundary); at 4x Nyquist below
    # a just-noticeable difference (Delta E 1)
    assert errors[-1] < 0.25 * errors[0] and errors[-1] < 1.0, errors


# ------------------------------------------------------------------- CLI
def test_cli_reference_and_compare(tmp_path, capsys):
    """``slicer reference`` on a scene file, then ``slicer compare`` of the image with itself
    and with the slicing renderer's (JSON keys exactly as other tools parse them)."""
    import json

    from slicer.cli import main
    scene = tmp_path / "s.toml"
    scene.write_text('[mesh]\nsource = "default"\n[image]\nsize = [48, 40]\n'
                     '[transfer]\ncolors = [[0.0, "#0000ff"], [1.0, "#ff0000"]]\n'
                     'opacity = [[0.0, 0.0], [1.0, 40.0]]\n[view]\nazimuth = 20.0\n')
    ref = tmp_path / "ref.png"
    assert main(["reference", str(scene), "--out", str(ref), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["size"] == [48, 40] and out["anomalies"] == 0 and out["segments"] > 1000
    assert main(["compare", str(ref), str(ref), "--json"]) == 0
    same = json.loads(capsys.readouterr().out.replace("Infinity", "1e999"))
    assert same["delta_e_mean"] == 0 and same["delta_e_p95"] == 0 and same["psnr"] > 1e300
    assert same["ssim"] == pytest.approx(1.0)
    other = tmp_path / "x.png"
    from slicer.images import save_png
    img = np.zeros((40, 48, 3))
    save_png(other, img)
    heat = tmp_path / "heat.png"
    assert main(["compare", str(ref), str(other), "--json", "--heatmap", str(heat)]) == 0
    diff = json.loads(capsys.readouterr().out)
    assert set(diff) >= {"delta_e_mean", "delta_e_p95", "psnr", "ssim"}
    assert diff["delta_e_mean"] > 0 and heat.is_file()
    assert main(["compare", str(ref), str(tmp_path / "missing.png")]) == 1
