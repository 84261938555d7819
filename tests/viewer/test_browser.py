"""The viewer in a real headless Chromium (pytest-playwright on Debian's chromium)."""

import os
import re
import tomllib
import urllib.request

import numpy as np

from .conftest import Server, drag, frames, open_page, wait_status

STATUS = re.compile(r"state=(interactive|refining|still) planes=(\d+) triangles=(\d+) "
                    r"ms=([0-9.]+)")


def get(url):
    with urllib.request.urlopen(url, timeout=90) as r:
        return r.status, r.headers.get("Content-Type"), r.read()


def parse(text):
    m = STATUS.search(text)
    assert m, f"status line {text!r}"
    return m.group(1), int(m.group(2)), int(m.group(3)), float(m.group(4))


def test_the_page_loads_and_shows_a_frame(vpage, server):
    page = vpage
    img = page.get_by_test_id("slicer-image")
    assert img.get_attribute("draggable") == "false"
    assert img.get_attribute("src").startswith("blob:")
    st = wait_status(page, "state=still")
    state, planes, triangles, ms = parse(st)
    assert planes > 0 and triangles > 0 and ms > 0
    box = img.bounding_box()
    assert (box["width"], box["height"]) == (256, 256)
    assert not page.errors, page.errors
    assert "Powered by trame" not in page.content() and not page.locator("footer").count()
    # everything the page loaded came from this server
    hosts = page.evaluate("performance.getEntriesByType('resource').map(e => e.name)")
    origin = f"http://127.0.0.1:{server.port}/"
    assert all(h.startswith(origin) or h.startswith(("blob:", "data:", "ws:"))
               for h in hosts), hosts


def test_drag_then_release_reaches_a_still_that_slicer_render_reproduces(vpage, server,
                                                                         tmp_path):
    page = vpage
    img = page.get_by_test_id("slicer-image")
    wait_status(page, "state=still")
    before = tomllib.loads(get(server.endpoint("scene.toml"))[2].decode())
    n0 = len(frames(page))
    seen = drag(page, img)
    inter = [parse(s) for s in seen if "state=interactive" in s]
    assert inter, seen
    target = before["slicing"]["regions"]
    assert min(p for _, p, _, _ in inter) < target
    shown = frames(page)[n0:]
    assert any(f["state"] == "interactive" for f in shown)
    assert all(f["planes"] < target for f in shown if f["state"] == "interactive")
    # after release: refining passes, then the still frame
    st = wait_status(page, "state=still", timeout=60_000)
    after = tomllib.loads(get(server.endpoint("scene.toml"))[2].decode())
    assert not np.allclose(after["view"]["direction"], before["view"]["direction"])
    assert parse(st)[1] == after["slicing"]["regions"]
    code, ctype, png = get(server.endpoint("image.png"))
    assert code == 200 and ctype == "image/png" and png[:8] == b"\x89PNG\r\n\x1a\n"
    # slicer render of the fetched scene gives the same image
    scene = tmp_path / "scene.toml"
    scene.write_bytes(get(server.endpoint("scene.toml"))[2])
    out = tmp_path / "render.png"
    from slicer.cli import main              # `slicer render scene.toml --out render.png`
    assert main(["render", str(scene), "--out", str(out), "--repeat", "1"]) == 0
    (tmp_path / "viewer.png").write_bytes(png)
    from slicer.colour.metrics import compare, load_image
    d = compare(load_image(out), load_image(tmp_path / "viewer.png"), mask="foreground")
    assert d.delta_e_mean <= 0.5, d
    # the still frame is lossless: the page shows exactly image.png
    shot = page.get_by_test_id("slicer-image").screenshot()
    (tmp_path / "shot.png").write_bytes(shot)
    a = np.asarray(load_image(tmp_path / "shot.png"))
    b = np.asarray(load_image(tmp_path / "viewer.png"))
    assert a.shape == b.shape and np.abs(a - b).max() <= 1.5 / 255
    if os.environ.get("SLICER_SCREENSHOT"):         # the README's picture
        page.screenshot(path=os.environ["SLICER_SCREENSHOT"])


def test_input_during_refinement_cancels_it(page):
    # a still target of millions of triangles: refinement takes seconds here
    slow = Server("default", "--size", "192x192", "--max-triangles", "4000000",
                  "--nyquist")
    try:
        img = open_page(page, slow.url)
        drag(page, img, steps=4)
        wait_status(page, "state=refining", timeout=30_000)
        n0 = len(frames(page))
        old_view = frames(page)[-1]["view"]
        drag(page, img, steps=4, dx=-6)
        page.wait_for_function(
            "v => window.slicerViewer.frames.some(f => f.view > v && f.state === "
            "'interactive')", arg=old_view, timeout=10_000)
        page.wait_for_timeout(500)
        shown = frames(page)
        views = [f["view"] for f in shown]
        assert views == sorted(views), "a frame of an older camera came after a newer one"
        later = shown[n0:]
        # the old camera's refinement never reached its still frame
        assert not [f for f in shown if f["view"] <= old_view and f["state"] == "still"], \
            ([(f["seq"], f["view"], f["state"], f["planes"]) for f in shown], old_view, n0)
        assert any(f["state"] == "interactive" and f["view"] > old_view for f in later)
        # nor was any of its passes shown once the newer camera's frames began
        first_new = next(i for i, f in enumerate(later) if f["view"] > old_view)
        assert all(f["view"] > old_view for f in later[first_new:])
    finally:
        assert slow.stop()[0] == 0

def test_two_tabs_both_work(vpage, vcontext, server):
    a, b = vpage, vcontext.new_page()
    img_a = a.get_by_test_id("slicer-image")
    img_b = open_page(b, server.url)
    wait_status(a, "state=still")
    n_b = len(frames(b))
    drag(a, img_a, steps=5)
    wait_status(a, "state=still", timeout=60_000)
    wait_status(b, "state=still", timeout=60_000)
    assert len(frames(b)) > n_b                      # tab b saw tab a's frames
    n_a = len(frames(a))
    drag(b, img_b, steps=5, dx=-5)
    wait_status(b, "state=still", timeout=60_000)
    wait_status(a, "state=still", timeout=60_000)
    assert len(frames(a)) > n_a
    b.close()


def test_r_resets_the_view_and_the_controls_change_the_picture(vpage, server):
    page = vpage
    img = page.get_by_test_id("slicer-image")
    wait_status(page, "state=still")
    home = server.home["view"]
    drag(page, img, steps=5)
    wait_status(page, "state=still", timeout=60_000)
    img.click()                                   # focus the area (keys go to it)
    page.keyboard.press("r")
    page.wait_for_timeout(300)
    wait_status(page, "state=still", timeout=60_000)
    now = tomllib.loads(get(server.endpoint("scene.toml"))[2].decode())["view"]
    np.testing.assert_allclose(now["direction"], home["direction"], atol=1e-12)
    # a transfer-function edit: same camera, another picture, no new slicing target
    page.get_by_label("range max").fill("0.5")
    page.get_by_label("range max").press("Enter")
    page.wait_for_timeout(300)
    wait_status(page, "state=still", timeout=60_000)
    scene = tomllib.loads(get(server.endpoint("scene.toml"))[2].decode())
    assert scene["transfer"]["range"][1] == 0.5
