"""A bare wslink client (aiohttp + msgpack), to talk to the viewer as a page
does, or as a page must not."""

from __future__ import annotations

import asyncio
import itertools

import aiohttp
import msgpack
from wslink.chunking import UnChunker, generate_chunks

SECRET = "wslink-secret"   # wslink's default secret (the viewer's is its token)


class Client:
    def __init__(self, ws, secret=SECRET):
        self.ws = ws
        self.secret = secret
        self.ids = itertools.count(1)
        self.unchunker = UnChunker()
        self.unchunker.set_max_message_size(1 << 30)

    async def send(self, message):
        for chunk in generate_chunks(msgpack.packb(message), 1 << 20):
            await self.ws.send_bytes(chunk)

    async def call(self, method, *args, system=False):
        rid = f"{'system' if system else 'rpc'}:c0:{next(self.ids)}"
        await self.send({"wslink": "1.0", "id": rid, "method": method, "args": list(args),
                         "kwargs": {}})
        return rid

    async def receive(self, rid=None, timeout=10.0):
        """The next whole message (the reply to ``rid`` if given)."""
        while True:
            msg = await asyncio.wait_for(self.ws.receive(), timeout)
            if msg.type != aiohttp.WSMsgType.BINARY:
                return msg
            full = self.unchunker.process_chunk(msg.data)
            if full is None:
                continue
            if rid is None or full.get("id") == rid:
                return full

    async def hello(self):
        rid = await self.call("wslink.hello", {"secret": self.secret}, system=True)
        reply = await self.receive(rid)
        assert "result" in reply, reply
        return reply


def run(coro_fn, *args, timeout=600):
    """``asyncio.run(coro_fn(*args))`` on a thread of its own (the sync
    Playwright of the browser tests keeps a loop running on this one)."""
    import threading
    out = {}

    def main():
        try:
            out["value"] = asyncio.run(coro_fn(*args))
        except BaseException as exc:   # re-raised in the caller
            out["error"] = exc
    t = threading.Thread(target=main)
    t.start()
    t.join(timeout)
    if "error" in out:
        raise out["error"]
    return out.get("value")


async def connect(session, url, **kwargs):
    """A client of the viewer at ``url`` (the printed URL: its ``?token=`` goes
    in the websocket's query and is the wslink secret)."""
    from urllib.parse import parse_qs, urlsplit
    parts = urlsplit(url)
    token = parse_qs(parts.query).get("token", [""])[0]
    ws_url = f"ws://{parts.netloc}/ws" + (f"?token={token}" if token else "")
    ws = await session.ws_connect(ws_url, max_msg_size=0, **kwargs)
    return Client(ws, token or SECRET)
