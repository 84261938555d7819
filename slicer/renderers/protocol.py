"""One renderer protocol and one factory: what draws a :class:`~slicer.frame.Frame`.

:class:`Renderer` is the protocol: ``render(frame) -> RenderResult``. The two
*drawers*, :class:`GLRenderer` (OpenGL, :mod:`.gl`) and
:class:`SoftwareRenderer` (the NumPy compositor, :mod:`.software`), also draw
a stack (:meth:`~GLRenderer.draw_stack`) and a step's new scalars
(:meth:`~GLRenderer.redraw`); :func:`.stream.target` draws windows of planes
into one image with either. The frame renderers wrap a drawer:
:class:`.stream.StreamedRenderer`, :class:`GpuSlicingRenderer`
(:mod:`.gpu_slicing`) and :class:`TargetRenderer` (a quality target,
:mod:`slicer.quality`); :class:`slicer.distributed.frame.DistributedRenderer`
is the fifth. :func:`slicer.frame.renderer_for` picks one from a frame;
:func:`drawer` is the one place "auto" / "gl" / "software" is decided.
``docs/design.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ..constants import DEFAULT_IMAGE_SIZE, RENDERERS
from ..errors import RenderError
from .result import RenderResult
from .software import composite_stack

__all__ = ["Renderer", "GLRenderer", "SoftwareRenderer",
           "GpuSlicingRenderer", "TargetRenderer", "drawer", "DrawSpec", "draw_spec"]


@runtime_checkable
class Renderer(Protocol):
    """Draws a frame."""

    name: str

    def render(self, frame: "Frame") -> RenderResult:
        ...


@dataclass(frozen=True)
class _DrawImage:
    background: tuple = (0.0, 0.0, 0.0)
    opacity_model: str = "exponential"


@dataclass(frozen=True)
class _DrawExecution:
    corrected_lut: bool = False


@dataclass(frozen=True, eq=False)
class DrawSpec:
    """What a drawer reads of a :class:`~slicer.frame.Frame` (``view``, ``tf``,
    ``image``, ``execution.corrected_lut``): for paths that draw stacks of
    their own (steps of a series, windows, slabs)."""

    view: Any = None
    tf: Any = None
    image: _DrawImage = field(default_factory=_DrawImage)
    execution: _DrawExecution = field(default_factory=_DrawExecution)


def draw_spec(view=None, tf=None, *, background=(0.0, 0.0, 0.0), opacity_model="exponential",
              corrected_lut=False) -> DrawSpec:
    return DrawSpec(view, tf, _DrawImage(background, opacity_model),
                    _DrawExecution(corrected_lut))


# ------------------------------------------------------------------ drawers
class SoftwareRenderer:
    """The NumPy compositor (float64): a drawer of ``size`` (width, height)."""

    name = "software"

    def __init__(self, size=None):
        self.size = tuple(size) if size is not None else DEFAULT_IMAGE_SIZE

    def resize(self, size) -> None:
        self.size = tuple(size)

    def draw_stack(self, stack, frame: "Frame") -> RenderResult:
        """Composite ``stack`` (sliced with ``frame.view``) back to front."""
        return composite_stack(stack, frame.view, frame.tf, self.size,
                               background=frame.image.background,
                               opacity_model=frame.image.opacity_model)

    def redraw(self, stack, scalars, field, frame: "Frame"):
        """``(result, uploaded bytes, upload seconds)`` of ``stack`` with new scalars."""
        return self.draw_stack(stack.with_scalars(scalars, field), frame), 0, 0.0

    def render(self, frame: "Frame") -> RenderResult:
        return _sliced(self, frame)


class GLRenderer:
    """OpenGL through :class:`.gl.Renderer` (``gl``): a drawer."""

    name = "gl"

    def __init__(self, gl):
        self.gl = gl
        self._upload = None     # gl.uploads after this drawer's last full upload (steps)

    @property
    def size(self):
        return self.gl.size

    def resize(self, size) -> None:
        self.gl.resize(size)

    def draw_stack(self, stack, frame: "Frame") -> RenderResult:
        return self.gl.render_stack(stack, frame.view, frame.tf,
                                    corrected_lut=frame.execution.corrected_lut,
                                    background=frame.image.background,
                                    opacity_model=frame.image.opacity_model)

    def keep(self, keep: bool) -> None:
        """Remember (or forget) the stack just uploaded, for :meth:`redraw`."""
        self._upload = self.gl.uploads if keep else None

    def redraw(self, stack, scalars, field, frame: "Frame"):
        """Upload only the new scalars (the whole stack when another upload came
        in between) and draw; ``(result, uploaded bytes, upload seconds)``."""
        t0 = time.perf_counter()
        if self._upload != self.gl.uploads:  # someone else's stack is on the GPU
            self.gl.upload(stack, frame.tf, frame.view)
            self._upload = self.gl.uploads
        nbytes = self.gl.upload_scalars(scalars, frame.tf)
        t1 = time.perf_counter()
        self.gl.draw(frame.view, corrected_lut=frame.execution.corrected_lut,
                     opacity_model=frame.image.opacity_model)
        t2 = time.perf_counter()
        rgba = self.gl.readback()
        t3 = time.perf_counter()
        res = RenderResult(rgba, _rgb(frame.image.background),
                           {"draw": t2 - t1, "readback": t3 - t2}, stack.n_planes,
                           stack.n_triangles, {"renderer": "gl"})
        return res, nbytes, t1 - t0

    def render(self, frame: "Frame") -> RenderResult:
        if frame.source.stack is not None or frame.lod is not None:
            return _sliced(self, frame)
        res = self.gl.render(frame.mesh, frame.view, frame.tf, frame.regions,
                             field=frame.field, clip=frame.clip, method=frame.method,
                             slicing=frame.execution.slicing, backend=frame.execution.backend,
                             corrected_lut=frame.execution.corrected_lut,
                             background=frame.image.background,
                             opacity_model=frame.image.opacity_model)
        return res.with_meta(**_meta(frame))


def _rgb(background):
    return tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))


def _meta(frame, **more):
    return dict({"tf": frame.tf, "view": frame.view, "regions": frame.regions,
                 "scene": frame.scene}, **more)


def _sliced(d, frame) -> RenderResult:
    """Slice on the CPU (or take the stack given), decimate (``lod``), draw."""
    from ..slicing import slice_mesh
    stack, lod_seconds, lod_info, t_slice = frame.source.stack, None, None, 0.0
    if stack is None and frame.lod is not None:
        if frame.execution.slicing != "cpu":
            raise RenderError("lod needs slicing='cpu'")
        from lod.reuse import level_for_render   # kept across renders with the view
        stack, lod_info = level_for_render(frame.mesh, frame.view, frame.regions, frame.lod,
                                           field=frame.field, method=frame.method,
                                           clip=frame.view.clip_range(frame.clip),
                                           backend=frame.execution.backend)
        t_slice, lod_seconds = lod_info["slice_seconds"], lod_info["lod_seconds"]
    elif stack is None:
        t0 = time.perf_counter()
        stack = slice_mesh(frame.mesh, frame.view, frame.regions, field=frame.field,
                           method=frame.method, clip=frame.view.clip_range(frame.clip),
                           backend=frame.execution.backend)
        t_slice = time.perf_counter() - t0
    if frame.lod is not None and lod_info is None:
        from lod.reuse import apply_spec
        t0 = time.perf_counter()
        stack = apply_spec(stack, frame.lod)
        lod_seconds = time.perf_counter() - t0
    meta = _meta(frame) if lod_info is None else _meta(frame, lod=lod_info)
    res = d.draw_stack(stack, frame).with_slicing(t_slice, stack=stack, **meta)
    if lod_seconds is not None:
        res.seconds["lod"] = lod_seconds
    return res


# ---------------------------------------------------------- frame renderers
class GpuSlicingRenderer(GLRenderer):
    """Slices computed in a geometry shader (:mod:`.gpu_slicing`), OpenGL only."""

    name = "gpu-slicing"


class TargetRenderer:
    """The planes a quality target predicts, from pilot renders the final image
    reuses (:func:`slicer.quality.render_to_target`)."""

    name = "quality"

    def __init__(self, d):
        self.drawer = d

    def render(self, frame: "Frame") -> RenderResult:
        from ..quality import render_to_target
        _check_target(frame)
        p = frame.planes
        res, _ = render_to_target(frame.mesh, frame.view, frame.tf,
                                  lambda st: self.drawer.draw_stack(st, frame),
                                  quality=p.quality, quality_p95=p.quality_p95,
                                  max_planes=p.max_planes, adaptive=p.adaptive,
                                  field=frame.field, method=frame.method,
                                  backend=frame.execution.backend, clip=frame.clip)
        return res.with_meta(**_meta(frame, regions=None))


def _check_target(frame):
    """Refuse what a quality target cannot be combined with."""
    p = frame.planes
    if p.quality is None and p.quality_p95 is None:
        raise RenderError("adaptive=True needs a quality target (quality or quality_p95)")
    for bad, what in ((frame.source.stack is not None, "a SliceStack (its planes are given)"),
                      (p.explicit, "regions (the target chooses them)"),
                      (frame.lod is not None, "lod (decimation adds its own error)"),
                      (frame.execution.slicing != "cpu",
                       "slicing='gpu' (pilots are reused from CPU slices)")):
        if bad:
            raise RenderError(f"a quality target cannot be combined with {what}")


# ------------------------------------------------------------------ factory
def drawer(choice, size=None, *, gl_factory: Callable | None = None):
    """The drawer of ``choice`` (the one place "auto" is decided).

    Parameters
    ----------
    choice : {"auto", "gl", "software"}, a GL ``Renderer`` or a drawer
        ``auto``: OpenGL when a context can be made, else software. A GL
        ``Renderer`` (or a drawer) is used as it is, resized to ``size``.
    size : (int, int), optional
        Default :data:`~slicer.constants.DEFAULT_IMAGE_SIZE`.
    gl_factory : callable, optional
        ``gl_factory(size) -> gl.Renderer`` (default
        :func:`.gl.shared_renderer`; a Dask worker gives its thread's).
    """
    if choice is None:
        raise RenderError(f"renderer must be one of auto, {', '.join(RENDERERS)} or a "
                          "Renderer, got None")
    if not isinstance(choice, str):
        d = choice if isinstance(choice, (GLRenderer, SoftwareRenderer)) else GLRenderer(choice)
        if size is not None:
            d.resize(size)
        return d
    if choice not in ("auto",) + RENDERERS:
        raise RenderError(f"renderer must be one of auto, {', '.join(RENDERERS)}, "
                          f"got {choice!r}")
    size = tuple(size) if size is not None else DEFAULT_IMAGE_SIZE
    if choice == "software":
        return SoftwareRenderer(size)
    if gl_factory is None:
        from .gl import shared_renderer as gl_factory
    if choice == "gl":
        return GLRenderer(gl_factory(size))
    try:
        return GLRenderer(gl_factory(size))
    except RenderError:
        return SoftwareRenderer(size)

