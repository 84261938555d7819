"""Images from meshes and slice stacks: the front door :func:`render`.

Renderers: :mod:`.gl` (OpenGL through moderngl, headless EGL; the only
module that imports moderngl, shaders in ``shaders/``), :mod:`.software` (the
NumPy compositor, its test oracle), :mod:`.reference` (the exact ray-cast
integral, the judge) and :mod:`.peers` (VTK's mappers, for comparison). All
return a :class:`RenderResult`. The optical model is ``docs/optics.md``.
"""

from __future__ import annotations

import os
import sys
import time
import types

from ..constants import RENDERERS
from ..errors import RenderError
from .image import load_png, save_png
from .result import RenderResult
from .software import composite_stack

__all__ = ["render", "RenderResult", "resolve", "save_png", "load_png"]


def render(source, view=None, tf=None, *, regions=None, size=None, field=None, clip=None,
           method=None, background=None, opacity_model=None, renderer="auto",
           slicing="cpu", backend="numpy", corrected_lut=False, lod=None,
           data_dir=None, quality=None, quality_p95=None, max_planes=None,
           adaptive=False, memory_budget=None, stream=None, scheduler=None, workers=None,
           slabs=None, blending=None, shade=None, ambient=None, diffuse=None,
           specular=None, specular_power=None, gradient_opacity=None,
           **pyvista) -> RenderResult:
    """Render a mesh, a dataset, a scene or a slice stack: the one obvious call.

    Parameters
    ----------
    source : TetMesh, str, path, Scene, SliceStack or pyvista dataset
        A mesh; a dataset name (``"default"``, ``"spx"``, ...) or a mesh file
        (anything :func:`slicer.load_mesh` reads); a scene (a :class:`Scene`
        or a ``.toml`` file); or a stack already sliced (then ``view`` is the
        view it was sliced with).
    view : View, optional
        Default: the scene's or the dataset's registered view, else
        :meth:`View.default`.
    tf : TransferFunction or str, optional
        A transfer function or a preset name (``"viridis"``, ``"coolwarm"``, ...);
        default: the scene's or dataset's, else viridis. An unset range becomes
        the field's range.
    regions : int, "nyquist" or ZRegions, optional
        The z-regions (one plane each). Default: the scene's, else 32.
    size : (int, int), optional
        (width, height); default the scene's, else 512 x 512.
    field : str, optional
        Point field to render (default: the scene's, else the mesh's first).
    clip : (near, far), optional
        Slice only the planes with view depth in ``[near, far]`` (a perspective
        view also stops at its near plane, :meth:`View.clip_range`).
    method : {"zregion", "yagel", "brute"}, optional
    background : (3,) float or str, optional
        Colour behind the volume: sRGB-encoded values, ``"#rrggbb"`` or a CSS
        name, as pyvista takes it (default black).
    opacity_model : {"exponential", "vtk-image"}, optional
    renderer : {"auto", "gl", "software"} or Renderer
        ``auto``: OpenGL when a context can be made, else the software
        compositor (keep images small then). A :class:`~.gl.Renderer` is used
        as it is (resized to ``size``).
    slicing : {"cpu", "gpu"}
        Where slices are computed (``gpu``: a geometry shader; OpenGL only).
    backend : {"numpy", "jax"}
        The CPU slicing kernel.
    corrected_lut : bool
        Fold the opacity correction into the LUT when the spacing is uniform
        (GL, CPU slicing): faster draws, within 2e-5 of the exact classification.
    lod : float, str, dict or lod.LevelSpec, optional
        Decimate the slices first (a reduction in [0, 1), a level name, or
        ``{"level": ..., "outline": bound}``); its time is ``seconds["lod"]``.
        The decimation of a mesh's whole stack is kept for renders that keep
        the view (another ``tf`` or ``clip``: the clip picks its planes), see
        ``meta["lod"]`` and :mod:`lod.reuse`.
    data_dir : str, optional
        Where dataset names are looked up (default ``$SLICER_DATA``).
    quality, quality_p95 : float, optional
        Instead of ``regions``: the plane count predicted to give a mean (95th
        percentile) CIEDE2000 of at most this against the exact image, from
        pilot renders that the final image reuses (:mod:`slicer.quality`;
        default: the scene's ``[slicing] quality``). ``seconds["pilot"]`` is
        their time, ``meta["quality"]`` the prediction.
    max_planes : int, optional
        Ceiling of a quality target (the memory budget is always one); when it
        binds, ``meta["quality"]["message"]`` says so.
    adaptive : bool
        Quality targets only: adaptive plane spacing (:mod:`slicer.adaptive`).
    blending : {"composite", "maximum", "minimum", "average", "additive"}, optional
        pyvista's ``blending`` (default: the scene's ``[transfer] blending``, else
        composite); ``docs/optics.md`` section 8 says what each mode produces.
    shade, ambient, diffuse, specular, specular_power : optional
        pyvista's Phong shading (defaults False, 0.0, 0.7, 0.2, 10; the scene's
        ``[light]``), with the exact gradient of each tet and a headlight;
        ``gradient_opacity`` scales the opacity by ``min(1, |grad t| / G)``
        (:mod:`.variants`, ``docs/optics.md`` section 9).
    **pyvista
        ``pyvista.Plotter.add_volume``'s arguments with pyvista's meaning:
        ``scalars`` (= ``field``), ``clim``, ``cmap``, ``n_colors``, ``opacity``,
        ``opacity_unit_distance`` (= the TF's ``unit_distance``), ``window_size``
        (= ``size``), and the plotter's ``camera_position`` and
        ``parallel_projection`` (:mod:`slicer.conventions`, ``docs/pyvista.md``).
    memory_budget : int, str or None
        Bytes a window of a streamed frame may use (``"2GB"``; None or
        ``"auto"``: :func:`.stream.memory_budget`). CPU slicing streams
        (:mod:`.stream`: windows of planes sliced, composited and freed back to
        front, the same image bit for bit) when the whole stack would not fit
        it; ``meta["streamed"]`` and ``meta["windows"]`` say so.
    stream : bool, optional
        Force streaming on (True) or off (False).
    scheduler, workers, slabs : optional
        Render the frame on Dask workers (:mod:`slicer.distributed`): slabs of
        planes apart, composited with ``over`` on the workers. ``scheduler``:
        ``"local"`` (a LocalCluster of ``workers`` processes), an address or a
        ``distributed.Client``; ``workers=0``: the slabs in this process;
        ``slabs``: how many (default the workers) or their plane ranges.
        ``meta["distributed"]``, ``workers``, ``slabs``, ``bytes_moved``;
        ``seconds`` adds ``load`` and ``composite``.

    Returns
    -------
    RenderResult
        ``image``, ``rgba``, ``seconds`` (``slice``, ``upload``, ``draw``,
        ``readback``, ``total``), ``save(path)``; ``meta`` holds the ``stack``,
        ``tf``, ``view``, ``regions`` and ``scene`` used. It shows itself in Jupyter.
    """
    from ..conventions import pyvista_arguments
    from ..stack import SliceStack
    pv = pyvista_arguments(pyvista)
    size = pv.merged("window_size", size, pv.window_size)
    if isinstance(background, str):
        from ..transfer import parse_color
        background = parse_color(background)
    explicit_regions = regions is not None
    if isinstance(source, SliceStack):
        if view is None:
            raise RenderError("rendering a SliceStack needs the view it was sliced with")
        if tf is None:
            raise RenderError("rendering a SliceStack needs a transfer function")
        if pv.camera_position is not None or pv.scalars is not None:
            raise RenderError("a SliceStack keeps the view and field it was sliced with: "
                              "camera_position and scalars do not apply")
        view = pv.view(view)
        scene, mesh, stack = None, None, source
        tf = pv.transfer(tf, (float(stack.scalars.min()), float(stack.scalars.max()))
                         if stack.n_vertices else (0.0, 1.0))
    else:
        scene, mesh, view, tf, regions = resolve(source, view, tf, regions=regions,
                                                 field=field, data_dir=data_dir, pyvista=pv)
        stack = None
    if scene is not None:
        size = scene.image_size if size is None else size
        background = scene.image_background if background is None else background
        opacity_model = scene.model if opacity_model is None else opacity_model
        field = scene.field if field is None else field
        clip = scene.clip if clip is None else clip
        method = scene.method if method is None else method
        lod = scene.lod if lod is None else lod
    kw = {"background": background if background is not None else (0.0, 0.0, 0.0),
          "opacity_model": opacity_model or "exponential"}
    size = tuple(size) if size is not None else None
    method = method or "zregion"
    from .variants import variant_options
    blending, lighting = variant_options(scene, blending, shade, ambient, diffuse, specular,
                                         specular_power, gradient_opacity)
    if blending != "composite" or lighting is not None:
        from .variants import refuse, render_variant
        distributed = scheduler is not None or workers is not None or slabs is not None
        refuse(blending, lighting, quality_targets=quality is not None or quality_p95 is not None or adaptive)
        if distributed:   # slabs' states combine by maximum or sum (.blending.combine)
            from ..distributed.frame import render_front_door
            return render_front_door(source, scene, mesh, view, tf, regions, stack=stack,
                                     size=size, field=field, clip=clip, method=method,
                                     renderer=renderer, slicing=slicing, backend=backend,
                                     lod=lod, data_dir=data_dir, memory_budget=memory_budget,
                                     scheduler=scheduler, workers=workers, slabs=slabs,
                                     blending=blending, lighting=lighting, **kw)
        return render_variant(mesh, stack, view, tf, regions, _renderer(renderer, size),
                              size=size, field=field, clip=clip, method=method,
                              backend=backend, lod=lod, memory_budget=memory_budget,
                              stream=stream, blending=blending, lighting=lighting,
                              slicing=slicing, meta={"tf": tf, "view": view, "regions": regions,
                                    "scene": scene}, **kw)
    if scheduler is not None or workers is not None or slabs is not None:
        from ..distributed.frame import render_front_door
        return render_front_door(source, scene, mesh, view, tf, regions, stack=stack,
                                 size=size, field=field, clip=clip, method=method,
                                 renderer=renderer, slicing=slicing, backend=backend,
                                 corrected_lut=corrected_lut, lod=lod, data_dir=data_dir,
                                 memory_budget=memory_budget, scheduler=scheduler,
                                 workers=workers, slabs=slabs, quality=(quality, quality_p95,
                                                                        adaptive), **kw)
    gl = _renderer(renderer, size)
    if gl is None and slicing != "cpu":
        raise RenderError("slicing='gpu' needs the OpenGL renderer")
    if scene is not None and not explicit_regions and quality is None and quality_p95 is None:
        quality, quality_p95 = scene.quality, scene.quality_p95
        max_planes = scene.max_planes if max_planes is None else max_planes
    if quality is not None or quality_p95 is not None or adaptive:
        from ..quality import render_to_target
        _check_quality(stack, explicit_regions, lod, slicing, quality, quality_p95)
        if gl is not None:
            def draw(st):
                return gl.render_stack(st, view, tf, corrected_lut=corrected_lut, **kw)
        else:
            def draw(st):
                return composite_stack(st, view, tf, size, **kw)
        res, _ = render_to_target(mesh, view, tf, draw, quality=quality,
                                  quality_p95=quality_p95, max_planes=max_planes,
                                  adaptive=adaptive, field=field, method=method,
                                  backend=backend, clip=clip)
        return RenderResult(res.rgba, res.background, res.seconds, res.n_planes,
                            res.n_triangles,
                            dict(res.meta, tf=tf, view=view, regions=None, scene=scene))
    if stack is None and slicing == "cpu" and lod is None:
        from .stream import plan_stream, render_streamed
        plan = plan_stream(mesh, view, regions, field=field, clip=view.clip_range(clip),
                           method=method, backend=backend, budget=memory_budget,
                           stream=stream)
        if plan.streamed:
            res = render_streamed(plan, gl, tf, size, corrected_lut=corrected_lut, **kw)
            return RenderResult(res.rgba, res.background, res.seconds, res.n_planes,
                                res.n_triangles, dict(res.meta, tf=tf, view=view,
                                                      regions=regions, scene=scene))
    lod_seconds, lod_info = None, None
    if stack is None and lod is not None:
        if slicing != "cpu":
            raise RenderError("lod needs slicing='cpu'")
        # a level reused across renders that keep the view (lod.reuse: bounded cache)
        from lod.reuse import level_for_render
        stack, lod_info = level_for_render(mesh, view, regions, lod, field=field,
                                           method=method, clip=view.clip_range(clip),
                                           backend=backend)
        t_slice, lod_seconds = lod_info["slice_seconds"], lod_info["lod_seconds"]
    elif stack is None and gl is None:
        from ..slicing import slice_mesh
        t0 = time.perf_counter()
        stack = slice_mesh(mesh, view, regions, field=field, method=method,
                           clip=view.clip_range(clip), backend=backend)
        t_slice = time.perf_counter() - t0
    else:
        t_slice = 0.0
    if lod is not None and lod_info is None:
        from lod.reuse import apply_spec
        t0 = time.perf_counter()
        stack = apply_spec(stack, lod)
        lod_seconds = time.perf_counter() - t0
    meta = {"tf": tf, "view": view, "regions": regions, "scene": scene}
    if lod_info is not None:
        meta["lod"] = lod_info
    if stack is not None:
        if gl is not None:
            res = gl.render_stack(stack, view, tf, corrected_lut=corrected_lut, **kw)
        else:
            res = composite_stack(stack, view, tf, size, **kw)
        res = res.with_slicing(t_slice, stack=stack, **meta)
    else:
        res = gl.render(mesh, view, tf, regions, field=field, clip=clip, method=method,
                        slicing=slicing, backend=backend, corrected_lut=corrected_lut, **kw)
        res = RenderResult(res.rgba, res.background, res.seconds, res.n_planes,
                           res.n_triangles, dict(res.meta, **meta))
    if lod_seconds is not None:
        res.seconds["lod"] = lod_seconds
    return res


def _check_quality(stack, explicit_regions, lod, slicing, quality, quality_p95):
    """Refuse what a quality target cannot be combined with."""
    if quality is None and quality_p95 is None:
        raise RenderError("adaptive=True needs a quality target (quality or quality_p95)")
    for bad, what in ((stack is not None, "a SliceStack (its planes are given)"),
                      (explicit_regions, "regions (the target chooses them)"),
                      (lod is not None, "lod (decimation adds its own error)"),
                      (slicing != "cpu", "slicing='gpu' (pilots are reused from CPU slices)")):
        if bad:
            raise RenderError(f"a quality target cannot be combined with {what}")


def resolve(source, view=None, tf=None, *, regions=None, field=None, data_dir=None,
            pyvista=None):
    """What :func:`render` renders: ``(scene, mesh, view, tf, regions)``.

    ``source`` is resolved to a scene (a dataset name to its registered scene,
    a ``.toml`` path to the file's, a mesh or path to a bare one) and the mesh
    is loaded; the explicit arguments win over the scene's entries, and
    ``pyvista`` (a dict of pyvista's arguments, or
    :func:`slicer.conventions.pyvista_arguments`' result) over both. A time
    series gives the step of the scene's ``[time]`` table and, unless
    ``transfer.range = "step"``, a TF range over every step.
    """
    from ..conventions import PyvistaArgs, pyvista_arguments
    from ..io import datasets, load_mesh
    from ..mesh import TetMesh
    from ..scene import Scene
    from ..transfer import TransferFunction, default_transfer
    from ..zregion import ZRegions
    if isinstance(source, Scene):
        scene = source
    elif isinstance(source, (str, os.PathLike)):
        scene = datasets.load_scene(os.fspath(source), data_dir)
    else:
        scene = Scene(source=getattr(source, "source", None) or "arrays")
    pv = pyvista if isinstance(pyvista, PyvistaArgs) else pyvista_arguments(pyvista or {})
    field = pv.merged("scalars", field, pv.scalars)
    if field is not None:
        scene = scene.override(field=field)
    series_range = None
    if view is None:
        scene = pv.scene(scene)
    elif pv.window_size is not None:
        scene = scene.override(size=pv.window_size)
    if isinstance(source, TetMesh) or not isinstance(source, (str, os.PathLike, Scene)):
        mesh = load_mesh(source, field=scene.field)
    else:
        from ..series import scene_mesh
        mesh, series_range, _ = scene_mesh(scene, data_dir=data_dir)
    if isinstance(tf, str):
        tf = default_transfer(mesh, scene.field, name=tf)
        if series_range is not None:
            tf = tf.with_range(*series_range)
    elif tf is None:
        tf = scene.make_tf(mesh, series_range)
    elif not isinstance(tf, TransferFunction):
        raise RenderError(f"tf must be a TransferFunction or a preset name, got "
                          f"{type(tf).__name__}")
    tf = tf.resolve(series_range) if series_range is not None else tf.for_mesh(mesh, scene.field)
    if pv.any_transfer:
        tf = pv.transfer(tf, series_range or mesh.scalar_range(scene.field))
    view = scene.make_view(mesh) if view is None else pv.view(view)
    if not isinstance(regions, ZRegions):
        if regions is None:
            regions = scene.make_regions(mesh, view)
        else:
            from ..spacing import make_regions
            regions = make_regions(mesh, view, regions=regions)
    return scene, mesh, view, tf, regions


def _renderer(renderer, size):
    """The GL renderer to use (resized to ``size``), or None for the software one."""
    from ..constants import DEFAULT_IMAGE_SIZE
    if not isinstance(renderer, str):
        if size is not None:
            renderer.resize(size)
        return renderer
    size = size or DEFAULT_IMAGE_SIZE
    if renderer not in ("auto",) + RENDERERS:
        raise RenderError(f"renderer must be one of auto, {', '.join(RENDERERS)}, "
                          f"got {renderer!r}")
    if renderer == "software":
        return None
    from .gl import shared_renderer
    if renderer == "gl":
        return shared_renderer(size)
    try:
        return shared_renderer(size)
    except RenderError:
        return None



class _FrontDoor(types.ModuleType):
    """This package, callable: ``slicer.render(...)`` is :func:`render`, and
    ``slicer.render.gl`` & co. stay reachable as submodules."""

    def __call__(self, *args, **kwargs):
        return render(*args, **kwargs)


sys.modules[__name__].__class__ = _FrontDoor
