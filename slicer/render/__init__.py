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

__all__ = ["render", "RenderResult", "resolve", "save_png", "load_png"]


def render(source, view=None, tf=None, *, regions=None, size=None, field=None, clip=None,
           method=None, background=None, opacity_model=None, renderer="auto",
           slicing="cpu", backend="numpy", corrected_lut=False, lod=None,
           data_dir=None) -> RenderResult:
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
        Slice only the planes with view depth in ``[near, far]``.
    method : {"zregion", "yagel", "brute"}, optional
    background : (3,) float, optional
        sRGB-encoded colour behind the volume (default black).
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

    Returns
    -------
    RenderResult
        ``image``, ``rgba``, ``seconds`` (``slice``, ``upload``, ``draw``,
        ``readback``, ``total``), ``save(path)``; ``meta`` holds the ``stack``,
        ``tf``, ``view``, ``regions`` and ``scene`` used. It shows itself in Jupyter.
    """
    from ..stack import SliceStack
    if isinstance(source, SliceStack):
        if view is None:
            raise RenderError("rendering a SliceStack needs the view it was sliced with")
        if tf is None:
            raise RenderError("rendering a SliceStack needs a transfer function")
        scene, mesh, stack = None, None, source
    else:
        scene, mesh, view, tf, regions = resolve(source, view, tf, regions=regions,
                                                 field=field, data_dir=data_dir)
        stack = None
    if scene is not None:
        size = scene.image_size if size is None else size
        background = scene.image_background if background is None else background
        opacity_model = scene.model if opacity_model is None else opacity_model
        field = scene.field if field is None else field
        clip = scene.clip if clip is None else clip
        method = scene.method if method is None else method
    kw = {"background": background if background is not None else (0.0, 0.0, 0.0),
          "opacity_model": opacity_model or "exponential"}
    size = tuple(size) if size is not None else None
    method = method or "zregion"
    gl = _renderer(renderer, size)
    if gl is None and slicing != "cpu":
        raise RenderError("slicing='gpu' needs the OpenGL renderer")
    lod_seconds, lod_info = None, None
    if stack is None and lod is not None:
        if slicing != "cpu":
            raise RenderError("lod needs slicing='cpu'")
        # a level reused across renders that keep the view (lod.reuse: bounded cache)
        from lod.reuse import level_for_render
        stack, lod_info = level_for_render(mesh, view, regions, lod, field=field,
                                           method=method, clip=clip, backend=backend)
        t_slice, lod_seconds = lod_info["slice_seconds"], lod_info["lod_seconds"]
    elif stack is None and gl is None:
        from ..slicing import slice_mesh
        t0 = time.perf_counter()
        stack = slice_mesh(mesh, view, regions, field=field, method=method, clip=clip,
                           backend=backend)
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
            from .software import composite_stack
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


def resolve(source, view=None, tf=None, *, regions=None, field=None, data_dir=None):
    """What :func:`render` renders: ``(scene, mesh, view, tf, regions)``.

    ``source`` is resolved to a scene (a dataset name to its registered scene,
    a ``.toml`` path to the file's, a mesh or path to a bare one) and the mesh
    is loaded; the explicit arguments win over the scene's entries.
    """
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
    if field is not None:
        scene = scene.override(field=field)
    if isinstance(source, TetMesh) or not isinstance(source, (str, os.PathLike, Scene)):
        mesh = load_mesh(source, field=scene.field)
    else:
        mesh = load_mesh(scene.source, field=scene.field, data_dir=data_dir)
    if isinstance(tf, str):
        tf = default_transfer(mesh, scene.field, name=tf)
    elif tf is None:
        tf = scene.make_tf(mesh)
    elif not isinstance(tf, TransferFunction):
        raise RenderError(f"tf must be a TransferFunction or a preset name, got "
                          f"{type(tf).__name__}")
    tf = tf.for_mesh(mesh, scene.field)
    view = scene.make_view(mesh) if view is None else view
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
