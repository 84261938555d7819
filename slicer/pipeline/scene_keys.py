"""The scene file's keys, one line each (:data:`SCENE_KEYS`), and how each is
checked as it is read: the right type, finite, in range, one of the choices,
with ``[table] key`` in the message. Unknown tables and keys are warned about
with the closest known name (:func:`checked_values`). See :mod:`slicer.pipeline.scene`
and docs/robustness.md.
"""

from __future__ import annotations

import difflib
import re
import warnings

import numpy as np

from .. import validate
from ..constants import BLEND_MODES, COLOR_SPACES, PROJECTIONS, SHADE_MAX_SPECULAR_POWER, \
    SLICING_METHODS
from ..errors import SceneError, SlicerError, SlicerWarning
from ..images import check_size
from ..colour.transfer import OPACITY_MODELS

__all__ = ["SCENE_KEYS", "checked_values", "parse_size"]


def _number(**limits):
    return lambda v, name, also=None: validate.number(v, name, error=SceneError, also=also,
                                                      **limits)


def _vector(n=None, **kw):
    return lambda v, name, also=None: validate.vector(v, name, n, error=SceneError, also=also,
                                                      **kw)


def _choice(choices):
    return lambda v, name: validate.choice(v, name, choices, error=SceneError)


def _text(v, name):
    return validate.text(v, name, error=SceneError)


def _flag(v, name):
    return validate.flag(v, name, error=SceneError)


def _auto(check):
    """``"auto"`` (None: the default), else ``check``."""
    def run(v, name):
        if isinstance(v, str) and v.strip().lower() == "auto":
            return None
        return check(v, name, also="'auto'")
    return run


def _points(v, name):
    """Control points ``[[position, value], ...]`` (their values: TransferFunction.from_dict)."""
    if (not isinstance(v, list) or not v
            or not all(isinstance(p, list) and len(p) == 2 for p in v)
            or any(isinstance(x, bool) for p in v for x in p)):
        raise SceneError(f"{name} must be a list of [position, value] pairs, got {v!r}")
    return v


def _camera_position(v, name):
    """pyvista's ``camera_position`` (:func:`slicer.pipeline.conventions.parse_camera_position`)."""
    from .conventions import parse_camera_position
    from ..errors import ViewError
    try:
        return parse_camera_position(v)
    except ViewError as exc:
        raise SceneError(f"[view] {exc}") from None


def _opacity(v, name):
    """Control points, or pyvista's forms: a preset name, a constant, a flat list."""
    if isinstance(v, str) or (isinstance(v, (int, float)) and not isinstance(v, bool)):
        return v
    if isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                         for x in v):
        return v
    return _points(v, name)


def _by_conventions(v, name):
    """Checked by :func:`slicer.pipeline.conventions.transfer_from_table` (its own errors)."""
    return v


def _size_key(v, name):
    return check_size(parse_size(v, name) if isinstance(v, str) else v, SceneError, name)


def _regions_key(v, name):
    from ..planes.regions import MAX_REGIONS
    if isinstance(v, str) and v.strip().lower() == "nyquist":
        return "nyquist"
    return validate.number(v, name, integer=True, lo=1, hi=MAX_REGIONS, error=SceneError,
                           also="'nyquist'")


def _transfer_range(v, name):
    if isinstance(v, str) and v.strip().lower() in ("auto", "step"):
        return None if v.strip().lower() == "auto" else "step"
    return validate.vector(v, name, 2, error=SceneError, also="'auto' or 'step'")


def _quality_key(check):
    """A quality target or plane ceiling, checked by :mod:`slicer.planes.quality`."""
    def run(v, name):
        from ..planes import quality
        try:
            return getattr(quality, check)(v, name)
        except SlicerError as exc:
            raise SceneError(str(exc)) from None
    return run


_POSITIVE = _number(lo=0, lo_open=True)

#: Every key of a scene file: ``{table: {key: check(value, name) -> value}}``, the
#: check raising a :class:`SceneError` that names the key (``name`` is ``"[view]
#: azimuth"``). A key is a :class:`Scene` field of its name (``[transfer]`` keys go
#: to :meth:`TransferFunction.from_dict`). A new key is one line here (and its
#: field); ``None`` as a table: its keys are other tools' and never read.
SCENE_KEYS = {
    "mesh": {
        "source": _text,
        "field": _text,
        "units": _text,
        "cell_to_point": _flag,
        "stride": _number(integer=True, lo=1),
    },
    "view": {
        "direction": _vector(3),
        "view_up": _vector(3),
        "azimuth": _number(),
        "elevation": _number(),
        "parallel_scale": _auto(_POSITIVE),
        "focal_point": _auto(_vector(3)),
        "projection": _choice(PROJECTIONS),
        "view_angle": _number(lo=0, hi=180, lo_open=True, hi_open=True),
        "distance": _auto(_POSITIVE),
        "camera_position": _camera_position,
    },
    "image": {
        "size": _size_key,
        "background": _vector(3, lo=0.0, hi=1.0),
        "legend": _flag,
    },
    "transfer": {
        "colors": _points,
        "opacity": _opacity,
        "range": _transfer_range,
        "color_space": _choice(COLOR_SPACES),
        "unit_distance": _POSITIVE,
        "preset": _text,
        "name": _text,
        "cmap": _text,
        "n_colors": _by_conventions,
        "paraview": _text,
        "blending": _choice(BLEND_MODES),
    },
    "light": {
        "shade": _flag,
        "ambient": _number(lo=0.0, hi=1.0),
        "diffuse": _number(lo=0.0, hi=1.0),
        "specular": _number(lo=0.0, hi=1.0),
        "specular_power": _number(lo=0.0, hi=SHADE_MAX_SPECULAR_POWER),
        "gradient_opacity": _number(lo=0.0, lo_open=True),
    },
    "slicing": {
        "method": _choice(SLICING_METHODS),
        "regions": _regions_key,
        "spacing": _POSITIVE,
        "clip": _vector(2),
        "bounds": _vector(min_len=2),
        "quality": _quality_key("check_target"),
        "quality_p95": _quality_key("check_target"),
        "max_planes": _quality_key("check_max_planes"),
        "bricks": _auto(_number(integer=True, lo=0)),
    },
    "render": {
        "opacity_model": _choice(OPACITY_MODELS),
    },
    "time": {
        "index": _number(integer=True, lo=0),
        "value": _number(),
    },
    "lod": {
        "level": lambda v, name: _lod(v, name),
    },
    "extra": None,
}

#: Keys whose :class:`Scene` field has another name.
_FIELDS = {("time", "index"): "time_index", ("time", "value"): "time_value",
           ("lod", "level"): "lod"}


def checked_values(d, where=""):
    """``{(table, key): value}`` of a scene dict, each checked by :data:`SCENE_KEYS`;
    unknown tables and keys are warned about (with the closest known name) and left out."""
    values = {}
    for table, body in d.items():
        if table not in SCENE_KEYS:
            if isinstance(body, dict):
                close = difflib.get_close_matches(table, list(SCENE_KEYS), n=1)
                _warn(f"{where}unknown table [{table}] has no effect; "
                      + (f"did you mean [{close[0]}]?" if close else
                         f"the tables are {_tables()} (other tools' keys go in [extra])"))
            else:
                owner = [t for t, keys in SCENE_KEYS.items() if keys and table in keys]
                _warn(f"{where}unknown top-level key {table!r} has no effect; "
                      + (f"did you mean {table!r} in [{owner[0]}]?" if owner
                         else f"keys go in tables: {_tables()}"))
            continue
        if not isinstance(body, dict):
            raise SceneError(f"{where}[{table}] must be a table, got {body!r}")
        keys = SCENE_KEYS[table]
        if keys is None:
            continue
        for key, value in body.items():
            check = keys.get(key)
            if check is None:
                hint = validate.suggest(key, keys)
                _warn(f"{where}unknown key {key!r} in [{table}] has no effect;"
                      + (hint or f" [{table}] has {', '.join(keys)}"))
                continue
            try:
                values[(table, key)] = check(value, f"[{table}] {key}")
            except SceneError as exc:
                raise SceneError(f"{where}{exc}") from None
    return values


def _tables():
    return ", ".join(f"[{t}]" for t in SCENE_KEYS if t != "extra")


def _warn(message):
    warnings.warn(message, SlicerWarning, stacklevel=4)


def parse_size(text, name="image size") -> tuple[int, int]:
    """``"WxH"`` (or a single ``"N"`` for a square) -> (width, height); errors name ``name``."""
    s = str(text).lower().replace(" ", "")
    m = re.fullmatch(r"(-?[0-9]+)(?:x(-?[0-9]+))?", s)  # ASCII digits only: no 1_0, no '١٢'
    if not m:
        raise SceneError(f"{name} must look like 512x512 (WxH), got {text!r}")
    w = int(m.group(1))
    h = int(m.group(2)) if m.group(2) is not None else w
    if w < 1 or h < 1:
        raise SceneError(f"{name} must be positive, got {text!r}")
    return w, h


def _time_index(x, what):
    """A step index (None when not given); ``what`` names the key or option."""
    if x is None:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) and not (
            isinstance(x, float) and x.is_integer()):
        raise SceneError(f"{what} must be a step index (an integer), got {x!r}")
    if int(x) < 0:
        raise SceneError(f"{what} must be at least 0, got {int(x)}")
    return int(x)


def _time_value(x, what):
    """A time (None when not given); ``what`` names the key or option."""
    if x is None:
        return None
    v = validate.as_float(x, what, error=SceneError)
    if not np.isfinite(v):
        raise SceneError(f"{what} must be finite, got {x!r}")
    return v


def _lod(x, name="[lod] level"):
    """``[lod] level``: a reduction in [0, 1) or a level name."""
    from ..constants import LOD_NAMED_LEVELS
    if x is None:
        return None
    if isinstance(x, str) and x.strip().lower() in LOD_NAMED_LEVELS:
        return x.strip().lower()
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0 <= x < 1:
        raise SceneError(f"{name} must be a reduction in [0, 1) or one of "
                         f"{', '.join(LOD_NAMED_LEVELS)}, got {x!r}")
    return float(x)


def _regions(x):
    return None if x is None else _regions_key(x, "regions")
