"""The viewer's controls: their values, checked, become a :class:`~.session.Request`.

Every value comes from a page and is checked here; a bad one is refused with
a :class:`~slicer.errors.ViewerError` (the page shows it and the control goes
back to its last good value).
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..constants import BLEND_MODES, PROJECTIONS
from ..errors import SlicerError, ViewerError
from ..colour.transfer import preset as get_preset
from ..validate import as_float
from .lodadapter import check_level
from .session import DEFAULT_DELTA_E, LOD_CHOICES, QUALITIES, Request, check_clip, \
    parse_hex_color

#: Control keys of the page's state: those that need new slices, and those
#: that redraw the slices made (an edit).
VIEW_KEYS = ("field", "quality", "regions", "max_planes", "delta_e")
LOOK_KEYS = ("preset", "range_lo", "range_hi", "opacity_log", "unit_distance", "clip",
             "background", "lod", "blending")
#: The projection toggle (moves the camera) and the time slider (a series' step).
CAMERA_KEYS = ("projection",)
TIME_KEYS = ("time",)

#: Largest value a numeric control may take (anything larger is refused).
MAX_CONTROL = 1e12


def make_request(c, *, mesh, base_tf, tfs, view, max_triangles, opacity_model, size,
                 n_steps=None):
    """A :class:`Request` from the control values ``c`` (a dict of
    :data:`VIEW_KEYS`, :data:`LOOK_KEYS` and, when given, :data:`CAMERA_KEYS`
    and :data:`TIME_KEYS`); ``tfs`` caches each field's base transfer
    function; ``n_steps``: the steps of a time series (None: no time slider)."""
    if "projection" in c:
        check_projection(c["projection"])
    step = check_step(c.get("time", 0), n_steps) if n_steps is not None else None
    field = c["field"] if c["field"] != "(none)" else None
    if field is not None and (not isinstance(field, str) or field not in mesh.fields):
        raise ViewerError(f"no point field {field!r}")
    base = tfs.get(field)
    if base is None:
        base = replace(base_tf, range=None).for_mesh(mesh, field)
        tfs[field] = base
    tf = base
    if c["preset"] != "scene":
        p = get_preset(c["preset"])
        tf = replace(tf, colors=p.colors, color_space=p.color_space, name=p.name)
    lo, hi = _number("range min", c["range_lo"]), _number("range max", c["range_hi"])
    if not lo <= hi:
        raise ViewerError(f"range min must be <= range max, got {lo:g} > {hi:g}")
    tf = tf.with_range(lo, hi)
    op = _number("opacity", c["opacity_log"])
    if not -6 <= op <= 6:
        raise ViewerError(f"opacity exponent must be in [-6, 6], got {op:g}")
    if op != 0:
        tf = tf.scaled(10.0 ** op)
    ud = _number("unit distance", c["unit_distance"])
    if not ud > 0:
        raise ViewerError(f"unit distance must be positive, got {ud:g}")
    if ud != tf.unit_distance:
        tf = replace(tf, unit_distance=ud)
    q = c["quality"]
    if q not in QUALITIES:
        raise ViewerError(f"quality must be one of {', '.join(QUALITIES)}, got {q!r}")
    n = _number("regions", c["regions"])
    if not (n.is_integer() and 1 <= n <= 100_000):
        raise ViewerError(f"regions must be an integer in [1, 100000], got {n:g}")
    if q == "regions":
        q = int(n)
    delta_e = c.get("delta_e", DEFAULT_DELTA_E)
    if q == "delta_e" or "delta_e" in c:
        from ..planes.quality import check_target
        try:
            delta_e = check_target(_number("ΔE target", delta_e), "ΔE target")
        except SlicerError as exc:
            raise ViewerError(str(exc)) from None
    cap = _number("plane cap", c["max_planes"] or 0)
    if not (cap.is_integer() and 0 <= cap <= 10_000_000):
        raise ViewerError(f"plane cap must be an integer >= 0, got {cap:g}")
    lod = c["lod"]
    if lod not in LOD_CHOICES:
        raise ViewerError(f"LoD must be one of {', '.join(LOD_CHOICES)}, got {lod!r}")
    if lod not in ("auto", "off"):
        lod = float(check_level(lod))
    blending = c.get("blending", "composite")
    if not isinstance(blending, str) or blending not in BLEND_MODES:
        raise ViewerError(f"blending must be one of {', '.join(BLEND_MODES)}, got {blending!r}")
    return Request(view=view, field=field, tf=tf, quality=q,
                   max_planes=int(cap) or None, max_triangles=max_triangles,
                   clip=check_clip(c["clip"]), background=parse_hex_color(c["background"]),
                   opacity_model=opacity_model, lod=lod, size=size, step=step,
                   blending=blending, delta_e=delta_e)


def check_projection(value) -> str:
    """The projection toggle's value: one of ``PROJECTIONS``."""
    if not isinstance(value, str) or value not in PROJECTIONS:
        raise ViewerError(f"projection must be one of {', '.join(PROJECTIONS)}, "
                          f"got {str(value)[:40]!r}")
    return value


def check_step(value, n_steps) -> int:
    """The time slider's value: an integer step in ``[0, n_steps)``."""
    k = _number("time step", value)
    if not (k.is_integer() and 0 <= k < n_steps):
        raise ViewerError(f"time step must be an integer in [0, {n_steps - 1}], got {value!r}")
    return int(k)


def _number(what, value):
    v = as_float(value, what, error=ViewerError)
    if not math.isfinite(v) or abs(v) > MAX_CONTROL:
        raise ViewerError(f"{what} must be a finite number, got {value!r}")
    return v


__all__ = ["make_request", "check_projection", "check_step", "VIEW_KEYS", "LOOK_KEYS",
           "CAMERA_KEYS", "TIME_KEYS", "MAX_CONTROL"]
