"""A fake GL thread for the planner: jobs take the time of given cost functions
on a fake clock, and the ladder is the real one."""

from __future__ import annotations

from dataclasses import dataclass, field

from slicer.viewer.ladder import Ladder
from slicer.viewer.scheduler import Result


@dataclass
class FakeCosts:
    """Seconds of each stage (linear, as a real machine roughly is)."""

    slice_fixed: float = 0.010
    slice_per_plane: float = 0.002
    draw_fixed: float = 0.004
    draw_per_triangle: float = 3e-7
    draw_per_plane: float = 0.0003
    triangles_per_plane: int = 5000
    decimate_per_triangle: float = 2e-6
    encode: dict = field(default_factory=lambda: {"jpeg": 0.002, "png": 0.03})

    def slice(self, planes):
        return self.slice_fixed + self.slice_per_plane * planes if planes else 0.0

    def draw(self, triangles, planes):
        return self.draw_fixed + self.draw_per_triangle * triangles + \
            self.draw_per_plane * planes


class FakeWorld:
    """Runs a planner's jobs against :class:`FakeCosts` on a fake clock."""

    def __init__(self, planner, costs=None, target=400):
        self.p = planner
        self.c = costs or FakeCosts()
        self.t = 0.0
        self.target = target
        self.ladder = None
        self.level = None
        self.log = []          # (t_start, t_end, job, result, accepted)
        self.lod_ready = False

    def frame_seconds(self, job, result):
        s = result.seconds
        probe = sum(x[2] for x in s.get("probe", ()))
        return sum(s.get(k, 0.0) for k in ("slice", "draw")) + probe + \
            self.c.encode[job.encoder]

    def run_job(self, job):
        c = self.c
        if job.kind == "view":
            self.ladder = Ladder.plan(0.0, 1.0, self.target, job.max_planes)
            self.level = self.ladder.top
            planes = self.ladder.count(self.level)
            tri = planes * c.triangles_per_plane
            res = Result(True, self.level, self.ladder.top, self.ladder.n, planes, tri, planes,
                         {"slice": c.slice(planes), "draw": c.draw(tri, planes)},
                         c.triangles_per_plane)
            self.lod_ready = False
        elif job.kind == "redraw":
            if job.lod:
                tri = job.triangles or int(0.1 * self.ladder.n * c.triangles_per_plane)
                planes = self.ladder.n
                res = Result(True, 0, self.ladder.top, self.ladder.n, planes, tri, 0,
                             {"draw": c.draw(tri, planes)}, None, 0.9)
            else:
                level = max(job.level, self.level)
                planes = self.ladder.count(level)
                tri = planes * c.triangles_per_plane
                res = Result(True, level, self.ladder.top, self.ladder.n, planes, tri, 0,
                             {"draw": c.draw(tri, planes)})
        elif job.kind == "refine":
            added = self.ladder.count(job.level) - self.ladder.count(self.level)
            self._before = self.level
            self.level = job.level
            planes = self.ladder.count(job.level)
            tri = planes * c.triangles_per_plane
            res = Result(True, job.level, self.ladder.top, self.ladder.n, planes, tri, added,
                         {"slice": c.slice(added), "draw": c.draw(tri, planes)},
                         c.triangles_per_plane)
        elif job.kind == "probe":
            k = 20
            res = Result(True, seconds={"probe": [
                (k * c.triangles_per_plane, k, c.draw(k * c.triangles_per_plane, k)),
                (k * c.triangles_per_plane // 4, k, c.draw(k * c.triangles_per_plane // 4, k))]})
        elif job.kind == "still":
            planes = self.ladder.n
            tri = planes * c.triangles_per_plane
            res = Result(True, 0, self.ladder.top, self.ladder.n, planes, tri, 0,
                         {"draw": c.draw(tri, planes)})
        else:
            raise AssertionError(job.kind)
        res.seconds["encode"] = c.encode[job.encoder]
        return res

    def step(self, inputs, until=None):
        """Run the next job (advancing the clock by its cost; inputs due meanwhile
        arrive at their times and may cancel it), or wait until the planner's
        wake time, the next input or ``until``. Returns the job or None."""
        job, wake = self.p.next_job(self.t)
        if job is None:
            cands = [x for x in (wake, inputs[0] if inputs else None, until) if x is not None]
            if not cands:
                return None
            self.t = max(self.t, min(cands))
            self._arrive(inputs, self.t)
            return None
        t0 = self.t
        res = self.run_job(job)
        t_slice = t0 + res.seconds.get("slice", 0.0)
        t1 = t0 + self.frame_seconds(job, res)
        # input during the slicing stage: the GL thread cancels at the next check
        if inputs and inputs[0] < t_slice and job.kind in ("refine", "still"):
            self._arrive(inputs, t_slice)
            if not self.p.is_current(job):
                from slicer.viewer.scheduler import Result
                self.t = t_slice
                self.p.done(job, Result(ok=False))
                self.log.append((t0, self.t, job, None, False))
                if job.kind == "refine":
                    self.level = self._before   # the merge never happened
                return job
        self._arrive(inputs, t1)
        self.t = t1
        self.p.done(job, res)
        ok = self.p.accept(job)
        self.log.append((t0, self.t, job, res, ok))
        return job

    def _arrive(self, inputs, t):
        while inputs and inputs[0] <= t:
            self.p.camera_changed(inputs.pop(0))

    def run_until(self, t_end, inputs=()):
        """Run jobs until ``t_end``; ``inputs``: sorted times of camera moves."""
        inputs = sorted(inputs)
        while self.t < t_end:
            if self.step(inputs, until=t_end) is None and self.t >= t_end:
                break

    def shown(self):
        """(job, result) of the frames accepted, in order."""
        return [(j, r) for _, _, j, r, ok in self.log if ok]
