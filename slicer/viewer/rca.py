"""trame-rca's protocols, answered by the viewer: its image source, its
render scheduler (frames come from the viewer's loop, not from trame-rca's
timer), a checked view adapter, and the encoder.
"""

from __future__ import annotations

import math
import time

from .camera import BadEvent, check_event

#: JPEG quality of interactive and refining frames (still frames are PNG).
JPEG_QUALITY = 85


def encode(image, encoder):
    """(bytes, meta, seconds) of ``image`` as JPEG or PNG (trame-rca's encoder)."""
    from trame_rca.encoders import RcaImageEncoder
    t0 = time.perf_counter()
    rows, cols = image.shape[:2]
    data, meta, _ = RcaImageEncoder(encoder).encode(image, cols, rows, JPEG_QUALITY)
    return data, meta, time.perf_counter() - t0


def no_argv(server, argv=()):
    """trame parses ``sys.argv`` for its own options (``--host``, ``--port``,
    ``--timeout`` ...); ours must decide, so give it only ``argv`` (the
    viewer passes ``--authKey=TOKEN``: wslink's secret)."""
    parser = server.cli
    cls = type(parser)
    parser.parse_known_args = lambda args=None, namespace=None: cls.parse_known_args(
        parser, list(argv) if args is None else args, namespace)


def checked_adapter(base):
    """trame-rca's view adapter, with every event and size report checked
    before trame-rca reads it (it indexes them as it finds them)."""

    class CheckedAdapter(base):
        def __init__(self, viewer, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._viewer = viewer

        def on_interaction(self, origin, event):
            try:
                check_event(event)
            except BadEvent as exc:
                return self._viewer.dropped("interaction event", exc)
            return super().on_interaction(origin, event)

        def update_size(self, origin, size):
            ok = isinstance(size, dict) and len(size) <= 8 and all(
                not isinstance(size.get(k, 1), bool) and isinstance(size.get(k, 1), (int, float))
                and math.isfinite(size.get(k, 1)) and 0 < size.get(k, 1) <= 1e5
                for k in ("w", "h", "p"))
            if not ok:
                return self._viewer.dropped("size report", str(size)[:80])
            return super().update_size(origin, size)

    return CheckedAdapter


class Source:
    """trame-rca's image source protocol, answered by the viewer (frames come
    from the planner, so ``img_cols_rows`` only reports the last one)."""

    def __init__(self, viewer):
        self.viewer = viewer

    @property
    def img_cols_rows(self):
        import numpy as np
        v = self.viewer
        img = v._still[2] if v._still is not None else np.zeros((*v.size[::-1], 3), np.uint8)
        return img, img.shape[1], img.shape[0]

    def process_resize_event(self, width, height):
        # frames fill the area (Viewer.fill), else keep the scene's image size
        self.viewer.on_resize(width, height)

    def process_interaction_event(self, event):
        self.viewer.on_event(event)


class RcaScheduler:
    """trame-rca's scheduler protocol: frames are made by the viewer's loop;
    this only hands them to the adapter's push callback."""

    def __init__(self, source):
        self._rca = source
        self._push = None
        self.target_fps = 30.0

    @property
    def rca(self):
        return self._rca

    def set_push_callback(self, callback):
        self._push = callback

    def push(self, data, meta):
        if self._push is not None:
            self._push(data, meta)

    def schedule_render(self):
        v = self._rca.viewer
        if v._wake is not None:
            # a page (re)connected or resized: show it the current picture again
            v.planner.repeat_still()
            v._wake.set()

    async def close(self):
        return None

    def reset(self):
        return None


__all__ = ["encode", "no_argv", "checked_adapter", "Source", "RcaScheduler", "JPEG_QUALITY"]
