"""Security and reliability: loopback by default, no file system from a request,
bad messages dropped with a log line, load errors before any server, ports in use,
signals, and no GL object leak over many page cycles."""

import http.client
import signal
import socket
import threading
import time
import urllib.request

import aiohttp
import pytest

from slicer.renderers import gl

from . import _wslink
from .conftest import Server

TRAVERSALS = [
    "/../../../../etc/passwd", "/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/..%2f..%2f..%2fetc%2fpasswd",
    "/%2e%2e%5c%2e%2e%5cetc%5cpasswd", "//etc/passwd", "/etc/passwd", "/index.html/../../etc/passwd",
    "/__slicer_viewer/../../../../etc/passwd", "/__slicer_viewer/%2e%2e/%2e%2e/app.py",
    "/__slicer_viewer/..%2fapp.py", "/__slicer_viewer/../app.py", "/scene.toml/../../etc/passwd",
    "/image.png/..%2f..%2fetc%2fpasswd", "/__slicer_viewer/", "/__slicer_viewer",
    "/%00/etc/passwd", "/static/../../etc/passwd", "/.git/config", "/slicer/viewer/app.py",
    "/__slicer_viewer/%252e%252e/app.py",
]


def raw_get(port, path, host=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    c.putrequest("GET", path, skip_host=True)
    c.putheader("Host", host or f"127.0.0.1:{port}")
    c.endheaders()
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, body


@pytest.mark.parametrize("path", TRAVERSALS)
def test_no_path_reaches_the_file_system(server, path):
    code, body = raw_get(server.port, path)
    assert code in (400, 403, 404), (path, code, body[:200])
    assert b"root:" not in body and b"import " not in body and b"[core]" not in body


def test_only_its_own_assets_scene_and_image_are_served(server):
    assert raw_get(server.port, "/__slicer_viewer/slicer_viewer.js")[0] == 200
    assert raw_get(server.port, "/scene.toml?token=" + server.token)[0] == 200
    assert raw_get(server.port, "/index.html")[0] == 200
    code, body = raw_get(server.port, "/scene.toml?token=" + server.token,
                         host="evil.example:80")
    assert code == 403                      # DNS rebinding: not a loopback host name
    assert "refused a request for host" in server.stderr()


def test_malformed_and_oversized_messages_are_dropped_and_the_server_lives(server):
    async def attack():
        async with aiohttp.ClientSession() as s:
            c = await _wslink.connect(s, server.url)
            await c.hello()
            await c.ws.send_str("not wslink")                       # a text frame
            await c.ws.send_bytes(b"\x01\x02")                      # shorter than a header
            await c.ws.send_bytes(b"\x00" * 8 + (1 << 31).to_bytes(4, "little") + b"x")
            await c.ws.send_bytes(b"\x07" * 12 + b"\xc1\xc1garbage")  # bad header and msgpack
            await c.send({"wslink": "1.0", "id": "rpc:c0:1"})       # no method
            for bad in [None, [], {"type": "Explode!"}, {"type": "MouseMove", "x": "NaN"},
                        {"type": "MouseWheel", "spinY": 1e308}, {"type": "x" * 10_000}]:
                await c.call("trame.rca.event", "slicer", "anonymous", bad)
            await c.call("trame.rca.event", "nope", "anonymous", {"type": "MouseMove"})
            await c.call("no.such.method", 1, 2)
            # the same connection still works: a real event is answered
            rid = await c.call("trame.rca.event", "slicer", "anonymous",
                               {"type": "MouseWheel", "spinY": 0, "x": 1, "y": 1})
            reply = await c.receive(rid)
            assert "result" in reply or "error" in reply
            # messages over the size limit, whole or chunked
            await c.ws.send_bytes(b"\x00" * (3 << 20))
            await c.ws.send_bytes(b"\x00" * 8 + (3 << 20).to_bytes(4, "little") + b"\x00" * 100)
            c2 = await _wslink.connect(s, server.url)    # others still connect
            await c2.hello()
            await c2.ws.close()
    _wslink.run(attack)
    assert server.proc.poll() is None
    assert raw_get(server.port, "/scene.toml?token=" + server.token)[0] == 200
    err = server.stderr()
    assert "dropped a websocket message" in err
    assert "dropped a malformed interaction event" in err
    assert "more than 1,048,576" in err and "beyond its message" in err
    assert "Traceback" not in err


def _view(capfd, *args):
    """``slicer view ARGS --no-browser`` in this process: (code, stdout, stderr)."""
    from slicer.cli import main
    code = main(["view", *args, "--no-browser"])
    out, err = capfd.readouterr()
    return code, out, err


def test_a_mesh_that_fails_to_load_errs_before_any_server(tmp_path, capfd):
    bad = tmp_path / "broken.vtu"
    bad.write_text("this is not a mesh")
    threads = threading.active_count()                # (earlier tests' pools may linger)
    for arg in (str(tmp_path / "missing.vtu"), str(bad), "nosuchdataset"):
        t0 = time.monotonic()
        code, out, err = _view(capfd, arg)
        assert code == 1, err
        assert out == ""                              # no JSON line: no server
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("slicer: error: "), err
        assert time.monotonic() - t0 < 30
    assert threading.active_count() <= threads        # and no server thread was left


@pytest.mark.parametrize("opt", [["--budget-ms", "0"], ["--budget-ms", "nan"],
                                 ["--budget-ms", "-5"], ["--max-triangles", "10"],
                                 ["--port", "70000"], ["--port", "-1"]])
def test_bad_options_give_one_clear_error(opt, capfd):
    code, out, err = _view(capfd, "default", *opt)
    assert code == 1 and out == ""
    assert err.startswith("slicer: error: ") and opt[0] in err
    assert len(err.strip().splitlines()) == 1


def test_a_port_in_use_gives_a_clear_error(capfd):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        t0 = time.monotonic()
        code, out, err = _view(capfd, "default", "--port", str(port), "--size", "32x32")
    assert code == 1 and out == ""
    assert "in use" in err and str(port) in err
    assert len(err.strip().splitlines()) == 1, err
    assert time.monotonic() - t0 < 30


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_other_hosts_warn_and_signals_end_it_cleanly(sig):
    s = Server("default", "--host", "0.0.0.0", "--size", "64x64")
    try:
        assert set(s.info) == {"url", "port", "token"} and isinstance(s.port, int)
        assert s.url == f"http://127.0.0.1:{s.port}/?token={s.token}"
        with urllib.request.urlopen(s.endpoint("scene.toml"), timeout=60) as r:
            assert r.status == 200
    finally:
        rc, rest = s.stop(sig)
    assert rc == 0
    assert rest == ""                            # exactly one line on stdout
    assert "anyone who can reach port" in s.stderr()


def test_no_gl_object_leaks_over_200_page_cycles():
    from slicer.viewer import open_viewer
    v = open_viewer("default", size=(64, 64))
    base = gl.live_objects()
    threads = threading.active_count()
    url = v.start()
    try:
        async def cycles(n):
            async with aiohttp.ClientSession() as s:
                for i in range(n):
                    c = await _wslink.connect(s, url)
                    await c.hello()
                    rid = await c.call("trame.rca.size", "slicer", "anonymous",
                                       {"w": 64, "h": 64, "p": 1})
                    await c.receive(rid)
                    await c.ws.close()
        v.image(timeout=120)                     # the first still frame is made
        _wslink.run(cycles, 10)
        warm = gl.live_objects()
        assert warm > base                       # the viewer's renderer exists
        _wslink.run(cycles, 200)
        assert gl.live_objects() == warm         # pages come and go: nothing new
        assert v.stats()["frames"] > 0
    finally:
        v.close()
    assert gl.live_objects() == base             # and closing releases everything
    assert threading.active_count() <= threads
