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
"""

from __future__ import annotations

import logging

log = logging.getLogger("slicer.viewer")

#: Seconds ``GET /image.png`` waits for the still frame.
STILL_TIMEOUT = 60.0

_LOOPBACK = {"127.0.0.1", "localhost", "::1", "[::1]"}


def _host_name(host):
    if not host:
        return ""
    if host.startswith("["):
        return host[:host.find("]") + 1]
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def install(app, viewer):
    """Add the routes (and the host check) to the aiohttp ``app`` of wslink."""
    from aiohttp import web

    async def scene_toml(request):
        import tomli_w

        from ..scene import _compact_arrays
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
        # POST to a launcher endpoint this server does not have)
        raise web.HTTPFound("index.html?sessionURL=ws://" + request.host + "/ws")

    app.router.add_get("/", root)   # first: wslink adds its own "/" after these
    app.router.add_get("/scene.toml", scene_toml)
    app.router.add_get("/image.png", image_png)
    if viewer.options.local_only:
        @web.middleware
        async def loopback_only(request, handler):
            if _host_name(request.host) not in _LOOPBACK:
                log.warning("slicer view: refused a request for host %r (this viewer "
                            "answers loopback names only)", request.host[:100])
                return web.Response(status=403, text="forbidden host\n")
            return await handler(request)
        app.middlewares.append(loopback_only)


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


__all__ = ["install", "guard_messages", "STILL_TIMEOUT"]
