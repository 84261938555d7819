"""OpenGL compositing of slice stacks (moderngl, headless): the renderer.

The only module of the toolkit that imports moderngl. It implements the
optical model of ``docs/optics.md``:

* the whole stack is uploaded once: one interleaved float32 vertex buffer
  (view x, y; normalised scalar ``t``, unclamped; the slab thickness ``ds``
  of the vertex's plane) and one uint32 index buffer holding the stack's
  triangles **in reverse order**, so a single draw call submits the last
  (farthest) plane first and plane 0 last: GL blends primitives in
  submission order, which is back to front;
* per fragment, ``t`` (interpolated linearly across the triangle) is clamped
  and classified through the transfer function's LUT (post-classification,
  linear interpolation between texels done in the shader with two
  ``texelFetch``, in full float precision: hardware filtering would quantise
  the weight to 8 bits), giving sRGB-encoded ``rgb`` and opacity ``a`` per
  unit distance; ``alpha = 1 - exp(-a * ds / unit_distance)``;
* premultiplied ``over``: blend ``(ONE, ONE_MINUS_SRC_ALPHA)`` into a float
  RGBA framebuffer cleared to transparent black; the background is
  composited afterwards (``rgb + (1 - A) * background``).

Read-back gives ``(H, W, 4)`` float32 with row 0 at the top (GL's origin is
bottom-left, so rows are flipped). The camera is :class:`slicer.view.View`'s
orthographic one: the stack's view-space x, y map to normalised device
coordinates by ``x / half_width``, ``y / half_height``, so pixel centres are
exactly :meth:`View.pixel_centers`.
"""

from __future__ import annotations

import time

import numpy as np

from .composite import RenderResult, check_opacity_model, resolve_tf, vertex_spacing, \
    vertex_t, _size
from .constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, DEFAULT_OPACITY_MODEL, LUT_SIZE
from .errors import RenderError
from .transfer import default_transfer

try:
    import moderngl
except ImportError as exc:  # pragma: no cover - moderngl is a dependency
    moderngl = None
    _IMPORT_ERROR = exc
else:
    _IMPORT_ERROR = None

#: Debian packages that provide a headless OpenGL context (Mesa's EGL).
SYSTEM_PACKAGES = ("libegl1", "libgl1-mesa-dri")

_CONTEXT = None
_CONTEXT_ERROR = None

_VERTEX_SHADER = """
#version 330
uniform vec2 u_scale;      // 1 / half extent: view xy -> NDC
uniform vec2 u_offset;     // view-space point at the image centre
in vec2 in_xy;
in float in_t;
in float in_ds;
out float v_t;
flat out float v_ds;
void main() {
    v_t = in_t;
    v_ds = in_ds;
    gl_Position = vec4((in_xy - u_offset) * u_scale, 0.0, 1.0);
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform sampler2D u_lut;   // (n, 1) RGBA32F: sRGB rgb, opacity per unit distance
uniform int u_lut_size;
uniform float u_inv_unit;  // 1 / unit_distance
uniform int u_model;       // 0: 1 - exp(-a ds / unit); 1: 1 - (1 - a)^(ds / unit)
in float v_t;
flat in float v_ds;
out vec4 f_color;
void main() {
    float u = clamp(v_t, 0.0, 1.0) * float(u_lut_size - 1);
    int i = min(int(floor(u)), u_lut_size - 2);
    float f = u - float(i);
    vec4 c = mix(texelFetch(u_lut, ivec2(i, 0), 0), texelFetch(u_lut, ivec2(i + 1, 0), 0), f);
    float x = c.a * v_ds * u_inv_unit;
    float alpha;
    if (u_model == 0) {
        alpha = x < 1e-3 ? x * (1.0 - x * (0.5 - x / 6.0)) : 1.0 - exp(-x);
    } else {
        alpha = 1.0 - pow(1.0 - min(c.a, 1.0), v_ds * u_inv_unit);
    }
    f_color = vec4(c.rgb * alpha, alpha);
}
"""


# With uniform plane spacing the opacity correction can be folded into the LUT:
# ``lut_ds[i] = (rgb_i * a'_i, a'_i)``, ``a'_i = 1 - exp(-opacity_i * ds / unit)``,
# and each fragment does one interpolated look-up. It differs from classifying
# the interpolated opacity (the shader above) by second-order terms in the LUT
# spacing: at most 2e-5 per channel on Blunt fin (docs/performance.md).
_FRAGMENT_SHADER_CORRECTED_LUT = """
#version 330
uniform sampler2D u_lut_ds;   // (n, 1) RGBA32F: premultiplied colour and alpha for ds
uniform int u_lut_size;
in float v_t;
out vec4 f_color;
void main() {
    float u = clamp(v_t, 0.0, 1.0) * float(u_lut_size - 1);
    int i = min(int(floor(u)), u_lut_size - 2);
    f_color = mix(texelFetch(u_lut_ds, ivec2(i, 0), 0), texelFetch(u_lut_ds, ivec2(i + 1, 0), 0),
                  u - float(i));
}
"""

# GPU slicing (``Renderer.render(..., slicing="gpu")``): the mesh is uploaded once
# (storage buffers: tets, points + scalar); per view only the vertices' plane
# ranks and the z-region draw plan (:func:`slicer.slicing.draw_plan`). One
# point per cut tet-plane pair goes in; the geometry shader computes the
# section with the CPU kernel's exact integer classification and emits its
# triangles (zero-area ones dropped, as on the CPU); the fragment shader is
# the one above.
_SLICE_VERTEX_SHADER = """
#version 430
#extension GL_ARB_shader_draw_parameters : require
in uint in_tet;
flat out uint g_tet;
flat out int g_plane;
void main() {
    g_tet = in_tet;
    g_plane = gl_BaseInstanceARB;   // each command's plane rides in its base instance
    gl_Position = vec4(0.0);
}
"""

_SLICE_GEOMETRY_SHADER = """
#version 430
layout(points) in;
layout(triangle_strip, max_vertices = 6) out;
layout(std430, binding = 0) readonly buffer Tets { uvec4 tets[]; };
layout(std430, binding = 1) readonly buffer Points { vec4 points[]; };  // xyz - centre, scalar
layout(std430, binding = 2) readonly buffer Ranks { uint ranks[]; };    // 2 rank + on_plane
layout(std430, binding = 3) readonly buffer Planes { vec2 planes[]; };  // depth rel. centre, ds
flat in uint g_tet[];
flat in int g_plane[];
uniform vec3 u_right, u_up, u_dir, u_focal;   // focal point relative to the centre
uniform vec2 u_scale;
uniform vec2 u_tmap;                           // t = s * u_tmap.x + u_tmap.y
uniform int u_case[96];                        // CASE_TRIANGLES, -1 where none
out float v_t;
flat out float v_ds;
const ivec2 EDGES[6] = ivec2[6](ivec2(0, 1), ivec2(0, 2), ivec2(0, 3),
                                ivec2(1, 2), ivec2(1, 3), ivec2(2, 3));
void main() {
    int k = g_plane[0];
    uvec4 tv = tets[g_tet[0]];
    uint vid[4] = uint[4](tv.x, tv.y, tv.z, tv.w);
    vec3 q[4]; float t[4]; int rk[4]; bool onp[4];
    int code = 0;
    for (int i = 0; i < 4; ++i) {
        vec4 p = points[vid[i]];
        vec3 d = p.xyz - u_focal;
        q[i] = vec3(dot(d, u_right), dot(d, u_up), dot(p.xyz, u_dir));
        t[i] = p.w * u_tmap.x + u_tmap.y;
        uint r = ranks[vid[i]];
        rk[i] = int(r >> 1u);
        onp[i] = (r & 1u) == 1u;
        if (rk[i] > k) code |= 1 << i;        // above: depth >= plane, exactly as on the CPU
    }
    vec2 pl = planes[k];
    for (int tri = 0; tri < 2; ++tri) {
        int base = code * 6 + tri * 3;
        if (u_case[base] < 0) break;
        vec3 c[3];
        int id[3];
        for (int j = 0; j < 3; ++j) {
            ivec2 e = EDGES[u_case[base + j]];
            int a = e.x, b = e.y;
            int top = rk[a] > k ? a : b;
            if (onp[top] && rk[top] - 1 == k) {       // lands on the vertex: welded
                c[j] = vec3(q[top].xy, t[top]);
                id[j] = top;
            } else {
                float w = clamp((pl.x - q[a].z) / (q[b].z - q[a].z), 0.0, 1.0);
                c[j] = vec3(mix(q[a].xy, q[b].xy, w), mix(t[a], t[b], w));
                id[j] = 4 + u_case[base + j];
            }
        }
        if (id[0] == id[1] || id[1] == id[2] || id[0] == id[2]) continue;  // zero area
        for (int j = 0; j < 3; ++j) {
            gl_Position = vec4(c[j].xy * u_scale, 0.0, 1.0);
            v_t = c[j].z;
            v_ds = pl.y;
            EmitVertex();
        }
        EndPrimitive();
    }
}
"""


def get_context():
    """The process's headless OpenGL context, created once and reused.

    EGL first (``moderngl.create_standalone_context(backend="egl")``), then
    moderngl's default backend.

    Raises
    ------
    RenderError
        When no context can be made; the message names the system packages.
    """
    global _CONTEXT, _CONTEXT_ERROR
    if _CONTEXT is not None:
        return _CONTEXT
    if moderngl is None:
        raise RenderError(f"moderngl is not importable ({_IMPORT_ERROR}); pip install moderngl")
    errors = []
    for kwargs in ({"backend": "egl"}, {}):
        try:
            _CONTEXT = moderngl.create_standalone_context(require=330, **kwargs)
            return _CONTEXT
        except Exception as exc:  # moderngl raises bare Exceptions here
            errors.append(f"{kwargs.get('backend', 'default')}: {exc}")
    _CONTEXT_ERROR = "; ".join(errors)
    raise RenderError("no OpenGL 3.3 context could be created (" + _CONTEXT_ERROR + "). "
                      "A headless one needs Mesa's EGL; on Debian/Ubuntu: apt-get install "
                      + " ".join(SYSTEM_PACKAGES))


def gl_max_size(ctx=None) -> tuple[int, int]:
    """(width, height): the largest framebuffer the context can make and draw into
    (the smaller of ``GL_MAX_RENDERBUFFER_SIZE`` and ``GL_MAX_VIEWPORT_DIMS``)."""
    ctx = ctx or get_context()
    rb = int(ctx.info.get("GL_MAX_RENDERBUFFER_SIZE") or 16384)
    vp = ctx.info.get("GL_MAX_VIEWPORT_DIMS") or (rb, rb)
    return min(rb, int(vp[0])), min(rb, int(vp[1]))


_DEFAULT_FBO = {}


def _default_framebuffer(ctx):
    """Framebuffer 0 of ``ctx`` (moderngl's wrapper, made once per context)."""
    fb = _DEFAULT_FBO.get(id(ctx))
    if fb is None:
        fb = _DEFAULT_FBO[id(ctx)] = ctx.detect_framebuffer(0)
    return fb


def context_info() -> dict:
    """Renderer, version and vendor strings of the shared context."""
    ctx = get_context()
    return {k: ctx.info.get(k) for k in ("GL_RENDERER", "GL_VERSION", "GL_VENDOR")}


class Renderer:
    """GL resources for compositing slice stacks into images of one size.

    Buffers grow as needed and are reused across frames; call :meth:`release`
    (or use it as a context manager) to free them.

    Parameters
    ----------
    size : (int, int)
        (width, height) in pixels; default 512 x 512.
    dtype : {"f4", "f2"}
        Framebuffer precision (32- or 16-bit float RGBA).
    lut_size : int
        Entries of the transfer-function texture (at least 1024 by default).
    """

    def __init__(self, size=DEFAULT_IMAGE_SIZE, *, dtype="f4", lut_size=LUT_SIZE):
        if dtype not in ("f4", "f2"):
            raise RenderError(f"framebuffer dtype must be 'f4' or 'f2', got {dtype!r}")
        self.ctx = get_context()
        self.dtype = dtype
        self.lut_size = int(lut_size)
        self._released = False
        self.prog = self.ctx.program(vertex_shader=_VERTEX_SHADER,
                                     fragment_shader=_FRAGMENT_SHADER)
        self.lut_texture = self.ctx.texture((self.lut_size, 1), 4, dtype="f4")
        self.lut_texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._lut_key = None
        self.vbo = self.ibo = self.vao = None
        self._vbo_bytes = self._ibo_bytes = 0
        self._n_indices = 0
        self.fbo = self._color = None
        self.size = None
        self._slicer = None        # GPU slicing: program, mesh buffers (lazy)
        self._corrected = None     # corrected-LUT draw: program, texture, vertex array (lazy)
        self._uniform_ds = None
        self.resize(size)

    # ------------------------------------------------------------ lifetime
    def resize(self, size):
        """Set the image size, reallocating the framebuffer if it changes.

        Raises
        ------
        RenderError
            A side above the context's ``GL_MAX_RENDERBUFFER_SIZE`` /
            ``GL_MAX_VIEWPORT_DIMS``, or a frame that cannot fit in memory.
        """
        size = _size(size)
        if size == self.size:
            return
        limit = gl_max_size(self.ctx)
        if size[0] > limit[0] or size[1] > limit[1]:
            raise RenderError(f"image size {size[0]}x{size[1]} exceeds this OpenGL context's "
                              f"maximum of {limit[0]}x{limit[1]} "
                              f"({self.ctx.info.get('GL_RENDERER', 'unknown renderer')})")
        from .memory import check_fits, frame_bytes
        check_fits(frame_bytes(*size), f"a {size[0]}x{size[1]} frame", error=RenderError,
                   hint="render a smaller image")
        self._release_fbo()
        self._color = self.ctx.renderbuffer(size, 4, dtype=self.dtype)
        self.fbo = self.ctx.framebuffer(color_attachments=[self._color])
        self.size = size

    def _release_fbo(self):
        if self.fbo is not None and self.ctx.fbo is self.fbo:
            # unbind first: moderngl rebinds the framebuffer it believes is bound after
            # creating another, and a deleted one gives GL_INVALID_OPERATION
            _default_framebuffer(self.ctx).use()
        for name in ("fbo", "_color"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.release()
                setattr(self, name, None)

    def _release_buffers(self):
        c = getattr(self, "_corrected", None)
        if c is not None and c["vao"] is not None:
            c["vao"].release()
            c["vao"] = None
        for name in ("vao", "vbo", "ibo"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.release()
                setattr(self, name, None)
        self._vbo_bytes = self._ibo_bytes = 0

    def release(self):
        """Free every GL object this renderer holds (idempotent)."""
        if self._released:
            return
        self._release_buffers()
        self._release_fbo()
        self._release_slicer()
        if self._corrected is not None:
            self._corrected["prog"].release()
            self._corrected["tex"].release()
            self._corrected = None
        for name in ("lut_texture", "prog"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.release()
                setattr(self, name, None)
        self._released = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()

    def _check(self):
        if self._released:
            raise RenderError("this Renderer has been released")

    # ----------------------------------------------------------- stages
    def upload(self, stack, tf):
        """Upload a stack's vertices and reversed triangles, and the TF's LUT.

        Parameters
        ----------
        stack : SliceStack or any object with ``vertices`` (v, >=2),
            ``scalars`` (v,), ``triangles`` (t, 3), ``vertex_offsets`` (k+1,),
            ``plane_spacing`` (k,)
        tf : TransferFunction
            With its range set (an unset one takes the stack's scalar range).

        Returns
        -------
        TransferFunction
            The transfer function as resolved.
        """
        self._check()
        tf = resolve_tf(tf, stack)
        self._upload_lut(tf)
        verts = np.asarray(stack.vertices)
        data = np.empty((len(verts), 4), np.float32)
        with np.errstate(over="ignore"):  # values beyond float32 become inf: refused below
            data[:, 0:2] = verts[:, :2]
            data[:, 2] = vertex_t(stack, tf)
            data[:, 3] = vertex_spacing(stack)
        if not np.isfinite(data).all():  # GL would draw them silently wrong, or not at all
            bad = int(np.count_nonzero(~np.isfinite(data).all(axis=1)))
            raise RenderError(f"{bad} stack vertices have NaN or infinite positions, "
                              "scalars or spacing")
        tris = np.asarray(stack.triangles)
        if len(tris) and (tris.min() < 0 or tris.max() >= len(verts)):
            raise RenderError("stack triangles index vertices out of range")
        if len(verts) >= 2 ** 32:
            raise RenderError("stack too large for 32-bit indices")
        index = np.ascontiguousarray(tris[::-1], dtype=np.uint32)
        vb, ib = data.tobytes(), index.tobytes()
        if len(vb) > self._vbo_bytes or len(ib) > self._ibo_bytes or self.vao is None:
            self._release_buffers()
            # grow geometrically so a sequence of similar stacks reallocates rarely
            self.vbo = self.ctx.buffer(reserve=max(len(vb) * 5 // 4, 64))
            self.ibo = self.ctx.buffer(reserve=max(len(ib) * 5 // 4, 64))
            self._vbo_bytes, self._ibo_bytes = self.vbo.size, self.ibo.size
            self.vao = self.ctx.vertex_array(
                self.prog, [(self.vbo, "2f 1f 1f", "in_xy", "in_t", "in_ds")],
                index_buffer=self.ibo, index_element_size=4)
        if vb:
            self.vbo.write(vb)
        if ib:
            self.ibo.write(ib)
        self._n_indices = index.size
        self._unit = tf.unit_distance
        sp = np.asarray(stack.plane_spacing, np.float64)
        # uniform regions differ in the last bits of their widths (bounds are z0 + ds * k)
        uniform = len(sp) and float(np.ptp(sp)) <= 1e-9 * float(np.abs(sp).max())
        self._uniform_ds = float(sp.mean()) if uniform else None
        return tf

    def _upload_lut(self, tf):
        key = (tf, self.lut_size)
        if key != self._lut_key:
            self.lut_texture.write(tf.lut(self.lut_size).tobytes())
            self._lut_key = key

    def _corrected_lut_vao(self):
        """Program, vertex array and LUT of the corrected-LUT draw (uniform spacing)."""
        c = self._corrected
        if c is None:
            prog = self.ctx.program(vertex_shader=_VERTEX_SHADER,
                                    fragment_shader=_FRAGMENT_SHADER_CORRECTED_LUT)
            tex = self.ctx.texture((self.lut_size, 1), 4, dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            c = self._corrected = {"prog": prog, "tex": tex, "vao": None, "key": None}
        if c["vao"] is None:  # (released with the buffers it reads)
            c["vao"] = self.ctx.vertex_array(c["prog"], [(self.vbo, "2f 1f 4x", "in_xy", "in_t")],
                                             index_buffer=self.ibo, index_element_size=4)
        key = (self._lut_key, self._uniform_ds)
        if c["key"] != key:
            tf = self._lut_key[0]
            lut = np.asarray(tf.lut(self.lut_size), np.float64)
            a = -np.expm1(-lut[:, 3] * self._uniform_ds / tf.unit_distance)
            c["tex"].write(np.column_stack([lut[:, :3] * a[:, None], a]).astype(np.float32)
                           .tobytes())
            c["key"] = key
        return c["prog"], c["vao"], c["tex"], key

    def _begin_frame(self):
        """Bind and clear the framebuffer; premultiplied back-to-front "over" blending."""
        ctx = self.ctx
        self.fbo.use()
        ctx.viewport = (0, 0, *self.size)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = moderngl.FUNC_ADD

    def draw(self, view, *, opacity_model=DEFAULT_OPACITY_MODEL, finish=True,
             corrected_lut=False):
        """Composite the uploaded stack, back to front, in one draw call.

        ``corrected_lut``: with uniform plane spacing and the exponential model,
        fold the opacity correction into the LUT (one look-up per fragment,
        about 25% less draw time on llvmpipe; see
        ``_FRAGMENT_SHADER_CORRECTED_LUT`` for the tolerance). Ignored otherwise.
        """
        self._check()
        model = check_opacity_model(opacity_model)
        if corrected_lut and model == "exponential" and self._uniform_ds is not None \
                and self._n_indices:
            prog, vao, tex, _ = self._corrected_lut_vao()
            w, h = self.size
            hw, hh = view.half_extent(w, h)
            ctx = self.ctx
            self._begin_frame()
            prog["u_scale"].value = (1.0 / hw, 1.0 / hh)
            prog["u_offset"].value = (0.0, 0.0)
            prog["u_lut_size"].value = self.lut_size
            prog["u_lut_ds"].value = 0
            tex.use(location=0)
            vao.render(moderngl.TRIANGLES, vertices=self._n_indices)
            if finish:
                ctx.finish()
            return
        w, h = self.size
        hw, hh = view.half_extent(w, h)
        ctx = self.ctx
        self._begin_frame()
        self.prog["u_scale"].value = (1.0 / hw, 1.0 / hh)
        self.prog["u_offset"].value = (0.0, 0.0)
        self.prog["u_lut_size"].value = self.lut_size
        self.prog["u_inv_unit"].value = 1.0 / self._unit
        self.prog["u_model"].value = 0 if model == "exponential" else 1
        self.prog["u_lut"].value = 0
        self.lut_texture.use(location=0)
        if self._n_indices:
            self.vao.render(moderngl.TRIANGLES, vertices=self._n_indices)
        if finish:
            ctx.finish()

    def readback(self) -> np.ndarray:
        """(h, w, 4) float32: the framebuffer, premultiplied, row 0 at the top."""
        self._check()
        w, h = self.size
        raw = self.fbo.read(components=4, dtype=self.dtype)
        a = np.frombuffer(raw, dtype=np.float32 if self.dtype == "f4" else np.float16)
        return np.ascontiguousarray(a.reshape(h, w, 4)[::-1], dtype=np.float32)

    # ------------------------------------------------------- GPU slicing
    def _release_slicer(self):
        sl = self._slicer
        if sl is None:
            return
        for key in ("prog", "tets", "points", "ranks", "planes", "order", "commands", "vao"):
            obj = sl.get(key)
            if obj is not None:
                obj.release()
        self._slicer = None

    def _slice_state(self):
        if self._slicer is None:
            if self.ctx.version_code < 430 or \
                    "GL_ARB_shader_draw_parameters" not in self.ctx.extensions:
                raise RenderError("GPU slicing needs OpenGL 4.3 with "
                                  "ARB_shader_draw_parameters; this context is "
                                  f"{self.ctx.info.get('GL_VERSION')} "
                                  "(use slicing='cpu')")
            from .slicing import CASE_COUNT, CASE_TRIANGLES
            prog = self.ctx.program(vertex_shader=_SLICE_VERTEX_SHADER,
                                    geometry_shader=_SLICE_GEOMETRY_SHADER,
                                    fragment_shader=_FRAGMENT_SHADER)
            case = np.full((16, 2, 3), -1, np.int64)
            for code in range(16):
                case[code, :CASE_COUNT[code]] = CASE_TRIANGLES[code, :CASE_COUNT[code]]
            prog["u_case"].value = [int(x) for x in case.ravel()]
            self._slicer = {"prog": prog, "mesh_key": None}
        return self._slicer

    @staticmethod
    def _grow(sl, name, data, ctx):
        """Write ``data`` into the reusable buffer ``name``, growing it if needed."""
        b = sl.get(name)
        nbytes = max(len(data), 4)
        if b is None or b.size < nbytes:
            if b is not None:
                b.release()
            b = sl[name] = ctx.buffer(reserve=max(nbytes * 5 // 4, 64))
            if name == "order":
                if sl.get("vao") is not None:
                    sl["vao"].release()
                sl["vao"] = ctx.vertex_array(sl["prog"], [(b, "1u", "in_tet")])
        if len(data):
            b.write(data)
        return b

    def upload_mesh(self, mesh, field=None):
        """Upload a mesh for GPU slicing (done once per mesh and field).

        Tets as ``uvec4`` and points (relative to the bounds' centre, float32,
        with the raw scalar) go to storage buffers; later views upload only
        the draw plan.
        """
        self._check()
        sl = self._slice_state()
        name = mesh.field_name(field) if mesh.fields else None
        key = (id(mesh), name)
        if sl["mesh_key"] == key and sl.get("mesh_ref") is not None and sl["mesh_ref"]() is mesh:
            return
        import weakref
        if mesh.n_points >= 2 ** 32:
            raise RenderError("mesh too large for 32-bit indices")
        centre = mesh.center
        pts = np.empty((mesh.n_points, 4), np.float32)
        pts[:, :3] = mesh.points - centre
        pts[:, 3] = mesh.fields[name] if name else 0.0
        for key_, data in (("tets", np.ascontiguousarray(mesh.tets, np.uint32).tobytes()),
                           ("points", pts.tobytes())):
            b = sl.pop(key_, None)
            if b is not None:
                b.release()
            sl[key_] = self.ctx.buffer(data)
        sl.update(mesh_key=key, mesh_ref=weakref.ref(mesh), centre=centre)

    def slice_and_draw(self, mesh, view, regions, tf, *, field=None, clip=None,
                       opacity_model=DEFAULT_OPACITY_MODEL, count_triangles=False):
        """Slice on the GPU and composite, back to front (see ``render``).

        Returns
        -------
        dict
            Timings ``slice`` (the CPU's draw plan), ``upload``, ``draw``, and
            ``n_triangles`` (from a primitives query) when ``count_triangles``.
        """
        from .slicing import draw_plan
        from .spacing import make_regions
        from .zregion import ZRegions
        self._check()
        model = check_opacity_model(opacity_model)
        t0 = time.perf_counter()
        if not isinstance(regions, ZRegions):
            regions = make_regions(mesh, view, regions=regions)
        plan = draw_plan(mesh, view, regions, clip=clip)
        t1 = time.perf_counter()
        self.upload_mesh(mesh, field)
        sl = self._slicer
        ctx = self.ctx
        self._upload_lut(tf)
        centre = sl["centre"]
        d0 = float(np.dot(centre - view.focal_point, view.direction))
        planes = np.empty((regions.num_regions, 2), np.float32)
        planes[:, 0] = regions.planes - d0
        planes[:, 1] = regions.spacing
        cmd = np.zeros((len(plan.commands), 5), np.uint32)   # moderngl's indirect stride: 20 B
        cmd[:, 0] = plan.commands[:, 0]
        cmd[:, 1] = 1
        cmd[:, 2] = plan.commands[:, 1]
        cmd[:, 3] = plan.commands[:, 2]
        self._grow(sl, "ranks", plan.vertex_ranks.tobytes(), ctx)
        self._grow(sl, "planes", planes.tobytes(), ctx)
        self._grow(sl, "order", plan.tet_order.tobytes(), ctx)
        self._grow(sl, "commands", cmd.tobytes(), ctx)
        prog = sl["prog"]
        w, h = self.size
        hw, hh = view.half_extent(w, h)
        scale, offset = tf.scale_offset()
        prog["u_right"].value = tuple(float(x) for x in view.right)
        prog["u_up"].value = tuple(float(x) for x in view.view_up)
        prog["u_dir"].value = tuple(float(x) for x in view.direction)
        prog["u_focal"].value = tuple(float(x) for x in view.focal_point - centre)
        prog["u_scale"].value = (1.0 / hw, 1.0 / hh)
        prog["u_tmap"].value = (float(scale), float(offset))
        prog["u_lut_size"].value = self.lut_size
        prog["u_inv_unit"].value = 1.0 / tf.unit_distance
        prog["u_model"].value = 0 if model == "exponential" else 1
        prog["u_lut"].value = 0
        t2 = time.perf_counter()
        self._begin_frame()
        self.lut_texture.use(location=0)
        for i, key in enumerate(("tets", "points", "ranks", "planes")):
            sl[key].bind_to_storage_buffer(i)
        out = {}
        if len(cmd):
            query = ctx.query(primitives=True) if count_triangles else None
            if query is not None:
                with query:
                    sl["vao"].render_indirect(sl["commands"], mode=moderngl.POINTS,
                                              count=len(cmd))
            else:
                sl["vao"].render_indirect(sl["commands"], mode=moderngl.POINTS, count=len(cmd))
        ctx.finish()
        t3 = time.perf_counter()
        if count_triangles:
            out["n_triangles"] = int(query.primitives) if len(cmd) else 0
        out.update(slice=t1 - t0, upload=t2 - t1, draw=t3 - t2, n_planes=len(regions.planes)
                   if clip is None else int(len(regions.planes_between(*clip))),
                   n_pairs=plan.n_pairs, regions=regions)
        return out

    # ------------------------------------------------------------ frames
    def render_stack(self, stack, tf, view, *, background=DEFAULT_BACKGROUND,
                     opacity_model=DEFAULT_OPACITY_MODEL, corrected_lut=False) -> RenderResult:
        """Upload, draw and read back one stack.

        Parameters
        ----------
        stack : SliceStack (or an object with the same arrays, e.g. a decimated stack)
        tf : TransferFunction
        view : View
            The view the stack was sliced with.
        background : (3,) float
            sRGB-encoded colour behind the volume.
        opacity_model : {"exponential", "vtk-image"}

        Returns
        -------
        RenderResult
            ``seconds`` has ``upload``, ``draw``, ``readback`` and ``total``
            (``slice`` 0: the stack was given).
        """
        t0 = time.perf_counter()
        self.upload(stack, tf)
        t1 = time.perf_counter()
        self.draw(view, opacity_model=opacity_model, corrected_lut=corrected_lut)
        t2 = time.perf_counter()
        rgba = self.readback()
        t3 = time.perf_counter()
        seconds = {"slice": 0.0, "upload": t1 - t0, "draw": t2 - t1, "readback": t3 - t2,
                   "total": t3 - t0}
        bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
        return RenderResult(rgba, bg, seconds, int(len(stack.plane_spacing)),
                            int(len(stack.triangles)), {"backend": "gl"})

    def render(self, mesh, view=None, regions=None, tf=None, *, field=None, clip=None,
               method="zregion", background=DEFAULT_BACKGROUND,
               opacity_model=DEFAULT_OPACITY_MODEL, slicing="cpu",
               backend="numpy", corrected_lut=False) -> RenderResult:
        """Slice ``mesh`` and render the stack (see :func:`render`)."""
        from .slicing import slice_mesh
        from .view import View
        if view is None:
            view = View.default(mesh)
        tf = default_transfer(mesh, field) if tf is None else tf
        if tf.range is None:
            tf = tf.with_range(*_field_range(mesh, field))
        if slicing == "gpu":
            if method != "zregion":
                raise RenderError(f"GPU slicing is the z-region method, not {method!r}")
            t0 = time.perf_counter()
            out = self.slice_and_draw(mesh, view, regions, tf, field=field, clip=clip,
                                      opacity_model=opacity_model, count_triangles=True)
            t1 = time.perf_counter()
            rgba = self.readback()
            t2 = time.perf_counter()
            sec = {"slice": out["slice"], "upload": out["upload"], "draw": out["draw"],
                   "readback": t2 - t1, "total": t2 - t0}
            bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
            return RenderResult(rgba, bg, sec, out["n_planes"], out["n_triangles"],
                                {"backend": "gl", "slicing": "gpu", "tf": tf, "view": view,
                                 "n_pairs": out["n_pairs"]})
        if slicing != "cpu":
            raise RenderError(f"slicing must be 'cpu' or 'gpu', got {slicing!r}")
        t0 = time.perf_counter()
        stack = slice_mesh(mesh, view, regions, field=field, method=method, clip=clip,
                           backend=backend)
        t1 = time.perf_counter()
        res = self.render_stack(stack, tf, view, background=background,
                                opacity_model=opacity_model, corrected_lut=corrected_lut)
        sec = dict(res.seconds)
        sec["slice"] = t1 - t0
        sec["total"] = sec["total"] + sec["slice"]
        meta = dict(res.meta, stack=stack, tf=tf, view=view)
        return RenderResult(res.rgba, res.background, sec, res.n_planes, res.n_triangles, meta)


def _field_range(mesh, field):
    if not mesh.fields:
        return 0.0, 1.0
    return mesh.field_range(mesh.field_name(field))


_SHARED = {}


def shared_renderer(size=DEFAULT_IMAGE_SIZE, dtype="f4") -> Renderer:
    """A process-wide renderer (one per framebuffer dtype), resized on demand."""
    r = _SHARED.get(dtype)
    if r is None or r._released:
        r = _SHARED[dtype] = Renderer(size, dtype=dtype)
    r.resize(size)
    return r


def render(mesh, view=None, regions=None, tf=None, *, field=None, size=DEFAULT_IMAGE_SIZE,
           clip=None, method="zregion", background=DEFAULT_BACKGROUND,
           opacity_model=DEFAULT_OPACITY_MODEL, renderer=None, slicing="cpu",
           backend="numpy", corrected_lut=False) -> RenderResult:
    """Slice a mesh and composite it on the GPU: the one-call API.

    Parameters
    ----------
    mesh : TetMesh
    view : View, optional
        Default: :meth:`View.default`.
    regions : int or "nyquist" or ZRegions, optional
        Default 32 regions.
    tf : TransferFunction, optional
        Default :func:`slicer.transfer.default_transfer`; an unset range becomes the field's range.
    field : str, optional
    size : (int, int)
        (width, height).
    clip : (near, far), optional
        Slice only the planes with view depth in ``[near, far]``.
    renderer : Renderer, optional
        Default: the shared one (:func:`shared_renderer`), so repeated calls
        allocate nothing new.
    slicing : {"cpu", "gpu"}
        Where the slices are computed: by :func:`slicer.slicing.slice_mesh`
        (then uploaded), or in a geometry shader from the mesh uploaded once
        and the view's z-region draw plan (same triangles; positions in
        float32). ``n_triangles`` is then counted by a GL query.
    backend : {"numpy", "jax"}
        The CPU slicing kernel (``slicing="cpu"``).
    corrected_lut : bool
        Fold the opacity correction into the LUT when the spacing is uniform
        (``slicing="cpu"``): faster draws, within 2e-5 of the exact classification.

    Returns
    -------
    RenderResult
        ``meta`` holds the ``stack``, ``tf`` and ``view`` used.
    """
    r = renderer or shared_renderer(size)
    if renderer is not None:
        r.resize(size)
    return r.render(mesh, view, regions, tf, field=field, clip=clip, method=method,
                    background=background, opacity_model=opacity_model, slicing=slicing,
                    backend=backend, corrected_lut=corrected_lut)
