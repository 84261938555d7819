"""Frames fill the view area and follow resizes (issue 31), in real Chromium:
the frame's size is the area's times devicePixelRatio, capped at
MAX_FRAME_PIXELS with the aspect kept, and scene.toml records it."""

import tomllib
import urllib.request

import pytest

from slicer.viewer.session import MAX_FRAME_PIXELS, frame_size

from .conftest import Server, open_page


@pytest.fixture(scope="module")
def fill_server():
    s = Server("default", "--max-triangles", "100000")      # no --size: frames fill
    yield s
    s.stop()


def area_px(page):
    box = page.get_by_test_id("slicer-area").bounding_box()
    dpr = page.evaluate("window.devicePixelRatio")
    return box["width"] * dpr, box["height"] * dpr


def wait_frame_size(page, size, timeout=60_000):
    page.wait_for_function(
        "([w, h]) => { const f = window.slicerViewer.frames; const l = f[f.length - 1];"
        " return l && l.w === w && l.h === h; }", arg=list(size), timeout=timeout)


def scene_size(server):
    with urllib.request.urlopen(server.endpoint("scene.toml"), timeout=90) as r:
        return tuple(tomllib.loads(r.read().decode())["image"]["size"])


@pytest.mark.slow
@pytest.mark.parametrize("dpr", [1, 2])
def test_frames_fill_the_area_and_follow_resizes(fill_server, browser, dpr):
    ctx = browser.new_context(viewport={"width": 1280, "height": 800},
                              device_scale_factor=dpr)
    try:
        page = ctx.new_page()
        open_page(page, fill_server.url)
        for viewport in ({"width": 1280, "height": 800}, {"width": 1800, "height": 1100}):
            page.set_viewport_size(viewport)
            w, h = area_px(page)
            assert w > 0.5 * viewport["width"] * dpr and h > 0.6 * viewport["height"] * dpr
            want = frame_size(int(w), int(h))
            wait_frame_size(page, want)
            assert want[0] * want[1] <= MAX_FRAME_PIXELS
            assert abs(want[0] / want[1] - w / h) < 2e-3 * (w / h)      # aspect kept
            if w * h <= MAX_FRAME_PIXELS:
                assert want == (int(w), int(h))                      # full resolution
            # the image element shows it over the whole area
            img = page.get_by_test_id("slicer-image").bounding_box()
            assert abs(img["width"] * dpr - w) <= 1 and abs(img["height"] * dpr - h) <= 1
            # scene.toml records the size of the frame shown
            page.wait_for_function("window.slicerViewer.frames.length > 0")
            assert scene_size(fill_server) == want
        if dpr == 2:     # 1800x1100 at dpr 2 is well over the cap
            assert want[0] * want[1] < w * h
    finally:
        ctx.close()
