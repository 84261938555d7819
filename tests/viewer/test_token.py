"""The launch token and the Origin check (issue 34): each protected endpoint
without, with a wrong and with an empty token; the three ways to give it; the
cookie flow; a page from another local port in real Chromium; ``--token``."""

import http.client
import http.server
import json
import threading

import aiohttp
import pytest

from slicer.viewer import http as vhttp

from . import _wslink
from .conftest import Server, open_page, wait_status

ENDPOINTS = ["/", "/scene.toml", "/image.png", "/ws"]

WS_HEADERS = {"Connection": "Upgrade", "Upgrade": "websocket", "Sec-WebSocket-Version": "13",
              "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="}


def request(port, path, headers=()):
    """(status, headers, body) of a GET (a websocket upgrade for ``/ws``)."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=90)
    h = dict(WS_HEADERS) if path.split("?")[0] == "/ws" else {}
    h.update(headers)
    c.request("GET", path, headers=h)
    r = c.getresponse()
    body = r.read() if r.status != 101 else b""
    out = r.status, r.headers, body
    c.close()
    return out


def ok_status(path):
    return {"/": 302, "/ws": 101}.get(path, 200)


def log_lines(server, text):
    return [ln for ln in server.stderr().splitlines() if text in ln]


@pytest.mark.parametrize("path", ENDPOINTS)
@pytest.mark.parametrize("given", [None, "wrong", ""])
def test_missing_wrong_and_empty_tokens_are_refused_with_one_log_line(server, path, given):
    before = len(log_lines(server, f"refused GET {path}:"))
    q = "" if given is None else "?token=" + given
    code, _, body = request(server.port, path + q)
    assert code == 403, (path, given, code)
    assert b"forbidden" in body and server.token.encode() not in body
    lines = log_lines(server, f"refused GET {path}:")
    assert len(lines) == before + 1
    assert server.token not in lines[-1]                 # the log never shows the token
    why = {None: "no token", "wrong": "a wrong token", "": "an empty token"}[given]
    assert why in lines[-1]
    # the same through the header
    if given is not None:
        code, _, _ = request(server.port, path, {"Authorization": f"token {given}"})
        assert code == 403


@pytest.mark.parametrize("path", ENDPOINTS)
def test_the_token_works_in_the_query_the_header_and_the_cookie(server, path):
    code, headers, _ = request(server.port, path + "?token=" + server.token)
    assert code == ok_status(path)
    if path != "/ws":          # a query token sets the cookie (not on a websocket's 101)
        cookie = headers["Set-Cookie"].split(";")[0]
        assert cookie.startswith(f"slicer-viewer-{server.port}=")
        assert server.token not in cookie             # an HMAC of it, not the token
        assert "HttpOnly" in headers["Set-Cookie"] and "SameSite=Strict" in headers["Set-Cookie"]
    else:
        cookie = vhttp.cookie_name(server.port) + "=" + vhttp.cookie_value(server.token)
    assert request(server.port, path, {"Authorization": "token " + server.token})[0] \
        == ok_status(path)
    assert request(server.port, path, {"Cookie": cookie})[0] == ok_status(path)
    # the cookie of another port, a wrong cookie, a cookie sent from another page
    assert request(server.port, path, {"Cookie": cookie.replace(
        str(server.port), str(server.port + 1), 1)})[0] == 403
    assert request(server.port, path, {"Cookie": cookie[:-4] + "0000"})[0] == 403
    assert request(server.port, path, {"Cookie": cookie, "Sec-Fetch-Site": "same-site"})[0] \
        == 403
    assert request(server.port, path, {"Authorization": "Bearer " + server.token})[0] == 403


def test_the_root_sends_the_page_its_websocket_url_and_secret(server):
    code, headers, _ = request(server.port, "/?token=" + server.token)
    loc = headers["Location"]
    assert code == 302 and loc.startswith("index.html?sessionURL=")
    from urllib.parse import parse_qs, urlsplit
    q = parse_qs(urlsplit(loc).query)
    assert q["secret"] == [server.token]
    assert q["sessionURL"] == [f"ws://127.0.0.1:{server.port}/ws?token={server.token}"]


@pytest.mark.parametrize("origin", ["http://evil.example", "http://127.0.0.1:1",
                                    "null", "https://127.0.0.1:{port}",
                                    "http://localhost:{port}"])
@pytest.mark.parametrize("path", ENDPOINTS + ["/index.html"])
def test_a_foreign_origin_is_refused_even_with_the_token(server, path, origin):
    origin = origin.format(port=server.port)
    before = len(log_lines(server, "is not this viewer's"))
    code, _, _ = request(server.port, path + "?token=" + server.token, {"Origin": origin})
    assert code == 403
    assert len(log_lines(server, "is not this viewer's")) == before + 1
    # its own origin passes
    own = f"http://127.0.0.1:{server.port}"
    assert request(server.port, path + "?token=" + server.token, {"Origin": own})[0] \
        == ok_status(path)


def test_the_websocket_needs_the_token_and_wslink_needs_it_as_secret(server):
    async def go():
        async with aiohttp.ClientSession() as s:
            with pytest.raises(aiohttp.WSServerHandshakeError) as e:
                await s.ws_connect(f"ws://127.0.0.1:{server.port}/ws")
            assert e.value.status == 403
            c = await _wslink.connect(s, server.url)          # with ?token=
            await c.hello()                                    # and the secret
            rid = await c.call("trame.rca.size", "slicer", "anonymous",
                               {"w": 64, "h": 64, "p": 1})
            assert "result" in await c.receive(rid)
            await c.ws.close()
            # the upgrade passes, but wslink's well-known default secret does not
            c = await _wslink.connect(s, server.url)
            c.secret = _wslink.SECRET
            rid = await c.call("wslink.hello", {"secret": c.secret}, system=True)
            reply = await c.receive(rid)
            assert "error" in reply and "Authentication" in str(reply["error"])
            await c.ws.close()
    _wslink.run(go)


# ------------------------------------------------------------- real Chromium
ATTACK = """<!doctype html><html><body><script>
window.result = (async () => {
  const port = %(port)d, out = {};
  const ws = (url) => new Promise((res) => {
    const w = new WebSocket(url);
    w.onopen = () => { res("open"); w.close(); };
    w.onerror = () => res("error");
  });
  out.ws_plain = await ws(`ws://127.0.0.1:${port}/ws`);
  out.ws_guess = await ws(`ws://127.0.0.1:${port}/ws?token=guess`);
  for (const [k, mode] of [["cors", "cors"], ["nocors", "no-cors"]]) {
    for (const p of ["scene.toml", "image.png"]) {
      try {
        const r = await fetch(`http://127.0.0.1:${port}/${p}`,
                              {mode, credentials: "include"});
        out[`${p}_${k}`] = r.type === "opaque" ? "opaque" : String(r.status);
      } catch (e) { out[`${p}_${k}`] = "failed"; }
    }
  }
  out.img = await new Promise((res) => {
    const i = new Image();
    i.onload = () => res("loaded"); i.onerror = () => res("error");
    i.src = `http://127.0.0.1:${port}/image.png`;
  });
  return out;
})();
</script></body></html>"""


def serve_page(html):
    """A page served from another local port: (server, url)."""
    body = html.encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv, f"http://127.0.0.1:{srv.server_address[1]}/"


def test_a_page_from_another_port_cannot_use_the_viewer_but_its_own_page_can(
        server, browser, browser_context_args):
    ctx = browser.new_context(**browser_context_args)
    attacker, url = serve_page(ATTACK % {"port": server.port})
    try:
        own = ctx.new_page()
        open_page(own, server.url)                     # the printed URL: it works
        wait_status(own, "state=still", timeout=60_000)
        # the cookie flow: later requests of the page need no query
        assert own.evaluate("fetch('scene.toml').then(r => r.status)") == 200
        assert own.evaluate("fetch('image.png').then(r => r.status)") == 200
        assert "?token" not in own.url and "secret" not in own.url
        n_refused = len(log_lines(server, "refused GET"))
        evil = ctx.new_page()                          # same browser, cookie set
        evil.goto(url)
        out = evil.evaluate("window.result")
        assert out["ws_plain"] == "error" and out["ws_guess"] == "error", out
        assert out["scene.toml_cors"] == "failed" and out["image.png_cors"] == "failed", out
        assert out["img"] == "error", out
        lines = log_lines(server, "refused GET")[n_refused:]
        # websockets and CORS fetches by their Origin; the no-CORS fetches and
        # the image, which carry no Origin, as the cookie of another page
        assert sum("/ws: Origin" in ln for ln in lines) == 2, lines
        assert sum("the cookie from a same-site page" in ln for ln in lines) >= 3, lines
        assert sum("is not this viewer's" in ln for ln in lines) >= 4, lines
        # a reload of the bare address (no query) still works: the cookie
        own.goto(f"http://127.0.0.1:{server.port}/")
        own.get_by_test_id("slicer-image").wait_for(timeout=30_000)
        own.wait_for_function("window.slicerViewer && window.slicerViewer.frames.length > 0",
                              timeout=30_000)
        # a fresh browser profile without the token gets nothing
        other = browser.new_context(**browser_context_args)
        p = other.new_page()
        resp = p.goto(f"http://127.0.0.1:{server.port}/scene.toml")
        assert resp.status == 403
        other.close()
    finally:
        attacker.shutdown()
        attacker.server_close()
        ctx.close()


# ---------------------------------------------------------------- --token
def test_a_fixed_token_and_no_token_on_loopback():
    s = Server("default", "--size", "32x32", "--token", "fixed-Token_1")
    try:
        assert s.token == "fixed-Token_1" and s.url.endswith("/?token=fixed-Token_1")
        assert request(s.port, "/scene.toml?token=fixed-Token_1")[0] == 200
        assert request(s.port, "/scene.toml?token=fixed-token_1")[0] == 403    # exact
        assert request(s.port, "/scene.toml")[0] == 403
    finally:
        assert s.stop()[0] == 0
    s = Server("default", "--size", "32x32", "--token", "")
    try:
        assert s.info["token"] is None and s.url == f"http://127.0.0.1:{s.port}/"
        assert "no token" in s.stderr() and "warning" in s.stderr()
        for path in ENDPOINTS:
            assert request(s.port, path)[0] == ok_status(path)
        # the Origin check stays
        assert request(s.port, "/ws", {"Origin": "http://127.0.0.1:1"})[0] == 403
    finally:
        assert s.stop()[0] == 0


def test_no_token_is_refused_off_loopback(capfd):
    from slicer.cli import main
    code = main(["view", "default", "--host", "0.0.0.0", "--token", "", "--no-browser"])
    out, err = capfd.readouterr()
    assert code == 1 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slicer: error: ") and "--token" in err
    for bad in ["has space", "x" * 300, "tab\there", "é"]:
        code = main(["view", "default", "--token", bad, "--no-browser"])
        out, err = capfd.readouterr()
        assert code == 1 and out == "" and len(err.strip().splitlines()) == 1, (bad, err)


def test_check_functions():
    t = "Abc-123_x"
    assert vhttp.check_token(t, 1, {"token": t}, {}, {}) is None
    assert vhttp.check_token(t, 1, {"token": t.lower()}, {}, {}) == "a wrong token"
    assert vhttp.check_token(t, 1, {"token": t.lower()}, {}, {}, fold_case=True) is None
    assert vhttp.check_token(t, 1, {}, {"Authorization": "Token " + t}, {}) is None
    assert vhttp.check_token(t, 1, {}, {"Authorization": "token "}, {}) == "an empty token"
    assert vhttp.check_token("", 1, {}, {}, {}) is None           # off
    assert vhttp.check_origin(None, "http", "127.0.0.1:5") is None
    assert vhttp.check_origin("http://127.0.0.1:5/", "http", "127.0.0.1:5") is None
    assert vhttp.check_origin("http://127.0.0.1:6", "http", "127.0.0.1:5") is not None
    assert vhttp.endpoint("http://h:1/?token=a%2Fb", "image.png") == \
        "http://h:1/image.png?token=a%2Fb"
    assert json.loads(json.dumps(vhttp.PROTECTED)) == ENDPOINTS
