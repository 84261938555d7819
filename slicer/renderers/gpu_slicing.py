"""Slicing on the GPU: the mesh is uploaded once (storage buffers: tets, points
and scalar); per view only the vertices' plane ranks and the z-region draw
plan (:func:`slicer.slicing.draw_plan`). One point per cut tet-plane pair goes
in; the geometry shader (``shaders/slice.geom``) computes the section with the
CPU kernel's exact integer classification and emits its triangles (zero-area
ones dropped, as on the CPU); the fragment shader is the compositing one. A
perspective view compiles both with ``PERSPECTIVE``: the section is emitted
with its plane's eye depth as clip ``w`` and each fragment's slab is
``ds / cos(theta)``; planes behind the near plane are not in the draw plan.

With bricks (:mod:`slicer.model.bricks`, the ``bricks`` setting as for CPU slicing)
only the bricks whose depth range meets a plane of the frame are drawn, in one
of two ways (:attr:`GpuSlicer.draw_ranges`):

* exact pairs (the default): the CPU ranks only the touched bricks' tets and
  the draw plan is the flat one, array for array (the same image bit for bit);
* brick ranges: no per-tet work on the CPU. The tet ids in brick order are
  uploaded once per mesh, and a view draws, for every plane, one indirect
  command per run of consecutive bricks whose depth range meets it
  (:func:`slicer.slicing.brick_draw_plan`); the shader emits nothing for a tet
  the plane does not cut, so every plane gets the flat plan's triangles (in
  brick order within the plane; the image is the same bit for bit, tested).
  It draws 2-5x the pairs: it pays where the GPU's pairs are cheap and the
  CPU's planning is not (on llvmpipe the exact pairs are faster).

``"auto"`` uses bricks when the touched ones hold at most
:data:`~slicer.constants.BRICK_AUTO_MAX_OPEN` of the tets, as on the CPU.

Uses the GL objects of a :class:`~slicer.renderers.gl.Renderer`; imports no GL
module itself (constants come from the context).
"""

from __future__ import annotations

import time
import weakref

import numpy as np

from ..constants import BRICK_AUTO_MAX_OPEN, DEFAULT_OPACITY_MODEL
from ..errors import RenderError
from ..slicing import CASE_COUNT, CASE_TRIANGLES, brick_draw_plan, draw_plan, plane_range
from ..slicing.bricked import mesh_bricks, open_bricks
from ..planes.spacing import make_regions
from ..planes.regions import ZRegions
from .optics import check_opacity_model, ray_uniform

_FLAT = {"count": 0, "touched": 0, "tets_per_brick": 0}


class GpuSlicer:
    """The GPU slicing program and buffers of one renderer (made on first use).

    ``draw_ranges``: with bricks, draw whole runs of touched bricks against each
    plane instead of the exact pairs (module docstring).

    Raises
    ------
    RenderError
        The context lacks OpenGL 4.3 with ``ARB_shader_draw_parameters``.
    """

    def __init__(self, renderer):
        ctx = renderer.ctx
        if ctx.version_code < 430 or "GL_ARB_shader_draw_parameters" not in ctx.extensions:
            raise RenderError("GPU slicing needs OpenGL 4.3 with "
                              "ARB_shader_draw_parameters; this context is "
                              f"{ctx.info.get('GL_VERSION')} (use slicing='cpu')")
        self.renderer = renderer
        self.ctx = ctx
        self.draw_ranges = False
        self.prog = renderer.program("slice.vert", "composite.frag", geometry="slice.geom")
        case = np.full((16, 2, 3), -1, np.int64)
        for code in range(16):
            case[code, :CASE_COUNT[code]] = CASE_TRIANGLES[code, :CASE_COUNT[code]]
        self._case = [int(x) for x in case.ravel()]
        self.prog["u_case"].value = self._case
        self.prog_perspective = None   # (made on first use)
        self.buffers = {}
        self.mesh_key = self.mesh_ref = self.centre = None
        self.bricks_ref = None     # the Bricks whose order is in buffers["brick_order"]
        self._brick_vaos = {}      # id(program) -> vertex array over buffers["brick_order"]

    def release(self):
        """Free the program and every buffer."""
        self._release_brick_vaos()
        for key in list(self.buffers):
            obj = self.buffers.pop(key)
            if obj is not None:
                obj.release()
        for name in ("prog", "prog_perspective"):
            prog = getattr(self, name)
            if prog is not None:
                prog.release()
                setattr(self, name, None)
        for prog in self.__dict__.pop("blend_programs", {}).values():
            prog.release()

    def _blend_program(self, perspective):
        """The program compiled with ``BLEND`` (and ``PERSPECTIVE``) and its vertex
        array (made once): a blending mode's state, :mod:`.gl_blend`."""
        progs = self.__dict__.setdefault("blend_programs", {})
        if perspective not in progs:
            progs[perspective] = self.renderer.program(
                "slice.vert", "composite.frag", geometry="slice.geom",
                defines=("BLEND",) + (("PERSPECTIVE",) if perspective else ()))
            progs[perspective]["u_case"].value = self._case
        key = f"vao_blend_{int(perspective)}"
        if self.buffers.get(key) is None:
            self.buffers[key] = self.ctx.vertex_array(progs[perspective],
                                                      [(self.buffers["order"], "1u", "in_tet")])
        return progs[perspective], self.buffers[key]

    def _release_brick_vaos(self):
        for vao in self._brick_vaos.values():
            vao.release()
        self._brick_vaos.clear()

    def _brick_order(self, bricks):
        """Upload ``bricks.order`` (tet ids in brick order), once per bricks."""
        if self.bricks_ref is not None and self.bricks_ref() is bricks \
                and "brick_order" in self.buffers:
            return
        self._release_brick_vaos()
        b = self.buffers.pop("brick_order", None)
        if b is not None:
            b.release()
        order = np.ascontiguousarray(bricks.order, np.uint32)
        self.buffers["brick_order"] = self.ctx.buffer(order.tobytes() if len(order)
                                                      else bytes(4))
        self.bricks_ref = weakref.ref(bricks)

    def _brick_vao(self, prog):
        """The vertex array of ``prog`` over the brick order (made once per upload)."""
        vao = self._brick_vaos.get(id(prog))
        if vao is None:
            vao = self._brick_vaos[id(prog)] = self.ctx.vertex_array(
                prog, [(self.buffers["brick_order"], "1u", "in_tet")])
        return vao

    def plan(self, mesh, view, regions, clip=None, bricks=None):
        """``(plan, info, bricks)``: the view's :class:`~slicer.slicing.DrawPlan` (flat,
        or of the touched bricks' tets) or, with :attr:`draw_ranges`,
        :class:`~slicer.slicing.BrickPlan` (then ``bricks`` is its Bricks, else
        None), and its ``"bricks"`` record (``tets_examined``: the tets ranked
        in this frame, by the CPU, or for brick ranges classified by the GPU)."""
        br, auto = mesh_bricks(mesh, bricks)
        info = dict(_FLAT)
        if br is not None:
            k0, k1 = plane_range(regions, clip)
            limit = BRICK_AUTO_MAX_OPEN * mesh.n_tets if auto else None
            opened = open_bricks(br, view, regions, k0, k1,
                                 max_open=0 if self.draw_ranges else limit)
            info = opened.info(br)
            if not auto or info["tets_examined"] <= limit:
                if self.draw_ranges:
                    return brick_draw_plan(mesh, view, regions, br, clip=clip,
                                           opened=opened), info, br
                return draw_plan(mesh, view, regions, clip=clip, tets=opened.tets), info, None
        return (draw_plan(mesh, view, regions, clip=clip), dict(info, tets_examined=mesh.n_tets),
                None)

    def _grow(self, name, data):
        """Write ``data`` into the reusable buffer ``name``, growing it if needed."""
        sl, ctx = self.buffers, self.ctx
        b = sl.get(name)
        nbytes = max(len(data), 4)
        if b is None or b.size < nbytes:
            if b is not None:
                b.release()
            b = sl[name] = ctx.buffer(reserve=max(nbytes * 5 // 4, 64))
            if name == "order":
                for key in [k for k in sl if k.startswith("vao")]:
                    sl.pop(key).release()
                sl["vao"] = ctx.vertex_array(self.prog, [(b, "1u", "in_tet")])
        if len(data):
            b.write(data)
        return b

    def _perspective_program(self):
        """The program compiled with ``PERSPECTIVE`` and its vertex array (made once)."""
        if self.prog_perspective is None:
            self.prog_perspective = self.renderer.program(
                "slice.vert", "composite.frag", geometry="slice.geom", defines=("PERSPECTIVE",))
            self.prog_perspective["u_case"].value = self._case
        sl = self.buffers
        if sl.get("vao_perspective") is None:
            sl["vao_perspective"] = self.ctx.vertex_array(self.prog_perspective,
                                                          [(sl["order"], "1u", "in_tet")])
        return self.prog_perspective, sl["vao_perspective"]

    def upload_mesh(self, mesh, field=None):
        """Upload a mesh (done once per mesh and field).

        Tets as ``uvec4`` and points (relative to the bounds' centre, float32,
        with the raw scalar) go to storage buffers; later views upload only
        the draw plan.
        """
        name = mesh.field_name(field) if mesh.fields else None
        key = (id(mesh), name)
        if self.mesh_key == key and self.mesh_ref is not None and self.mesh_ref() is mesh:
            return
        if mesh.n_points >= 2 ** 32:
            raise RenderError("mesh too large for 32-bit indices")
        centre = mesh.center
        pts = np.empty((mesh.n_points, 4), np.float32)
        pts[:, :3] = mesh.points - centre
        pts[:, 3] = mesh.fields[name] if name else 0.0
        for key_, data in (("tets", np.ascontiguousarray(mesh.tets, np.uint32).tobytes()),
                           ("points", pts.tobytes())):
            b = self.buffers.pop(key_, None)
            if b is not None:
                b.release()
            self.buffers[key_] = self.ctx.buffer(data)
        self.mesh_key, self.mesh_ref, self.centre = key, weakref.ref(mesh), centre

    def slice_and_draw(self, mesh, view, regions, tf, *, field=None, clip=None,
                       opacity_model=DEFAULT_OPACITY_MODEL, count_triangles=False,
                       blending="composite", bricks=None, spacing=None):
        """Slice on the GPU and composite into the renderer's framebuffer, back to front
        (another ``blending``: its state, :meth:`Renderer.read_state`, :mod:`.gl_blend`).

        ``bricks``: ``"auto"``, 0 (flat) or N tets a brick (None: the setting in
        force, :func:`slicer.slicing.bricks_setting`). ``spacing``: (k,) slab
        thickness of each plane instead of the regions' widths (a subset of
        planes drawn with its own spacing, as a stack's ``plane_spacing``).

        Returns
        -------
        dict
            Timings ``slice`` (the CPU's draw plan), ``upload``, ``draw``;
            ``n_planes``, ``n_pairs``, ``regions``, ``bricks`` (the ``"bricks"``
            record with ``tets_examined``); and ``n_triangles`` (from a
            primitives query) when ``count_triangles``.
        """
        r = self.renderer
        r._check()
        model = check_opacity_model(opacity_model)
        t0 = time.perf_counter()
        if not isinstance(regions, ZRegions):
            regions = make_regions(mesh, view, regions=regions)
        clip = view.clip_range(clip)
        plan, info, br = self.plan(mesh, view, regions, clip, bricks)
        bricked = br is not None    # brick ranges (exact pairs: a DrawPlan, as flat)
        t1 = time.perf_counter()
        self.upload_mesh(mesh, field)
        if bricked:
            self._brick_order(br)
        ctx = self.ctx
        r._upload_lut(tf)
        d0 = float(np.dot(self.centre - view.focal_point, view.direction))
        planes = np.empty((regions.num_regions, 2), np.float32)
        planes[:, 0] = regions.planes - d0
        planes[:, 1] = regions.spacing if spacing is None else spacing
        cmd = np.zeros((len(plan.commands), 5), np.uint32)   # moderngl's indirect stride: 20 B
        cmd[:, 0] = plan.commands[:, 0]
        cmd[:, 1] = 1
        cmd[:, 2] = plan.commands[:, 1]
        cmd[:, 3] = plan.commands[:, 2]
        self._grow("ranks", plan.vertex_ranks.tobytes())
        self._grow("planes", planes.tobytes())
        if not bricked or "order" not in self.buffers:   # (the programs' vertex arrays)
            self._grow("order", b"" if bricked else plan.tet_order.tobytes())
        self._grow("commands", cmd.tobytes())
        w, h = r.size
        hw, hh = view.half_extent(w, h)
        blend = blending != "composite"
        if view.perspective:
            prog, vao = self._blend_program(True) if blend else self._perspective_program()
            self._grow("eye", view.eye_depth(regions.planes).astype(np.float32).tobytes())
            prog["u_scale"].value = (view.distance / hw, view.distance / hh)
            prog["u_near2"].value = view.near_distance     # twice the matrix's near plane
            prog["u_ray"].value = ray_uniform(view, w, h)
        else:
            prog, vao = self._blend_program(False) if blend else (self.prog, self.buffers["vao"])
            prog["u_scale"].value = (1.0 / hw, 1.0 / hh)
        if bricked:
            vao = self._brick_vao(prog)
        scale, offset = tf.scale_offset()
        prog["u_right"].value = tuple(float(x) for x in view.right)
        prog["u_up"].value = tuple(float(x) for x in view.view_up)
        prog["u_dir"].value = tuple(float(x) for x in view.direction)
        prog["u_focal"].value = tuple(float(x) for x in view.focal_point - self.centre)
        prog["u_tmap"].value = (float(scale), float(offset))
        prog["u_lut_size"].value = r.lut_size
        for name, value in (("u_inv_unit", 1.0 / tf.unit_distance),
                            ("u_model", 0 if model == "exponential" else 1)):
            if prog.get(name, None) is not None:   # (absent in BLEND)
                prog[name].value = value
        prog["u_lut"].value = 0
        t2 = time.perf_counter()
        r._begin_frame()
        if blend:
            r.blend_state(prog, blending)
        r.lut_texture.use(location=0)
        sl = self.buffers
        for i, key in enumerate(("tets", "points", "ranks", "planes", "eye")[
                :5 if view.perspective else 4]):
            sl[key].bind_to_storage_buffer(i)
        out = {}
        if len(cmd):
            query = ctx.query(primitives=True) if count_triangles else None
            if query is not None:
                with query:
                    vao.render_indirect(sl["commands"], mode=ctx.POINTS, count=len(cmd))
            else:
                vao.render_indirect(sl["commands"], mode=ctx.POINTS, count=len(cmd))
        ctx.finish()
        t3 = time.perf_counter()
        if count_triangles:
            out["n_triangles"] = int(query.primitives) if len(cmd) else 0
        out.update(slice=t1 - t0, upload=t2 - t1, draw=t3 - t2, n_planes=len(regions.planes)
                   if clip is None else int(len(regions.planes_between(*clip))),
                   n_pairs=plan.n_pairs, regions=regions, bricks=info)
        return out
