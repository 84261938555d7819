"""VTK peer mappers in subprocesses: images, timings, crashes and timeouts recorded."""

import subprocess

import numpy as np
import pytest

from slicer.renderers import peers
from slicer.io.structured import structured_tets
from slicer.model.mesh import TetMesh
from slicer.colour.transfer import TransferFunction
from slicer.model.view import View


def _slab(L=0.7, jitter=0.2):
    n = (5, 5, 4)
    axes = [np.linspace(-1, 1, n[0]), np.linspace(-1, 1, n[1]), np.linspace(0, L, n[2])]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).transpose(2, 1, 0, 3).reshape(-1, 3)
    rng = np.random.default_rng(0)
    inner = np.all(np.abs(pts[:, :2]) < 1 - 1e-9, axis=1) & (pts[:, 2] > 1e-9) & \
        (pts[:, 2] < L - 1e-9)
    pts[inner] += jitter * 0.25 * rng.uniform(-1, 1, (inner.sum(), 3))
    return TetMesh.from_arrays(pts, structured_tets(n), {"s": np.full(len(pts), 0.5)})


@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_zsweep_and_projected_tetrahedra_match_the_analytic_slab(jitter):
    """A constant slab: VTK's ZSweep and projected tetrahedra give 1 - exp(-a L / unit)
    (their 8-bit read-back truncates: within 1.5/255) on a regular grid. With interior
    vertices moved in xy they overshoot along projected mesh edges (seams; recorded in
    docs/quality.md, measured by experiments/nyquist_study.py); only the mean is checked."""
    L = 0.7
    mesh = _slab(L, jitter)
    tf = TransferFunction(((0, "#ffffff"), (1, "#ffffff")), ((0, 1.5), (1, 1.5)), range=(0, 1),
                          unit_distance=1.0)
    view = View.create(focal_point=(0, 0, 0.35), parallel_scale=1.5)
    res = peers.render_peers(mesh, view, tf, (48, 48), peers=("zsweep", "projected-tetrahedra"),
                             timeout=120)
    expected = 1 - np.exp(-1.5 * L)
    xy = view.pixel_centers(48, 48)
    inner = (np.abs(xy[..., 0]) < 0.8) & (np.abs(xy[..., 1]) < 0.8)
    for name, r in res.items():
        assert r.status == "ok", (name, r.status, r.message)
        assert r.image.shape == (48, 48, 3)
        alpha = r.image[..., 0][inner]
        if jitter == 0:
            np.testing.assert_allclose(alpha, expected, atol=1.5 / 255)
        else:
            assert abs(alpha.mean() - expected) < 0.03
        assert np.all(r.image[np.abs(xy[..., 0]) > 1.1] == 0)   # outside: background
        assert r.seconds["first"] > 0 and len(r.seconds["frames"]) == 1


@pytest.mark.slow
def test_every_peer_returns_a_result():
    """Each peer gives an image or a recorded failure (never an exception)."""
    mesh = _slab()
    tf = TransferFunction(((0, "#0000ff"), (1, "#ff0000")), ((0, 1.0), (1, 1.0)), range=(0, 1))
    view = View.fit(mesh.bounds, azimuth=20, elevation=30)
    for name in peers.PEERS:
        r = peers.render_peer(mesh, view, tf, name, (16, 16), timeout=120)
        assert r.status in ("ok", "crashed", "timeout", "error")
        assert (r.image is not None) == r.ok
        assert r.to_dict()["name"] == name
        if r.ok:  # an image of the volume: coloured where it is, black at the corners
            assert r.image.shape == (16, 16, 3) and r.image.max() > 0.1
            assert np.all(r.image[[0, 0, -1, -1], [0, -1, 0, -1]] == 0)
        else:     # a recorded failure says what happened
            assert r.message, (name, r.status)


def test_crash_and_timeout_are_results(monkeypatch):
    mesh = _slab()
    tf = TransferFunction(((0, "#0000ff"), (1, "#ff0000")), ((0, 1.0), (1, 1.0)), range=(0, 1))
    view = View.fit(mesh.bounds)

    def segv(*a, **k):
        return subprocess.CompletedProcess(a[0], -11, "", "")

    monkeypatch.setattr(peers.subprocess, "run", segv)
    r = peers.render_peer(mesh, view, tf, "raycast-partial", (8, 8))
    assert r.status == "crashed" and r.message == "SIGSEGV" and r.image is None

    def slow(*a, **k):
        raise subprocess.TimeoutExpired(a[0], k.get("timeout"))

    monkeypatch.setattr(peers.subprocess, "run", slow)
    r = peers.render_peer(mesh, view, tf, "zsweep", (8, 8), timeout=3)
    assert r.status == "timeout" and "3 s" in r.message


def test_unknown_peer():
    from slicer.errors import RenderError
    mesh = _slab()
    with pytest.raises(RenderError, match="unknown peer"):
        peers.render_peer(mesh, View.fit(mesh.bounds), None, "nope")


PERSPECTIVE = View.create(focal_point=(0, 0, 0.35), projection="perspective", view_angle=70.0,
                          distance=2.2)


def test_peers_see_the_perspective_ray_angle():
    """A constant slab under a perspective view: where the ray crosses both faces VTK's
    ZSweep and projected tetrahedra give about 1 - exp(-a L / (unit cos theta)) with
    each pixel's own ray angle (corners brighter than the centre by the closed form's
    0.03, to 25%). VTK is not exact here: mean 3-5/255, at most 17/255 off the closed
    form, which ours meets to 1e-6 (tests/renderers/test_perspective.py)."""
    L = 0.7
    mesh = _slab(L, 0.0)
    tf = TransferFunction(((0, "#ffffff"), (1, "#ffffff")), ((0, 1.5), (1, 1.5)), range=(0, 1),
                          unit_distance=1.0)
    view, size = PERSPECTIVE, (48, 40)
    res = peers.render_peers(mesh, view, tf, size, peers=("zsweep", "projected-tetrahedra"),
                             timeout=120)
    xy = view.pixel_centers(*size)
    expected = 1 - np.exp(-1.5 * L * view.ray_secant(xy))
    k_back = view.distance / view.eye_depth(L / 2)      # the slab's back face on the image
    inner = (np.abs(xy[..., 0]) < 0.9 * k_back) & (np.abs(xy[..., 1]) < 0.9 * k_back)
    r2 = xy[..., 0] ** 2 + xy[..., 1] ** 2
    centre, corners = inner & (r2 < 0.1), inner & (r2 > 0.8)
    contrast = expected[corners].mean() - expected[centre].mean()
    assert centre.sum() > 20 and corners.sum() > 20 and contrast > 0.025
    for name, r in res.items():
        assert r.status == "ok", (name, r.status, r.message)
        img = r.image[..., 0]
        err = np.abs(img - expected)[inner]
        assert err.mean() < 8 / 255 and err.max() < 24 / 255, name
        assert img[corners].mean() - img[centre].mean() == pytest.approx(contrast, rel=0.25)


def _squares(*specs, thickness=0.02):
    """Thin squares ``(cx, cy, z, half)`` as one mesh (constant scalar)."""
    pts, tets = [], []
    for cx, cy, z, half in specs:
        axes = [np.array([cx - half, cx + half]), np.array([cy - half, cy + half]),
                np.array([z - thickness / 2, z + thickness / 2])]
        p = np.stack(np.meshgrid(*axes, indexing="ij"), -1).transpose(2, 1, 0, 3).reshape(-1, 3)
        tets.append(structured_tets((2, 2, 2)) + sum(len(q) for q in pts))
        pts.append(p)
    pts = np.concatenate(pts)
    return TetMesh.from_arrays(pts, np.concatenate(tets), {"s": np.full(len(pts), 0.5)})


def test_peers_get_the_perspective_camera():
    """Thin squares near and far, left and right: each VTK mapper covers the pixels
    inside their perspective images (eye, angle, focal point, view-up as ours), up to
    pixel centres within half a pixel of an outline."""
    specs = ((0.45, 0.1, 0.9, 0.25), (-0.5, -0.3, -0.2, 0.2), (0.0, 0.55, 0.2, 0.15))
    mesh = _squares(*specs)
    tf = TransferFunction(((0, "#ffffff"), (1, "#ffffff")), ((0, 20.0), (1, 20.0)),
                          range=(0, 1), unit_distance=1.0)
    view, size = PERSPECTIVE, (48, 40)
    res = peers.render_peers(mesh, view, tf, size, peers=("zsweep", "projected-tetrahedra"),
                             timeout=120)
    c = view.pixel_centers(*size)
    half_pixel = view.half_extent(*size)[1] / size[1]
    want = np.zeros(size[::-1], bool)
    near_outline = np.zeros(size[::-1], bool)
    for cx, cy, z, half in specs:
        for depth in (0.35 - z - 0.01, 0.35 - z + 0.01):    # the square's two faces
            k = view.distance / view.eye_depth(depth)
            dx, dy = np.abs(c[..., 0] - cx * k), np.abs(c[..., 1] - cy * k)
            inside = (dx < half * k) & (dy < half * k)
            want |= inside
            near_outline |= (np.abs(dx - half * k) < half_pixel) & (dy < half * k + half_pixel)
            near_outline |= (np.abs(dy - half * k) < half_pixel) & (dx < half * k + half_pixel)
    assert want.sum() > 80
    for name, r in res.items():
        assert r.status == "ok", (name, r.status, r.message)
        shown = r.image[..., 0] > 0
        np.testing.assert_array_equal(shown[~near_outline], want[~near_outline], err_msg=name)
