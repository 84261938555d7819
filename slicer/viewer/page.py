"""The viewer's page: trame + vuetify controls around a trame-rca area.

The pinned hooks (``docs/viewer.md``): the ``<img data-testid="slicer-image"
draggable="false">`` inside the area that takes the mouse, and
``data-testid="slicer-status"`` with ``state=... planes=N triangles=N ms=T``;
the projection toggle ``slicer-projection`` and, for a time series, the time
slider ``slicer-time`` with ``slicer-play``, ``slicer-loop`` and
``slicer-rate``; the colour legend ``slicer-legend`` (``-field``, ``-range``,
``-ticks``, ``-image``), the fields and their ranges ``slicer-fields``, the
screenshot button ``slicer-screenshot``, the ΔE target ``slicer-quality-de``
and the orientation axes ``slicer-axes``.
"""

from __future__ import annotations

from pathlib import Path

from ..constants import BLEND_MODES, PROJECTIONS
from .session import LOD_CHOICES, QUALITIES

#: URL prefix of the page's own script (served from ``static/``).
STATIC_PREFIX = "__slicer_viewer"
STATIC_DIR = Path(__file__).with_name("static")

#: CSS pixels of the page's height that are not the filling view area (the
#: toolbar, the padding and the status line).
FILL_MARGIN_PX = 104

#: CSS pixels of the column beside the frame (the colour legend and the axes).
SIDE_PX = 140

#: The trame-rca area's name (frames are published under it).
AREA = "slicer"

MODULE = {"serve": {STATIC_PREFIX: str(STATIC_DIR)},
          "scripts": [f"{STATIC_PREFIX}/slicer_viewer.js"], "vue_use": ["slicer_viewer"]}


def _select(v3, label, model, items, values, **kw):
    """A compact select of the drawer: state ``model`` among state ``items``."""
    return v3.VSelect(label=label, v_model=(model,), items=(items, list(values)),
                      density="compact", hide_details=True, classes="mb-2", **kw)


def build(server, *, title, size, fields, presets, extra_controls=(), times=None,
          fill=False):
    """Lay out the page on ``server``; returns the RemoteControlledArea widget.

    ``extra_controls``: callables ``(vuetify3_module) -> None`` run inside the
    controls drawer. ``times``: the steps' times of a time series (a time
    slider over their indices), or None. ``fill``: the view area fills the
    page's content (frames follow it), else it is ``size`` CSS pixels.
    """
    from ..extras import require
    for module in ("trame.widgets.vuetify3", "trame.widgets.rca"):
        require(module, "viewer", "the viewer")
    from trame.ui.vuetify3 import SinglePageWithDrawerLayout
    from trame.widgets import html, rca, vuetify3 as v3

    SlicerFrame, SlicerAxes = _elements()
    server.enable_module(MODULE)
    with SinglePageWithDrawerLayout(server, full_height=True) as layout:
        # no trame footer ("Powered by trame", a copyright line): the view
        # area gets the height
        layout.root.children.remove(layout.footer)
        layout.title.set_text(title)
        with layout.toolbar:
            v3.VSpacer()
            v3.VBtn("screenshot", click="slicerScreenshot()", variant="text",
                    title="save the still PNG and its scene.toml",
                    raw_attrs=['data-testid="slicer-screenshot"'])
            v3.VBtn("reset view (r)", click="trame.trigger('slicer_reset')", variant="text",
                    raw_attrs=['data-testid="slicer-reset"'])
        with layout.drawer as drawer:
            drawer.width = 320
            with v3.VContainer(classes="pa-3", raw_attrs=['data-testid="slicer-controls"']):
                _select(v3, "field", "field", "fields", fields)
                with html.Div(classes="text-caption mb-2",
                              raw_attrs=['data-testid="slicer-fields"']):
                    html.Div("{{ f.text }}", v_for="f in field_ranges", key="f.name",
                             raw_attrs=[':data-field="f.name"'],
                             style="font-family: monospace;")
                _select(v3, "colour map", "preset", "presets", presets)
                with v3.VRow(dense=True):
                    with v3.VCol():
                        v3.VTextField(label="range min", v_model=("range_lo",), type="number",
                                      density="compact", hide_details=True)
                    with v3.VCol():
                        v3.VTextField(label="range max", v_model=("range_hi",), type="number",
                                      density="compact", hide_details=True)
                v3.VSlider(label="opacity x10^", v_model=("opacity_log",), min=-2, max=2,
                           step=0.05, density="compact", thumb_label=True, hide_details=True)
                v3.VTextField(label="unit distance", v_model=("unit_distance",), type="number",
                              density="compact", hide_details=True, classes="mb-2")
                _select(v3, "quality", "quality", "qualities", QUALITIES,
                        raw_attrs=['data-testid="slicer-quality"'])
                v3.VTextField(label="mean ΔE target (quality = delta_e)", v_model=("delta_e",),
                              type="number", step="0.1", min="0.05", density="compact",
                              hide_details=True, classes="mb-2",
                              raw_attrs=['data-testid="slicer-quality-de"'])
                v3.VTextField(label="regions (quality = regions)", v_model=("regions",),
                              type="number", density="compact", hide_details=True,
                              classes="mb-2")
                v3.VTextField(label="plane cap (0: none)", v_model=("max_planes",),
                              type="number", density="compact", hide_details=True,
                              classes="mb-2")
                _select(v3, "LoD", "lod", "lods", LOD_CHOICES)
                _select(v3, "blending", "blending", "blendings", BLEND_MODES,
                        raw_attrs=['data-testid="slicer-blending"'])
                v3.VRangeSlider(label="depth clip", v_model=("clip",), min=0, max=1,
                                step=0.01, density="compact", hide_details=True)
                v3.VTextField(label="background", v_model=("background",),
                              density="compact", hide_details=True, classes="mb-2")
                with v3.VBtnToggle(v_model=("projection",), mandatory=True, density="compact",
                                   variant="outlined", divided=True, classes="mb-2",
                                   raw_attrs=['data-testid="slicer-projection"']):
                    for p in PROJECTIONS:
                        v3.VBtn(p, value=p, size="small",
                                raw_attrs=[f'data-testid="slicer-projection-{p}"'])
                if times:
                    # the step index; the label shows its time
                    v3.VSlider(label="time", v_model=("time",), min=0, max=len(times) - 1,
                               step=1, density="compact", hide_details=True,
                               thumb_label="always", classes="mt-4",
                               raw_attrs=['data-testid="slicer-time"'])
                    html.Div("step {{ time }}: t = {{ Number(Number(times[time])"
                             ".toPrecision(6)) }}",
                             classes="text-caption mb-2",
                             style="white-space: nowrap; overflow: hidden;",
                             raw_attrs=['data-testid="slicer-time-label"'])
                    _playback(v3)
                for add in extra_controls:
                    add(v3)
                html.Div("{{ error }}", v_show="error", classes="text-error text-caption",
                         raw_attrs=['data-testid="slicer-error"'])
        with layout.content:
            area = _content(html, rca, size, fill, SlicerFrame, SlicerAxes)
    return layout, area


def _elements():
    """The page's own Vue elements: ``<slicer-frame>`` and ``<slicer-axes>``
    (``static/slicer_viewer.js``)."""
    from trame_client.widgets.core import AbstractElement

    class SlicerFrame(AbstractElement):
        def __init__(self, **kwargs):
            super().__init__("slicer-frame", **kwargs)
            self._attr_names += ["name"]

    class SlicerAxes(AbstractElement):
        def __init__(self, **kwargs):
            super().__init__("slicer-axes", **kwargs)
            self._attr_names += ["axes"]
    return SlicerFrame, SlicerAxes


def _content(html, rca, size, fill, SlicerFrame, SlicerAxes):
    """The view area (its size, or filling the page), the colour legend and the
    axes beside it, the status line; returns the trame-rca area."""
    w, h = size
    box = (f"width: {w}px; height: {h}px;" if not fill else
           f"width: 100%; height: calc(100vh - {FILL_MARGIN_PX}px); min-height: 120px;")
    outer = (f"width: {w}px; height: {h}px; flex: none;" if not fill else
             f"height: calc(100vh - {FILL_MARGIN_PX}px); min-height: 120px; "
             "flex: 1 1 auto; min-width: 0;")
    with html.Div(classes="pa-2"):
        # the frame, and beside it (never over it: the page shows the still's
        # pixels exactly) the colour legend and the axes
        with html.Div(style="display: flex; gap: 8px; align-items: flex-start;"):
            with html.Div(style=outer + " position: relative;"):
                area = rca.RemoteControlledArea(
                    name=AREA, display="slicer-frame", style=box,
                    raw_attrs=['data-testid="slicer-area"'])
                with area:
                    SlicerFrame(name=AREA)
            with html.Div(classes="text-caption",
                          style=f"flex: 0 0 {SIDE_PX}px; width: {SIDE_PX}px; "
                                "text-align: center;"):
                _legend(html)
                SlicerAxes(axes=("axes",))
        html.Div("{{ status }}", classes="text-body-2 mt-1", style="font-family: monospace;",
                 raw_attrs=['data-testid="slicer-status"'])
    return area


def _playback(v3):
    """Play/pause, loop and the step rate of a time series."""
    with v3.VRow(dense=True, align="center"):
        with v3.VCol(cols="auto"):
            v3.VBtn("{{ playing ? 'pause' : 'play' }}",
                    click="trame.trigger('slicer_play')", size="small",
                    variant="outlined",
                    raw_attrs=['data-testid="slicer-play"',
                               ':data-playing="playing"'])
        with v3.VCol(cols="auto"):
            v3.VCheckbox(label="loop", v_model=("loop",), density="compact",
                         hide_details=True,
                         raw_attrs=['data-testid="slicer-loop"'])
        with v3.VCol():
            v3.VTextField(label="steps/s", v_model=("rate",), type="number",
                          density="compact", hide_details=True,
                          raw_attrs=['data-testid="slicer-rate"'])


def _legend(html):
    """The colour legend: field, panel (colour bar and opacity curve), range, ticks."""
    with html.Div(v_if="legend", raw_attrs=['data-testid="slicer-legend"']):
        html.Div("{{ legend.field }}", style="font-weight: 600;",
                 raw_attrs=['data-testid="slicer-legend-field"'])
        html.Img(src=("legend.src",), alt="colour legend",
                 draggable="false",
                 style="display: block; height: 200px; margin: 0 auto;",
                 raw_attrs=['data-testid="slicer-legend-image"'])
        html.Div("{{ legend.lo_text }} – {{ legend.hi_text }}",
                 raw_attrs=['data-testid="slicer-legend-range"'])
        html.Div("ticks {{ legend.ticks.join(' ') }}",
                 raw_attrs=['data-testid="slicer-legend-ticks"'])
        html.Div("opacity max {{ legend.opacity_max }}",
                 raw_attrs=['data-testid="slicer-legend-opacity"'])


__all__ = ["build", "AREA", "STATIC_DIR", "STATIC_PREFIX"]
