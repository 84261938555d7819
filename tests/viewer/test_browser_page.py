"""The page's legend, field list, screenshot button, playback, ΔE target and axes, in
a real headless Chromium on ``slicer view default-series`` (one page for the module)."""

import tomllib

import numpy as np
import pytest

from slicer.viewer.overlay import axes_state, legend_ticks

from .conftest import Server, drag, frames, open_page, status, wait_status
from .test_browser import get


@pytest.fixture(scope="module")
def pserver():
    s = Server("default-series", "--size", "192x192", "--max-triangles", "300000")
    yield s
    assert s.stop()[0] == 0


@pytest.fixture(scope="module")
def ppage(vcontext, pserver):
    page = vcontext.new_page()
    page.errors = []
    page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
    open_page(page, pserver.url)
    wait_status(page, "state=still", timeout=60_000)
    yield page
    page.close()


def _scene(server):
    return tomllib.loads(get(server.endpoint("scene.toml"))[2].decode())


def _text(page, testid):
    return page.get_by_test_id(testid).inner_text()


def _fmt(x):
    return f"{float(x):.4g}"


def _still_after(page, act, timeout=90_000):
    n0 = len(frames(page))
    act()
    page.wait_for_function(
        "n => { const f = window.slicerViewer.frames; return f.length > n && "
        "f[f.length - 1].state === 'still'; }", arg=n0, timeout=timeout)


def test_the_legend_and_the_field_list_say_what_the_scene_says(ppage, pserver):
    page = ppage
    page.get_by_test_id("slicer-legend").wait_for(timeout=30_000)
    scene = _scene(pserver)
    lo, hi = scene["transfer"]["range"]
    assert _text(page, "slicer-legend-field") == scene["mesh"]["field"]
    assert _text(page, "slicer-legend-range") == f"{_fmt(lo)} – {_fmt(hi)}"
    assert _text(page, "slicer-legend-ticks") == "ticks " + " ".join(
        _fmt(t) for t in legend_ticks(lo, hi))
    src = page.get_by_test_id("slicer-legend-image").get_attribute("src")
    assert src.startswith("data:image/png;base64,")
    # the fields, each with its range over every step
    from slicer import load_series
    series = load_series("default-series")
    rows = page.get_by_test_id("slicer-fields").locator("[data-field]")
    names = [rows.nth(i).get_attribute("data-field") for i in range(rows.count())]
    assert names and scene["mesh"]["field"] in names
    for i, name in enumerate(names):
        flo, fhi = series.field_range(name)
        assert rows.nth(i).inner_text() == f"{name}: [{_fmt(flo)}, {_fmt(fhi)}]"
    # a new range: the legend follows, and scene.toml has it
    new_hi = round(lo + 0.5 * (hi - lo), 6)
    box = page.get_by_label("range max")
    _still_after(page, lambda: (box.fill(str(new_hi)), box.press("Enter")))
    page.wait_for_function(
        "t => document.querySelector('[data-testid=slicer-legend-range]').innerText === t",
        arg=f"{_fmt(lo)} – {_fmt(new_hi)}", timeout=30_000)
    assert _scene(pserver)["transfer"]["range"] == [lo, new_hi]
    assert page.get_by_test_id("slicer-legend-image").get_attribute("src") != src
    assert not page.errors, page.errors


def test_the_screenshot_button_saves_the_still_png_and_its_scene(ppage, pserver, tmp_path):
    page = ppage
    wait_status(page, "state=still")
    downloads = []
    page.on("download", downloads.append)
    page.get_by_test_id("slicer-screenshot").click()
    page.wait_for_function("1", timeout=1000)
    for _ in range(100):
        if len(downloads) >= 2:
            break
        page.wait_for_timeout(100)
    page.remove_listener("download", downloads.append)
    assert len(downloads) == 2, downloads
    png, toml = sorted(downloads, key=lambda d: d.suggested_filename)
    assert png.suggested_filename.endswith(".png") and toml.suggested_filename.endswith(".toml")
    png.save_as(tmp_path / "shot.png")
    toml.save_as(tmp_path / "shot.toml")
    assert (tmp_path / "shot.png").read_bytes() == get(pserver.endpoint("image.png"))[2]
    assert tomllib.loads((tmp_path / "shot.toml").read_text()) == _scene(pserver)
    assert not page.evaluate("window.slicerViewer.errors.filter(e => e.screenshot)")


def _step(page):
    return int(_text(page, "slicer-time-label").split(":")[0].split()[1])


def test_play_pause_and_loop_step_through_the_series(ppage, pserver):
    page = ppage
    rate = page.get_by_test_id("slicer-rate").locator("input")
    rate.fill("8")
    rate.press("Enter")
    slider = page.get_by_test_id("slicer-time").get_by_role("slider")
    slider.focus()
    slider.press("End")                                  # the last step
    page.wait_for_function("() => document.querySelector('[data-testid=slicer-time-label]')"
                           ".innerText.startsWith('step 49')", timeout=30_000)
    play = page.get_by_test_id("slicer-play")
    assert play.inner_text().strip().lower() == "play"
    play.click()                                          # loop is on: on to step 0, 1, ...
    page.wait_for_function(
        "() => { const t = document.querySelector('[data-testid=slicer-time-label]')"
        ".innerText; const k = parseInt(t.split(':')[0].split(' ')[1]); return k >= 2 && "
        "k < 40; }", timeout=60_000)
    assert play.inner_text().strip().lower() == "pause"
    play.click()
    page.wait_for_function(
        "() => document.querySelector('[data-testid=slicer-play]')"
        ".getAttribute('data-playing') === 'false'", timeout=30_000)
    page.wait_for_timeout(1000)                           # a step in flight lands
    k = _step(page)
    page.wait_for_timeout(1500)                           # paused: it stays
    assert _step(page) == k and play.inner_text().strip().lower() == "play"
    # loop off: playing stops at the last step
    page.get_by_test_id("slicer-loop").locator("input").uncheck()
    play.click()
    page.wait_for_function(
        "() => document.querySelector('[data-testid=slicer-time-label]').innerText"
        ".startsWith('step 49') && document.querySelector('[data-testid=slicer-play]')"
        ".getAttribute('data-playing') === 'false'", timeout=60_000)
    page.wait_for_timeout(800)
    assert _step(page) == 49
    wait_status(page, "state=still", timeout=60_000)
    assert _scene(pserver)["time"]["index"] == 49
    assert not page.errors, page.errors


def test_the_delta_e_target_sets_the_planes_and_scene_toml_keeps_them(ppage, pserver):
    page = ppage
    wait_status(page, "state=still", timeout=60_000)
    from slicer import load_series
    from slicer.pipeline.scene import Scene
    from slicer.planes.spacing import nyquist_count
    mesh = load_series("default-series").mesh_at(0)
    nyquist = nyquist_count(mesh, Scene.from_dict(_scene(pserver)).make_view(mesh))
    page.get_by_test_id("slicer-quality").click()
    _still_after(page, lambda: page.get_by_role("option", name="delta_e").click())
    targets = {}
    box = page.get_by_test_id("slicer-quality-de").locator("input")
    for de in ("0.3", "3"):
        _still_after(page, lambda: (box.fill(de), box.press("Enter")))
        page.wait_for_timeout(500)
        wait_status(page, "state=still", timeout=60_000)
        st = status(page)
        assert " de=" in st, st
        target = int(st.split("target=")[1].split()[0])
        assert _scene(pserver)["slicing"]["regions"] == target
        targets[de] = (target, float(st.split(" de=")[1].split()[0]))
    assert targets["3"][0] < targets["0.3"][0] <= nyquist, targets
    assert targets["3"][1] <= 3.0 * 1.05
    assert not page.errors, page.errors


def test_the_axes_show_the_camera_of_scene_toml(ppage, pserver):
    page = ppage
    svg = page.get_by_test_id("slicer-axes")
    assert svg.locator("line").count() == 3

    def drawn():
        return {g.get_attribute("data-axis"): (float(g.locator("line").get_attribute("x2")) - 36,
                                               float(g.locator("line").get_attribute("y2")) - 36)
                for g in svg.locator("g").all()}

    def expected():
        from slicer.model.view import View
        v = _scene(pserver)["view"]
        view = View(direction=np.array(v["direction"]), view_up=np.array(v["view_up"]),
                    focal_point=np.array(v["focal_point"]),
                    parallel_scale=v["parallel_scale"])
        a = axes_state(view)
        return {k: tuple(a[k]) for k in "xyz"}
    wait_status(page, "state=still")
    before = drawn()
    for k, xy in expected().items():
        np.testing.assert_allclose(before[k], xy, atol=0.02)
    _still_after(page, lambda: drag(page, page.get_by_test_id("slicer-image")))
    after = drawn()
    assert after != before
    for k, xy in expected().items():
        np.testing.assert_allclose(after[k], xy, atol=0.02)
