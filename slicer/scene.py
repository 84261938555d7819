"""Scene files: everything needed to reproduce an image, in TOML.

Read with :mod:`tomllib`, written with ``tomli_w``. The layout (other tools
write it; keep it exactly, extra keys are accepted)::

    [mesh]
    source = "default"            # dataset name or path
    field = "scalar"              # optional: the mesh's first point field
    stride = 2                    # optional: structured grids, every 2nd point per axis

    [view]
    direction = [0.0, 0.0, -1.0]  # direction of projection (camera -> focal point)
    view_up = [0.0, 1.0, 0.0]
    azimuth = 0.0                 # degrees, applied after direction/view_up (VTK Camera.Azimuth)
    elevation = 0.0               # degrees, VTK Camera.Elevation, applied after azimuth
    parallel_scale = "auto"       # half the view height; auto = half the bounds' diagonal
    focal_point = "auto"          # (extra) auto = the bounds' centre
    projection = "parallel"       # or "perspective"
    view_angle = 30.0             # degrees, vertical (perspective; VTK Camera.ViewAngle)
    distance = "auto"             # eye to focal point (perspective); auto = VTK's ResetCamera

    [image]
    size = [512, 512]             # width, height
    background = [0.0, 0.0, 0.0]

    [transfer]
    range = "auto"                # or [lo, hi]
    color_space = "srgb"          # srgb | oklab | cielab | cam16ucs
    colors = [[0.0, "#0000ff"], [0.5, "#00ff00"], [1.0, "#ff0000"]]
    opacity = [[0.0, 0.0], [1.0, 0.8]]
    unit_distance = 1.0           # world units

    [slicing]
    method = "zregion"
    regions = 32                  # an integer, or "nyquist"; or spacing = 0.01 instead
    quality = 1.0                 # (instead of regions) mean CIEDE2000 target (slicer.quality);
                                  # quality_p95 = 2.0 for the 95th percentile, max_planes = N
    clip = [near, far]            # (optional) view-depth range to slice

    [render]                      # (extra)
    opacity_model = "exponential" # or "vtk-image"

A missing table or key takes the dataset's default (``slicer.datasets.load_scene``)
and then the toolkit's. Command-line options override the
file (:meth:`Scene.override`).
"""

from __future__ import annotations

import os
import re
import tomllib
import warnings
from dataclasses import dataclass, field as dc_field, replace

import numpy as np

from .constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, DEFAULT_OPACITY_MODEL, \
    DEFAULT_REGIONS, DEFAULT_VIEW_ANGLE, PROJECTIONS
from .errors import SceneError, SlicerError
from .files import atomic_write
from .render.image import check_size
from .transfer import OPACITY_MODELS, TransferFunction, TransferFunctionError, default_transfer

__all__ = ["Scene", "SceneError"]


_KNOWN = {
    "mesh": {"source", "field", "cell_to_point", "stride"},
    "view": {"direction", "view_up", "azimuth", "elevation", "parallel_scale", "focal_point",
             "projection", "view_angle", "distance"},
    "image": {"size", "background"},
    "transfer": None,  # validated by TransferFunction.from_dict
    "slicing": {"method", "regions", "spacing", "clip", "bounds", "quality", "quality_p95",
                "max_planes"},
    "render": {"opacity_model"},
}


@dataclass(frozen=True)
class Scene:
    """A scene: mesh, view, image, transfer function, slicing, render options.

    ``None`` (or ``"auto"``) means "the default": the dataset's, then the
    toolkit's. Build with :meth:`from_dict` / :meth:`load` (or :func:`slicer.load_scene`); resolve
    against a mesh with :meth:`make_view`, :meth:`make_regions`,
    :meth:`make_tf`.
    """

    source: str = "default"
    field: str | None = None
    direction: tuple | None = None
    view_up: tuple | None = None
    azimuth: float | None = None
    elevation: float | None = None
    parallel_scale: float | str | None = None
    focal_point: tuple | str | None = None
    projection: str | None = None
    view_angle: float | None = None
    distance: float | str | None = None
    size: tuple | None = None
    background: tuple | None = None
    transfer: TransferFunction | None = None
    method: str | None = None
    regions: int | str | None = None
    spacing: float | None = None
    clip: tuple | None = None
    bounds: tuple | None = None
    opacity_model: str | None = None
    quality: float | None = None
    quality_p95: float | None = None
    max_planes: int | None = None
    stride: int | None = None
    path: str | None = dc_field(default=None, compare=False)

    # ------------------------------------------------------------ parsing
    @classmethod
    def from_dict(cls, d, *, path=None) -> "Scene":
        """Parse the scene layout (a dict as :func:`tomllib.load` returns)."""
        if not isinstance(d, dict):
            raise SceneError("a scene must be a table")
        where = f"{path}: " if path else ""
        for table, value in d.items():
            if table not in _KNOWN:
                warnings.warn(f"{where}ignoring unknown scene table [{table}]", stacklevel=2)
                continue
            if not isinstance(value, dict):
                raise SceneError(f"{where}[{table}] must be a table")
            keys = _KNOWN[table]
            if keys is not None and set(value) - keys:
                warnings.warn(f"{where}ignoring unknown keys in [{table}]: "
                              f"{', '.join(sorted(set(value) - keys))}", stacklevel=2)
        m, v, im = d.get("mesh", {}), d.get("view", {}), d.get("image", {})
        sl, rd = d.get("slicing", {}), d.get("render", {})
        try:
            kw = dict(
                source=str(m.get("source", "default")),
                field=_opt(m.get("field"), str),
                direction=_vec(v.get("direction"), 3, "view.direction"),
                view_up=_vec(v.get("view_up"), 3, "view.view_up"),
                azimuth=_opt(v.get("azimuth"), float),
                elevation=_opt(v.get("elevation"), float),
                parallel_scale=_auto(v.get("parallel_scale"), float),
                focal_point=_auto(v.get("focal_point"), lambda x: _vec(x, 3,
                                                                      "view.focal_point")),
                projection=_opt(v.get("projection"), str),
                view_angle=_opt(v.get("view_angle"), _number("view.view_angle")),
                distance=_auto(v.get("distance"), _number("view.distance")),
                size=_size(im.get("size")),
                background=_vec(im.get("background"), 3, "image.background"),
                transfer=(TransferFunction.from_dict(d["transfer"]) if "transfer" in d
                          else None),
                method=_opt(sl.get("method"), str),
                regions=_regions(sl.get("regions")),
                spacing=_opt(sl.get("spacing"), float),
                clip=_vec(sl.get("clip"), 2, "slicing.clip"),
                bounds=_opt(sl.get("bounds"), lambda b: tuple(float(x) for x in b)),
                opacity_model=_opt(rd.get("opacity_model"), str),
                quality=sl.get("quality"), quality_p95=sl.get("quality_p95"),
                max_planes=sl.get("max_planes"),
                stride=m.get("stride"),
            )
        except (SceneError, TransferFunctionError) as exc:
            if where:
                raise type(exc)(f"{where}{exc}") from None
            raise
        except (TypeError, ValueError) as exc:
            raise SceneError(f"{where}{exc}") from None
        scene = cls(**kw, path=None if path is None else os.fspath(path))
        scene._validate(where)
        return scene

    def _validate(self, where=""):
        given = [k for k in ("regions", "spacing", "bounds") if getattr(self, k) is not None]
        if len(given) > 1:
            raise SceneError(f"{where}[slicing] takes one of regions, spacing or bounds, "
                             f"got {', '.join(given)}")
        if self.opacity_model is not None and self.opacity_model not in OPACITY_MODELS:
            raise SceneError(f"{where}render.opacity_model must be one of "
                             f"{', '.join(OPACITY_MODELS)}, got {self.opacity_model!r}")
        if self.background is not None and not all(0 <= c <= 1 for c in self.background):
            raise SceneError(f"{where}image.background must be three values in [0, 1]")
        if self.clip is not None and not self.clip[0] <= self.clip[1]:
            raise SceneError(f"{where}slicing.clip must be [near, far] with near <= far")
        if self.projection is not None and self.projection not in PROJECTIONS:
            raise SceneError(f"{where}view.projection must be one of {', '.join(PROJECTIONS)}, "
                             f"got {self.projection!r}")
        if self.view_angle is not None and not 0 < self.view_angle < 180:
            raise SceneError(f"{where}view.view_angle must be in (0, 180) degrees, "
                             f"got {self.view_angle}")
        if self.distance not in (None, "auto") and not (np.isfinite(self.distance)
                                                        and self.distance > 0):
            raise SceneError(f"{where}view.distance must be positive or \"auto\", "
                             f"got {self.distance}")
        if self.stride is not None and (isinstance(self.stride, bool)
                                        or not isinstance(self.stride, int) or self.stride < 1):
            raise SceneError(f"{where}mesh.stride must be a positive integer, "
                             f"got {self.stride!r}")
        self._validate_quality(where, given)

    def _validate_quality(self, where, given):
        from .quality import check_max_planes, check_target
        targets = [k for k in ("quality", "quality_p95") if getattr(self, k) is not None]
        if targets and given:
            raise SceneError(f"{where}[slicing] takes {' or '.join(given)} or a quality "
                             f"target, not both")
        try:
            for k in targets:
                check_target(getattr(self, k), f"slicing.{k}")
            check_max_planes(self.max_planes, "slicing.max_planes")
        except SlicerError as exc:
            raise SceneError(f"{where}{exc}") from None

    @classmethod
    def load(cls, path) -> "Scene":
        """Read a TOML scene file; a relative mesh path is taken relative to the file."""
        path = os.fspath(path)
        try:
            with open(path, "rb") as f:
                d = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"{path}: not valid TOML: {exc}") from None
        scene = cls.from_dict(d, path=path)
        src = scene.source
        if not os.path.isabs(src) and not os.path.exists(src):
            beside = os.path.join(os.path.dirname(os.path.abspath(path)), src)
            if os.path.exists(beside):
                scene = replace(scene, source=beside)
        return scene

    # ------------------------------------------------------------ writing
    def to_dict(self) -> dict:
        """The scene layout as a dict (``None`` entries left out, TOML-ready)."""
        out = {"mesh": {"source": self.source}}
        if self.field is not None:
            out["mesh"]["field"] = self.field
        if self.stride is not None:
            out["mesh"]["stride"] = int(self.stride)
        view = {}
        for k in ("direction", "view_up"):
            if getattr(self, k) is not None:
                view[k] = [float(x) for x in getattr(self, k)]
        for k in ("azimuth", "elevation"):
            if getattr(self, k) is not None:
                view[k] = float(getattr(self, k))
        view["parallel_scale"] = ("auto" if self.parallel_scale in (None, "auto")
                                  else float(self.parallel_scale))
        if self.focal_point not in (None, "auto"):
            view["focal_point"] = [float(x) for x in self.focal_point]
        if self.projection is not None:
            view["projection"] = self.projection
        if self.view_angle is not None:
            view["view_angle"] = float(self.view_angle)
        if self.distance not in (None, "auto"):
            view["distance"] = float(self.distance)
        elif self.projection == "perspective":
            view["distance"] = "auto"
        out["view"] = view
        image = {}
        if self.size is not None:
            image["size"] = [int(self.size[0]), int(self.size[1])]
        if self.background is not None:
            image["background"] = [float(x) for x in self.background]
        out["image"] = image
        if self.transfer is not None:
            out["transfer"] = self.transfer.to_dict()
        sl = {}
        if self.method is not None:
            sl["method"] = self.method
        if self.regions is not None:
            sl["regions"] = self.regions
        if self.spacing is not None:
            sl["spacing"] = float(self.spacing)
        if self.bounds is not None:
            sl["bounds"] = [float(x) for x in self.bounds]
        if self.clip is not None:
            sl["clip"] = [float(self.clip[0]), float(self.clip[1])]
        out["slicing"] = sl
        for k in ("quality", "quality_p95", "max_planes"):
            if getattr(self, k) is not None:
                sl[k] = getattr(self, k)
        if self.opacity_model is not None:
            out["render"] = {"opacity_model": self.opacity_model}
        return {k: v for k, v in out.items() if v}

    def save(self, path) -> str:
        """Write the scene as TOML (atomically); returns the path."""
        import tomli_w
        text = _compact_arrays(tomli_w.dumps(self.to_dict()))
        with atomic_write(path) as tmp:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
        return os.fspath(path)

    # ---------------------------------------------------------- overrides
    def override(self, **kw) -> "Scene":
        """A copy with the given entries replaced; ``None`` values are ignored.

        Setting one of ``regions``/``spacing``/``bounds`` clears the others and
        the quality targets; setting a quality target clears the three.
        """
        kw = {k: v for k, v in kw.items() if v is not None}
        if any(k in kw for k in ("regions", "spacing", "bounds")):
            for k in ("regions", "spacing", "bounds", "quality", "quality_p95"):
                kw.setdefault(k, None)
        elif any(k in kw for k in ("quality", "quality_p95")):
            for k in ("regions", "spacing", "bounds"):
                kw.setdefault(k, None)
        if "regions" in kw and kw["regions"] is not None:
            kw["regions"] = _regions(kw["regions"])
        s = replace(self, **kw)
        s._validate()
        return s

    def with_defaults(self, defaults: "Scene") -> "Scene":
        """Fill this scene's unset entries from ``defaults`` (e.g. a dataset's)."""
        kw = {}
        for k in self.__dataclass_fields__:
            if k in ("source", "path"):
                continue
            mine = getattr(self, k)
            if mine is None or (mine == "auto" and k in ("parallel_scale", "focal_point",
                                                         "distance")):
                theirs = getattr(defaults, k)
                if theirs is not None:
                    kw[k] = theirs
        if any(getattr(self, k) is not None for k in _SPACING_KEYS):
            for k in _SPACING_KEYS:
                kw.pop(k, None)
        return replace(self, **kw)

    # ---------------------------------------------------------- resolving
    def make_view(self, mesh):
        """The :class:`View`: fitted to the mesh's bounds unless given."""
        from .view import View
        from .view import reset_camera_distance
        direction = self.direction or (0.0, 0.0, -1.0)
        view_up = self.view_up or (0.0, 1.0, 0.0)
        ps = None if self.parallel_scale in (None, "auto") else float(self.parallel_scale)
        proj = {}
        if self.projection not in (None, "parallel") or self.view_angle is not None:
            proj = dict(projection=self.projection or "parallel",
                        view_angle=self.view_angle or DEFAULT_VIEW_ANGLE,
                        distance=None if self.distance in (None, "auto") else self.distance)
        if self.focal_point in (None, "auto"):
            return View.fit(mesh.bounds, direction, view_up, azimuth=self.azimuth or 0.0,
                            elevation=self.elevation or 0.0, parallel_scale=ps, **proj)
        b = np.asarray(mesh.bounds)
        radius = 0.5 * float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0
        if ps is None:
            ps = radius
        if proj.get("projection") == "perspective" and proj["distance"] is None:
            proj["distance"] = reset_camera_distance(radius, proj["view_angle"])
        return View.create(direction, view_up, focal_point=self.focal_point,
                           parallel_scale=ps, azimuth=self.azimuth or 0.0,
                           elevation=self.elevation or 0.0, **proj)

    def make_regions(self, mesh, view):
        """The :class:`ZRegions` of ``[slicing]`` (default 32 regions)."""
        from .spacing import make_regions
        if self.bounds is not None:
            return make_regions(mesh, view, bounds=self.bounds)
        if self.spacing is not None:
            return make_regions(mesh, view, spacing=self.spacing)
        if self.regions is not None:
            return make_regions(mesh, view, regions=self.regions)
        return make_regions(mesh, view, regions=DEFAULT_REGIONS)

    def make_tf(self, mesh) -> TransferFunction:
        """The transfer function, its range resolved to the field's when "auto"."""
        tf = self.transfer if self.transfer is not None else default_transfer(mesh, self.field)
        return tf.for_mesh(mesh, self.field)

    @property
    def image_size(self) -> tuple[int, int]:
        return tuple(self.size) if self.size is not None else DEFAULT_IMAGE_SIZE

    @property
    def image_background(self) -> tuple:
        return tuple(self.background) if self.background is not None else DEFAULT_BACKGROUND

    @property
    def model(self) -> str:
        return self.opacity_model or DEFAULT_OPACITY_MODEL


#: The [slicing] keys that choose the planes: one of the first three, or targets.
_SPACING_KEYS = ("regions", "spacing", "bounds", "quality", "quality_p95")


_INNER_ARRAY = re.compile(r"\[\n((?:[ \t]*[^\[\]\n]*,\n)+)[ \t]*\]")


def _compact_arrays(text):
    """tomli_w puts one array element per line; put arrays of scalars on one
    line (so a control point reads ``[0.5, "#00ff00"]``), checked by re-parsing."""
    def inline(m):
        items = [line.strip().rstrip(",") for line in m.group(1).splitlines()]
        return "[" + ", ".join(items) + "]"
    out = _INNER_ARRAY.sub(inline, text)
    return out if tomllib.loads(out) == tomllib.loads(text) else text


# ------------------------------------------------------------------ parsing
def _opt(x, conv):
    return None if x is None else conv(x)


def _auto(x, conv):
    """None for a missing or "auto" entry (the two mean the same), else ``conv(x)``."""
    if x is None or (isinstance(x, str) and x.strip().lower() == "auto"):
        return None
    return conv(x)


def _number(what):
    """A converter to float that names the key when it fails."""
    def conv(x):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise SceneError(f"{what} must be a number, got {x!r}")
        return float(x)
    return conv


def _vec(x, n, what):
    if x is None:
        return None
    try:
        v = tuple(float(c) for c in x)
    except (TypeError, ValueError):
        raise SceneError(f"{what} must be {n} numbers, got {x!r}") from None
    if len(v) != n or not all(np.isfinite(v)):
        raise SceneError(f"{what} must be {n} finite numbers, got {x!r}")
    return v


def _size(x):
    if x is None:
        return None
    if isinstance(x, str):
        x = parse_size(x)
    return check_size(x, SceneError, "image.size")


def parse_size(text) -> tuple[int, int]:
    """``"WxH"`` (or a single ``"N"`` for a square) -> (width, height)."""
    s = str(text).lower().replace(" ", "")
    m = re.fullmatch(r"(-?[0-9]+)(?:x(-?[0-9]+))?", s)  # ASCII digits only: no 1_0, no '١٢'
    if not m:
        raise SceneError(f"image size must look like 512x512, got {text!r}")
    w = int(m.group(1))
    h = int(m.group(2)) if m.group(2) is not None else w
    if w < 1 or h < 1:
        raise SceneError(f"image size must be positive, got {text!r}")
    return w, h


def _regions(x):
    if x is None:
        return None
    if isinstance(x, str):
        if x.strip().lower() == "nyquist":
            return "nyquist"
        try:
            return int(x)
        except ValueError:
            raise SceneError(f"slicing.regions must be an integer or 'nyquist', "
                             f"got {x!r}") from None
    if isinstance(x, bool) or not float(x).is_integer():
        raise SceneError(f"slicing.regions must be an integer or 'nyquist', got {x!r}")
    return int(x)
