"""Progressive refinement: which frame to make next, from measured costs.

A pure state machine, no threads and no clock of its own (``now`` is given),
so it is unit-tested with a fake clock and fake costs. The viewer's loop asks
:meth:`Planner.next_job`, runs the job on the GL thread, and reports back with
:meth:`Planner.done`; input calls :meth:`Planner.camera_changed` (a new view:
slice again) or :meth:`Planner.look_changed` (same view, same slices: a
transfer function, clip or background edit). The rules (``docs/viewer.md``):

* while input arrives, every frame keeps to the budget: a new view is sliced
  with the most planes the measured costs allow (a ladder level, see
  :mod:`.ladder`; while all frames had one size, the fits bound larger ones
  from above, and the next size is tried once that bound fits); an edit redraws the slices already made, every ``2**p``-th
  plane of them as the budget allows, or a decimated level once one is ready;
* ``idle`` seconds after the last input it refines, one pass at a time: more
  planes midway between the current ones down to level 0 (the target), then
  no decimation; the last pass is the still frame (lossless). Passes whose
  showing would make the still frame later than :data:`STILL_SECONDS` after
  the last input (by the measured costs) are skipped: the pass then goes
  straight to the target;
* a decimated level (LoD) is built only for a view that stays while edits
  keep coming, and only once :func:`lod.reuse.pays_off` says so: the edit
  frames drawn of the view so far, expected again (ski rental), times the
  time a level saves per frame against the full slices repay the measured
  decimation (:func:`lod.reuse.break_even_frames`); a view that moves never
  pays one back;
* input makes every job of an older request stale: the loop drops stale
  results, and :meth:`Planner.accept` never lets a frame of an older request
  follow one of a newer.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..constants import BOUND_FILL, BUDGET_FILL, CHEAP_PASS, IDLE_SECONDS, MAX_GROWTH, \
    MIN_PLANES, PROBE_PLANES, STILL_SECONDS
from .costs import CostModel, LinearCost
from .ladder import _count as ladder_count

STATES = ("interactive", "refining", "still")


@dataclass(frozen=True)
class Job:
    """One unit of GL-thread work.

    Attributes
    ----------
    seq : int
        Increasing job number (frames are shown in this order).
    kind : {"view", "redraw", "refine", "still", "probe", "decimate", "calibrate"}
        ``view``: slice a new view at ``max_planes``; ``redraw``: draw the
        current slices again (an edit) at ``level`` or the decimated level;
        ``refine``: add the planes of ``level``; ``still``: the undecimated
        target, lossless; ``probe``: draw the calibration sample and its
        decimated level (same planes, fewer triangles: it tells the cost of a
        triangle from that of filling a plane; never shown); ``decimate``:
        build a level of ``triangles`` (a CPU job beside the GL thread);
        ``calibrate``: time one decimation of a sample.
    view_v, look_v : int
        The request (view and look versions) the job serves.
    state : str
        What the frame shows: interactive, refining or still.
    encoder : {"jpeg", "png"}
    max_planes : int
        ``view``: the first frame's plane budget.
    level : int
        Ladder level to draw (``redraw``, ``refine``).
    lod : bool
        ``redraw``: draw the decimated level.
    triangles : int
        ``decimate``: the level's triangle budget.
    slicing : {"cpu", "gpu"}
        ``view``: where the view is sliced (:meth:`CostModel.slicing_for`; a
        view sliced on the GPU keeps no slices: the first job that needs them
        slices its level on the CPU).
    """

    seq: int
    kind: str
    view_v: int
    look_v: int
    state: str
    encoder: str = "jpeg"
    max_planes: int = 0
    level: int = 0
    lod: bool = False
    triangles: int = 0
    slicing: str = "cpu"


@dataclass(frozen=True)
class Result:
    """What the GL thread reports for a job.

    Attributes
    ----------
    ok : bool
        False when the job was cancelled or failed (nothing to show).
    level, top, n : int
        Ladder level drawn, the ladder's coarsest level and its target planes.
    planes, triangles : int
        Drawn.
    sliced : int
        Planes sliced by this job (0 for a redraw).
    seconds : dict
        ``slice``, ``draw`` (upload + draw + read-back), ``decimate``, ``encode``.
    triangles_per_plane : float, optional
    lod : float, optional
        The reduction of the decimated level drawn (None: undecimated).
    replanned : bool
        The view's still target was planned again (its ladder changed): this
        frame is a refining one, whatever the job said.
    """

    ok: bool = True
    level: int = 0
    top: int = 0
    n: int = 0
    planes: int = 0
    triangles: int = 0
    sliced: int = 0
    seconds: dict = field(default_factory=dict)
    triangles_per_plane: float | None = None
    lod: float | None = None
    replanned: bool = False


@dataclass
class _Progress:
    """The current view's slices as the GL thread holds them."""

    view_v: int
    level: int       # finest level sliced
    top: int
    n: int
    drawn_look: int = -1
    drawn_level: int = -1
    drawn_lod: bool = False
    edit_seconds: float = 0.0   # time spent on edits of this view (the rent)
    edit_frames: int = 0        # edit frames drawn of this view
    lod_state: str = "none"     # none | building | ready | failed
    lod_triangles: int = 0


class Planner:
    """Chooses the next job from the request versions and measured costs.

    Parameters
    ----------
    budget : float
        Seconds an interactive frame may take.
    pixels : int
        Pixels of a frame (encoding cost).
    idle : float
        Seconds without input before refinement.
    lod : {"auto", "off"} or float
        ``auto``: decimate when it pays (see the module docstring); ``off``:
        never; a reduction: every frame at that level (done by the GL thread).
    costs : CostModel, optional
    slicing : {"cpu", "auto"}
        Where new views are sliced: always the CPU, or where the measured
        costs fit more planes in the budget (:meth:`CostModel.slicing_for`).
    """

    def __init__(self, budget, *, pixels=512 * 512, idle=IDLE_SECONDS, lod="auto",
                 costs=None, slicing="cpu"):
        if slicing not in ("cpu", "auto"):
            raise ValueError(f"slicing must be 'cpu' or 'auto', got {slicing!r}")
        self.slicing = slicing
        self.budget = float(budget)
        self.pixels = int(pixels)
        self.idle = float(idle)
        self.lod = lod
        self.costs = costs or CostModel()
        self.view_v = 0
        self.look_v = 0
        self.last_input = float("-inf")
        self.progress = None
        self.busy = None          # the GL job being run
        self.background = None    # the CPU job being run
        self.seq = 0
        self.shown = None         # (seq, view_v, look_v, state) of the last frame shown
        self.last_planes = None   # planes of the last interactive view frame
        self._done_still = None   # (view_v, look_v) whose still frame was shown
        self._probe = "none"      # none | pending | done: the draw-cost probe

    # ------------------------------------------------------------ input
    def camera_changed(self, now):
        """The view moved (or anything that needs new slices: field, quality)."""
        self.view_v += 1
        self.last_input = float(now)

    def look_changed(self, now):
        """Same view, same slices, another picture (transfer function, clip, ...)."""
        self.look_v += 1
        self.last_input = float(now)

    def repeat_still(self):
        """Show the still frame once more (a page connected and needs a picture)."""
        if self._done_still == (self.view_v, self.look_v):
            self._done_still = None

    # ---------------------------------------------------------- queries
    def is_current(self, job) -> bool:
        """Whether ``job`` still serves the latest request (else cancel it).

        Frames made for input are always finished (during a drag every frame
        is one event behind by the time it is done, and still the newest
        there is); refinement and decimation stop as soon as the request changes.
        """
        if job.kind in ("view", "redraw"):
            return True
        if job.kind in ("decimate", "calibrate"):
            return job.view_v == self.view_v
        return job.view_v == self.view_v and job.look_v == self.look_v

    def accept(self, job) -> bool:
        """Whether the frame of ``job`` may be shown now (never one of an
        older request after a newer, never a refinement of a stale request);
        records it as shown when it may."""
        if job.kind in ("decimate", "calibrate", "probe"):
            return False
        if job.kind in ("refine", "still") and not (
                job.view_v == self.view_v and job.look_v == self.look_v):
            return False
        if self.shown is not None:
            seq, view_v, look_v, _ = self.shown
            if job.seq <= seq or (job.view_v, job.look_v) < (view_v, look_v):
                return False
        self.shown = (job.seq, job.view_v, job.look_v, job.state)
        return True

    def state(self, now) -> str:
        """interactive (input within the idle time, or its frame pending),
        refining, or still (the still frame of the latest request is shown)."""
        if self._done_still == (self.view_v, self.look_v):
            return "still"
        if now < self.last_input + self.idle or self.progress is None or \
                self.progress.view_v != self.view_v or \
                self.progress.drawn_look != self.look_v:
            return "interactive"
        return "refining"

    # -------------------------------------------------------- decisions
    def next_job(self, now):
        """The next job, or ``(None, wake)``: nothing now, ask again at time
        ``wake`` (None: only after new input)."""
        if self.busy is not None:
            return None, None
        p = self.progress
        if p is None or p.view_v != self.view_v:
            return self._start(self._view_job()), None
        if p.drawn_look != self.look_v or p.drawn_level < 0:
            return self._start(self._redraw_job(p)), None
        if now < self.last_input + self.idle:     # the same sum as the wake time
            return None, self.last_input + self.idle
        if p.level > 0:
            level = self._next_level(p, now)
            last = level == 0
            return self._start(Job(self._next_seq(), "refine", self.view_v, self.look_v,
                                   "still" if last else "refining",
                                   "png" if last else "jpeg", level=level)), None
        if self._done_still != (self.view_v, self.look_v):
            return self._start(Job(self._next_seq(), "still", self.view_v, self.look_v,
                                   "still", "png")), None
        if self._probe == "pending":
            return self._start(Job(self._next_seq(), "probe", self.view_v, self.look_v,
                                   "still")), None
        return None, None

    def _next_seq(self):
        self.seq += 1
        return self.seq

    def _start(self, job):
        self.busy = job
        return job

    def _view_job(self):
        """A new view at the most planes the measured costs allow within the budget."""
        c = self.costs
        device = "cpu"
        if self.slicing == "auto":
            device, k = c.slicing_for(BUDGET_FILL * self.budget, pixels=self.pixels)
        else:
            k = c.planes_within(BUDGET_FILL * self.budget, pixels=self.pixels)
        if device == "cpu" and k is not None and c.bounds_larger:
            wide = c.planes_within(BOUND_FILL * self.budget, pixels=self.pixels)
            if wide >= c.slice.largest:       # a size above those measured: bounded
                k = max(k, wide)
        if k is None:
            k = PROBE_PLANES
        else:
            k = int(k)
            if self.last_planes is not None:
                k = min(k, int(MAX_GROWTH * self.last_planes) + 1)   # (ladder steps: 1, 3, 5, 9, ...)
        k = max(k, MIN_PLANES)
        return Job(self._next_seq(), "view", self.view_v, self.look_v, "interactive",
                   max_planes=k, slicing=device)

    def _redraw_job(self, p):
        """An edit: the slices of this view, as many planes as the budget allows."""
        fill = BUDGET_FILL * self.budget
        if p.lod_state == "ready":
            return Job(self._next_seq(), "redraw", self.view_v, self.look_v, "interactive",
                       level=0, lod=True)
        tpp = self.costs.triangles_per_plane
        level = p.level
        while tpp and level < p.top:
            k = self._count(p, level)
            t = self.costs.redraw(tpp * k, k, pixels=self.pixels)
            if t is None or t <= fill:
                break
            level += 1
        return Job(self._next_seq(), "redraw", self.view_v, self.look_v, "interactive",
                   level=level)

    @staticmethod
    def _count(p, level):
        return ladder_count(p.n, level)

    def _pass_seconds(self, p, start, level):
        """Predicted seconds of one pass from ``start`` down to ``level``: slice
        the planes added on the way, draw ``level``'s (None if unknown)."""
        added = self._count(p, level) - self._count(p, start)
        k = self._count(p, level)
        tpp = self.costs.triangles_per_plane
        if not tpp or len(self.costs.slice) == 0:
            return None
        draw = self.costs.redraw(tpp * k, k, pixels=self.pixels)
        return None if draw is None else self.costs.slice.predict(added) + draw

    def _next_level(self, p, now):
        """One level down if that pass and then one straight to the target end
        within :data:`STILL_SECONDS` of the last input, or if it is cheap beside
        the rest (:data:`CHEAP_PASS`: progress is worth showing); else straight
        to level 0 (the levels skipped are sliced, never drawn)."""
        one = self._pass_seconds(p, p.level, p.level - 1)
        rest = self._pass_seconds(p, p.level - 1, 0) if p.level > 1 else 0.0
        if one is None or rest is None:
            return p.level - 1
        left = self.last_input + STILL_SECONDS - now
        return p.level - 1 if one + rest <= left or one <= CHEAP_PASS * rest else 0

    def _lod_pays(self, p):
        """Ski rental: decimate this view's target slices once the edits made
        of it have cost as much time as the measured decimation would, and
        only if a decimated level of all the planes can be drawn within the
        budget (when filling the planes' pixels is what costs, fewer triangles
        do not help)."""
        if self.lod != "auto" or p.lod_state != "none" or p.level != 0:
            return False
        tpp = self.costs.triangles_per_plane
        fill = BUDGET_FILL * self.budget
        full = (tpp or 0) * p.n
        if not tpp or (self.costs.redraw(full, p.n, pixels=self.pixels) or 0) <= fill:
            return False          # the full slices already fit: nothing to buy
        tri = self.costs.triangles_within(fill, p.n, pixels=self.pixels)
        if not tri or tri < 0.05 * full:
            return False          # even a coarse level would not fit the budget
        price = self.costs.decimate.predict(full)
        if price is None or self._probe != "done":
            return False          # never measured: no guess (the viewer calibrates once)
        # lod.reuse's rule: the level pays off when the edit frames expected of
        # this view (as many again as drawn so far: ski rental) repay its price
        # from the time each saves against the full slices
        from lod.reuse import pays_off
        frame = self.costs.redraw(full, p.n, pixels=self.pixels)
        level = self.costs.redraw(tri, p.n, pixels=self.pixels)
        if frame is None or level is None:
            return False
        return pays_off(price, frame, level, p.edit_frames)

    def background_job(self, now):
        """A CPU job to run beside the GL thread, or None: ``decimate`` (this
        view's target slices, once LoD pays) or ``calibrate`` (decimation was
        never measured: time it once on the current slices, after a still frame)."""
        if self.background is not None or self.lod != "auto":
            return None
        p = self.progress
        if p is None or p.view_v != self.view_v:
            return None
        if self._lod_pays(p):
            tri = self.costs.triangles_within(BUDGET_FILL * self.budget, p.n,
                                              pixels=self.pixels)
            p.lod_state = "building"
            job = Job(self._next_seq(), "decimate", self.view_v, self.look_v, "interactive",
                      triangles=max(int(tri), 1))
        elif len(self.costs.decimate) == 0 and self._done_still == (self.view_v, self.look_v):
            job = Job(self._next_seq(), "calibrate", self.view_v, self.look_v, "still")
        else:
            return None
        self.background = job
        return job

    # ----------------------------------------------------------- results
    def done(self, job, result: Result):
        """Record what the GL thread did: costs, and where the view's slices stand."""
        if self.busy is job:
            self.busy = None
        if self.background is job:
            self.background = None
        c, s = self.costs, result.seconds
        if "slice" in s and result.sliced:
            c.slice.add(result.sliced, s["slice"])
        if "draw" in s and result.ok:
            c.draw.add(result.triangles, result.planes, s["draw"])
        if "encode" in s:
            c.encode.setdefault(job.encoder, LinearCost()).add(self.pixels, s["encode"])
        if "decimate" in s and s.get("decimate_triangles"):
            c.decimate.add(s["decimate_triangles"], s["decimate"])
        if result.triangles_per_plane:
            c.triangles_per_plane = float(result.triangles_per_plane)
        if job.slicing == "gpu":
            if s.get("gpu_unavailable"):
                c.gpu_available = False
            elif "gpu" in s and result.ok:
                c.gpu_available = True
                c.gpu.add(result.planes, s["gpu"])
        p = self.progress
        if job.kind == "calibrate":
            if result.ok and self._probe == "none":
                self._probe = "pending"
            return
        if job.kind == "probe":
            for tri, planes, sec in s.get("probe", ()):
                c.draw.add(tri, planes, sec, pinned=True)
            # cancelled (input came): try again when idle
            self._probe = "done" if result.ok and s.get("probe") else "pending"
            return
        if job.kind == "decimate":
            if p is not None and p.view_v == job.view_v:
                p.lod_state = "ready" if result.ok else "failed"
                p.lod_triangles = result.triangles
            return
        if not result.ok:
            return
        if job.state == "still" and not result.replanned and job.view_v == self.view_v \
                and job.look_v == self.look_v:
            self._done_still = (job.view_v, job.look_v)
        if job.kind == "view":
            self.last_planes = result.planes
            self.progress = _Progress(job.view_v, result.level, result.top, result.n,
                                      drawn_look=job.look_v, drawn_level=result.level)
            return
        if p is None or p.view_v != job.view_v:
            return
        if job.kind == "redraw":
            p.edit_seconds += sum(v for k, v in s.items() if k in ("draw", "encode"))
            p.edit_frames += 1
            p.drawn_look, p.drawn_level, p.drawn_lod = job.look_v, job.level, job.lod
        elif job.kind in ("refine", "still"):
            p.level = result.level
            p.drawn_look, p.drawn_level, p.drawn_lod = job.look_v, result.level, False
            p.top, p.n = result.top, result.n

    def snapshot(self) -> dict:
        """Versions and progress, for logs and tests."""
        p = self.progress
        return {"view_v": self.view_v, "look_v": self.look_v, "shown": self.shown,
                "progress": None if p is None else replace(p).__dict__}


__all__ = ["Job", "Result", "Planner", "PROBE_PLANES", "MIN_PLANES", "IDLE_SECONDS",
           "STILL_SECONDS", "STATES"]
