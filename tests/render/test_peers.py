"""VTK peer mappers in subprocesses: images, timings, crashes and timeouts recorded."""

import subprocess

import numpy as np
import pytest

from slicer.render import peers
from slicer.io.structured import structured_tets
from slicer.mesh import TetMesh
from slicer.transfer import TransferFunction
from slicer.view import View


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
