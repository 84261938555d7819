"""What the viewer renders: options, the request of one frame, the scene file.

:class:`ViewerOptions` are the command line's (checked here, one clear
error each); :class:`Request` is an immutable snapshot of everything a frame
depends on, built from the controls; :func:`scene_for` writes the scene file
that reproduces the still image with ``slicer render`` (``docs/viewer.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, DEFAULT_OPACITY_MODEL
from ..errors import ViewerError

#: Default frame budget (milliseconds) while input arrives.
DEFAULT_BUDGET_MS = 100.0

#: Default ceiling on the still image's triangles (the Nyquist count is capped by it).
DEFAULT_MAX_TRIANGLES = 2_000_000

#: Most pixels of a frame that fills the page (its area times devicePixelRatio
#: beyond it is rendered smaller, same aspect, and scaled up by the browser).
MAX_FRAME_PIXELS = 2_000_000

#: Smallest frame side (a collapsed area still gets a picture).
MIN_FRAME_SIDE = 16


def frame_size(width, height, cap=MAX_FRAME_PIXELS):
    """(w, h) int of a frame for a view area of ``width x height`` device
    pixels: at most ``cap`` pixels, the aspect ratio kept, each side at least
    :data:`MIN_FRAME_SIDE`.

    >>> frame_size(2560, 1600)
    (1788, 1118)
    """
    w, h = max(float(width), 1.0), max(float(height), 1.0)
    k = min(1.0, math.sqrt(cap / (w * h)))
    return max(MIN_FRAME_SIDE, int(w * k)), max(MIN_FRAME_SIDE, int(h * k))


#: Longest ``--token`` accepted (a generated one has 43 characters).
MAX_TOKEN_CHARS = 256

#: Quality modes: the Nyquist count, a fixed region count, adaptive spacing, or
#: a CIEDE2000 target (the planes predicted to give a mean ΔE of at most
#: :attr:`Request.delta_e`, from the refinement's own passes).
QUALITIES = ("nyquist", "regions", "adaptive", "delta_e")

#: The ΔE target a ``delta_e`` quality starts with (about 1 is just noticeable).
DEFAULT_DELTA_E = 1.0

#: Steps per second of a series' playback, by default and at most.
DEFAULT_PLAY_RATE = 2.0
MAX_PLAY_RATE = 30.0

#: LoD choices of the controls: ``auto`` (the scheduler's), ``off``, or a level.
LOD_CHOICES = ("auto", "off", "high", "medium", "low", "lowest")


def _positive(name, value, *, lo=0.0, hi=math.inf, integer=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ViewerError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(v) or not lo < v <= hi:
        raise ViewerError(f"{name} must be in ({lo:g}, {hi:g}], got {value!r}")
    if integer:
        if not v.is_integer():
            raise ViewerError(f"{name} must be an integer, got {value!r}")
        return int(v)
    return v


@dataclass(frozen=True)
class ViewerOptions:
    """Options of ``slicer view`` / :func:`slicer.show`.

    Attributes
    ----------
    host : str
        Interface to bind (default 127.0.0.1: this machine only).
    port : int
        0 picks a free port.
    budget_ms : float
        Frame budget while input arrives.
    max_triangles : int
        Ceiling on the still image's triangles.
    idle_ms : float
        Quiet time before refinement starts.
    open_browser : bool
    token : str or None
        The token every page and request must present (``docs/viewer.md``,
        "Security"): None makes a random one per launch
        (``secrets.token_urlsafe``), ``""`` turns the check off (loopback
        only).
    slicing : {"cpu", "auto"}
        Where views are sliced: ``cpu`` (default), or ``auto``: on the GPU where
        the measured costs say it fits more planes in the budget (``docs/viewer.md``,
        "The scheduler"; experimental on software OpenGL).
    """

    host: str = "127.0.0.1"
    port: int = 0
    budget_ms: float = DEFAULT_BUDGET_MS
    max_triangles: int = DEFAULT_MAX_TRIANGLES
    idle_ms: float = 200.0
    open_browser: bool = False
    token: str | None = None
    slicing: str = "cpu"

    def __post_init__(self):
        object.__setattr__(self, "budget_ms", _positive("--budget-ms", self.budget_ms,
                                                        hi=60_000.0))
        object.__setattr__(self, "max_triangles",
                           _positive("--max-triangles", self.max_triangles, lo=999,
                                     hi=2 ** 31, integer=True))
        object.__setattr__(self, "idle_ms", _positive("idle_ms", self.idle_ms, hi=60_000.0))
        if isinstance(self.port, bool) or not isinstance(self.port, int) or \
                not 0 <= self.port <= 65535:
            raise ViewerError(f"--port must be an integer in [0, 65535], got {self.port!r}")
        if not isinstance(self.host, str) or not self.host.strip() or len(self.host) > 255 \
                or any(c.isspace() for c in self.host):
            raise ViewerError(f"--host must be a host name or address, got {self.host!r}")
        if self.slicing not in ("cpu", "auto"):
            raise ViewerError(f"--slicing must be cpu or auto, got {self.slicing!r}")
        if self.token is not None:
            if not isinstance(self.token, str) or len(self.token) > MAX_TOKEN_CHARS or any(
                    not (33 <= ord(c) < 127) for c in self.token):
                raise ViewerError(f"--token must be at most {MAX_TOKEN_CHARS} printable ASCII "
                                  "characters without spaces")
            if not self.token and not self.local_only:
                raise ViewerError(f"--token '' (no token) is allowed on loopback only; "
                                  f"--host {self.host} always needs a token")

    @property
    def local_only(self) -> bool:
        return self.host in ("127.0.0.1", "localhost", "::1")


@dataclass(frozen=True)
class Request:
    """Everything one frame depends on (a snapshot; compare by identity).

    Attributes
    ----------
    view : View
    field : str or None
    tf : TransferFunction
        With its range set.
    quality : "nyquist", "adaptive", "delta_e" or int
        The still target: the Nyquist count, adaptive spacing, a CIEDE2000
        target (:attr:`delta_e`, at most the Nyquist count), or a region count.
    max_planes : int or None
        A plane cap of the controls.
    max_triangles : int
    clip : (float, float)
        Near and far as fractions of the view's depth range ((0, 1): no clip).
    background : (3,) float
    opacity_model : str
    lod : "auto", "off" or float
        A float: every frame decimated at that reduction.
    size : (int, int)
    triangles_per_plane : float or None
        Measured on the last stack (plans the triangle cap of a new view).
    step : int or None
        The time step shown (a time series), else None.
    blending : str
        How samples along a ray combine (``BLEND_MODES``; ``docs/optics.md``).
    delta_e : float
        The mean CIEDE2000 target of the ``delta_e`` quality.
    """

    view: object
    field: str | None
    tf: object
    quality: object = "nyquist"
    max_planes: int | None = None
    max_triangles: int = DEFAULT_MAX_TRIANGLES
    clip: tuple = (0.0, 1.0)
    background: tuple = DEFAULT_BACKGROUND
    opacity_model: str = DEFAULT_OPACITY_MODEL
    lod: object = "auto"
    size: tuple = DEFAULT_IMAGE_SIZE
    triangles_per_plane: float | None = None
    step: int | None = None
    blending: str = "composite"
    delta_e: float = DEFAULT_DELTA_E

    def clip_depths(self, ladder):
        """(near, far) view depths of :attr:`clip` on ``ladder``'s range, or None."""
        f0, f1 = self.clip
        if f0 <= 0.0 and f1 >= 1.0:
            return None
        z0, z1 = ladder.z_min, ladder.z_max
        return z0 + f0 * (z1 - z0), z0 + f1 * (z1 - z0)


def check_clip(clip):
    """(near, far) fractions in [0, 1] with near <= far."""
    try:
        f0, f1 = (float(x) for x in clip)
    except (TypeError, ValueError):
        raise ViewerError(f"clip must be two numbers in [0, 1], got {clip!r}") from None
    if not (0.0 <= f0 <= f1 <= 1.0):
        raise ViewerError(f"clip must be near <= far within [0, 1], got {clip!r}")
    return f0, f1


def clip_fractions(clip, z_min, z_max):
    """An absolute ``[slicing] clip`` as fractions of ``[z_min, z_max]`` (None: (0, 1))."""
    if clip is None:
        return 0.0, 1.0
    ext = (z_max - z_min) or 1.0
    f = [min(max((float(c) - z_min) / ext, 0.0), 1.0) for c in clip]
    return f[0], max(f[0], f[1])


def scene_for(base, request, ladder, *, bounds=None):
    """The scene file of the still image of ``request``: ``slicer render`` of
    it gives that image (``docs/viewer.md``, "Reproducing an image").

    Parameters
    ----------
    base : Scene
        The scene the viewer started from (source, field, method, ...).
    request : Request
    ladder : Ladder or None
        The view's planes (its ``n`` is the region count); None before any frame.
    bounds : (k + 1,) float, optional
        Region bounds (adaptive quality) instead of a count.
    """
    v = request.view
    clip = None
    if ladder is not None:
        c = request.clip_depths(ladder)
        clip = None if c is None else (float(c[0]), float(c[1]))
    kw = dict(field=request.field, direction=tuple(float(x) for x in v.direction),
              view_up=tuple(float(x) for x in v.view_up), azimuth=0.0, elevation=0.0,
              focal_point=tuple(float(x) for x in v.focal_point),
              parallel_scale=float(v.parallel_scale), size=tuple(request.size),
              background=tuple(float(x) for x in request.background),
              transfer=request.tf, method="zregion", opacity_model=request.opacity_model)
    # the projection as the view has it (parallel: the scene default), the step shown
    proj = dict(projection=None, view_angle=None, distance=None)
    if v.perspective:
        proj = dict(projection="perspective", view_angle=float(v.view_angle),
                    distance=float(v.distance))
    step = dict(time_index=int(request.step), time_value=None,
                transfer_range=None) if request.step is not None else {}
    scene = replace(base, clip=clip, path=None, camera_position=None, **proj, **step,
                    blending=None if request.blending == "composite" else request.blending,
                    shade=None,   # the viewer draws unshaded
                    **{k: None for k in ("regions", "spacing", "bounds")})
    scene = scene.override(**kw)
    if bounds is not None:
        return scene.override(bounds=tuple(float(b) for b in bounds))
    if ladder is not None:
        return scene.override(regions=int(ladder.n))
    return scene


def parse_hex_color(text):
    """``#rrggbb`` -> (3,) float in [0, 1] (:class:`ViewerError` otherwise)."""
    from ..errors import TransferFunctionError
    from ..colour.transfer import parse_color
    if not isinstance(text, str) or len(text) > 64:
        raise ViewerError(f"background must be a colour such as '#000000', got {text!r}")
    try:
        return tuple(float(c) for c in parse_color(text.strip()))
    except TransferFunctionError as exc:
        raise ViewerError(f"background: {exc}") from None


def hex_color(rgb) -> str:
    return "#" + "".join(f"{int(round(float(c) * 255)):02x}" for c in np.asarray(rgb).reshape(3))


__all__ = ["frame_size", "MAX_FRAME_PIXELS", "ViewerOptions", "ViewerError", "Request", "scene_for", "check_clip",
           "clip_fractions", "QUALITIES", "LOD_CHOICES", "DEFAULT_BUDGET_MS",
           "DEFAULT_MAX_TRIANGLES", "DEFAULT_DELTA_E", "DEFAULT_PLAY_RATE", "MAX_PLAY_RATE",
           "check_rate"]


def check_rate(value) -> float:
    """A playback rate: steps per second in (0, :data:`MAX_PLAY_RATE`]."""
    return _positive("step rate", value, hi=MAX_PLAY_RATE)
