"""One image, described: :class:`Frame`, and the one resolver :func:`resolve`.

Every entry point (``slicer.render``, ``slicer.show``, the CLI, the viewer,
:class:`~slicer.renderers.steps.StepRenderer`, sweeps, distributed frames) turns what
it was given into a :class:`Frame` here, and renders that
(:func:`slicer.renderers.protocol.renderer_for`). pyvista's argument names and
the other spellings of one idea (``window_size``/``size``,
``scalars``/``field``, ``time``/``time_value``, ``budget``/``memory_budget``,
``nyquist=True``/``regions="nyquist"``) are accepted at this edge only
(:data:`ALIASES`) and mapped to one internal spelling; defaults come from
:mod:`slicer.constants`. ``docs/design.md`` ("Frame, resolve and the renderer
protocol").
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Any, Literal

from ..constants import DEFAULT_BACKGROUND, DEFAULT_BLENDING, DEFAULT_OPACITY_MODEL, \
    DEFAULT_RENDERER, DEFAULT_SLICING_METHOD
from ..errors import FieldError, RenderError

__all__ = ["Frame", "Source", "Planes", "Image", "Execution", "resolve", "renderer_for",
           "render_frame", "ALIASES",
           "RendererName", "SlicingDevice", "Backend", "Method", "OpacityModel", "Blending"]

RendererName = Literal["auto", "gl", "software"]
SlicingDevice = Literal["cpu", "gpu"]
Backend = Literal["numpy", "jax"]
Method = Literal["zregion", "yagel", "brute"]
OpacityModel = Literal["exponential", "vtk-image"]
Blending = Literal["composite", "maximum", "minimum", "average", "additive"]

#: Other spellings accepted by :func:`resolve` -> the one it uses.
ALIASES = {"time": "time_value", "budget": "memory_budget", "tf_file": "paraview"}

#: Scene entries an option may override (``slicer render``'s options).
SCENE_OPTIONS = ("azimuth", "elevation", "projection", "view_angle", "spacing", "stride",
                 "time_index", "time_value", "bricks", "units")

#: Transfer-function options of the command line (on top of the scene's TF).
TRANSFER_OPTIONS = ("preset", "color_space", "unit_distance", "paraview")

#: Blending and lighting options (pyvista's ``add_volume`` names), over the
#: scene's ``[transfer] blending`` and ``[light]``.
OPTICS_OPTIONS = ("blending", "shade", "ambient", "diffuse", "specular", "specular_power",
                  "gradient_opacity")


# ----------------------------------------------------------------- the types
@dataclass(frozen=True, eq=False)
class Source:
    """What is rendered: a scene's mesh (or a series' step), or a stack already sliced.

    ``series`` and ``series_range`` are set for a time series (the range over
    every step, None with ``transfer.range = "step"``).
    """

    scene: Any = None          # Scene (None for a SliceStack)
    mesh: Any = None           # TetMesh (None for a SliceStack)
    stack: Any = None          # SliceStack given instead of a mesh
    series: Any = None
    series_range: tuple | None = None
    data_dir: str | None = None
    cell_to_point: bool = False

    @property
    def time_index(self) -> int | None:
        return None if self.scene is None else self.scene.time_index


@dataclass(frozen=True, eq=False)
class Planes:
    """The planes: z-regions (a count, Nyquist, a spacing or bounds, resolved), or a
    quality target (``regions`` None) with its ceiling and adaptive spacing."""

    regions: Any = None        # ZRegions; None: a quality target chooses, or a stack
    explicit: bool = False     # given by the caller (not the scene's or the default)
    quality: float | None = None
    quality_p95: float | None = None
    max_planes: int | None = None
    adaptive: bool = False

    @property
    def target(self) -> bool:
        """A quality target (or adaptive spacing) chooses the planes."""
        return self.quality is not None or self.quality_p95 is not None or self.adaptive


@dataclass(frozen=True)
class Image:
    """The image: ``size`` (width, height; None: the renderer's own, for a stack),
    the sRGB ``background``, the slab ``opacity_model``, ``legend`` (a colour
    legend appended on the right of the saved PNG; the rendered pixels unchanged),
    how samples along a ray combine (``blending``, pyvista's modes) and the Phong
    ``lighting`` (a :class:`slicer.renderers.blending.Lighting`; None: not shaded)."""

    size: tuple | None = None
    background: tuple = DEFAULT_BACKGROUND
    opacity_model: OpacityModel = DEFAULT_OPACITY_MODEL
    legend: bool = False
    blending: Blending = DEFAULT_BLENDING
    lighting: Any = None


@dataclass(frozen=True, eq=False)
class Execution:
    """How: the renderer (a name or a GL ``Renderer`` object), where slices are
    computed, the CPU kernel, the streaming budget and the Dask frame."""

    renderer: Any = DEFAULT_RENDERER   # RendererName or a slicer.renderers.gl.Renderer
    slicing: SlicingDevice = "cpu"
    backend: Backend = "numpy"
    corrected_lut: bool = False
    memory_budget: Any = None
    stream: bool | None = None
    scheduler: Any = None
    workers: int | None = None
    slabs: Any = None
    worker_memory: Any = None

    @property
    def distributed(self) -> bool:
        return self.scheduler is not None or self.workers is not None or self.slabs is not None


@dataclass(frozen=True, eq=False)
class Frame:
    """A typed, frozen description of one image: what :func:`resolve` returns and
    every renderer (:mod:`slicer.renderers.protocol`) draws.

    Compare two frames with :meth:`key` (plain numbers and strings).
    """

    source: Source
    view: Any                  # View
    tf: Any                    # TransferFunction, range resolved
    planes: Planes
    image: Image
    execution: Execution
    field: str | None = None
    clip: tuple | None = None
    method: Method = DEFAULT_SLICING_METHOD
    lod: Any = None
    units: str | None = None   # the field's, for the legend

    @property
    def scene(self):
        return self.source.scene

    @property
    def mesh(self):
        return self.source.mesh

    @property
    def regions(self):
        return self.planes.regions

    def replace(self, **kw: Any) -> "Frame":
        """A copy with fields replaced (``image=``, ``execution=``, ...)."""
        return replace(self, **kw)

    def key(self) -> dict:
        """The frame as plain values: equal keys draw the same image."""
        import numpy as np

        def arr(x):
            return None if x is None else tuple(float(v) for v in np.ravel(x))
        v, tf, r = self.view, self.tf, self.planes.regions
        ex = self.execution
        return {
            "source": None if self.scene is None else self.scene.source,
            "time_index": self.source.time_index,
            "field": self.field,
            "units": self.units,
            "view": None if v is None else (arr(v.direction), arr(v.view_up),
                                            arr(v.focal_point), float(v.parallel_scale),
                                            v.projection, float(v.view_angle),
                                            None if v.distance is None else float(v.distance)),
            "tf": None if tf is None else _plain((tf.colors, tf.opacity, tf.range,
                                                  tf.color_space, tf.unit_distance)),
            "regions": None if r is None else (arr(r.bounds), bool(r.uniform)),
            "quality": (self.planes.quality, self.planes.quality_p95,
                        self.planes.max_planes, self.planes.adaptive),
            "size": None if self.image.size is None else tuple(self.image.size),
            "background": arr(self.image.background),
            "opacity_model": self.image.opacity_model,
            "legend": self.image.legend,
            "blending": self.image.blending,
            "lighting": None if self.image.lighting is None else _plain(
                tuple(getattr(self.image.lighting, k) for k in (
                    "ambient", "diffuse", "specular", "specular_power", "gradient_opacity"))),
            "clip": None if self.clip is None else arr(self.clip),
            "method": self.method,
            "lod": self.lod if isinstance(self.lod, (str, float, int, type(None))) else repr(
                self.lod),
            "renderer": ex.renderer if isinstance(ex.renderer, str) else "object",
            "slicing": ex.slicing, "backend": ex.backend,
            "corrected_lut": ex.corrected_lut, "memory_budget": ex.memory_budget,
            "stream": ex.stream, "distributed": (ex.scheduler if isinstance(
                ex.scheduler, (str, type(None))) else "client", ex.workers,
                ex.slabs if not isinstance(ex.slabs, list) else tuple(map(tuple, ex.slabs))),
        }


def _plain(x):
    """Nested tuples of floats, strings and None (arrays and NumPy scalars too)."""
    import numpy as np
    if isinstance(x, (str, type(None), bool)):
        return x
    if isinstance(x, (int, float, np.number)):
        return float(x)
    return tuple(_plain(v) for v in (np.asarray(x).tolist() if isinstance(x, np.ndarray)
                                     else x))


# ------------------------------------------------------------------ resolving
def resolve(source: Any, view: Any = None, tf: Any = None, *, scene: dict | None = None,
            complete_scene: bool = False, mesh: Any = None, **options: Any) -> Frame:
    """The :class:`Frame` of ``source`` with ``options``: the one resolver.

    Parameters
    ----------
    source : TetMesh, str, path, Scene, SliceStack or pyvista dataset
        As :func:`slicer.render` takes it.
    view : View, optional
    tf : TransferFunction or str, optional
        A transfer function, or a preset name (colours and opacity).
    scene : dict, optional
        Entries that override the scene's (:meth:`Scene.override`: ``size``,
        ``regions``, ``quality``, ``background`` ...), as the command line and
        the viewer give them; the keyword arguments below are the frame's and
        leave the scene as it is.
    complete_scene : bool
        The command line's rules: a ``.toml`` scene naming a dataset takes the
        dataset's entries it lacks, and the TF used is written into the scene
        (so ``--save-scene`` writes it).
    mesh : TetMesh, optional
        The mesh of ``source`` (a Scene), already loaded.
    **options
        :func:`slicer.render`'s keyword arguments (``regions``, ``size``,
        ``field``, ``clip``, ``method``, ``background``, ``opacity_model``,
        ``renderer``, ``slicing``, ``backend``, ``corrected_lut``, ``lod``,
        ``data_dir``, ``quality``, ``quality_p95``, ``max_planes``,
        ``adaptive``, ``memory_budget``, ``stream``, ``scheduler``,
        ``workers``, ``slabs``, ``worker_memory``), pyvista's (``scalars``, ``window_size``,
        ``clim``, ``cmap``, ``n_colors``, ``opacity``,
        ``opacity_unit_distance``, ``camera_position``,
        ``parallel_projection``), scene entries (``azimuth``, ``elevation``,
        ``projection``, ``view_angle``, ``spacing``, ``stride``,
        ``time_index``, ``time_value``/``time``, ``nyquist``), the command
        line's TF options (``preset``, ``color_space``, ``unit_distance``,
        ``paraview``), the blending and lighting (``blending``, ``shade``,
        ``ambient``, ``diffuse``, ``specular``, ``specular_power``,
        ``gradient_opacity``: over the scene's ``[transfer] blending`` and
        ``[light]``) and ``cell_to_point``.

    Returns
    -------
    Frame
    """
    from .conventions import pyvista_arguments
    from ..model.stack import SliceStack
    o = _canonical(options)
    pv = pyvista_arguments({k: o.pop(k) for k in list(o) if k in _PYVISTA})
    o["size"] = pv.merged("window_size", o.get("size"), pv.window_size)
    if isinstance(o.get("background"), str):
        from ..colour.transfer import parse_color
        o["background"] = parse_color(o["background"])
    execution = _execution(o)
    if isinstance(source, SliceStack):
        return _stack_frame(source, view, tf, pv, o, execution)
    explicit = o.get("regions") is not None
    o["_complete"] = complete_scene
    scene, mesh, series, series_range = _scene_and_mesh(source, view, pv, o, scene or {}, mesh)
    tf, scene = _transfer(scene, mesh, tf, pv, o, series_range)
    view = scene.make_view(mesh) if view is None else pv.view(view)
    planes = _planes(scene, mesh, view, o, explicit)
    blending, lighting = _optics(scene, o)
    image = Image(size=tuple(o["size"]) if o.get("size") is not None else scene.image_size,
                  background=(o["background"] if o.get("background") is not None
                              else scene.image_background),
                  opacity_model=o.get("opacity_model") or scene.model,
                  legend=bool(o["legend"] if o.get("legend") is not None else scene.legend),
                  blending=blending, lighting=lighting)
    lod = o["lod"] if o.get("lod") is not None else scene.lod
    _check_lighting(lighting, lod=lod is not None)
    field = o["field"] if o.get("field") is not None else scene.field
    return Frame(source=Source(scene=scene, mesh=mesh, series=series,
                               series_range=series_range, data_dir=o.get("data_dir"),
                               cell_to_point=bool(o.get("cell_to_point"))),
                 view=view, tf=tf, planes=planes, image=image, execution=execution,
                 field=field, clip=o["clip"] if o.get("clip") is not None else scene.clip,
                 method=o.get("method") or scene.method or DEFAULT_SLICING_METHOD,
                 lod=lod, units=_units(o, scene, mesh, field))


def _units(o, scene, mesh, field):
    """The field's units: the option, the scene's ``[mesh] units``, the file's."""
    for u in (o.get("units"), getattr(scene, "units", None)):
        if u is not None and str(u).strip():
            return str(u).strip()
    # (a class attribute: a lazy mesh, e.g. a store's, would load itself to answer)
    lookup = getattr(type(mesh), "field_units", None)
    try:
        return lookup(mesh, field) if lookup is not None and mesh.fields else None
    except FieldError:      # a field the mesh lacks: refused where it is drawn
        return None


_PYVISTA = ("scalars", "clim", "cmap", "n_colors", "opacity", "opacity_unit_distance",
            "window_size", "camera_position", "parallel_projection", "rng", "colormap")


#: The keyword arguments of :func:`resolve` besides pyvista's and :data:`ALIASES`.
OPTIONS = ("regions", "size", "field", "clip", "method", "background", "opacity_model",
           "renderer", "slicing", "backend", "corrected_lut", "lod", "data_dir", "quality",
           "quality_p95", "max_planes", "adaptive", "memory_budget", "stream", "scheduler",
           "workers", "slabs", "worker_memory", "nyquist", "cell_to_point", "legend") \
    + SCENE_OPTIONS + TRANSFER_OPTIONS + OPTICS_OPTIONS + ("cmap", "n_colors", "clim", "opacity")


def _canonical(options) -> dict:
    """One spelling per idea: the aliases mapped, ``nyquist=True`` -> regions."""
    import difflib
    known = OPTIONS + tuple(ALIASES) + _PYVISTA
    for k in options:
        if k not in known:
            close = difflib.get_close_matches(k, known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            from .conventions import PYVISTA_ARGS
            raise TypeError(f"unexpected argument {k!r}{hint} (pyvista's names accepted: "
                            f"{', '.join(PYVISTA_ARGS)})")
    o = {}
    for k, v in options.items():
        name = ALIASES.get(k, k)
        if name in o and v is not None and o[name] is not None and o[name] != v:
            raise RenderError(f"{k} and {name} name the same thing; give one")
        if v is not None or name not in o:
            o[name] = v
    if o.pop("nyquist", None):
        if o.get("regions") not in (None, "nyquist"):
            raise RenderError("nyquist=True and regions name the same thing; give one")
        o["regions"] = "nyquist"
    return o


def _execution(o) -> Execution:
    return Execution(renderer=o.get("renderer") or DEFAULT_RENDERER,
                     slicing=o.get("slicing") or "cpu", backend=o.get("backend") or "numpy",
                     corrected_lut=bool(o.get("corrected_lut")),
                     memory_budget=o.get("memory_budget"), stream=o.get("stream"),
                     scheduler=o.get("scheduler"), workers=o.get("workers"),
                     slabs=o.get("slabs"), worker_memory=o.get("worker_memory"))


def _stack_frame(stack, view, tf, pv, o, execution) -> Frame:
    """A stack already sliced: its view and a TF must be given."""
    if view is None:
        raise RenderError("rendering a SliceStack needs the view it was sliced with")
    if tf is None:
        raise RenderError("rendering a SliceStack needs a transfer function")
    if pv.camera_position is not None or pv.scalars is not None:
        raise RenderError("a SliceStack keeps the view and field it was sliced with: "
                          "camera_position and scalars do not apply")
    tf = pv.transfer(tf, (float(stack.scalars.min()), float(stack.scalars.max()))
                     if stack.n_vertices else (0.0, 1.0))
    blending, lighting = _optics(None, o)
    image = Image(size=tuple(o["size"]) if o.get("size") is not None else None,
                  background=(o["background"] if o.get("background") is not None
                              else DEFAULT_BACKGROUND),
                  opacity_model=o.get("opacity_model") or DEFAULT_OPACITY_MODEL,
                  legend=bool(o.get("legend")),
                  blending=blending, lighting=lighting)
    _check_lighting(lighting, stack=True, lod=o.get("lod") is not None)
    return Frame(source=Source(stack=stack), view=pv.view(view), tf=tf,
                 planes=Planes(explicit=o.get("regions") is not None,
                               quality=o.get("quality"), quality_p95=o.get("quality_p95"),
                               max_planes=o.get("max_planes"),
                               adaptive=bool(o.get("adaptive"))),
                 image=image, execution=execution, field=o.get("field"), clip=o.get("clip"),
                 method=o.get("method") or DEFAULT_SLICING_METHOD, lod=o.get("lod"),
                 units=o.get("units"))


def _optics(scene, o) -> tuple:
    """``(blending, lighting)``: the options over the scene's ``[transfer] blending``
    and ``[light]`` (:func:`slicer.renderers.variants.variant_options`)."""
    from ..renderers.variants import variant_options
    return variant_options(scene, *(o.get(k) for k in OPTICS_OPTIONS))


def _check_lighting(lighting, stack=False, lod=False) -> None:
    """Shading lights each slice triangle with its tet's gradient: refuse what
    has no tet per triangle."""
    if lighting is None:
        return
    for bad, what in ((stack, "a SliceStack (its triangles carry no tet: render the mesh)"),
                      (lod, "lod (a decimated triangle lies in no one tet)")):
        if bad:
            raise RenderError(f"shade=True cannot be combined with {what}")


def scene_of(source, data_dir=None, complete=False):
    """The scene of ``source``: a Scene as it is, a name or ``.toml`` path loaded."""
    from .scene import load_scene
    from .scene import Scene
    if isinstance(source, Scene):
        return source
    if isinstance(source, (str, os.PathLike)):
        scene = load_scene(os.fspath(source), data_dir)
        if complete and os.fspath(source).lower().endswith(".toml") \
                and not _is_path(scene.source):
            scene = scene.with_defaults(load_scene(scene.source))
        return scene
    return Scene(source=getattr(source, "source", None) or "arrays")


def _store_of(scene, cell_to_point=False):
    """The store a scene's frame opens: its source ``X.zarr``, or the cached store of
    a generated dataset (:func:`slicer.io.cached_store`); else None."""
    from ..io import cached_store
    from ..store.format import looks_like_store
    src = scene.source
    if not isinstance(src, (str, os.PathLike)):
        return None
    if looks_like_store(src):
        return src
    if cell_to_point:
        return None
    return cached_store(src, getattr(scene, "stride", None) or 1)


def _is_path(source) -> bool:
    return os.sep in source or "." in os.path.basename(source) or os.path.exists(source)


def _scene_and_mesh(source, view, pv, o, overrides, mesh):
    """``(scene, mesh, series, series_range)``: the scene with the overrides and
    the options' scene entries, its mesh (or a series' step) loaded."""
    from ..model.mesh import TetMesh
    from .scene import Scene
    scene = scene_of(source, o.get("data_dir"), o["_complete"])
    field = pv.merged("scalars", o.get("field"), pv.scalars)
    o["field"] = field
    over = dict({k: o.get(k) for k in SCENE_OPTIONS}, **overrides)
    if field is not None:
        over["field"] = field
    if any(v is not None for v in over.values()):
        scene = scene.override(**over)
    if view is None:
        scene = pv.scene(scene)
    elif pv.window_size is not None:
        scene = scene.override(size=pv.window_size)
    series = series_range = None
    if mesh is not None:
        pass
    elif isinstance(source, TetMesh) or not isinstance(source, (str, os.PathLike, Scene)):
        from ..io import load_mesh
        mesh = load_mesh(source, field=scene.field)
    elif (store := _store_of(scene, o.get("cell_to_point"))) is not None:
        # a store, or a generated dataset's cached one: the metadata and brick table only
        from ..store.lazy import store_scene_mesh
        mesh, series_range = store_scene_mesh(scene, store,
                                              memory_budget=o.get("memory_budget"))
    else:
        from ..renderers.steps import scene_mesh
        mesh, series_range, series = scene_mesh(scene, data_dir=o.get("data_dir"),
                                                cell_to_point=bool(o.get("cell_to_point")))
    return scene, mesh, series, series_range


def _transfer(scene, mesh, tf, pv, o, series_range):
    """``(tf, scene)``: the TF given (a preset name or a TransferFunction) or the
    scene's with the options on top; a range unset becomes the field's (a
    series': over every step)."""
    from ..colour.transfer import TransferFunction, default_transfer
    if tf is None:
        scene, tf = _scene_transfer(scene, mesh, pv, o, series_range)
        return tf, scene
    if isinstance(tf, str):
        tf = default_transfer(mesh, scene.field, name=tf)
        if series_range is not None:
            tf = tf.with_range(*series_range)
    elif not isinstance(tf, TransferFunction):
        raise RenderError(f"tf must be a TransferFunction or a preset name, got "
                          f"{type(tf).__name__}")
    tf = tf.resolve(series_range) if series_range is not None else tf.for_mesh(mesh, scene.field)
    if pv.any_transfer:
        tf = pv.transfer(tf, series_range or mesh.scalar_range(scene.field))
    return tf, scene


def _scene_transfer(scene, mesh, pv, o, series_range):
    """The command line's TF: the scene's (or the default), ``preset``,
    ``color_space``, ``unit_distance``, then pyvista's options and ``paraview``;
    written into the scene (so ``--save-scene`` keeps it)."""
    from .conventions import transfer_with
    from ..errors import TransferFunctionError
    from ..colour.transfer import default_transfer, preset
    base = scene.transfer
    if not pv.any_transfer and o.get("paraview") is None and not any(
            o.get(k) is not None for k in TRANSFER_OPTIONS):
        if base is None and not o["_complete"]:
            tf = scene.make_tf(mesh, series_range)
            return scene, tf.resolve(series_range) if series_range is not None \
                else tf.for_mesh(mesh, scene.field)
    if o.get("preset"):
        if o.get("paraview"):
            raise TransferFunctionError("--tf and --preset both give the colours; give one")
        p = preset(o["preset"])
        if base is None:
            base = replace(default_transfer(mesh, scene.field, name=p.name), range=None)
        else:
            base = replace(base, colors=p.colors, color_space=p.color_space, name=p.name)
    if o.get("color_space") or o.get("unit_distance") is not None:
        base = base if base is not None else replace(default_transfer(mesh, scene.field),
                                                     range=None)
        if o.get("color_space"):
            base = replace(base, color_space=o["color_space"])
        if o.get("unit_distance") is not None:
            base = replace(base, unit_distance=o["unit_distance"])
    if base is None:
        base = replace(default_transfer(mesh, scene.field), range=None)
    base = transfer_with(base, cmap=pv.cmap, opacity=pv.opacity, n_colors=pv.n_colors,
                         clim=pv.clim, unit_distance=pv.opacity_unit_distance,
                         paraview=o.get("paraview"))
    scene = scene.override(transfer=base)
    return scene, scene.make_tf(mesh, series_range)


def _planes(scene, mesh, view, o, explicit) -> Planes:
    """The z-regions, or the quality target that chooses them (given, else the scene's)."""
    regions = o.get("regions")
    quality, quality_p95 = o.get("quality"), o.get("quality_p95")
    max_planes, adaptive = o.get("max_planes"), bool(o.get("adaptive"))
    if not explicit and quality is None and quality_p95 is None:
        quality, quality_p95 = scene.quality, scene.quality_p95
        max_planes = scene.max_planes if max_planes is None else max_planes
    if hasattr(regions, "spacing"):          # ZRegions as they are
        return Planes(regions, True, quality, quality_p95, max_planes, adaptive)
    target = quality is not None or quality_p95 is not None or adaptive
    if target and not explicit:
        return Planes(None, False, quality, quality_p95, max_planes, adaptive)
    if regions is None:
        zr = scene.make_regions(mesh, view)
    else:
        from ..planes.spacing import make_regions
        zr = make_regions(mesh, view, regions=regions)
    return Planes(zr, explicit, quality, quality_p95, max_planes, adaptive)


# ------------------------------------------------------------------ factory
def renderer_for(frame: Frame):
    """The one renderer factory: distributed (:mod:`slicer.distributed`), a quality
    target, streamed, GPU slicing, or a drawer that slices on the CPU (or draws
    the stack given); all :class:`slicer.renderers.protocol.Renderer`."""
    from ..renderers.protocol import GLRenderer, GpuSlicingRenderer, SoftwareRenderer, \
        TargetRenderer, drawer
    from ..renderers.stream import StreamedRenderer, plan_for
    ex = frame.execution
    lazy = getattr(frame.source.mesh, "lazy_store", False)
    if ex.distributed:
        if lazy:
            from ..distributed.store import StoreDistributedRenderer
            return StoreDistributedRenderer()
        from ..distributed.frame import DistributedRenderer
        return DistributedRenderer()
    d = drawer(ex.renderer, frame.image.size)
    if lazy:                     # a store: only the bricks the planes meet are read
        from ..renderers.store import StoreRenderer
        return StoreRenderer(d, renderer_for)
    if isinstance(d, SoftwareRenderer) and ex.slicing != "cpu":
        raise RenderError("slicing='gpu' needs the OpenGL renderer")
    if frame.planes.target:
        return TargetRenderer(d)
    if frame.source.stack is None and ex.slicing == "cpu" and frame.lod is None:
        plan = plan_for(frame)
        if plan.streamed:
            return StreamedRenderer(d, plan)
    if ex.slicing == "gpu" and isinstance(d, GLRenderer):
        return GpuSlicingRenderer(d.gl)
    return d


def render_frame(frame: Frame):
    """Render ``frame`` with :func:`renderer_for`'s renderer: a RenderResult
    (its slicing with the scene's ``[slicing] bricks``)."""
    from ..slicing import bricks_setting
    scene = frame.source.scene
    with bricks_setting(None if scene is None else getattr(scene, "bricks", None)):
        result = renderer_for(frame).render(frame)
    if frame.units is not None:
        result = result.with_meta(units=frame.units)
    if frame.image.legend:  # RenderResult.save appends the legend; the pixels stay as drawn
        result = result.with_meta(legend=True, field=result.meta.get("field") or frame.field)
    return result
