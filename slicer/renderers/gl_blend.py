"""Blending modes and shading on the GPU: a mixin of :class:`slicer.renderers.gl.Renderer`.

* **Blending** (``maximum``, ``minimum``, ``average``, ``additive``): the
  uploaded stack is drawn with ``composite.frag`` compiled with ``BLEND``, which
  writes each fragment's pixel state (:mod:`.blending`) into the float
  framebuffer's red and green channels under ``GL_MAX`` (maximum, minimum) or
  additive blending ``(ONE, ONE)`` (average, additive); the state is read back
  and resolved on the CPU in float64, as the software compositor resolves its.
  Triangle order does not matter (both operators commute), so a streamed
  frame's windows draw onto one another with ``clear=False``.
* **Shading**: every triangle carries its tet's lighting ``(f, g, k)``
  (:func:`.blending.triangle_shading`). Vertices are shared by triangles of
  different tets, so the lighting is not a vertex attribute: the stack is
  uploaded indexed, as for compositing, and the lighting of the drawn triangles
  goes into a float texture in draw order that ``composite.frag`` (``SHADE``
  defined) reads at ``gl_PrimitiveID``.

Uses the renderer's context only (no moderngl import).
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import RenderError
from .blending import check_blending, resolve
from .optics import check_opacity_model, front_triangles, perspective_matrix, ray_uniform, \
    resolve_tf, vertex_depth, vertex_spacing, vertex_t
from .result import RenderResult

_MODE_ID = {"maximum": 1, "minimum": 2, "average": 3, "additive": 3}


class BlendModes:
    """What :class:`~slicer.renderers.gl.Renderer` adds for blending modes and shading.

    The renderer calls :meth:`_release_variants` with its buffers
    (``programs=True`` when it is released).
    """

    def _variant(self, perspective, blend, shade):
        """``{"prog", "vao"}`` of the program with these defines (made once)."""
        variants = self.__dict__.setdefault("_variants", {})
        key = (perspective, blend, shade)
        v = variants.get(key)
        if v is None:
            defines = tuple(d for d, on in (("PERSPECTIVE", perspective), ("BLEND", blend),
                                            ("SHADE", shade)) if on)
            v = variants[key] = {"prog": self.program("composite.vert", "composite.frag",
                                                      defines=defines), "vao": None}
        if v["vao"] is None:
            fmt = "2f 1f 1f" + (" 1f" if perspective else "")
            names = ("in_xy", "in_t", "in_ds") + (("in_eye",) if perspective else ())
            v["vao"] = self.ctx.vertex_array(v["prog"], [(self.vbo, fmt, *names)],
                                             index_buffer=self.ibo, index_element_size=4)
        return v

    def _release_variants(self, programs=False):
        light = self.__dict__.pop("_light", None)
        if light is not None:
            light.release()
        for v in self.__dict__.get("_variants", {}).values():
            if v["vao"] is not None:
                v["vao"].release()
                v["vao"] = None
            if programs:
                v["prog"].release()
        if programs:
            self.__dict__["_variants"] = {}

    def upload_shaded(self, stack, tf, view, shading):
        """Upload a stack (as :meth:`upload`) with its triangles' lighting
        ``shading`` (t, 3), read by the fragment shader at ``gl_PrimitiveID``."""
        self._check()
        light = np.asarray(shading, np.float64).reshape(-1, 3)
        if len(light) != len(stack.triangles):
            raise RenderError(f"shading has {len(light)} rows for {len(stack.triangles)} "
                              "triangles")
        if not np.isfinite(light).all():
            raise RenderError("shading has NaN or infinite values")
        tf = self.upload(stack, tf, view)
        if self._drawn is not None:
            light = light[self._drawn]
        self._upload_light(np.ascontiguousarray(light[::-1], np.float32))  # draw order
        self._shaded = True
        return tf

    def _upload_light(self, light):
        """The (t, 3) float32 lighting of the drawn triangles as a (w, h) RGB32F texture."""
        old = self.__dict__.pop("_light", None)
        if old is not None:
            old.release()
        n = len(light)
        w = int(min(max(n, 1), self.limits["max_texture_size"]))
        h = -(-max(n, 1) // w)
        if h > self.limits["max_texture_size"]:
            raise RenderError(f"{n:,} shaded triangles exceed this context's largest "
                              "texture: render the frame streamed (smaller windows)")
        data = np.zeros((h * w, 3), np.float32)
        data[:n] = light
        tex = self.ctx.texture((w, h), 3, data.tobytes(), dtype="f4")
        tex.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
        self.__dict__["_light"], self.__dict__["_light_width"] = tex, w

    def draw_variant(self, view, *, blending="composite", opacity_model="exponential",
                     clear=True, finish=True):
        """Draw the uploaded stack in a blending mode, or shaded (composite after
        :meth:`upload_shaded`); ``clear=False`` draws onto the framebuffer."""
        self._check()
        model = check_opacity_model(opacity_model)
        blend = check_blending(blending) != "composite"
        shade = bool(self.__dict__.get("_shaded"))
        if blend and shade:
            raise RenderError("shading applies to blending 'composite' only")
        v = self._variant(view.perspective, blend, shade)
        prog, ctx = v["prog"], self.ctx
        self._begin_frame(clear)
        if blend:
            self.blend_state(prog, blending)
        w, h = self.size
        if view.perspective:
            prog["u_projection"].write(perspective_matrix(view, w, h).T.astype(np.float32)
                                       .tobytes())
            prog["u_ray"].value = ray_uniform(view, w, h)
        else:
            hw, hh = view.half_extent(w, h)
            prog["u_scale"].value = (1.0 / hw, 1.0 / hh)
            prog["u_offset"].value = (0.0, 0.0)
        prog["u_lut_size"].value = self.lut_size
        for name, value in (("u_inv_unit", 1.0 / self._unit),
                            ("u_model", 0 if model == "exponential" else 1)):
            if prog.get(name, None) is not None:  # (unused, so absent, in BLEND)
                prog[name].value = value
        prog["u_lut"].value = 0
        self.lut_texture.use(location=0)
        if shade:
            prog["u_light"].value = 1
            prog["u_light_width"].value = self.__dict__["_light_width"]
            self.__dict__["_light"].use(location=1)
        if self._n_indices:
            v["vao"].render(ctx.TRIANGLES, vertices=self._n_indices)
        if finish:
            ctx.finish()

    def blend_state(self, prog, blending):
        """Blend equation and ``u_blend`` of a non-composite mode (after ``_begin_frame``)."""
        ctx = self.ctx
        ctx.blend_func = ctx.ONE, ctx.ONE
        ctx.blend_equation = ctx.MAX if _MODE_ID[blending] < 3 else ctx.FUNC_ADD
        prog["u_blend"].value = _MODE_ID[blending]

    def render_gpu_variant(self, mesh, view, regions, tf, *, blending, field=None, clip=None,
                           background=(0.0, 0.0, 0.0), opacity_model="exponential"):
        """Slice on the GPU (:mod:`.gpu_slicing`) in a blending mode; resolve on the CPU."""
        t0 = time.perf_counter()
        out = self.gpu_slicer().slice_and_draw(mesh, view, regions, tf, field=field, clip=clip,
                                               opacity_model=opacity_model,
                                               count_triangles=True, blending=blending)
        t1 = time.perf_counter()
        w, h = self.size
        rgba = resolve(blending, self.read_state(), tf.lut(self.lut_size),
                       tf.unit_distance).reshape(h, w, 4)
        sec = {"slice": out["slice"], "upload": out["upload"], "draw": out["draw"],
               "readback": time.perf_counter() - t1, "total": time.perf_counter() - t0}
        bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
        return RenderResult(rgba, bg, sec, out["n_planes"], out["n_triangles"],
                            {"renderer": "gl", "slicing": "gpu", "blending": blending,
                             "n_pairs": out["n_pairs"], "bricks": out["bricks"]})

    def read_state(self) -> np.ndarray:
        """(h * w, 2) float64: the blending state in the framebuffer."""
        return self.readback()[..., :2].reshape(-1, 2).astype(np.float64)

    def render_variant(self, stack, view, tf, *, blending="composite", shading=None,
                       background=(0.0, 0.0, 0.0), opacity_model="exponential"):
        """Upload, draw and read back one stack in a blending mode or shaded."""
        t0 = time.perf_counter()
        self.__dict__["_shaded"] = False
        if shading is not None:
            tf = self.upload_shaded(stack, tf, view, shading)
        else:
            tf = self.upload(stack, tf, view)
        t1 = time.perf_counter()
        self.draw_variant(view, blending=blending, opacity_model=opacity_model)
        t2 = time.perf_counter()
        if blending == "composite":
            rgba = self.readback()
        else:
            w, h = self.size
            rgba = resolve(blending, self.read_state(), tf.lut(self.lut_size),
                           tf.unit_distance).reshape(h, w, 4)
        t3 = time.perf_counter()
        self.__dict__["_shaded"] = False
        seconds = {"slice": 0.0, "upload": t1 - t0, "draw": t2 - t1, "readback": t3 - t2,
                   "total": t3 - t0}
        bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
        return RenderResult(rgba, bg, seconds, int(len(stack.plane_spacing)),
                            int(len(stack.triangles)),
                            {"renderer": "gl", "blending": blending,
                             "shade": shading is not None})
