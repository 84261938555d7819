"""Mouse and keyboard to camera, with VTK's trackball-camera conventions.

Events come from trame-rca's client in vtk.js form (``LeftButtonPress``,
``MouseMove``, ``MouseWheel`` with ``spinY``, ``keyPress`` ...), positions in
CSS pixels with y from the bottom, no deltas (``docs/viewer.md``):

* left drag orbits: azimuth ``-200 dx / width`` then elevation ``-200 dy /
  height`` degrees, as ``vtkInteractorStyleTrackballCamera`` (its motion
  factor 10), applied with :meth:`View.azimuth` / :meth:`View.elevation`;
* shift-left, middle or right drag pans (the point under the cursor follows it);
* the wheel zooms as VTK's ``Dolly``: the parallel scale times ``1.1 ** spinY``
  (parallel projection), the eye's distance to the focal point times it
  (perspective; the focal point stays);
* ``r`` resets the view (keeping the projection chosen).

Every event is checked: one with a wrong shape or out-of-range numbers is
dropped with a log line (:class:`BadEvent`), never acted on.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import replace

import numpy as np

log = logging.getLogger("slicer.viewer")

#: Degrees of orbit per pixel of drag, times the image size (VTK: 20 x motion factor 10).
ORBIT_DEGREES = 200.0

#: Parallel-scale (perspective: distance) factor per wheel step.
ZOOM_STEP = 1.1

#: The parallel scale (perspective: distance) stays within this factor of the home view's.
ZOOM_LIMIT = 1e4

#: Largest coordinate (CSS pixels) and wheel spin an event may carry.
MAX_COORD = 1e5
MAX_SPIN = 100.0

#: Event types acted on; other well-formed names (pointer enter and leave,
#: interaction start and end, ...) are ignored quietly.
EVENT_TYPES = {"LeftButtonPress", "LeftButtonRelease", "MiddleButtonPress",
               "MiddleButtonRelease", "RightButtonPress", "RightButtonRelease", "MouseMove",
               "MouseWheel", "KeyPress", "KeyDown", "KeyUp", "keyPress", "keyDown", "keyUp"}

_NAME = re.compile(r"[A-Za-z]{1,40}")

#: Most keys an event may have.
MAX_KEYS = 32


class BadEvent(ValueError):
    """An interaction event that is not what the client sends."""


def _number(event, key, limit=MAX_COORD):
    v = event.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or abs(v) > limit:
        raise BadEvent(f"{key}={v!r}")
    return float(v)


def check_event(event) -> dict:
    """``event`` if it is a well-formed interaction event, else :class:`BadEvent`."""
    if not isinstance(event, dict):
        raise BadEvent(f"not an object: {type(event).__name__}")
    if len(event) > MAX_KEYS:
        raise BadEvent(f"{len(event)} keys")
    kind = event.get("type")
    if not isinstance(kind, str) or not _NAME.fullmatch(kind):
        raise BadEvent(f"type={str(kind)[:40]!r}")
    if kind.endswith(("Press", "Release")) and "Button" in kind or kind == "MouseMove":
        for k in ("x", "y"):
            _number(event, k)
        for k in ("w", "h"):
            if k in event and not _number(event, k) > 0:
                raise BadEvent(f"{k}={event[k]!r}")
    if kind == "MouseWheel":
        _number(event, "spinY", MAX_SPIN)
    if kind.lower() in ("keypress", "keydown", "keyup"):
        key = event.get("key")
        if key is not None and (not isinstance(key, str) or len(key) > 32):
            raise BadEvent(f"key={str(key)[:40]!r}")
    return event


class Camera:
    """The current view and the drag in progress.

    Parameters
    ----------
    home : View
        The view ``r`` returns to.
    size : (int, int)
        Image (width, height) in pixels.
    """

    def __init__(self, home, size):
        self.home = home
        self.view = home
        self.size = tuple(int(s) for s in size)
        self._drag = None       # "orbit" | "pan" | None
        self._last = None       # (x, y) of the previous event
        self.last_input = None  # (x, y) of the last event that moved the camera

    def reset(self):
        self.view = self.home
        self._drag = None

    def handle(self, event) -> bool:
        """Apply one checked event; True when the view changed."""
        kind = event["type"]
        if kind.endswith("ButtonPress"):
            pan = kind.startswith(("Middle", "Right")) or bool(event.get("shiftKey"))
            self._drag = "pan" if pan else "orbit"
            self._last = (float(event["x"]), float(event["y"]))
            return False
        if kind.endswith("ButtonRelease"):
            self._drag, self._last = None, None
            return False
        if kind == "MouseMove":
            if self._drag is None or not any(event.get(b) for b in
                                             ("buttonLeft", "buttonMiddle", "buttonRight")):
                return False
            x, y = float(event["x"]), float(event["y"])
            last, self._last = self._last, (x, y)
            if last is None or (x, y) == last:
                return False
            dx, dy = x - last[0], y - last[1]
            w = float(event.get("w") or self.size[0])
            h = float(event.get("h") or self.size[1])
            self.view = (self._orbit if self._drag == "orbit" else self._pan)(dx, dy, w, h)
            self.last_input = (x, y)
            return True
        if kind == "MouseWheel":
            spin = float(event["spinY"])
            if spin == 0:
                return False
            self.view = self._zoom(spin)
            if "x" in event and "y" in event:
                self.last_input = (event["x"], event["y"])
            return True
        if kind.lower() == "keypress" and str(event.get("key", "")).lower() == "r":
            if self.view is self.home:
                return False
            self.reset()
            return True
        return False

    def set_projection(self, projection) -> bool:
        """Switch the view (and the home view ``r`` returns to) to ``projection``
        (:meth:`View.with_projection`: a perspective view made from a parallel
        one frames the focal plane as it was); True when the view changed."""
        if projection == self.view.projection:
            return False
        self.view = self.view.with_projection(projection)
        self.home = self.home.with_projection(projection)
        return True

    def _zoom(self, spin):
        v, f = self.view, ZOOM_STEP ** spin
        if v.perspective:    # VTK's Dolly: the eye moves along the view axis
            ref = self.home.with_projection("perspective").distance
            d = min(max(v.distance * f, ref / ZOOM_LIMIT), ref * ZOOM_LIMIT)
            return replace(v, distance=float(d))
        ps = v.parallel_scale * f
        lo, hi = self.home.parallel_scale / ZOOM_LIMIT, self.home.parallel_scale * ZOOM_LIMIT
        return replace(v, parallel_scale=float(min(max(ps, lo), hi)))

    def _orbit(self, dx, dy, w, h):
        v = self.view.azimuth(-ORBIT_DEGREES * dx / w)
        return v.elevation(-ORBIT_DEGREES * dy / h)

    def _pan(self, dx, dy, w, h):
        v = self.view
        hw, hh = v.half_extent(*self.size)
        shift = -(dx * 2 * hw / w) * v.right - (dy * 2 * hh / h) * v.view_up
        return replace(v, focal_point=np.asarray(v.focal_point, np.float64) + shift)


__all__ = ["Camera", "BadEvent", "check_event", "ORBIT_DEGREES", "ZOOM_STEP"]
