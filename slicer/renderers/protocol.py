"""One renderer protocol and one factory: what draws a :class:`~slicer.pipeline.frame.Frame`.

:class:`Renderer` is the protocol: ``render(frame) -> RenderResult``. The two
*drawers*, :class:`GLRenderer` (OpenGL, :mod:`.gl`) and
:class:`SoftwareRenderer` (the NumPy compositor, :mod:`.software`), also draw
a stack (:meth:`~GLRenderer.draw_stack`) and a step's new scalars
(:meth:`~GLRenderer.redraw`); :func:`.stream.target` draws windows of planes
into one image with either. The frame renderers wrap a drawer:
:class:`.stream.StreamedRenderer`, :class:`GpuSlicingRenderer`
(:mod:`.gpu_slicing`) and :class:`TargetRenderer` (a quality target,
:mod:`slicer.planes.quality`); :class:`slicer.distributed.frame.DistributedRenderer`
is the fifth. :func:`slicer.pipeline.frame.renderer_for` picks one from a frame;
:func:`drawer` is the one place "auto" / "gl" / "software" is decided.
``docs/design.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Protocol, runtime_checkable

import numpy as np

from ..constants import DEFAULT_IMAGE_SIZE, RENDERERS
from ..errors import RenderError
from .result import RenderResult
from .software import composite_stack

if TYPE_CHECKING:
    from ..pipeline.frame import Frame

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
    blending: str = "composite"
    lighting: Any = None


@dataclass(frozen=True)
class _DrawExecution:
    corrected_lut: bool = False


@dataclass(frozen=True, eq=False)
class DrawSpec:
    """What a drawer reads of a :class:`~slicer.pipeline.frame.Frame` (``view``, ``tf``,
    ``image``, ``execution.corrected_lut``): for paths that draw stacks of
    their own (steps of a series, windows, slabs)."""

    view: Any = None
    tf: Any = None
    image: _DrawImage = field(default_factory=_DrawImage)
    execution: _DrawExecution = field(default_factory=_DrawExecution)


def draw_spec(view=None, tf=None, *, background=(0.0, 0.0, 0.0), opacity_model="exponential",
              corrected_lut=False, blending="composite", lighting=None) -> DrawSpec:
    return DrawSpec(view, tf, _DrawImage(background, opacity_model, blending, lighting),
                    _DrawExecution(corrected_lut))


def optics(frame) -> tuple:
    """``(blending, lighting)`` of a frame or :class:`DrawSpec` (``docs/optics.md``
    sections 8 and 9)."""
    im = frame.image
    return getattr(im, "blending", "composite"), getattr(im, "lighting", None)


def shading_of(stack, frame):
    """Per triangle of ``stack`` (sliced from ``frame.mesh``), the lighting factors
    of :func:`.blending.triangle_shading`; None when the frame is not shaded."""
    lighting = optics(frame)[1]
    if lighting is None:
        return None
    from .blending import triangle_shading
    return triangle_shading(stack, frame.mesh, frame.view, frame.tf, lighting, frame.field)


# ------------------------------------------------------------------ drawers
class SoftwareRenderer:
    """The NumPy compositor (float64): a drawer of ``size`` (width, height)."""

    name = "software"

    def __init__(self, size=None):
        self.size = tuple(size) if size is not None else DEFAULT_IMAGE_SIZE

    def resize(self, size) -> None:
        self.size = tuple(size)

    def draw_stack(self, stack, frame: "Frame", shading=None) -> RenderResult:
        """Composite ``stack`` (sliced with ``frame.view``) back to front (in the
        frame's blending mode; ``shading``: :func:`shading_of`)."""
        return composite_stack(stack, frame.view, frame.tf, self.size,
                               background=frame.image.background,
                               opacity_model=frame.image.opacity_model,
                               blending=optics(frame)[0], shading=shading)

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

    def draw_stack(self, stack, frame: "Frame", shading=None) -> RenderResult:
        return self.gl.render_stack(stack, frame.view, frame.tf,
                                    corrected_lut=frame.execution.corrected_lut,
                                    background=frame.image.background,
                                    opacity_model=frame.image.opacity_model,
                                    blending=optics(frame)[0], shading=shading)

    def keep(self, keep: bool) -> None:
        """Remember (or forget) the stack just uploaded, for :meth:`redraw`."""
        self._upload = self.gl.uploads if keep else None

    def redraw(self, stack, scalars, field, frame: "Frame"):
        """Upload only the new scalars (the whole stack when another upload came
        in between) and draw; ``(result, uploaded bytes, upload seconds)``."""
        blending, lighting = optics(frame)
        if lighting is not None:
            raise RenderError("shade=True cannot redraw new scalars (each step has its own "
                              "gradients): render the step")
        if blending != "composite":   # the whole stack drawn in its mode (.gl_blend)
            res = self.draw_stack(stack.with_scalars(scalars, field), frame)
            self._upload = None
            return res, 16 * stack.n_vertices + 12 * stack.n_triangles, res.seconds["upload"]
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
        blending, lighting = optics(frame)
        plain = blending == "composite" and lighting is None
        if frame.source.stack is not None or frame.lod is not None or (
                not plain and frame.execution.slicing == "cpu"):
            return _sliced(self, frame)
        if not plain:     # GPU slicing in a blending mode (.gl_blend)
            if lighting is not None:
                raise RenderError("shade=True needs slicing='cpu' (each slice triangle "
                                  "carries its tet's gradient)")
            if frame.method != "zregion":
                raise RenderError(f"GPU slicing is the z-region method, not {frame.method!r}")
            res = self.gl.render_gpu_variant(frame.mesh, frame.view, frame.regions, frame.tf,
                                             blending=blending, field=frame.field,
                                             clip=frame.clip,
                                             background=frame.image.background,
                                             opacity_model=frame.image.opacity_model)
            return res.with_meta(**_meta(frame))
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
    blending, lighting = optics(frame)
    if blending == "composite" and lighting is None:
        res = d.draw_stack(stack, frame).with_slicing(t_slice, stack=stack, **meta)
    else:
        t0 = time.perf_counter()   # each triangle's tet and its lighting: seconds["shade"]
        shading = shading_of(stack, frame)
        t_shade = time.perf_counter() - t0
        res = d.draw_stack(stack, frame, shading).with_slicing(
            t_slice, stack=stack, blending=blending, shade=lighting is not None, **meta)
        if lighting is not None:
            res.seconds["shade"] = t_shade
            res.seconds["total"] += t_shade
    if lod_seconds is not None:
        res.seconds["lod"] = lod_seconds
    return res


# ---------------------------------------------------------- frame renderers
class GpuSlicingRenderer(GLRenderer):
    """Slices computed in a geometry shader (:mod:`.gpu_slicing`), OpenGL only."""

    name = "gpu-slicing"


class TargetRenderer:
    """The planes a quality target predicts, from pilot renders the final image
    reuses (:func:`slicer.planes.quality.render_to_target`)."""

    name = "quality"

    def __init__(self, d):
        self.drawer = d

    def render(self, frame: "Frame") -> RenderResult:
        from ..planes.quality import render_to_target
        _check_target(frame)
        p = frame.planes
        # a shaded frame's pilots are shaded too: the lit samples are the same
        # quadrature of the same integral, converging as the composite ones do
        res, _ = render_to_target(frame.mesh, frame.view, frame.tf,
                                  lambda st: self.drawer.draw_stack(st, frame,
                                                                    shading_of(st, frame)),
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
                       "slicing='gpu' (pilots are reused from CPU slices)"),
                      (optics(frame)[0] != "composite",
                       f"blending={optics(frame)[0]!r} (it predicts composite images)")):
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

