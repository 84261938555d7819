"""slicer.show in a real Jupyter kernel (nbclient + ipykernel): the output is
an inline iframe whose ``src`` carries the token and works, in HTTP and in
Chromium; the handle's ``.token``, ``.url`` and ``.endpoint``."""

import json
import os
import re
import urllib.request
from html import unescape

import pytest

from .conftest import ROOT, wait_status

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

SHOW = """
import os, json
os.environ["TRAME_IPYWIDGETS_DISABLE"] = "1"    # no ipywidgets here: plain HTML output
import slicer
v = slicer.show("default", size=(96, 80), max_triangles=100_000)
im = v.image()
print(json.dumps({"token": v.token, "url": v.url, "src": v.iframe_src,
                  "scene": v.endpoint("scene.toml"), "image": list(im.shape),
                  "dtype": str(im.dtype), "size": list(v.scene.image_size),
                  "frames": v.stats()["frames"], "waited": v.wait(0.01),
                  "png": v.endpoint("image.png")}))
"""


def _html_outputs(cell):
    out = []
    for o in cell.outputs:
        data = o.get("data", {})
        if "text/html" in data:
            out.append(data["text/html"])
    return out


def _stdout(cell):
    return "".join(o.get("text", "") for o in cell.outputs if o.get("name") == "stdout")


@pytest.mark.slow
def test_show_inline_in_a_kernel_and_its_iframe_url_works(browser, browser_context_args):
    from nbformat.v4 import new_code_cell, new_notebook
    nb = new_notebook(cells=[new_code_cell(SHOW), new_code_cell("v.close(); print('closed')")])
    env_path = str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(ROOT)}})
    os.environ["PYTHONPATH"], old = env_path, os.environ.get("PYTHONPATH")
    try:
        with client.setup_kernel():
            client.execute_cell(nb.cells[0], 0)
            info = json.loads(_stdout(nb.cells[0]).strip().splitlines()[-1])
            token = info["token"]
            assert len(token) >= 40                        # secrets.token_urlsafe(32)
            html = "".join(_html_outputs(nb.cells[0]))
            srcs = [unescape(s) for s in re.findall(r'<iframe[^>]*src="([^"]+)"', html)]
            assert srcs, html[:500]
            src = srcs[0]
            assert src == info["src"] and f"token={token}" in src and f"secret={token}" in src
            assert info["url"].endswith(f"/?token={token}")
            # the handle's methods: the still image at the scene's size, counters
            assert info["image"] == [80, 96, 3] and info["dtype"] == "uint8"
            assert info["size"] == [96, 80] and info["frames"] >= 1
            assert info["waited"] is False                 # still open
            with urllib.request.urlopen(info["png"], timeout=60) as r:
                assert r.read()[:8] == b"\x89PNG\r\n\x1a\n"
            # the iframe's URL, in HTTP and in a real page
            with urllib.request.urlopen(src, timeout=60) as r:
                assert r.status == 200 and b"<html" in r.read().lower()
            with urllib.request.urlopen(info["scene"], timeout=60) as r:
                assert b"[view]" in r.read()
            ctx = browser.new_context(**browser_context_args)
            try:
                page = ctx.new_page()
                page.goto(src)
                page.get_by_test_id("slicer-image").wait_for(timeout=60_000)
                wait_status(page, "state=still", timeout=120_000)
                box = page.get_by_test_id("slicer-image").bounding_box()
                assert box["width"] > 0 and box["height"] > 0
            finally:
                ctx.close()
            # without the token, the same server refuses
            bare = info["scene"].split("?")[0]
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(bare, timeout=60)
            assert e.value.code == 403
            client.execute_cell(nb.cells[1], 1)
            assert "closed" in _stdout(nb.cells[1])
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old
