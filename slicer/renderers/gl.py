"""OpenGL compositing of slice stacks (moderngl, headless EGL): the only module
that imports moderngl. Shaders are the ``.glsl`` files of ``shaders/``.

The whole stack is uploaded once (one interleaved float32 vertex buffer: view
x, y, the unclamped normalised scalar ``t``, the slab thickness ``ds``; one
uint32 index buffer of the stack's triangles **in reverse order**, so one
draw call submits the farthest plane first: GL blends in submission order,
which is back to front); each fragment classifies ``t`` through the transfer
function's LUT (post-classification) and blends premultiplied ``over`` into a
float RGBA framebuffer. A perspective view adds each vertex's eye depth to
the buffer and draws with the view's perspective matrix and per-fragment
``ds / cos(theta)`` (the shaders compiled with ``PERSPECTIVE`` defined). The
optical model is ``docs/optics.md``.

A new time step of the same stack needs only new scalars:
:meth:`Renderer.upload_scalars` (:mod:`.gl_scalars`) writes them into a buffer
of their own (``docs/timeseries.md``).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from ..constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, DEFAULT_OPACITY_MODEL, \
    LUT_SIZE, SLICING_DEVICES
from ..errors import RenderError
from ..memory import check_fits, frame_bytes
from ..images import check_size
from .optics import check_opacity_model, front_triangles, perspective_matrix, ray_uniform, \
    resolve_tf, vertex_depth, vertex_spacing, vertex_t
from .gl_blend import BlendModes
from .gl_scalars import ScalarUpdates
from .result import RenderResult

try:
    import moderngl
except ImportError as exc:  # pragma: no cover - moderngl is a dependency
    moderngl = None
    _IMPORT_ERROR = exc
else:
    _IMPORT_ERROR = None

#: Debian packages that provide a headless OpenGL context (Mesa's EGL).
SYSTEM_PACKAGES = ("libegl1", "libgl1-mesa-dri")

_SHADERS = Path(__file__).with_name("shaders")
_THREAD = threading.local()   # .context: the calling thread's context
_CONTEXT_ERROR = None


def shader(name, defines=()) -> str:
    """The source of ``shaders/<name>`` (e.g. ``composite.frag``), with a
    ``#define`` after the ``#version`` line for each name in ``defines``."""
    text = (_SHADERS / name).read_text()
    if not defines:
        return text
    version, _, rest = text.partition("\n")
    return "\n".join([version] + [f"#define {d}" for d in defines] + [rest])


def get_context():
    """The calling thread's headless OpenGL context, created once and reused.

    A context is current in one thread only, so each thread that renders (the
    interactive viewer's GL thread, a worker's task thread) gets its own; in a
    single-threaded program this is one context for the process. EGL first
    (``moderngl.create_standalone_context(backend="egl")``), then moderngl's
    default backend.

    Raises
    ------
    RenderError
        When no context can be made; the message names the system packages.
    """
    global _CONTEXT_ERROR
    ctx = getattr(_THREAD, "context", None)
    if ctx is not None:
        if _alive(ctx):
            return ctx
        # another OpenGL user in this process (VTK's render windows, e.g. a
        # pyvista.Plotter) invalidated it: its objects are gone, start afresh
        me = threading.get_ident()
        for key in [k for k in _SHARED if k[0] == me]:
            del _SHARED[key]
        _DEFAULT_FBO.pop(id(ctx), None)
        _release_dead(ctx)
        _THREAD.context = None
    if moderngl is None:
        raise RenderError(f"moderngl is not importable ({_IMPORT_ERROR}); pip install moderngl")
    errors = []
    for kwargs in ({"backend": "egl"}, {}):
        try:
            _THREAD.context = moderngl.create_standalone_context(require=330, **kwargs)
            return _THREAD.context
        except Exception as exc:  # moderngl raises bare Exceptions here
            errors.append(f"{kwargs.get('backend', 'default')}: {exc}")
    _CONTEXT_ERROR = "; ".join(errors)
    raise RenderError("no OpenGL 3.3 context could be created (" + _CONTEXT_ERROR + "). "
                      "A headless one needs Mesa's EGL; on Debian/Ubuntu: apt-get install "
                      + " ".join(SYSTEM_PACKAGES))


def _release_dead(ctx) -> None:
    """Mark an invalidated context released, so that no stale object counts as live."""
    try:
        ctx.release()
    except Exception:  # its EGL display may be gone already; nothing left to free
        ctx.mglo = moderngl.mgl.InvalidObject()


def _alive(ctx) -> bool:
    """Whether ``ctx`` can still make objects (a 4-byte buffer, made and freed)."""
    try:
        ctx.buffer(reserve=4).release()
    except Exception:  # moderngl.Error: no current context behind it any more
        return False
    return True
def release_context():
    """Release the calling thread's shared renderers and its context (a thread
    that is about to end calls this; the next :func:`get_context` makes a new one)."""
    ctx = getattr(_THREAD, "context", None)
    if ctx is None:
        return
    me = threading.get_ident()
    for key in [k for k in _SHARED if k[0] == me]:
        _SHARED.pop(key).release()
    fb = _DEFAULT_FBO.pop(id(ctx), None)
    if fb is not None:
        fb.release()
    ctx.release()
    _THREAD.context = None


def live_objects() -> int:
    """How many moderngl objects (buffers, textures, programs, framebuffers,
    vertex arrays, contexts ...) are alive and not released, in every thread:
    a leak check for long-running processes such as the viewer."""
    import gc
    n = 0
    for o in gc.get_objects():
        if type(o).__module__ == "moderngl" and hasattr(o, "mglo") and \
                type(o.mglo).__name__ != "InvalidObject":
            n += 1
    return n


def gl_max_size(ctx=None) -> tuple[int, int]:
    """(width, height): the largest framebuffer the context can make and draw into
    (the smaller of ``GL_MAX_RENDERBUFFER_SIZE`` and ``GL_MAX_VIEWPORT_DIMS``)."""
    ctx = ctx or get_context()
    rb = int(ctx.info.get("GL_MAX_RENDERBUFFER_SIZE") or 16384)
    vp = ctx.info.get("GL_MAX_VIEWPORT_DIMS") or (rb, rb)
    return min(rb, int(vp[0])), min(rb, int(vp[1]))


def gl_limits(ctx=None) -> dict:
    """The context's limits a renderer must respect, queried (never assumed):
    ``max_element_index`` (largest vertex index one draw may use),
    ``max_texture_size`` (the LUT's width), ``max_ssbo_bytes`` (a storage
    buffer, GPU slicing) and ``max_texture_buffer`` (texels)."""
    info = (ctx or get_context()).info
    return {"max_element_index": int(info.get("GL_MAX_ELEMENT_INDEX") or 2 ** 24 - 1),
            "max_texture_size": int(info.get("GL_MAX_TEXTURE_SIZE") or 1024),
            "max_ssbo_bytes": int(info.get("GL_MAX_SHADER_STORAGE_BLOCK_SIZE") or 2 ** 24),
            "max_texture_buffer": int(info.get("GL_MAX_TEXTURE_BUFFER_SIZE") or 65536)}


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


class Renderer(ScalarUpdates, BlendModes):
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
        self.limits = gl_limits(self.ctx)
        if self.lut_size > self.limits["max_texture_size"]:
            raise RenderError(f"a LUT of {self.lut_size} entries exceeds this context's "
                              f"GL_MAX_TEXTURE_SIZE of {self.limits['max_texture_size']}")
        self._released = False
        self.prog = self.program("composite.vert", "composite.frag")
        self.lut_texture = self.ctx.texture((self.lut_size, 1), 4, dtype="f4")
        self.lut_texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._lut_key = None
        self.vbo = self.ibo = self.vao = None
        self._vbo_bytes = self._ibo_bytes = 0
        self._n_indices = 0
        self.fbo = self._color = None
        self.size = None
        self._gpu = None           # GPU slicing (gpu_slicing.GpuSlicer, lazy)
        self._corrected = None     # corrected-LUT draw: program, texture, vertex array (lazy)
        self._perspective = None   # perspective draw: program, vertex array (lazy)
        self._uploaded_perspective = False
        self._uniform_ds = None
        self._tbo = self._split = None  # scalars-only updates: t buffer, vertex arrays
        self._scalars_apart = False     # draw t from the t buffer
        self._n_vertices = 0
        self.uploads = 0                # stacks uploaded so far (scalar updates check it)
        self.resize(size)

    def program(self, vertex, fragment, geometry=None, defines=()):
        """A GL program from the files ``shaders/<vertex>``, ``<fragment>`` (and
        ``<geometry>``), compiled in this renderer's context with ``defines``."""
        return self.ctx.program(vertex_shader=shader(vertex, defines),
                                fragment_shader=shader(fragment, defines),
                                geometry_shader=None if geometry is None
                                else shader(geometry, defines))

    # ------------------------------------------------------------ lifetime
    def resize(self, size):
        """Set the image size, reallocating the framebuffer if it changes.

        Raises
        ------
        RenderError
            A side above the context's ``GL_MAX_RENDERBUFFER_SIZE`` /
            ``GL_MAX_VIEWPORT_DIMS``, or a frame that cannot fit in memory.
        """
        size = check_size(size, RenderError)
        if size == self.size:
            return
        limit = gl_max_size(self.ctx)
        if size[0] > limit[0] or size[1] > limit[1]:
            raise RenderError(f"image size {size[0]}x{size[1]} exceeds this OpenGL context's "
                              f"maximum of {limit[0]}x{limit[1]} "
                              f"({self.ctx.info.get('GL_RENDERER', 'unknown renderer')})")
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
        self._release_scalars()
        self._release_variants()
        for c in (getattr(self, "_corrected", None), getattr(self, "_perspective", None)):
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
        self._release_variants(programs=True)
        if self._gpu is not None:
            self._gpu.release()
            self._gpu = None
        if self._corrected is not None:
            self._corrected["prog"].release()
            self._corrected["tex"].release()
            self._corrected = None
        if self._perspective is not None:
            self._perspective["prog"].release()
            self._perspective = None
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
    def upload(self, stack, tf, view=None, *, spacing=None):
        """Upload a stack's vertices and reversed triangles, and the TF's LUT.

        Parameters
        ----------
        stack : SliceStack or any object with ``vertices`` (v, >=2),
            ``scalars`` (v,), ``triangles`` (t, 3), ``vertex_offsets`` (k+1,),
            ``plane_spacing`` (k,)
        tf : TransferFunction
            With its range set (an unset one takes the stack's scalar range).
        view : View, optional
            Needed for a perspective view (draw it with the same one): each
            vertex gets its eye depth, and planes behind the near plane are
            left out. A parallel view (or None) uploads the stack as it is.
        spacing : (k,) float, optional
            The plane spacing of the whole frame, which decides whether the
            corrected LUT applies (uniform spacing) and its slab (default: the
            stack's; a streamed window passes the whole stack's).

        Returns
        -------
        TransferFunction
            The transfer function as resolved.
        """
        self._check()
        tf = resolve_tf(tf, stack)
        self._upload_lut(tf)
        verts = np.asarray(stack.vertices)
        persp = view is not None and view.perspective
        data = np.empty((len(verts), 5 if persp else 4), np.float32)
        with np.errstate(over="ignore"):  # values beyond float32 become inf: refused below
            data[:, 0:2] = verts[:, :2]
            data[:, 2] = vertex_t(stack, tf)
            data[:, 3] = vertex_spacing(stack)
            if persp:
                data[:, 4] = eye = view.eye_depth(vertex_depth(stack))
        if not np.isfinite(data).all():  # GL would draw them silently wrong, or not at all
            bad = int(np.count_nonzero(~np.isfinite(data).all(axis=1)))
            raise RenderError(f"{bad} stack vertices have NaN or infinite positions, "
                              "scalars or spacing")
        tris = np.asarray(stack.triangles)
        if len(tris) and (tris.min() < 0 or tris.max() >= len(verts)):
            raise RenderError("stack triangles index vertices out of range")
        if len(verts) > min(2 ** 32, self.limits["max_element_index"] + 1):
            raise RenderError(f"{len(verts):,} stack vertices exceed this context's largest "
                              f"index ({self.limits['max_element_index']:,}): render it "
                              "streamed (slicer.renderers.stream), which splits it")
        drawn = front_triangles(stack, eye, view) if persp else None
        if drawn is not None:
            tris = np.take(tris, drawn, axis=0)
        self._drawn = drawn   # the triangles uploaded (None: all), for their shading
        index = np.ascontiguousarray(tris[::-1], dtype=np.uint32)
        vb, ib = data.nbytes, index.nbytes  # written from the arrays: no bytes copies
        if vb > self._vbo_bytes or ib > self._ibo_bytes or self.vbo is None:
            self._release_buffers()
            # grow geometrically so a sequence of similar stacks reallocates rarely
            self.vbo = self.ctx.buffer(reserve=max(vb * 5 // 4, 64))
            self.ibo = self.ctx.buffer(reserve=max(ib * 5 // 4, 64))
            self._vbo_bytes, self._ibo_bytes = self.vbo.size, self.ibo.size
        if not persp and self.vao is None:  # (the perspective one is made by its draw)
            self.vao = self.ctx.vertex_array(
                self.prog, [(self.vbo, "2f 1f 1f", "in_xy", "in_t", "in_ds")],
                index_buffer=self.ibo, index_element_size=4)
        if vb:
            self.vbo.write(data)
        if ib:
            self.ibo.write(index)
        self._n_indices = index.size
        self._uploaded_perspective = persp
        self._n_vertices = len(verts)
        self._scalars_apart = False
        self.uploads += 1
        self._unit = tf.unit_distance
        sp = np.asarray(stack.plane_spacing if spacing is None else spacing, np.float64)
        # uniform regions differ in the last bits of their widths (bounds are z0 + ds * k)
        uniform = len(sp) and float(np.ptp(sp)) <= 1e-9 * float(np.abs(sp).max())
        self._uniform_ds = float(sp.mean()) if uniform else None
        return tf

    def _upload_lut(self, tf):
        key = (tf, self.lut_size)
        if key != self._lut_key:
            self.lut_texture.write(tf.lut(self.lut_size).tobytes())
            self._lut_key = key
            return self.lut_size * 16
        return 0

    def _corrected_lut_vao(self):
        """Program, vertex array and LUT of the corrected-LUT draw (uniform spacing)."""
        c = self._corrected
        if c is None:
            prog = self.program("composite.vert", "corrected_lut.frag")
            tex = self.ctx.texture((self.lut_size, 1), 4, dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            c = self._corrected = {"prog": prog, "tex": tex, "vao": None, "key": None}
        if c["vao"] is None:  # (released with the buffers it reads)
            c["vao"] = self.ctx.vertex_array(c["prog"], [(self.vbo, "2f 1f 4x", "in_xy", "in_t")],
                                             index_buffer=self.ibo, index_element_size=4)
        vao = self._split_vao("corrected", c["prog"]) if self._scalars_apart else c["vao"]
        key = (self._lut_key, self._uniform_ds)
        if c["key"] != key:
            tf = self._lut_key[0]
            lut = np.asarray(tf.lut(self.lut_size), np.float64)
            a = -np.expm1(-lut[:, 3] * self._uniform_ds / tf.unit_distance)
            c["tex"].write(np.column_stack([lut[:, :3] * a[:, None], a]).astype(np.float32)
                           .tobytes())
            c["key"] = key
        return c["prog"], vao, c["tex"], key

    def _begin_frame(self, clear=True):
        """Bind (and clear) the framebuffer; premultiplied back-to-front "over" blending."""
        ctx = self.ctx
        self.fbo.use()
        ctx.viewport = (0, 0, *self.size)
        if clear:
            self.fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = moderngl.FUNC_ADD

    def draw(self, view, *, opacity_model=DEFAULT_OPACITY_MODEL, finish=True,
             corrected_lut=False, clear=True):
        """Composite the uploaded stack, back to front, in one draw call.

        ``clear=False`` composites onto what the framebuffer holds (the nearer
        windows of a streamed frame go over the farther ones drawn before).

        ``corrected_lut``: with uniform plane spacing and the exponential model,
        fold the opacity correction into the LUT (one look-up per fragment,
        about 25% less draw time on llvmpipe; see
        ``shaders/corrected_lut.frag`` for the tolerance). Ignored otherwise.
        """
        self._check()
        model = check_opacity_model(opacity_model)
        if view.perspective != self._uploaded_perspective:
            raise RenderError("draw with the view the stack was uploaded with "
                              "(Renderer.upload(stack, tf, view) for a perspective view)")
        if view.perspective:
            self._draw_perspective(view, model, finish, clear)
            return
        if corrected_lut and model == "exponential" and self._uniform_ds is not None \
                and self._n_indices:
            prog, vao, tex, _ = self._corrected_lut_vao()
            w, h = self.size
            hw, hh = view.half_extent(w, h)
            ctx = self.ctx
            self._begin_frame(clear)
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
        self._begin_frame(clear)
        self.prog["u_scale"].value = (1.0 / hw, 1.0 / hh)
        self.prog["u_offset"].value = (0.0, 0.0)
        self.prog["u_lut_size"].value = self.lut_size
        self.prog["u_inv_unit"].value = 1.0 / self._unit
        self.prog["u_model"].value = 0 if model == "exponential" else 1
        self.prog["u_lut"].value = 0
        self.lut_texture.use(location=0)
        vao = self._split_vao("composite", self.prog) if self._scalars_apart else self.vao
        if self._n_indices:
            vao.render(moderngl.TRIANGLES, vertices=self._n_indices)
        if finish:
            ctx.finish()

    def _draw_perspective(self, view, model, finish, clear=True):
        """The draw of :meth:`draw` for a perspective view (per-fragment ``ds / cos``;
        the corrected LUT does not apply: the opacity varies per pixel)."""
        c = self._perspective
        if c is None:
            c = self._perspective = {"prog": self.program("composite.vert", "composite.frag",
                                                          defines=("PERSPECTIVE",)), "vao": None}
        prog = c["prog"]
        if c["vao"] is None:
            c["vao"] = self.ctx.vertex_array(
                prog, [(self.vbo, "2f 1f 1f 1f", "in_xy", "in_t", "in_ds", "in_eye")],
                index_buffer=self.ibo, index_element_size=4)
        self._begin_frame(clear)
        w, h = self.size
        prog["u_projection"].write(perspective_matrix(view, w, h).T.astype(np.float32).tobytes())
        prog["u_ray"].value = ray_uniform(view, w, h)
        prog["u_lut_size"].value = self.lut_size
        prog["u_inv_unit"].value = 1.0 / self._unit
        prog["u_model"].value = 0 if model == "exponential" else 1
        prog["u_lut"].value = 0
        self.lut_texture.use(location=0)
        vao = self._split_vao("perspective", prog) if self._scalars_apart else c["vao"]
        if self._n_indices:
            vao.render(moderngl.TRIANGLES, vertices=self._n_indices)
        if finish:
            self.ctx.finish()

    def readback(self) -> np.ndarray:
        """(h, w, 4) float32: the framebuffer, premultiplied, row 0 at the top."""
        self._check()
        w, h = self.size
        raw = self.fbo.read(components=4, dtype=self.dtype)
        a = np.frombuffer(raw, dtype=np.float32 if self.dtype == "f4" else np.float16)
        return np.ascontiguousarray(a.reshape(h, w, 4)[::-1], dtype=np.float32)

    # ------------------------------------------------------- GPU slicing
    def gpu_slicer(self):
        """The GPU slicing state of this renderer (:class:`~.gpu_slicing.GpuSlicer`)."""
        self._check()
        if self._gpu is None:
            from .gpu_slicing import GpuSlicer
            self._gpu = GpuSlicer(self)
        return self._gpu

    # ------------------------------------------------------------ frames
    def render_stack(self, stack, view, tf, *, background=DEFAULT_BACKGROUND,
                     opacity_model=DEFAULT_OPACITY_MODEL, corrected_lut=False,
                     blending="composite", shading=None) -> RenderResult:
        """Upload, draw and read back one stack (another ``blending`` or a
        ``shading``: :meth:`render_variant`, :mod:`.gl_blend`).

        Parameters
        ----------
        stack : SliceStack (or an object with the same arrays, e.g. a decimated stack)
        view : View
            The view the stack was sliced with.
        tf : TransferFunction
        background : (3,) float
            sRGB-encoded colour behind the volume.
        opacity_model : {"exponential", "vtk-image"}

        Returns
        -------
        RenderResult
            ``seconds`` has ``upload``, ``draw``, ``readback`` and ``total``
            (``slice`` 0: the stack was given).
        """
        if blending != "composite" or shading is not None:
            return self.render_variant(stack, view, tf, blending=blending, shading=shading,
                                       background=background, opacity_model=opacity_model)
        t0 = time.perf_counter()
        self.upload(stack, tf, view)
        t1 = time.perf_counter()
        self.draw(view, opacity_model=opacity_model, corrected_lut=corrected_lut)
        t2 = time.perf_counter()
        rgba = self.readback()
        t3 = time.perf_counter()
        seconds = {"slice": 0.0, "upload": t1 - t0, "draw": t2 - t1, "readback": t3 - t2,
                   "total": t3 - t0}
        return RenderResult(rgba, _rgb(background), seconds, int(len(stack.plane_spacing)),
                            int(len(stack.triangles)), {"renderer": "gl"})

    def render(self, mesh, view, tf, regions=None, *, field=None, clip=None,
               method="zregion", background=DEFAULT_BACKGROUND,
               opacity_model=DEFAULT_OPACITY_MODEL, slicing="cpu",
               backend="numpy", corrected_lut=False, bricks=None) -> RenderResult:
        """Slice ``mesh`` and render the stack (``tf`` with its range set).

        ``slicing="cpu"``: by :func:`slicer.slicing.slice_mesh` (``method``,
        ``backend``), then uploaded; ``"gpu"``: in a geometry shader
        (:mod:`.gpu_slicing`; the z-region method, positions in float32,
        ``n_triangles`` from a GL query). ``bricks``: ``"auto"``, 0 or N (None: the
        setting in force, :func:`slicer.slicing.bricks_setting`); either way the
        result's ``meta["bricks"]`` is the ``"bricks"`` record with ``tets_examined``.
        """
        if slicing not in SLICING_DEVICES:
            raise RenderError(f"slicing must be one of {', '.join(SLICING_DEVICES)}, "
                              f"got {slicing!r}")
        if slicing == "gpu":
            if method != "zregion":
                raise RenderError(f"GPU slicing is the z-region method, not {method!r}")
            t0 = time.perf_counter()
            out = self.gpu_slicer().slice_and_draw(mesh, view, regions, tf, field=field,
                                                   clip=clip, opacity_model=opacity_model,
                                                   count_triangles=True, bricks=bricks)
            t1 = time.perf_counter()
            rgba = self.readback()
            t2 = time.perf_counter()
            sec = {"slice": out["slice"], "upload": out["upload"], "draw": out["draw"],
                   "readback": t2 - t1, "total": t2 - t0}
            return RenderResult(rgba, _rgb(background), sec, out["n_planes"],
                                out["n_triangles"],
                                {"renderer": "gl", "slicing": "gpu", "tf": tf, "view": view,
                                 "n_pairs": out["n_pairs"], "bricks": out["bricks"]})
        from ..slicing import slice_mesh
        t0 = time.perf_counter()
        stack = slice_mesh(mesh, view, regions, field=field, method=method,
                           clip=view.clip_range(clip), backend=backend, bricks=bricks)
        t1 = time.perf_counter()
        res = self.render_stack(stack, view, tf, background=background,
                                opacity_model=opacity_model, corrected_lut=corrected_lut)
        return res.with_slicing(t1 - t0, stack=stack, tf=tf, view=view)


def _rgb(background):
    return tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))


_SHARED = {}   # (thread id, dtype) -> Renderer


def shared_renderer(size=DEFAULT_IMAGE_SIZE, dtype="f4") -> Renderer:
    """A renderer shared by the calling thread's callers (one per framebuffer
    dtype, in that thread's context), resized on demand."""
    key = (threading.get_ident(), dtype)
    r = _SHARED.get(key)
    if r is not None and not _alive(r.ctx):
        get_context()  # a new context (and no shared renderers) after an invalidated one
        r = None
    if r is None or r._released:
        r = _SHARED[key] = Renderer(size, dtype=dtype)
    r.resize(size)
    return r
