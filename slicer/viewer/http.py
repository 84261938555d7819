"""The viewer's HTTP routes, besides trame's own assets.

``GET /scene.toml``: the scene of the frame shown, in the scene-file layout
(``slicer render`` of it reproduces the still image); ``GET /image.png``: the
still image, lossless (it waits for the still frame, up to a timeout). No
path from a request reaches the file system here: both answers are made in
memory. When the viewer is bound to the loopback interface, requests whose
``Host`` is not a loopback name are refused (a web page elsewhere cannot reach
it through DNS rebinding), with a log line.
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


__all__ = ["install", "STILL_TIMEOUT"]
