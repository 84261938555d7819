"""slicer.show: the viewer in this process (inline in Jupyter), its handle, its controls."""

import sys
import types
import urllib.request

import numpy as np
import pytest

import slicer
from slicer.errors import ViewerError


@pytest.fixture
def fake_ipython(monkeypatch):
    """An IPython whose display records what it was given (no Jupyter here)."""
    shown = []
    ip = types.ModuleType("IPython")
    disp = types.ModuleType("IPython.display")

    class Shell:
        pass
    ip.get_ipython = lambda: Shell()
    disp.display = lambda obj, **kw: (shown.append(("display", obj)),
                                      getattr(obj, "_ipython_display_", lambda: None)())
    disp.display_html = lambda html, raw=False: shown.append(("html", html))
    ip.display = disp
    monkeypatch.setitem(sys.modules, "IPython", ip)
    monkeypatch.setitem(sys.modules, "IPython.display", disp)
    monkeypatch.setenv("TRAME_IPYWIDGETS_DISABLE", "1")
    return shown


def test_show_returns_a_handle_with_scene_image_and_close(fake_ipython):
    v = slicer.show("default", size=(96, 80), azimuth=15.0, max_triangles=100_000)
    try:
        iframes = [h for k, h in fake_ipython if k == "html" and "<iframe" in h]
        assert iframes and f":{v.port}/index.html" in iframes[0]    # trame's iframe builder
        assert f"token={v.token}" in iframes[0] and f"secret={v.token}" in iframes[0]
        assert len(v.token) >= 40 and v.url == f"http://127.0.0.1:{v.port}/?token={v.token}"
        img = v.image(timeout=120)
        assert img.shape == (80, 96, 3) and img.dtype == np.uint8 and img.any()
        scene = v.scene
        assert isinstance(scene, slicer.Scene) and scene.image_size == (96, 80)
        ref = slicer.render(scene, renderer="gl")
        from slicer.images import to_uint8
        assert np.abs(to_uint8(ref.image).astype(int) - img.astype(int)).max() <= 1
        with urllib.request.urlopen(v.endpoint("image.png"), timeout=60) as r:
            assert r.read()[:4] == b"\x89PNG"
        # a second show closes the first (one trame server per process)
        w = slicer.show(slicer.load_mesh("default"), size=(32, 32))
        assert v.wait(0) and not w.wait(0)
        w.close()
    finally:
        v.close()


def test_show_refuses_unknown_and_bad_options():
    with pytest.raises(ViewerError, match="unknown option"):
        slicer.show("default", sizee=(3, 3))
    with pytest.raises(ViewerError, match="budget"):
        slicer.show("default", budget_ms=-1)


def test_controls_are_checked_and_make_the_request():
    from slicer.viewer import open_viewer
    v = open_viewer("bluntfin" if slicer.datasets.is_present("bluntfin") else "default",
                    size=(32, 32))
    c = dict(v.controls)
    r = v._make_request(dict(c, preset="grayscale", range_lo=0.2, range_hi=0.4,
                             opacity_log=1.0, clip=[0.1, 0.6], background="#102030",
                             quality="regions", regions=50, max_planes=40, lod="medium"))
    assert r.tf.range == (0.2, 0.4) and r.tf.name == "grayscale"
    assert r.tf.opacity_values.max() == pytest.approx(10 * v.base_tf.opacity_values.max())
    assert r.clip == (0.1, 0.6) and r.quality == 50 and r.max_planes == 40 and r.lod == 0.75
    assert r.background == pytest.approx((0x10 / 255, 0x20 / 255, 0x30 / 255))
    for bad in [dict(range_lo=2, range_hi=1), dict(range_hi="x"), dict(range_hi=float("inf")),
                dict(opacity_log=99), dict(unit_distance=0), dict(quality="best"),
                dict(regions=0), dict(regions=2.5), dict(max_planes=-1), dict(lod="huge"),
                dict(clip=[0.7, 0.2]), dict(clip="all"), dict(background="not a colour"),
                dict(field="nope"), dict(preset="nope")]:
        with pytest.raises(slicer.SlicerError):
            v._make_request(dict(c, **bad))


def test_the_first_camera_without_a_registered_view_is_pyvistas_isometric(tmp_path):
    """A mesh (or file) without a registered view starts at pyvista's default
    camera (its theme's position (1, 1, 1), view-up +z); registered datasets
    keep their own view, and scene files resolve as ``slicer render`` does."""
    pv = pytest.importorskip("pyvista")
    from slicer.datasets import load_scene
    from slicer.viewer import open_viewer
    mesh = slicer.load_mesh("default")
    cam = pv.global_theme.camera
    want = -np.asarray(cam.position, float) / np.linalg.norm(cam.position)
    v = open_viewer(mesh, size=(32, 32))
    home = v.camera.view
    np.testing.assert_allclose(home.direction, want, atol=1e-12)
    up = np.asarray(cam.viewup, float)
    up = up - np.dot(up, want) * want
    np.testing.assert_allclose(home.view_up, up / np.linalg.norm(up), atol=1e-12)
    assert v.scene.direction == pytest.approx(tuple(want))        # scene.toml says so
    # a registered dataset keeps its view (and an explicit azimuth composes)
    for name in ("default", "bluntfin"):
        if name == "bluntfin" and not slicer.datasets.is_present("bluntfin"):
            continue
        w = open_viewer(name, size=(32, 32))
        ref = load_scene(name).override(size=(32, 32)).make_view(w.mesh)
        np.testing.assert_allclose(w.camera.view.direction, ref.direction, atol=1e-12)
    # a scene file without a view: as slicer render resolves it (-z)
    toml = tmp_path / "s.toml"
    toml.write_text('[mesh]\nsource = "default"\n')
    s = open_viewer(str(toml), size=(32, 32))
    ref = slicer.Scene.load(toml).with_defaults(load_scene("default")).make_view(s.mesh)
    np.testing.assert_allclose(s.camera.view.direction, ref.direction, atol=1e-12)
