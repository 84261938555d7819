"""The projection toggle, the time slider and the blending select in a real headless Chromium:
``slicer view default-series``, each control moved through the page, the
still compared with ``slicer render`` of the fetched scene.toml."""

import tomllib

import numpy as np
import pytest

from .conftest import Server, frames, open_page, status, wait_status
from .test_browser import get


@pytest.fixture(scope="module")
def series_server():
    s = Server("default-series", "--size", "192x192", "--max-triangles", "300000")
    yield s
    assert s.stop()[0] == 0


@pytest.fixture(scope="module")
def spage(vcontext, series_server):
    page = vcontext.new_page()
    page.errors = []
    page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
    open_page(page, series_server.url)
    wait_status(page, "state=still", timeout=60_000)
    yield page
    page.close()


def _after(page, act):
    """Do ``act()``, then wait for a new still frame; returns the frames it made."""
    n0 = len(frames(page))
    act()
    page.wait_for_function(
        "n => { const f = window.slicerViewer.frames; return f.length > n && "
        "f[f.length - 1].state === 'still'; }", arg=n0, timeout=90_000)
    return frames(page)[n0:]


def _scene(server):
    return tomllib.loads(get(server.endpoint("scene.toml"))[2].decode())


def _still_is_slicer_render_of_scene_toml(server, tmp_path):
    (tmp_path / "scene.toml").write_bytes(get(server.endpoint("scene.toml"))[2])
    code, ctype, png = get(server.endpoint("image.png"))
    assert code == 200 and ctype == "image/png"
    (tmp_path / "viewer.png").write_bytes(png)
    from slicer.cli import main
    out = tmp_path / "render.png"
    assert main(["render", str(tmp_path / "scene.toml"), "--out", str(out),
                 "--repeat", "1"]) == 0
    from slicer.colour.metrics import compare, load_image
    d = compare(load_image(out), load_image(tmp_path / "viewer.png"), mask="foreground")
    assert d.delta_e_mean <= 0.5, d
    return tomllib.loads((tmp_path / "scene.toml").read_text())


def test_the_projection_toggle_gives_a_perspective_still_that_slicer_render_reproduces(
        spage, series_server, tmp_path):
    page = spage
    before = _scene(series_server)
    assert before["view"].get("projection", "parallel") == "parallel"
    assert before["time"]["index"] == 0
    toggle = page.get_by_test_id("slicer-projection")
    assert toggle.is_visible()
    shown = _after(page, lambda: page.get_by_test_id("slicer-projection-perspective").click())
    assert any(f["state"] == "interactive" for f in shown)        # a new view: coarse first
    scene = _still_is_slicer_render_of_scene_toml(series_server, tmp_path)
    v = scene["view"]
    assert v["projection"] == "perspective" and v["view_angle"] == 30.0
    # the focal plane keeps its framing: distance = parallel scale / tan(angle / 2)
    assert v["distance"] == pytest.approx(v["parallel_scale"] / np.tan(np.radians(15.0)))
    np.testing.assert_allclose(v["direction"], before["view"]["direction"], atol=1e-12)
    # the wheel dollies: the same camera, a larger distance
    img = page.get_by_test_id("slicer-image")
    box = img.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    _after(page, lambda: page.mouse.wheel(0, 100))
    scene = _still_is_slicer_render_of_scene_toml(series_server, tmp_path)
    assert scene["view"]["distance"] > v["distance"]
    assert scene["view"]["parallel_scale"] == v["parallel_scale"]
    assert not page.errors, page.errors


def test_the_time_slider_changes_the_step_keeps_the_camera_and_slicer_render_reproduces_it(
        spage, series_server, tmp_path):
    page = spage
    before = _scene(series_server)
    png0 = get(series_server.endpoint("image.png"))[2]
    slider = page.get_by_test_id("slicer-time").get_by_role("slider")
    slider.focus()

    def move():
        for _ in range(7):
            slider.press("ArrowRight")
    shown = _after(page, move)
    scene = _still_is_slicer_render_of_scene_toml(series_server, tmp_path)
    k = scene["time"]["index"]
    assert get(series_server.endpoint("image.png"))[2] != png0        # another picture
    assert k == before["time"]["index"] + 7
    assert f"step {k}" in page.get_by_test_id("slicer-time-label").inner_text()
    for key in ("direction", "view_up", "focal_point", "parallel_scale"):
        np.testing.assert_allclose(scene["view"][key], before["view"][key], atol=1e-12)
    assert scene["transfer"]["range"] == before["transfer"]["range"]   # over every step
    # a fixed mesh: the steps re-interpolate the slices, never a coarse new view
    assert shown and all(f["view"] == shown[0]["view"] for f in shown)
    assert "state=still" in status(page)
    assert not page.errors, page.errors


def test_the_blending_select_gives_a_mip_still_that_slicer_render_reproduces(
        spage, series_server, tmp_path):
    """The drawer's blending select: maximum through the page, the camera kept, the
    still equal to ``slicer render`` of the scene, which says so."""
    page = spage
    select = page.get_by_test_id("slicer-blending")
    assert select.is_visible()

    def pick():
        select.click()
        page.get_by_role("option", name="maximum").click()
    shown = _after(page, pick)
    assert shown and all(f["view"] == shown[0]["view"] for f in shown)   # the camera stays
    scene = _still_is_slicer_render_of_scene_toml(series_server, tmp_path)
    assert scene["transfer"]["blending"] == "maximum"
    assert not page.errors
