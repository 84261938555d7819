"""Fixtures of the viewer tests: a ``slicer view`` server, and Debian's Chromium
for pytest-playwright (``playwright install`` cannot download a browser here)."""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: Debian's package; the flags keep a headless Chromium off a closed network.
CHROMIUM = os.environ.get("SLICER_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync"]


def _have_chromium():
    return os.path.exists(CHROMIUM) or shutil.which(CHROMIUM) is not None


@pytest.fixture(scope="session")
def browser_type_launch_args():
    if not _have_chromium():
        pytest.skip(f"no Chromium at {CHROMIUM} (Debian: apt-get install chromium)")
    return {"executable_path": CHROMIUM, "args": CHROMIUM_FLAGS, "headless": True}


@pytest.fixture(scope="session")
def browser_context_args():
    # device_scale_factor 1: event coordinates are frame pixels
    return {"viewport": {"width": 1100, "height": 720}, "device_scale_factor": 1}


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    return e


class Server:
    """A ``slicer view`` subprocess and its JSON line."""

    def __init__(self, *args, timeout=120):
        self.log = open(_tmp(f"viewer-{os.getpid()}-{time.monotonic_ns()}.log"), "w+")
        self.proc = subprocess.Popen([sys.executable, "-m", "slicer", "view", *args,
                                      "--no-browser"], cwd=ROOT, env=env(),
                                     stdout=subprocess.PIPE, stderr=self.log, text=True)
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait(timeout)
            self.proc.stdout.close()
            text = self.stderr()
            self.log.close()
            raise RuntimeError("slicer view ended: " + text)
        self.info = json.loads(line)
        self.url = self.info["url"]
        self.port = self.info["port"]
        self.token = self.info.get("token")

    def endpoint(self, name):
        """``scene.toml``, ``image.png`` ... with the token."""
        from slicer.viewer.http import endpoint
        return endpoint(self.url, name)

    def stderr(self):
        if self.log.closed:
            return self._stderr
        self.log.flush()
        self.log.seek(0)
        return self.log.read()

    def stop(self, sig=None):
        import signal
        if self.proc.poll() is None:
            self.proc.send_signal(sig or signal.SIGTERM)
        try:
            rc = self.proc.wait(60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        rest = self.proc.stdout.read()
        self.proc.stdout.close()
        if not self.log.closed:
            self._stderr = self.stderr()
            self.log.close()
        return rc, rest


def _tmp(name):
    import tempfile
    return os.path.join(tempfile.gettempdir(), name)


@pytest.fixture(scope="module")
def server():
    """``slicer view default`` at 256 x 256 (a small image keeps the tests quick)."""
    import tomllib
    import urllib.request
    s = Server("default", "--size", "256x256", "--max-triangles", "300000")
    with urllib.request.urlopen(s.endpoint("scene.toml"), timeout=60) as r:
        s.home = tomllib.loads(r.read().decode())     # before any test moves it
    yield s
    s.stop()


@pytest.fixture(scope="module")
def vcontext(browser, browser_context_args):
    ctx = browser.new_context(**browser_context_args)
    yield ctx
    ctx.close()


@pytest.fixture(scope="module")
def vpage(vcontext, server):
    """One page on :func:`server` for the module (loading it is the slow part)."""
    page = vcontext.new_page()
    page.errors = []
    page.on("console", lambda m: page.errors.append(m.text) if m.type == "error" else None)
    open_page(page, server.url)
    yield page
    page.close()


def wait_status(page, text, timeout=30_000):
    """Wait until the status line contains ``text``; returns the line."""
    page.wait_for_function(
        "t => (document.querySelector('[data-testid=slicer-status]') || {}).innerText"
        "?.includes(t)", arg=text, timeout=timeout)
    return status(page)


def status(page):
    return page.get_by_test_id("slicer-status").inner_text()


def frames(page):
    return page.evaluate("window.slicerViewer ? window.slicerViewer.frames : []")


def open_page(page, url):
    page.goto(url)
    page.get_by_test_id("slicer-image").wait_for(timeout=30_000)
    page.wait_for_function("window.slicerViewer && window.slicerViewer.frames.length > 0",
                           timeout=30_000)
    return page.get_by_test_id("slicer-image")


def drag(page, img, steps=15, dx=6, dy=2, pause_ms=30):
    """A left drag across the image (press, moves, release)."""
    box = img.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    seen = []
    for i in range(1, steps + 1):
        page.mouse.move(x + dx * i, y + dy * i)
        page.wait_for_timeout(pause_ms)
        seen.append(status(page))
    page.mouse.up()
    return seen
