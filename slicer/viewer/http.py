"""The viewer's HTTP routes, besides trame's own assets.

``GET /scene.toml``: the scene of the frame shown, in the scene-file layout
(``slicer render`` of it reproduces the still image); ``GET /image.png``: the
still image, lossless (it waits for the still frame, up to a timeout). No
path from a request reaches the file system here: both answers are made in
memory. When the viewer is bound to the loopback interface, requests whose
``Host`` is not a loopback name are refused (a web page elsewhere cannot reach
it through DNS rebinding), with a log line. Websocket messages are guarded
too (:func:`guard_messages`): a malformed or oversized one is dropped with
one log line and the connection goes on.

Every request whose ``Origin`` is present but is not the viewer's own
(scheme, host and port) gets 403; ``/``, ``/scene.toml``, ``/image.png`` and
the websocket ``/ws`` need the launch's token (:data:`TOKEN_PARAM` in the
query, ``Authorization: token ...``, or the cookie set on a request that
carried it in the query), else 403, each with one log line
(``docs/viewer.md``, "Security").
"""

from __future__ import annotations

import hashlib
import hmac
import logging
from urllib.parse import quote, urlsplit, urlunsplit

log = logging.getLogger("slicer.viewer")

#: Query parameter carrying the token.
TOKEN_PARAM = "token"

#: Paths that need the token (the page's shell and trame's assets do not:
#: they hold no data).
PROTECTED = ("/", "/scene.toml", "/image.png", "/ws")

#: Refusals logged one by one before only every thousandth is.
_LOG_FIRST = 100

#: Seconds ``GET /image.png`` waits for the still frame.
STILL_TIMEOUT = 60.0

_LOOPBACK = {"127.0.0.1", "localhost", "::1", "[::1]"}


def _host_name(host):
    if not host:
        return ""
    if host.startswith("["):
        return host[:host.find("]") + 1]
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def endpoint(url: str, name: str) -> str:
    """The URL of ``name`` (``"scene.toml"``, ``"image.png"``) on the viewer
    at ``url`` (the printed URL, ``?token=`` kept).

    >>> endpoint("http://127.0.0.1:8080/?token=abc", "scene.toml")
    'http://127.0.0.1:8080/scene.toml?token=abc'
    """
    parts = urlsplit(url)
    path = parts.path if parts.path.endswith("/") else parts.path + "/"
    return urlunsplit((parts.scheme, parts.netloc, path + name, parts.query, ""))


def token_query(token: str | None) -> str:
    """``token=...`` for a URL query (empty when the token is off)."""
    return f"{TOKEN_PARAM}={quote(token, safe='')}" if token else ""


def cookie_name(port: int) -> str:
    """The token cookie's name: cookies ignore ports, so the port is in it."""
    return f"slicer-viewer-{int(port)}"


def cookie_value(token: str) -> str:
    """An HMAC of the token (a leaked cookie is not the token itself)."""
    return hmac.new(token.encode(), b"slicer-viewer-cookie", hashlib.sha256).hexdigest()


def _same(a, b):
    return isinstance(a, str) and hmac.compare_digest(a.encode(), b.encode())


def check_token(token, port, query, headers, cookies, *, fold_case=False):
    """None if a request carries ``token``, else why not (for the log line).

    ``query``, ``headers`` and ``cookies`` are mappings of the request's.
    ``fold_case``: compare the query's token ignoring case (the websocket's
    URL: trame's client lowercases it; its wslink ``hello`` then sends the
    exact token as the secret)."""
    if not token:
        return None
    given = query.get(TOKEN_PARAM)
    if given is not None:
        ok = _same(given.lower(), token.lower()) if fold_case else _same(given, token)
        return None if ok else ("an empty token" if not given else "a wrong token")
    auth = headers.get("Authorization")
    if auth is not None:
        scheme, _, value = auth.strip().partition(" ")
        if scheme.lower() != "token":
            return "an Authorization header that is not 'token ...'"
        return None if _same(value.strip(), token) else ("an empty token" if not value.strip()
                                                         else "a wrong token")
    cookie = cookies.get(cookie_name(port))
    if cookie is not None:
        # browsers send it from every page of the same site, other ports
        # included: it counts only for this viewer's own pages or a typed URL
        site = headers.get("Sec-Fetch-Site")
        if site not in (None, "same-origin", "none"):
            return f"the cookie from a {site[:20]} page"
        return None if _same(cookie, cookie_value(token)) else "a wrong cookie"
    return "no token (?token=, 'Authorization: token ...' or the cookie)"


def check_origin(origin, scheme, host):
    """None if ``origin`` is absent or the viewer's own (``scheme://host``,
    the port included), else why not."""
    if origin is None:
        return None
    own = f"{scheme}://{host}".lower()
    if origin.strip().rstrip("/").lower() == own:
        return None
    return f"Origin {origin[:100]!r} is not this viewer's ({own})"


def install(app, viewer):
    """Add the routes, the host, Origin and token checks to the aiohttp
    ``app`` of wslink."""
    from aiohttp import web

    async def scene_toml(request):
        import tomli_w

        from ..pipeline.scene import _compact_arrays
        text = _compact_arrays(tomli_w.dumps(viewer.scene.to_dict()))
        return web.Response(text=text, content_type="application/toml",
                            headers={"Cache-Control": "no-store"})

    async def image_png(request):
        data = await viewer.still_png(STILL_TIMEOUT)
        if data is None:
            return web.Response(status=503, text="no still image yet\n",
                                headers={"Retry-After": "1"})
        return web.Response(body=data, content_type="image/png",
                            headers={"Cache-Control": "no-store"})

    async def root(request):
        # straight to the page with its websocket URL (the client would first
        # POST to a launcher endpoint this server does not have); the token
        # rides in the websocket's URL and as wslink's secret
        # (returned, not raised, so the token's cookie goes with it)
        return web.Response(status=302, headers={
            "Location": page_path(request.host, viewer.token, request.scheme),
            "Cache-Control": "no-store"})

    app.router.add_get("/", root)   # first: wslink adds its own "/" after these
    app.router.add_get("/scene.toml", scene_toml)
    app.router.add_get("/image.png", image_png)
    local_only = viewer.options.local_only
    refused = {"n": 0}

    def refuse(request, why):
        refused["n"] += 1
        n = refused["n"]
        if n <= _LOG_FIRST or n % 1000 == 0:
            log.warning("slicer view: refused %s %s: %s%s", request.method,
                        request.path[:100], why, f"; {n} so far" if n > _LOG_FIRST else "")
        return web.Response(status=403, text=f"forbidden: {why}\n")

    @web.middleware
    async def guard(request, handler):
        if local_only and _host_name(request.host) not in _LOOPBACK:
            log.warning("slicer view: refused a request for host %r (this viewer "
                        "answers loopback names only)", request.host[:100])
            return web.Response(status=403, text="forbidden host\n")
        why = check_origin(request.headers.get("Origin"), request.scheme, request.host)
        if why is None and request.path in PROTECTED:
            why = check_token(viewer.token, viewer.port, request.query, request.headers,
                              request.cookies, fold_case=request.path == "/ws")
        if why is not None:
            return refuse(request, why)
        response = await handler(request)
        given = request.query.get(TOKEN_PARAM)
        if viewer.token and given and not response.prepared and _same(given, viewer.token):
            response.set_cookie(cookie_name(viewer.port), cookie_value(viewer.token),
                                path="/", httponly=True, samesite="Strict",
                                secure=request.secure)
        return response
    app.middlewares.append(guard)


def page_path(host, token, scheme="http"):
    """The page's path with its websocket URL (and the token, when on)."""
    ws = ("wss" if scheme == "https" else "ws") + "://" + host + "/ws"
    if not token:
        return "index.html?sessionURL=" + quote(ws, safe=":/")
    return ("index.html?sessionURL=" + quote(ws + "?" + token_query(token), safe="")
            + "&secret=" + quote(token, safe=""))


#: wslink's chunk header: message id, offset, total size (little-endian uint32 each).
_HEADER = 12


def guard_messages(web_app, limit):
    """Wrap each wslink websocket handler of ``web_app`` (wslink's aiohttp
    ``WebAppServer``) so that a message it cannot take is dropped with one log
    line: text frames, frames the websocket layer refused (too big), chunks
    declaring more than ``limit`` bytes (wslink would allocate them), and
    anything whose unpacking or dispatch raises."""
    import aiohttp

    for handler in getattr(web_app, "_ws_handlers", ()):
        original = handler.onMessage
        counter = {"n": 0}

        def drop(why, client_id, counter=counter):
            counter["n"] += 1
            n = counter["n"]
            if n <= 10 or n % 1000 == 0:
                log.warning("slicer view: dropped a websocket message from client %s (%s)%s",
                            str(client_id)[:12], why, f"; {n} so far" if n > 10 else "")

        async def on_message(is_binary, msg, client_id, original=original, drop=drop):
            if msg.type == aiohttp.WSMsgType.TEXT:
                return drop(f"a text message of {len(msg.data)} characters", client_id)
            if msg.type != aiohttp.WSMsgType.BINARY:
                return drop(f"{msg.type.name.lower()}: {str(msg.data)[:80]}", client_id)
            data = msg.data
            if len(data) < _HEADER:
                return drop(f"{len(data)} bytes, shorter than a chunk header", client_id)
            offset = int.from_bytes(data[4:8], "little")
            size = int.from_bytes(data[8:12], "little")
            if size > limit:
                return drop(f"declares {size:,} bytes, more than {limit:,}", client_id)
            if offset + len(data) - _HEADER > size:
                return drop(f"a chunk beyond its message's {size:,} bytes", client_id)
            try:
                await original(is_binary, msg, client_id)
            except Exception as exc:  # noqa: BLE001 - a bad message must not end the connection
                drop(f"{type(exc).__name__}: {str(exc)[:80]}", client_id)

        handler.onMessage = on_message


__all__ = ["install", "guard_messages", "endpoint", "check_token", "check_origin",
           "page_path", "token_query", "STILL_TIMEOUT", "TOKEN_PARAM", "PROTECTED"]
