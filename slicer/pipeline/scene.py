"""Scene files: everything needed to reproduce an image, in TOML.

Read with :mod:`tomllib`, written with ``tomli_w``. The layout (other tools
write it; keep it exactly; their own keys go in ``[extra]``)::

    [mesh]
    source = "default"            # dataset name or path
    field = "scalar"              # optional: the mesh's first point field
    units = "kg/m^3"              # optional: the field's units, shown in the legend
                                  # (default: the file's, VTK's UNITS_LABEL)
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
    camera_position = "xz"        # (extra) pyvista's: "xy" ..., a view vector or
                                  # [position, focal point, view up]; replaces the above

    [image]
    size = [512, 512]             # width, height
    background = [0.0, 0.0, 0.0]
    legend = true                 # (optional) a colour legend appended on the right of the PNG

    [transfer]
    range = "auto"                # or [lo, hi]; or "step" (a series: each step's own range)
    color_space = "srgb"          # srgb | oklab | cielab | cam16ucs
    colors = [[0.0, "#0000ff"], [0.5, "#00ff00"], [1.0, "#ff0000"]]
    opacity = [[0.0, 0.0], [1.0, 0.8]]
    unit_distance = 1.0           # world units
    # or pyvista's / ParaView's names: cmap = "magma", n_colors = 256,
    # opacity = "sigmoid" (or [0.0, 0.3, 1.0]), paraview = "FILE.json", name = "..."
    blending = "composite"        # maximum | minimum | average | additive (pyvista's)

    [slicing]
    method = "zregion"
    regions = 32                  # an integer, or "nyquist"; or spacing = 0.01 instead
    quality = 1.0                 # (instead of regions) mean CIEDE2000 target (slicer.planes.quality);
                                  # quality_p95 = 2.0 for the 95th percentile, max_planes = N
    clip = [near, far]            # (optional) view-depth range to slice

    [light]                       # pyvista's shading (shade = true turns it on)
    shade = false
    ambient = 0.0                 # diffuse = 0.7, specular = 0.2, specular_power = 10.0
                                  # gradient_opacity = G: opacity x min(1, |grad t| / G)

    [render]                      # (extra)
    opacity_model = "exponential" # or "vtk-image"

    [lod]                         # (extra) decimate the slices first (lod.apply_lod)
    level = 0.5                   # a reduction in [0, 1) or full|high|medium|low|lowest

    [time]                        # (a time series) one of:
    index = 0                     # the step's index
    value = 0.5                   # or a time: the last step at or before it

    [extra]                       # other tools' keys: never read, never warned about

For a time series, ``range = "auto"`` is the field's range over every step, so
colours mean the same in every frame (``docs/timeseries.md``).

A missing table or key takes the dataset's default (``slicer.datasets.load_scene``)
and then the toolkit's. Command-line options override the
file (:meth:`Scene.override`). Every key is checked as it is read
(:data:`slicer.pipeline.scene_keys.SCENE_KEYS`, one line per key); an unknown table or key is a warning
naming the closest known one (``did you mean 'azimuth'?``), an error with
``slicer ... --strict``.
"""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass, field as dc_field, replace
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .. import validate
from ..constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, DEFAULT_OPACITY_MODEL, \
    DEFAULT_REGIONS, DEFAULT_VIEW_ANGLE, PROJECTIONS
from .conventions import CAMERA_REPLACES, camera_view, transfer_from_table, \
    transfer_table
from ..errors import DatasetError, SceneError, SlicerError, ViewError
from ..files import atomic_write, input_problem
from .scene_keys import _FIELDS, SCENE_KEYS, _regions, _time_index, _time_value, \
    checked_values, parse_size
from ..colour.transfer import OPACITY_MODELS, TransferFunction, TransferFunctionError, default_transfer
from ..types import PathLike

if TYPE_CHECKING:
    from ..model.mesh import TetMesh
    from ..model.view import View
    from ..planes.regions import ZRegions

__all__ = ["Scene", "SceneError", "SCENE_KEYS", "parse_size", "load_scene"]

#: ``[light]`` keys (and :class:`Scene` fields): pyvista's shading arguments.
_LIGHT_KEYS = ("shade", "ambient", "diffuse", "specular", "specular_power", "gradient_opacity")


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
    units: str | None = None
    direction: tuple | None = None
    view_up: tuple | None = None
    azimuth: float | None = None
    elevation: float | None = None
    parallel_scale: float | str | None = None
    focal_point: tuple | str | None = None
    projection: str | None = None
    view_angle: float | None = None
    distance: float | str | None = None
    camera_position: object = None
    size: tuple | None = None
    background: tuple | None = None
    legend: bool | None = None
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
    bricks: int | None = None   # [slicing] bricks: 0 flat, N tets a brick; None: auto
    time_index: int | None = None
    time_value: float | None = None
    transfer_range: str | None = None  # "step": a series' TF range per step
    lod: float | str | None = None
    stride: int | None = None
    blending: str | None = None
    shade: bool | None = None
    ambient: float | None = None
    diffuse: float | None = None
    specular: float | None = None
    specular_power: float | None = None
    gradient_opacity: float | None = None
    path: str | None = dc_field(default=None, compare=False)

    # ------------------------------------------------------------ parsing
    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, path: PathLike | None = None) -> Scene:
        """Parse the scene layout (a dict as :func:`tomllib.load` returns).

        Every key is checked by its entry in :data:`SCENE_KEYS` (type, range:
        a :class:`SceneError` naming the table, the key, the value and what was
        expected). An unknown table or key is ignored with a
        :class:`~slicer.errors.SlicerWarning` naming the closest known one;
        ``[extra]`` (other tools' keys) is never warned about.
        """
        if not isinstance(d, dict):
            raise SceneError("a scene must be a table")
        where = f"{path}: " if path else ""
        values = checked_values(d, where)
        fields = {f.name for f in cls.__dataclass_fields__.values()}
        kw, tf = {}, {}
        for (table, key), value in values.items():
            if table == "transfer" and key != "blending":
                tf[key] = value
            else:
                name = _FIELDS.get((table, key), key)
                if name in fields:
                    kw[name] = value
        kw["source"] = kw.get("source", "default")
        if tf.get("range") == "step":  # a series' range per step: the TF's range is "auto"
            kw["transfer_range"], tf["range"] = "step", None
        step_only = kw.get("transfer_range") == "step" and set(tf) == {"range"}
        step_only = step_only or set(d.get("transfer") or {}) == {"blending"}
        if "transfer" in d and not step_only:  # only range = "step": the dataset's or default TF
            try:
                kw["transfer"] = transfer_from_table(
                    tf, path and os.path.dirname(os.path.abspath(path)))
            except (TransferFunctionError, ViewError) as exc:
                msg = str(exc)
                raise TransferFunctionError(
                    f"{where}{msg if msg.startswith('[transfer]') else '[transfer] ' + msg}"
                ) from None
        scene = cls(**kw, path=None if path is None else os.fspath(path))
        view = d.get("view", {})
        both = [k for k in ("direction", "view_up", "focal_point") if k in view]
        if scene.camera_position is not None and both:
            raise SceneError(f"{where}[view] camera_position replaces {', '.join(both)}: "
                             "give one or the other")
        scene._validate(where)
        return scene

    def _validate(self, where=""):
        given = [k for k in ("regions", "spacing", "bounds") if getattr(self, k) is not None]
        if len(given) > 1:
            raise SceneError(f"{where}[slicing] takes one of regions, spacing or bounds, "
                             f"got {', '.join(given)}")
        if self.opacity_model is not None and self.opacity_model not in OPACITY_MODELS:
            raise SceneError(f"{where}[render] opacity_model must be one of "
                             f"{', '.join(OPACITY_MODELS)}, got {self.opacity_model!r}")
        if self.background is not None and not all(0 <= c <= 1 for c in self.background):
            raise SceneError(f"{where}[image] background must be three values in [0, 1], "
                             f"got {list(self.background)}")
        if self.clip is not None and not self.clip[0] <= self.clip[1]:
            raise SceneError(f"{where}[slicing] clip must be [near, far] with near <= far, "
                             f"got {list(self.clip)}")
        if self.projection is not None and self.projection not in PROJECTIONS:
            raise SceneError(f"{where}[view] projection must be one of "
                             f"{', '.join(PROJECTIONS)}, got {self.projection!r}")
        if self.view_angle is not None:
            validate.number(self.view_angle, f"{where}[view] view_angle", lo=0, hi=180,
                            lo_open=True, hi_open=True, error=SceneError)
        if self.distance not in (None, "auto"):
            validate.positive(self.distance, f"{where}[view] distance", error=SceneError)
        if self.time_index is not None and self.time_value is not None:
            raise SceneError(f"{where}[time] takes one of index or value, got both")
        if self.transfer_range not in (None, "step"):
            raise SceneError(f"{where}[transfer] range must be 'auto', 'step' or [lo, hi], "
                             f"got {self.transfer_range!r}")
        if self.stride is not None:
            validate.number(self.stride, f"{where}[mesh] stride", integer=True, lo=1,
                            error=SceneError)
        self._validate_quality(where, given)

    def _validate_quality(self, where, given):
        from ..planes.quality import check_max_planes, check_target
        targets = [k for k in ("quality", "quality_p95") if getattr(self, k) is not None]
        if targets and given:
            raise SceneError(f"{where}[slicing] takes {' or '.join(given)} or a quality "
                             f"target, not both")
        try:
            for k in targets:
                check_target(getattr(self, k), f"[slicing] {k}")
            check_max_planes(self.max_planes, "[slicing] max_planes")
        except SlicerError as exc:
            raise SceneError(f"{where}{exc}") from None

    @classmethod
    def load(cls, path: PathLike) -> Scene:
        """Read a TOML scene file; a relative mesh path is taken relative to the file."""
        path = os.fspath(path)
        problem = input_problem(path, "a scene file")
        if problem:
            raise SceneError(f"{path}: {problem.replace('no such file', 'no such scene file')}")
        try:
            with open(path, "rb") as f:
                d = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"{path}: not valid TOML: {exc}") from None
        except UnicodeDecodeError:
            raise SceneError(f"{path}: not a scene file: not UTF-8 text (TOML)") from None
        scene = cls.from_dict(d, path=path)
        src = scene.source
        if not os.path.isabs(src) and not os.path.exists(src):
            beside = os.path.join(os.path.dirname(os.path.abspath(path)), src)
            if os.path.exists(beside):
                scene = replace(scene, source=beside)
        return scene

    # ------------------------------------------------------------ writing
    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The scene layout as a dict (``None`` entries left out, TOML-ready)."""
        out: dict[str, dict[str, Any]] = {"mesh": {"source": self.source}}
        if self.field is not None:
            out["mesh"]["field"] = self.field
        if self.units is not None:
            out["mesh"]["units"] = self.units
        if self.stride is not None:
            out["mesh"]["stride"] = int(self.stride)
        view: dict[str, Any] = {}
        for k in ("direction", "view_up"):
            if getattr(self, k) is not None and self.camera_position is None:
                view[k] = [float(x) for x in getattr(self, k)]
        for k in ("azimuth", "elevation"):
            if getattr(self, k) is not None:
                view[k] = float(getattr(self, k))
        view["parallel_scale"] = ("auto" if self.parallel_scale in (None, "auto")
                                  else float(self.parallel_scale))
        if self.focal_point not in (None, "auto") and self.camera_position is None:
            view["focal_point"] = [float(x) for x in self.focal_point]
        if self.projection is not None:
            view["projection"] = self.projection
        if self.view_angle is not None:
            view["view_angle"] = float(self.view_angle)
        if self.distance not in (None, "auto"):
            view["distance"] = float(self.distance)
        elif self.projection == "perspective":
            view["distance"] = "auto"
        if self.camera_position is not None:
            cp: Any = self.camera_position
            view["camera_position"] = cp if isinstance(cp, str) else \
                [list(r) if isinstance(r, tuple) else r for r in cp]
        out["view"] = view
        image: dict[str, Any] = {}
        if self.size is not None:
            image["size"] = [int(self.size[0]), int(self.size[1])]
        if self.background is not None:
            image["background"] = [float(x) for x in self.background]
        if self.legend is not None:
            image["legend"] = bool(self.legend)
        out["image"] = image
        if self.transfer is not None:
            out["transfer"] = transfer_table(self.transfer)
            if self.transfer_range == "step":
                out["transfer"]["range"] = "step"
        elif self.transfer_range == "step":
            out["transfer"] = {"range": "step"}
        sl: dict[str, Any] = {}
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
        for k in ("quality", "quality_p95", "max_planes", "bricks"):
            if getattr(self, k) is not None:
                sl[k] = getattr(self, k)
        if self.blending is not None:
            out.setdefault("transfer", {})["blending"] = self.blending
        light = {k: getattr(self, k) for k in _LIGHT_KEYS if getattr(self, k) is not None}
        if light:
            out["light"] = light
        if self.opacity_model is not None:
            out["render"] = {"opacity_model": self.opacity_model}
        if self.time_index is not None:
            out["time"] = {"index": int(self.time_index)}
        elif self.time_value is not None:
            out["time"] = {"value": float(self.time_value)}
        if self.lod is not None:
            out["lod"] = {"level": self.lod}
        return {k: v for k, v in out.items() if v}

    def save(self, path: PathLike) -> str:
        """Write the scene as TOML (atomically); returns the path."""
        import tomli_w
        text = _compact_arrays(tomli_w.dumps(self.to_dict()))
        with atomic_write(path) as tmp:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
        return os.fspath(path)

    # ---------------------------------------------------------- overrides
    def override(self, **kw: Any) -> Scene:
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
        if "time_index" in kw or "time_value" in kw:  # one of the two
            kw.setdefault("time_index", None)
            kw.setdefault("time_value", None)
            kw["time_index"] = _time_index(kw["time_index"], "--time-index")
            kw["time_value"] = _time_value(kw["time_value"], "--time")
        s = replace(self, **kw)
        s._validate()
        return s

    def with_defaults(self, defaults: "Scene") -> "Scene":
        """Fill this scene's unset entries from ``defaults`` (e.g. a dataset's)."""
        kw = {}
        for k in self.__dataclass_fields__:
            if k in ("source", "path") or (self.camera_position is not None
                                              and k in CAMERA_REPLACES):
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
        if self.time_index is not None or self.time_value is not None:
            kw.pop("time_index", None)
            kw.pop("time_value", None)
        return replace(self, **kw)

    # ---------------------------------------------------------- resolving
    def make_view(self, mesh: TetMesh) -> View:
        """The :class:`View`: fitted to the mesh's bounds unless given."""
        from ..model.view import View
        from ..model.view import reset_camera_distance
        if self.camera_position is not None:
            v = camera_view(self.camera_position, mesh.bounds,
                            projection=self.projection or "parallel",
                            view_angle=self.view_angle or DEFAULT_VIEW_ANGLE, size=self.image_size,
                            parallel_scale=None if self.parallel_scale in (None, "auto")
                            else float(self.parallel_scale))
            v = v.azimuth(self.azimuth) if self.azimuth else v
            return v.elevation(self.elevation) if self.elevation else v
        direction = self.direction or (0.0, 0.0, -1.0)
        view_up = self.view_up or (0.0, 1.0, 0.0)
        ps = None if self.parallel_scale in (None, "auto") else float(self.parallel_scale)
        proj: dict[str, Any] = {}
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

    def make_regions(self, mesh: TetMesh, view: View) -> ZRegions:
        """The :class:`ZRegions` of ``[slicing]`` (default 32 regions)."""
        from ..planes.spacing import make_regions
        if self.bounds is not None:
            return make_regions(mesh, view, bounds=self.bounds)
        if self.spacing is not None:
            return make_regions(mesh, view, spacing=self.spacing)
        if self.regions is not None:
            return make_regions(mesh, view, regions=self.regions)
        return make_regions(mesh, view, regions=DEFAULT_REGIONS)

    def make_tf(self, mesh: TetMesh,
                field_range: tuple[float, float] | None = None) -> TransferFunction:
        """The transfer function, its range resolved to the field's when "auto"
        (to ``field_range`` when given: a series' range over every step)."""
        tf = self.transfer if self.transfer is not None else default_transfer(mesh, self.field)
        if field_range is not None:
            if self.transfer is None:
                tf = replace(tf, range=None)
            return tf.resolve(field_range)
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


def load_scene(name, data_dir=None):
    """The scene of a dataset or a scene file (a :class:`Scene`;
    resolve it against the mesh with :meth:`~slicer.pipeline.scene.Scene.make_view` and
    friends).

    A ``.toml`` path is read (:meth:`Scene.load`); a dataset name gives its
    registered scene: its mesh source, view, transfer function, image and
    slicing tables. Any other name :func:`slicer.io.load_mesh` accepts (a mesh
    file) gives a scene with only its source set.
    """
    from ..io.datasets import get_info
    if os.fspath(name).lower().endswith(".toml"):
        return Scene.load(name)
    try:
        info = get_info(name, data_dir)
    except DatasetError:
        return Scene(source=str(name))
    d = {"mesh": {"source": str(name)}}
    for key in ("view", "transfer", "image", "slicing"):
        v = getattr(info, key, None)
        if isinstance(v, dict) and v:
            d[key] = v
    return Scene.from_dict(d)
