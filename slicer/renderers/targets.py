"""Where windows of planes are drawn, back to front, into one image: a target
of a drawer (:mod:`.protocol`): ``add(stack, seconds)``, ``finish(seconds)``.
Used by streamed frames and slabs (:mod:`.stream`, :mod:`slicer.distributed`)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import RenderError
from .software import composite_stack

__all__ = ["target", "TARGETS", "gl_parts"]


def _resolved(blending, state, tf, lut_size, w, h) -> np.ndarray:
    """(h, w, 4): a blending mode's (h * w, 2) state resolved (:mod:`.blending`)."""
    from .blending import resolve
    return resolve(blending, state, tf.lut(lut_size), tf.unit_distance).reshape(h, w, 4)


class _SoftwareTarget:
    """Windows composited into one float64 image (``composite_stack(into=)``), or
    (another blending mode) accumulated into one (h * w, 2) state."""

    name = "software"

    def __init__(self, d, view, tf, spacing, frame):
        from ..images import check_size
        from .protocol import optics
        self.view, self.tf, self.frame = view, tf, frame
        self.blending = optics(frame)[0]
        self.w, self.h = check_size(d.size)
        self.out = np.zeros((self.h * self.w, 4 if self.blending == "composite" else 2))
        self.state = None

    def add(self, stack, seconds, finish=False, shading=None) -> None:
        if self.blending == "composite" and shading is None:
            r = composite_stack(stack, self.view, self.tf, (self.w, self.h),
                                background=self.frame.image.background,
                                opacity_model=self.frame.image.opacity_model, into=self.out)
        else:
            r = composite_stack(stack, self.view, self.tf, (self.w, self.h),
                                background=self.frame.image.background,
                                opacity_model=self.frame.image.opacity_model, into=self.out,
                                blending=self.blending, shading=shading)
        seconds["draw"] += r.seconds["draw"]

    def finish(self, seconds) -> np.ndarray:
        if self.blending == "composite":
            return self.out.reshape(self.h, self.w, 4)
        from ..constants import LUT_SIZE
        self.state = self.out.reshape(self.h, self.w, 2)
        return _resolved(self.blending, self.out, self.tf, LUT_SIZE, self.w, self.h)


class _GLTarget:
    """Windows drawn into the GL framebuffer (parts within the index limit)."""

    name = "gl"

    def __init__(self, d, view, tf, spacing, frame):
        from .protocol import optics
        self.gl, self.view, self.tf, self.spacing, self.frame = d.gl, view, tf, spacing, frame
        self.blending = optics(frame)[0]
        self.first = True
        self.state = None

    def add(self, stack, seconds, finish=False, shading=None) -> None:
        model = self.frame.image.opacity_model
        if shading is not None or self.blending != "composite":
            return self._add_variant(stack, seconds, finish, shading)
        for piece in gl_parts(stack, self.gl.limits["max_element_index"] + 1):
            t1 = time.perf_counter()
            self.gl.upload(piece, self.tf, self.view, spacing=self.spacing)
            t2 = time.perf_counter()
            self.gl.draw(self.view, opacity_model=model, finish=finish,
                         corrected_lut=self.frame.execution.corrected_lut, clear=self.first)
            seconds["upload"] += t2 - t1
            seconds["draw"] += time.perf_counter() - t2
            self.first = False

    def _add_variant(self, stack, seconds, finish, shading) -> None:
        """A window shaded (its triangles' light in a texture) or in a blending mode (:mod:`.gl_blend`)."""
        gl, model = self.gl, self.frame.image.opacity_model
        if shading is not None:
            t1 = time.perf_counter()
            gl.upload_shaded(stack, self.tf, self.view, shading)
            t2 = time.perf_counter()
            gl.draw_variant(self.view, opacity_model=model, finish=finish, clear=self.first)
            gl.__dict__["_shaded"] = False
            seconds["upload"] += t2 - t1
            seconds["draw"] += time.perf_counter() - t2
            self.first = False
            return
        for piece in gl_parts(stack, gl.limits["max_element_index"] + 1):
            t1 = time.perf_counter()
            gl.upload(piece, self.tf, self.view, spacing=self.spacing)
            t2 = time.perf_counter()
            gl.draw_variant(self.view, blending=self.blending, finish=finish, clear=self.first)
            seconds["upload"] += t2 - t1
            seconds["draw"] += time.perf_counter() - t2
            self.first = False

    def finish(self, seconds) -> np.ndarray:
        if self.first:  # no window at all: a cleared frame
            self.gl.draw(self.view, opacity_model=self.frame.image.opacity_model, clear=True)
        t1 = time.perf_counter()
        self.gl.ctx.finish()
        seconds["draw"] += time.perf_counter() - t1
        t1 = time.perf_counter()
        if self.blending == "composite":
            rgba = self.gl.readback()
        else:
            state = self.gl.read_state()
            w, h = self.gl.size
            self.state = state.reshape(h, w, 2)
            rgba = _resolved(self.blending, state, self.tf, self.gl.lut_size, w, h)
        seconds["readback"] = time.perf_counter() - t1
        return rgba


# ---------------------------------------------------------- frame renderers


#: The window target of each drawer (:mod:`.protocol`), by its name.
TARGETS = {"software": _SoftwareTarget, "gl": _GLTarget}


def target(d, view, tf, spacing, spec):
    """An image that windows of planes are drawn into, back to front, by the
    drawer ``d``: ``add(stack, seconds)``, then ``finish(seconds) -> rgba``."""
    return TARGETS[d.name](d, view, tf, spacing, spec)


@dataclass(frozen=True, eq=False)
class _Part:
    """Consecutive planes of a stack, re-based: what :meth:`Renderer.upload` takes."""

    vertices: np.ndarray
    scalars: np.ndarray
    triangles: np.ndarray
    vertex_offsets: np.ndarray
    triangle_offsets: np.ndarray
    plane_spacing: np.ndarray
    plane_depths: np.ndarray


def gl_parts(stack, max_vertices):
    """The stack in parts of consecutive planes of at most ``max_vertices``
    vertices each (the GL index limit), far part first; the stack itself when
    it fits."""
    if stack.n_vertices <= max_vertices:
        return [stack]
    vo = np.asarray(stack.vertex_offsets)
    if int(np.diff(vo).max()) > max_vertices:
        raise RenderError(f"one plane has {int(np.diff(vo).max()):,} slice vertices, more "
                          f"than this GL context can index ({max_vertices:,})")
    parts, b = [], stack.n_planes
    while b > 0:
        a = int(np.searchsorted(vo, vo[b] - max_vertices, side="left"))
        a = min(a, b - 1)
        parts.append(_part(stack, a, b))
        b = a
    return parts


def _part(st, a, b):
    v0, v1 = int(st.vertex_offsets[a]), int(st.vertex_offsets[b])
    t0, t1 = int(st.triangle_offsets[a]), int(st.triangle_offsets[b])
    return _Part(vertices=st.vertices[v0:v1], scalars=st.scalars[v0:v1],
                 triangles=st.triangles[t0:t1] - v0,
                 vertex_offsets=st.vertex_offsets[a:b + 1] - v0,
                 triangle_offsets=st.triangle_offsets[a:b + 1] - t0,
                 plane_spacing=st.plane_spacing[a:b], plane_depths=st.plane_depths[a:b])


