"""What the viewer's GL thread (:mod:`.glthread`) does: slice, draw and read back
every frame.

An EGL context is current in one thread only and ``img_cols_rows`` of
trame-rca would run a frame on the event loop (stalling the websocket), so
frames are made here, on one thread that owns a
:class:`slicer.renderers.gl.Renderer` (its own context, see
:func:`slicer.renderers.gl.get_context`), and handed to the loop as futures.
What each job does is :mod:`.scheduler`'s; the planes are :mod:`.ladder`'s.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, replace

import numpy as np

from ..memory import available_bytes
from ..constants import MEMORY_FRACTION, OFF_LADDER_FILL
from ..planes.progressive import merge_stacks, voronoi_spacing
from ..images import over_background, to_uint8
from ..slicing import bricks_setting, slice_mesh
from ..planes.spacing import depth_range, nyquist_count
from ..model.stack import SliceStack, StackBuilder
from ..planes.regions import ZRegions
from ..renderers.result import RenderResult
from . import lodadapter
from .delta_e import DELTA_E_REPLANS, DeltaETarget
from .gpu_view import GpuViews
from .ladder import Ladder
from .scheduler import Result

log = logging.getLogger("slicer.viewer")

#: Share of the memory available that the viewer's slices may take; a stack is
#: held with its predecessor while a pass merges (and the GL upload copies it).
VIEWER_MEMORY_SHARE = 0.25


#: Planes a view's slices need before their triangles per plane may re-plan
#: its still target (fewer planes estimate it poorly).
REPLAN_PLANES = 9

#: Triangles of the sample whose decimation is timed once to seed the cost.
CALIBRATION_TRIANGLES = 50_000


class Cancelled(Exception):
    """A job became stale between two of its stages."""


@dataclass
class Frame:
    """A finished frame: the image and what made it."""

    image: np.ndarray          # (h, w, 3) uint8
    result: Result
    ladder: Ladder | None = None
    bounds: np.ndarray | None = None   # region bounds of an adaptive still stack


class FrameMaker(DeltaETarget, GpuViews):
    """The frames of one mesh; every method runs on the GL thread.

    Parameters
    ----------
    mesh : TetMesh
    renderer : slicer.renderers.gl.Renderer, optional
        Made (in the calling thread) on first use when not given.
    series : TimeSeries, optional
        The series ``mesh`` is step ``step`` of: a request for another step
        re-interpolates the slices (:meth:`set_step`).
    step : int, optional
    bricks : "auto", 0 or int, optional
        The slicing's bricks (the frame's scene's ``[slicing] bricks``, as
        :func:`slicer.pipeline.frame.render_frame` uses it; None: ``"auto"``).
    """

    def __init__(self, mesh, renderer=None, *, series=None, step=None, bricks=None):
        self.mesh = mesh
        self.bricks = bricks
        self.renderer = renderer
        self.series = series
        self.step = step
        self.stack_moves = False   # the slices are of a deforming step's points
        self.series_lock = threading.Lock()   # a TimeSeries is read by one thread at a time
        self.view_v = None
        self.ladder = None
        self.stack = None          # the view's slices at level ``level``
        self.level = None
        self.lod_stack = None      # a decimated level of ``stack`` (level 0), or None
        self.lod_reduction = None
        self.last = None           # (look_v, level, lod, image, exact, rgba) last drawn
        self._rgba = None
        self.fixed_lod = {}        # id(stack) -> decimated copy (fixed LoD mode)
        self.dense_tpp = None      # triangles per plane of the last stack at level <= 1
        self._calibration = None   # (sample, decimated sample) for the draw probe
        self.bounds = None         # region bounds of the view's adaptive still stack
        self.plan_tpp = None       # triangles per plane the view's ladder was planned with
        self.replanned = False
        self.de_want = None        # planes a ΔE target needs (the last prediction)
        self.de_pred = None        # (predicted mean ΔE, planes) of a pass of this view
        self.de_replans = 0
        self.gpu_view = False      # the view was sliced on the GPU: no slices kept yet
        self._uploaded = None      # (renderer, its uploads, geometry arrays, view) drawn last
        self.scalar_uploads = 0    # draws that uploaded only new scalars (a time step)
        self.off_ladder = False    # the view's slices are uniform planes, no ladder level

    # ------------------------------------------------------------ helpers
    def _renderer(self, size):
        if self.renderer is None:
            from ..renderers.gl import Renderer
            self.renderer = Renderer(size)
        self.renderer.resize(size)
        return self.renderer

    def release(self):
        """Free the GL objects (call on the GL thread)."""
        if self.renderer is not None:
            self.renderer.release()
            self.renderer = None
        self.stack = self.lod_stack = self.last = self._calibration = None
        self._uploaded, self.off_ladder = None, False
        self.fixed_lod.clear()

    def target(self, request, view, tpp, stack=None):
        """(planes, capped): the still target of ``request`` at ``view``, and
        whether a cap (planes, triangles, memory) set it. ``tpp``: triangles
        per plane; ``stack``: slices whose bytes per plane size the memory cap
        (default the current ones)."""
        q = request.quality
        want = nyquist_count(self.mesh, view) if q in ("nyquist", "adaptive", "delta_e") \
            else int(q)
        if q == "delta_e" and self.de_want is not None:   # at most the Nyquist count
            want = max(1, min(want, int(self.de_want)))
        caps = [c for c in (request.max_planes,) if c]
        if tpp:
            caps.append(int(request.max_triangles // tpp))
        stack = self.stack if stack is None else stack
        if stack is not None and stack.n_planes:
            per_plane = stack.nbytes / stack.n_planes
            caps.append(int(VIEWER_MEMORY_SHARE * MEMORY_FRACTION * available_bytes()
                            / max(per_plane, 1.0)))
        cap = min(caps) if caps else None
        if cap is not None and cap < want:
            return max(cap, 1), True
        return want, False

    def _draw(self, stack, request, view, check, exact=False):
        """Render ``stack`` (clipped as the request says): (image, seconds,
        triangles, planes). ``exact``: the 8-bit image exactly as ``slicer
        render`` writes it (float64 rounding; a few ms more)."""
        # a perspective view also stops at its near plane, as slicer render does
        stack = clip_stack(stack, view.clip_range(request.clip_depths(self.ladder)))
        check()
        r = self._renderer(request.size)
        t0 = time.perf_counter()
        if self._on_gpu(r, stack, view, request):      # a new step of the slices drawn
            r.upload_scalars(stack.scalars, request.tf)
            self.scalar_uploads += 1
            r.draw(view, opacity_model=request.opacity_model)
            res = RenderResult(r.readback(), tuple(float(c) for c in request.background))
        else:
            res = r.render_stack(stack, view, request.tf, background=request.background,
                                 opacity_model=request.opacity_model, blending=request.blending)
            self._uploaded = ((r, r.uploads, stack.vertices, stack.triangles,
                               stack.plane_spacing, view) if request.blending == "composite"
                              else None)
        image = to_uint8(res.image) if exact else fast_uint8(res.rgba, request.background)
        self._rgba = res.rgba
        return image, time.perf_counter() - t0, int(stack.n_triangles), int(stack.n_planes)

    def _on_gpu(self, r, stack, view, request):
        """Whether ``stack``'s geometry is what ``r`` holds from the last draw (a
        time step re-interpolated the same slices: only the scalars go up)."""
        up = self._uploaded
        if up is None or request.blending != "composite":
            return False
        r0, uploads, vertices, triangles, spacing, v0 = up
        return (r0 is r and r.uploads == uploads and vertices is stack.vertices
                and triangles is stack.triangles and spacing is stack.plane_spacing
                and (v0 is view or not view.perspective and not v0.perspective))

    def _fixed(self, stack, request, level=0):
        """The stack as drawn under a fixed LoD level: a view's target slices
        (``level`` 0) decimated once, kept while the view's edits redraw them;
        the coarse planes of a moving view are drawn as sliced (they are within
        the frame budget already, and a decimation per new view would not be)."""
        if not isinstance(request.lod, float) or request.lod <= 0 or level != 0:
            return stack, None, 0.0
        key = (id(stack), request.lod)
        if key not in self.fixed_lod:
            t0 = time.perf_counter()
            self.fixed_lod = {key: lodadapter.at_reduction(stack, request.lod)}
            return self.fixed_lod[key], request.lod, time.perf_counter() - t0
        return self.fixed_lod[key], request.lod, 0.0

    # --------------------------------------------------------------- jobs
    def run(self, job, request, is_current) -> Frame:
        """Do ``job`` for ``request``; raises :class:`Cancelled` when
        ``is_current(job)`` turns false between stages."""
        def check():
            if not is_current(job):
                raise Cancelled(job.seq)
        check()
        with bricks_setting(self.bricks):
            return self._run(job, request, check)

    def _run(self, job, request, check):
        if self.series is not None and request.step is not None and request.step != self.step:
            self.set_step(request.step)
        if job.kind == "view":
            return self._view(job, request, check)
        if self.view_v != job.view_v or (self.stack is None and not self.gpu_view):
            raise Cancelled(job.seq)
        if self.stack is None:     # sliced on the GPU: the CPU's slices of its level now
            self.stack = self._slice(self.ladder, self.level, request)
            self.gpu_view = False
        if job.kind == "redraw":
            return self._redraw(job, request, check)
        if job.kind == "refine":
            return self._refine(job, request, check)
        if job.kind == "still":
            return self._still(job, request, check)
        if job.kind == "probe":
            return self._probe_draws(job, request, check)
        raise ValueError(f"not a GL job: {job.kind}")

    def set_step(self, k):
        """Show step ``k`` of the series: a step whose points are step 0's
        re-interpolates the slices at their edges (one gather and lerp, no
        slicing: ``docs/timeseries.md``); after a deforming step the slices are
        dropped (the next view job slices the step afresh)."""
        from ..renderers.steps import _share_kernel_mesh
        series = self.series
        with self.series_lock:
            mesh = series.mesh_at(k)
            moves = series.moves(k)
        if not moves:
            _share_kernel_mesh(series.mesh, mesh)
        reuse = self.stack is not None and not moves and not self.stack_moves
        self.mesh, self.step = mesh, k
        self.last, self._calibration = None, None
        self.fixed_lod.clear()
        if reuse:
            self.stack = self._reinterpolate(self.stack)
            self.lod_stack = self._reinterpolate(self.lod_stack)
            if self.lod_stack is None:
                self.lod_reduction = None
        else:
            self.stack = self.lod_stack = self.lod_reduction = None
            self.view_v = None
        self.stack_moves = moves

    def _reinterpolate(self, stack):
        """``stack`` with the current mesh's field at its vertices (a decimated
        level too: its vertices keep their edges and weights); None when it
        cannot be (None, or not a slice stack)."""
        if not isinstance(stack, SliceStack):
            return None
        if stack.field is None:
            return stack
        return stack.with_scalars(stack.interpolate(self.mesh, stack.field), stack.field)

    def _probe_draws(self, job, request, check):
        """Draw the calibration sample and its decimated level (same planes,
        fewer triangles), to tell the draw cost of a triangle from that of a
        plane's pixels; nothing is shown."""
        if self._calibration is None:
            raise Cancelled(job.seq)
        out = []
        for stack in self._calibration:
            r = self._renderer(request.size)
            for _ in range(2):           # the second is the one measured (buffers sized)
                t0 = time.perf_counter()
                r.render_stack(stack, request.view, request.tf, background=request.background,
                               opacity_model=request.opacity_model)
                sec = time.perf_counter() - t0
            check()
            out.append((int(stack.n_triangles), int(stack.n_planes), sec))
        self._calibration = None
        return Frame(None, Result(True, seconds={"probe": out}), self.ladder)

    def _view(self, job, request, check):
        view, mesh = request.view, self.mesh
        z0, z1 = depth_range(mesh, view)
        # triangles per plane for the triangle cap: of the last densely refined
        # stack (views move little between frames), else of this frame's planes
        tpp = self.dense_tpp or request.triangles_per_plane
        target, _ = self.target(request, view, tpp)
        ladder = Ladder.plan(z0, z1, target, job.max_planes)
        unavailable = {}
        if job.slicing == "gpu" and self._gpu_allowed(request):
            self._uploaded = None
            self.off_ladder = False
            out = self._view_gpu(job, request, view, ladder, tpp, check)
            if out is not None:
                image = fast_uint8(out[0], request.background)
                self.last = (job.look_v, ladder.top, False, image, False, out[0])
                return Frame(image, out[1], ladder)
            unavailable = {"gpu_unavailable": 1.0}
        self.gpu_view = False
        sliced = 0
        t0 = time.perf_counter()
        off = off_ladder_count(ladder, job.max_planes)
        stack = self._slice_uniform(z0, z1, off, request) if off else \
            self._slice(ladder, ladder.top, request)
        sliced += stack.n_planes
        measured = stack.n_triangles / max(stack.n_planes, 1)
        # the caps again with this view's own slices: its triangles per plane when
        # there was no estimate, or when it has planes enough to tell and differs by
        # more than a tenth (one middle plane is no estimate); its bytes per plane
        if measured > 0 and (tpp is None or stack.n_planes >= REPLAN_PLANES
                             and abs(measured - tpp) > 0.1 * tpp):
            tpp = measured
        if stack.n_planes:
            target2, _ = self.target(request, view, tpp, stack)
            if abs(target2 - target) > 0.1 * target:
                ladder2 = Ladder.plan(z0, z1, target2, job.max_planes)
                if ladder2 != ladder:
                    check()
                    ladder = ladder2
                    if not off:     # (planes off the ladder are no level of either)
                        stack = self._slice(ladder, ladder.top, request)
                        sliced += stack.n_planes
        t_slice = time.perf_counter() - t0
        self.view_v, self.ladder, self.stack, self.level = job.view_v, ladder, stack, ladder.top
        self.off_ladder = bool(off)
        self.lod_stack = self.lod_reduction = self.bounds = None
        self.plan_tpp, self.replanned = tpp, False
        self.de_replans, self.de_pred = 0, None
        if ladder.top <= 1 and stack.n_planes:
            self.dense_tpp = stack.n_triangles / stack.n_planes
        drawn, lod, t_lod = self._fixed(stack, request, ladder.top)
        image, t_draw, tri, planes = self._draw(drawn, request, view, check)
        self.last = (job.look_v, -1 if off else ladder.top, lod is not None, image, False,
                     self._rgba)
        sec = {"slice": t_slice, "draw": t_draw, **unavailable}
        if t_lod:
            sec["decimate"] = t_lod
        return Frame(image, Result(True, ladder.top, ladder.top, ladder.n, planes, tri, sliced,
                                   sec, measured or None, lod), ladder)

    def _slice_uniform(self, z0, z1, k, request):
        """``k`` uniform planes over the view's depth range (a view frame off the
        ladder, :func:`off_ladder_count`)."""
        return slice_mesh(self.mesh, request.view, ZRegions.uniform_regions(z0, z1, k),
                          field=request.field)

    def _slice(self, ladder, level, request):
        stack = slice_mesh(self.mesh, request.view, ladder.regions(level), field=request.field)
        if level:
            stack = replace(stack, plane_spacing=voronoi_spacing(stack.plane_depths,
                                                                 ladder.z_min, ladder.z_max))
        return stack

    def _redraw(self, job, request, check):
        view = request.view
        if job.lod and self.lod_stack is not None:
            drawn, lod = self.lod_stack, self.lod_reduction
            level = 0
        else:
            level = max(job.level, self.level)
            drawn = self._level_of_stack(level)
            drawn, lod, _ = self._fixed(drawn, request, level)
        image, t_draw, tri, planes = self._draw(drawn, request, view, check)
        self.last = (job.look_v, -1 if self.off_ladder else level, lod is not None, image,
                     False, self._rgba)
        return Frame(image, Result(True, level, self.ladder.top, self.ladder.n, planes, tri, 0,
                                   {"draw": t_draw}, None, lod), self.ladder)

    def _replan(self, request, check):
        """Plan the view's still target again when its slices, now dense enough
        (``REPLAN_PLANES``), show triangles per plane more than a tenth off the
        estimate the ladder was planned with; returns the new ladder or None."""
        stack, lad = self.stack, self.ladder
        if request.quality == "delta_e" and self.de_want is not None \
                and self.de_replans < DELTA_E_REPLANS:
            target, _ = self.target(request, request.view, self.plan_tpp, stack)
            if abs(target - lad.n) > 0.1 * lad.n and target != lad.n:
                self.de_replans += 1
                return Ladder.plan(lad.z_min, lad.z_max, target, 2 * stack.n_planes)
        if stack.n_planes < REPLAN_PLANES or not stack.n_triangles or self.plan_tpp is None \
                or self.replanned:
            return None
        tpp = stack.n_triangles / stack.n_planes
        if abs(tpp - self.plan_tpp) <= 0.1 * self.plan_tpp:
            return None
        target, _ = self.target(request, request.view, tpp, stack)
        self.replanned = True            # once per view
        if abs(target - lad.n) <= 0.1 * lad.n:
            return None
        return Ladder.plan(lad.z_min, lad.z_max, target, 2 * stack.n_planes)

    def _level_of_stack(self, level):
        """The planes of ladder ``level`` out of the current (finer) slices:
        exactly that level's planes, with their Voronoi spacing (an adaptive
        still stack is not on the ladder: every ``2**d``-th of its planes)."""
        lad = self.ladder
        if level <= self.level:
            return self.stack
        if self.bounds is not None or self.off_ladder:
            return subsample(self.stack, 1 << (level - self.level), lad)
        pos = np.searchsorted(lad.indices(self.level), lad.indices(level))
        return _select(self.stack, pos, voronoi_spacing(self.stack.plane_depths[pos],
                                                        lad.z_min, lad.z_max))

    def _refine(self, job, request, check):
        lad = self.ladder
        level = job.level
        if self.off_ladder:           # the view's frames were off the ladder: its top first
            self.stack, self.off_ladder = self._slice(lad, self.level, request), False
            check()
        prev, prev_level = self.last, self.level
        if level >= self.level:       # already sliced (e.g. after an edit): draw it
            return self._still(job, request, check) if level == 0 else \
                self._redraw(replace(job, kind="redraw", lod=False), request, check)
        new = self._replan(request, check)
        if new is not None:           # the target moved: slice the new ladder's top
            return self._replanned(new, job, request, check)
        t0 = time.perf_counter()
        adaptive = self._adaptive_regions(request, lad) if level == 0 else None
        if adaptive is not None:      # the still stack: adaptive spacing, sliced whole
            added = stack = slice_mesh(self.mesh, request.view, adaptive, field=request.field)
            self.bounds = adaptive.bounds
        else:                         # one level or several (passes skipped)
            stack, n_added = self.stack, 0
            for lv in range(self.level - 1, level - 1, -1):
                added = slice_mesh(self.mesh, request.view, lad.added_regions(lv),
                                   field=request.field)
                stack = merge_stacks(stack, added, lad.z_min, lad.z_max)
                n_added += added.n_planes
                if lv > level:
                    check()
        t_slice = time.perf_counter() - t0
        check()
        self.stack, self.level = stack, level
        self.lod_stack = self.lod_reduction = None
        if level <= 1 and stack.n_planes:
            self.dense_tpp = stack.n_triangles / stack.n_planes
        drawn, lod, t_lod = self._fixed(stack, request, level)
        exact = job.state == "still"
        image, t_draw, tri, planes = self._draw(drawn, request, request.view, check, exact)
        if request.quality == "delta_e" and lod is None and adaptive is None \
                and prev is not None and prev[:3] == (job.look_v, prev_level, False):
            self._predict_delta_e(prev[5], self._rgba, lad.count(prev_level), lad.count(level),
                                  request)
        self.last = (job.look_v, level, lod is not None, image, exact, self._rgba)
        sec = {"slice": t_slice, "draw": t_draw}
        if t_lod:
            sec["decimate"] = t_lod
        sliced = added.n_planes if adaptive is not None else n_added
        return Frame(image, Result(True, level, lad.top, lad.n, planes, tri, sliced,
                                   sec, stack.n_triangles / max(stack.n_planes, 1), lod), lad,
                     self.bounds)

    def _every(self, step):
        """Every ``step``-th plane of the current slices (:func:`subsample`)."""
        return subsample(self.stack, step, self.ladder)

    def _replanned(self, new, job, request, check):
        """Slice and draw the top of the re-planned ladder ``new`` (a refining frame)."""
        t0 = time.perf_counter()
        stack = self._slice(new, new.top, request)
        t_slice = time.perf_counter() - t0
        check()
        self.ladder, self.stack, self.level = new, stack, new.top
        self.off_ladder = False
        self.plan_tpp = stack.n_triangles / max(stack.n_planes, 1)
        self.lod_stack = self.lod_reduction = self.bounds = None
        image, t_draw, tri, planes = self._draw(stack, request, request.view, check)
        self.last = (job.look_v, new.top, False, image, False, self._rgba)
        return Frame(image, Result(True, new.top, new.top, new.n, planes, tri,
                                   stack.n_planes, {"slice": t_slice, "draw": t_draw},
                                   self.plan_tpp, None, replanned=True), new)

    def _adaptive_regions(self, request, lad):
        """Adaptive z-regions of ``lad.n`` planes (:mod:`slicer.planes.adaptive`) when
        the quality asks for them and the target is below the Nyquist count
        (at or above it, adaptive spacing is uniform: the ladder's)."""
        if request.quality != "adaptive":
            return None
        from ..planes.adaptive import adaptive_regions
        if lad.n >= nyquist_count(self.mesh, request.view):
            return None
        return adaptive_regions(self.mesh, request.view, lad.n, tf=request.tf,
                                field=request.field)

    def _still(self, job, request, check):
        """The undecimated target (or the fixed level), lossless: the last
        frame again if it was exactly that."""
        lad = self.ladder
        if self.level != 0:
            raise Cancelled(job.seq)
        if request.quality == "delta_e":  # the last pass predicted another count
            if self.de_pred is None and not (isinstance(request.lod, float) and request.lod > 0):
                self._still_pilot(job, request, check)
            new = self._replan(request, check)
            if new is not None:
                return self._replanned(new, job, request, check)
        if self.bounds is None:
            adaptive = self._adaptive_regions(request, lad)
            if adaptive is not None:     # a first frame at the target: slice it adaptively
                self.stack = slice_mesh(self.mesh, request.view, adaptive, field=request.field)
                self.bounds, self.last = adaptive.bounds, None
        fixed = isinstance(request.lod, float) and request.lod > 0
        if self.last is not None and self.last[:3] == (job.look_v, 0, fixed):
            t0 = time.perf_counter()
            image = self.last[3] if self.last[4] else \
                to_uint8(over_background(self.last[5], request.background))
            self.last = (job.look_v, 0, fixed, image, True, self.last[5])
            return Frame(image, Result(True, 0, lad.top, lad.n, self._planes_drawn(request),
                                       self._triangles_drawn(request), 0,
                                       {"convert": time.perf_counter() - t0},
                                       None, request.lod if fixed else None), lad,
                         self.bounds)
        drawn, lod, _ = self._fixed(self.stack, request)
        image, t_draw, tri, planes = self._draw(drawn, request, request.view, check, True)
        self.last = (job.look_v, 0, lod is not None, image, True, self._rgba)
        return Frame(image, Result(True, 0, lad.top, lad.n, planes, tri, 0, {"draw": t_draw},
                                   None, lod), lad, self.bounds)

    def _planes_drawn(self, request):
        return clip_stack(self.stack, request.clip_depths(self.ladder)).n_planes

    def _triangles_drawn(self, request):
        s = self.stack
        if isinstance(request.lod, float) and request.lod > 0:
            s = self._fixed(s, request)[0]
        return clip_stack(s, request.clip_depths(self.ladder)).n_triangles

    # ------------------------------------------------------------ LoD (CPU)
    def decimate(self, job, triangles):
        """Build a decimated level of the current level-0 slices (any thread:
        the stack is immutable); installs it if the view is unchanged."""
        stack, view_v = self.stack, self.view_v
        if stack is None or view_v != job.view_v or self.level != 0:
            raise Cancelled(job.seq)
        t0 = time.perf_counter()
        level, reduction = lodadapter.for_triangles(stack, triangles)
        seconds = time.perf_counter() - t0
        if self.view_v == view_v and self.stack is stack:
            self.lod_stack, self.lod_reduction = level, reduction
        return Result(True, 0, 0, 0, level.n_planes, level.n_triangles, 0,
                      {"decimate": seconds, "decimate_triangles": stack.n_triangles}, None,
                      reduction)

    def calibrate(self, job):
        """Time one decimation of a few of the current slices (any thread), to
        seed the decimation cost (per triangle); the level is not used."""
        stack, lad = self.stack, self.ladder
        if stack is None or stack.n_triangles == 0 or self.level is None:
            raise Cancelled(job.seq)
        step = 1
        while stack.n_triangles / step > CALIBRATION_TRIANGLES and step < stack.n_planes:
            step *= 2
        sample = subsample(stack, step, lad)
        t0 = time.perf_counter()
        level, _ = lodadapter.for_triangles(sample, max(sample.n_triangles // 4, 1))
        seconds = time.perf_counter() - t0
        self._calibration = (sample, level)    # drawn by the next probe job
        return Result(True, seconds={"decimate": seconds,
                                     "decimate_triangles": sample.n_triangles})


def fast_uint8(rgba, background):
    """(h, w, 3) uint8 of premultiplied float32 ``rgba`` over ``background``, in
    float32 (within one 8-bit step of :func:`slicer.images.to_uint8`;
    for frames that are not still)."""
    bg = np.asarray(background, np.float32).reshape(3)
    out = np.empty(rgba.shape[:2] + (3,), np.float32)
    if bg.any():
        np.multiply(np.float32(1) - rgba[..., 3:4], bg, out=out)
        out += rgba[..., :3]
    else:
        out[...] = rgba[..., :3]
    out *= np.float32(255)
    np.clip(out, 0.0, 255.0, out=out)
    np.rint(out, out=out)
    return out.astype(np.uint8)


def off_ladder_count(ladder, max_planes) -> int:
    """The planes of a new view's frame when they are to be off ``ladder``: up to
    ``max_planes`` uniform ones when the coarsest level would draw fewer than
    :data:`~slicer.constants.OFF_LADDER_FILL` of them; else 0 (the level itself).

    >>> off_ladder_count(Ladder(0.0, 1.0, 419, 5), 20)   # level 5: 13 planes
    20
    >>> off_ladder_count(Ladder(0.0, 1.0, 419, 5), 15)
    0
    """
    k = int(max_planes or 0)
    have = ladder.count(ladder.top)
    if ladder.top > 0 and k > have and have < OFF_LADDER_FILL * k:
        return min(k, ladder.n)
    return 0


def subsample(stack, step, ladder):
    """Every ``step``-th plane of ``stack`` (from the first), with Voronoi
    spacing over the ladder's depth range; ``step`` 1 is the stack itself."""
    if step <= 1:
        return stack
    idx = np.arange(0, stack.n_planes, int(step))
    return _select(stack, idx, voronoi_spacing(stack.plane_depths[idx], ladder.z_min,
                                               ladder.z_max))


def clip_stack(stack, clip):
    """The planes of ``stack`` with depth in ``clip = (near, far)`` (None: all),
    each keeping its spacing, as ``slice_mesh(..., clip=clip)`` keeps its regions'."""
    if clip is None:
        return stack
    near, far = clip
    d = stack.plane_depths
    idx = np.flatnonzero((d >= near) & (d <= far))
    if len(idx) == stack.n_planes:
        return stack
    return _select(stack, idx, stack.plane_spacing[idx])


def _select(stack, idx, spacing):
    out = StackBuilder(len(idx))
    runs = np.split(idx, np.flatnonzero(np.diff(idx) != 1) + 1) if len(idx) else []
    for run in runs:
        out.add(stack.planes(int(run[0]), int(run[-1]) + 1))
    return out.build(stack.plane_depths[idx], spacing, stack.plane_ids[idx], stack.stats,
                     stack.field, stack.meta)


__all__ = ["FrameMaker", "Frame", "Cancelled", "subsample", "clip_stack", "fast_uint8",
           "off_ladder_count"]
