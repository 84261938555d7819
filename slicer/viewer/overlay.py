"""What the page draws over the frame: the colour legend and the orientation axes.

:func:`legend_state` is the legend of the transfer function shown (the field's
name, its range, ticks, and :func:`slicer.renderers.legend.legend_panel` as a PNG
data URL: the colour bar and the opacity curve); :func:`axes_state` the world
axes as the camera sees them (a small triad in the view area's corner). Both
are plain values for the page's state, made on the server from the request of
the frame shown.
"""

from __future__ import annotations

import asyncio
import base64
import functools
import logging

import numpy as np

from ..errors import SlicerError
from .session import check_rate

log = logging.getLogger("slicer.viewer")

#: Page state of a series' playback (``slicer-play``, ``slicer-loop``, ``slicer-rate``).
PLAY_KEYS = ("playing", "loop", "rate")

#: Height (CSS pixels) of the legend panel in the page.
LEGEND_HEIGHT = 240


def legend_ticks(lo, hi, n=5) -> list:
    """Tick values inside ``[lo, hi]`` (matplotlib's MaxNLocator, as the panel's).

    >>> legend_ticks(0.0, 1.0)
    [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    """
    from matplotlib.ticker import MaxNLocator
    lo, hi = float(lo), float(hi)
    if not hi > lo:
        return [lo]
    ticks = MaxNLocator(nbins=n).tick_values(lo, hi)
    eps = 1e-9 * (hi - lo)
    return [float(round(t, 12)) for t in ticks if lo - eps <= t <= hi + eps]


def _fmt(x) -> str:
    return f"{float(x):.4g}"


def legend_state(tf, field, background=(0.0, 0.0, 0.0), *, height=LEGEND_HEIGHT,
                 units=None) -> dict:
    """The page's legend of ``tf`` (range set): ``field`` (with its ``units`` when
    known, ``"rho [kg/m^3]"``), ``lo``, ``hi`` (numbers
    and ``lo_text``/``hi_text``), ``ticks`` (text), ``opacity_max`` (the opacity
    curve's peak per unit distance) and ``src`` (a PNG data URL of the panel)."""
    from ..images import png_bytes
    from ..renderers.legend import legend_panel
    lo, hi = (float(x) for x in tf.range)
    panel = legend_panel(tf, height, field=field, units=units, background=tuple(background))
    src = "data:image/png;base64," + base64.b64encode(png_bytes(panel)).decode()
    alpha = np.maximum(tf.lut(256)[:, 3], 0.0)
    from ..renderers.legend import legend_label
    return {"field": legend_label(field, units), "lo": lo, "hi": hi, "lo_text": _fmt(lo),
            "hi_text": _fmt(hi), "ticks": [_fmt(t) for t in legend_ticks(lo, hi)],
            "opacity_max": _fmt(alpha.max()), "src": src}


def field_ranges(mesh, fields, range_of=None) -> list:
    """``[{"name", "lo", "hi", "text"}]`` of the mesh's point fields (``range_of``:
    a field's range, default the mesh's)."""
    out = []
    for name in fields:
        if name not in getattr(mesh, "fields", {}):
            continue
        lo, hi = range_of(name) if range_of is not None else mesh.scalar_range(name)
        out.append({"name": name, "lo": float(lo), "hi": float(hi),
                    "text": f"{name}: [{_fmt(lo)}, {_fmt(hi)}]"})
    return out


def axes_state(view, length=28.0) -> dict:
    """The world x, y and z axes on screen for ``view``: each ``[dx, dy]`` in CSS
    pixels from the triad's origin (y down, as SVG draws) and ``order``, the
    axes back to front (the nearest drawn last)."""
    d = np.asarray(view.direction, np.float64)
    d = d / np.linalg.norm(d)
    up = np.asarray(view.view_up, np.float64)
    up = up - d * float(up @ d)
    up = up / np.linalg.norm(up)
    right = np.cross(d, up)              # VTK: direction of projection x view up
    out, depth = {}, {}
    for i, name in enumerate("xyz"):
        e = np.zeros(3)
        e[i] = 1.0
        out[name] = [round(float(e @ right) * length, 2), round(-float(e @ up) * length, 2)]
        depth[name] = float(e @ d)       # larger: farther from the camera
    out["order"] = sorted("xyz", key=lambda k: -depth[k])
    return out


class PageState:
    """The :class:`~slicer.viewer.app.Viewer`'s page state beside the frames: the
    legend, the field list, the axes and a series' playback (a mixin; it uses
    the viewer's ``request``, ``controls``, ``server``, ``loop`` and ``_shown``)."""

    def _field_ranges(self):
        return field_ranges(self.mesh, self.fields, self._field_range)

    def _axes_of(self, view):
        return axes_state(view)

    def _units_of(self, field):
        """The units of ``field``: the scene's ``[mesh] units`` for its own field,
        else the file's (VTK's ``UNITS_LABEL``); None when unknown."""
        scene = self.base_scene
        if scene.units is not None and field in (scene.field, None):
            return scene.units
        lookup = getattr(type(self.mesh), "field_units", None)   # (not a lazy mesh's)
        try:
            return lookup(self.mesh, field) if lookup is not None and self.mesh.fields \
                else None
        except SlicerError:
            return None

    def _refresh_legend(self):
        """Redraw the page's legend (off the loop) when the field, the transfer
        function or the background of the request changed."""
        r = self.request
        units = self._units_of(r.field)
        key = (r.field, r.tf, tuple(r.background), units)
        if key == self._legend_key or self.loop is None or self.server is None:
            return
        self._legend_key = key

        def done(fut):
            try:
                value = fut.result()
            except Exception as exc:  # noqa: BLE001 - the legend must not end the viewer
                log.warning("slicer view: the legend failed: %s", exc)
                return
            if self._legend_key == key and self.server is not None:
                with self.server.state:
                    self.server.state.legend = value
        fut = self.loop.run_in_executor(None, functools.partial(
            legend_state, r.tf, r.field, r.background, units=units))
        fut.add_done_callback(done)

    def _on_play(self, state, changed):
        """Play, pause, loop and the step rate of a series (checked; a bad rate
        goes back to the last good one)."""
        new = dict(self.play)
        for k in PLAY_KEYS:
            if k in changed:
                new[k] = changed[k]
        try:
            new["rate"] = check_rate(new["rate"])
        except SlicerError as exc:
            state.error = str(exc)
            state.rate = self.play["rate"]
            return
        new["playing"], new["loop"] = bool(new["playing"]), bool(new["loop"])
        self.play = new
        if self._play_wake is not None:
            self._play_wake.set()

    def _toggle_play(self, *_, **__):
        """The play/pause button (the server owns the playback state)."""
        self.play = dict(self.play, playing=not self.play["playing"])
        with self.server.state:
            self.server.state.playing = self.play["playing"]
        if self._play_wake is not None:
            self._play_wake.set()

    async def _player(self):
        """Advance the time step at the step rate while playing (from the last step
        back to the first with loop on, else stop there); a step is held until a
        frame of it has been shown, so playback never outruns the frames."""
        while True:
            if not self.play["playing"]:
                self._play_wake.clear()
                await self._play_wake.wait()
                continue
            await asyncio.sleep(1.0 / self.play["rate"])
            if not self.play["playing"]:
                continue
            shown = self._shown
            k = int(self.controls.get("time", 0))
            if shown is None or shown[2].step != k:
                continue                    # this step's frame is not on screen yet
            k += 1
            state = self.server.state
            if k >= self.n_steps:
                if not self.play["loop"]:
                    self.play = dict(self.play, playing=False)
                    with state:
                        state.playing = False
                    continue
                k = 0
            with state:
                state.time = k

__all__ = ["PageState", "PLAY_KEYS", "legend_state", "legend_ticks", "field_ranges", "axes_state", "LEGEND_HEIGHT"]
