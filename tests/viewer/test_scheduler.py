"""The progressive-refinement planner, on a fake clock with fake frame costs."""

import random

import pytest

from slicer.viewer.costs import CostModel, DrawCost, LinearCost
from slicer.viewer.scheduler import BUDGET_FILL, CHEAP_PASS, IDLE_SECONDS, PROBE_PLANES, \
    STILL_SECONDS, Job, Planner, Result

from ._fake import FakeCosts, FakeWorld

BUDGET = 0.1


def drag(t0, t1, every=0.02):
    """Times of mouse moves of a drag from t0 to t1."""
    n = int(round((t1 - t0) / every))
    return [t0 + i * every for i in range(n + 1)]


def frames_of(world, kind=None, state=None):
    return [(j, r) for j, r in world.shown()
            if (kind is None or j.kind == kind) and (state is None or j.state == state)]


# ------------------------------------------------------------------ costs
def test_linear_cost_fits_a_line_and_refuses_nonsense():
    c = LinearCost()
    assert c.predict(10) is None and c.units_within(1.0) is None
    for u in (1, 5, 10, 20):
        c.add(u, 0.01 + 0.002 * u)
    fixed, per = c.coefficients
    assert fixed == pytest.approx(0.01) and per == pytest.approx(0.002)
    assert c.units_within(0.05) == pytest.approx(20)
    c.add(float("nan"), 1.0)
    c.add(-1, 1.0)
    assert len(c) == 4


def test_linear_cost_at_one_size_goes_through_the_origin():
    c = LinearCost()
    c.add(10, 0.05)
    c.add(10, 0.05)
    assert c.coefficients == (0.0, pytest.approx(0.005))


def test_cost_model_predicts_the_planes_of_a_budget():
    m = CostModel()
    assert m.planes_within(0.1) is None
    for k in (4, 8, 16):
        m.slice.add(k, 0.01 + 0.002 * k)
        m.draw.add(k * 1000, k, 0.004 + 1e-6 * k * 1000)
    m.triangles_per_plane = 1000
    k = m.planes_within(0.1)
    assert m.frame(k) == pytest.approx(0.1)


def test_draw_cost_separates_triangles_from_filling_planes():
    d = DrawCost()
    rnd = random.Random(1)
    for _ in range(20):
        t, p = rnd.randint(1000, 200_000), rnd.randint(1, 60)
        d.add(t, p, 0.003 + 2e-7 * t + 0.001 * p)
    fixed, per_t, per_p = d.coefficients
    assert fixed == pytest.approx(0.003, rel=1e-3)
    assert per_t == pytest.approx(2e-7, rel=1e-3) and per_p == pytest.approx(0.001, rel=1e-3)
    assert d.triangles_within(0.003 + 0.001 * 50 + 2e-7 * 1000, 50) == pytest.approx(1000)
    assert d.triangles_within(0.01, 100) == 0.0          # the planes alone take longer


# -------------------------------------------------------------- budgets
def test_the_first_frame_is_a_probe_then_frames_keep_the_budget():
    p = Planner(BUDGET)
    w = FakeWorld(p, target=400)
    w.run_until(3.0, inputs=drag(0.0, 3.0))
    views = frames_of(w, kind="view")
    assert views[0][0].max_planes == PROBE_PLANES
    assert len(views) > 20
    for job, res in views[3:]:        # once the costs are measured
        assert w.frame_seconds(job, res) <= BUDGET
    # and it uses the budget: the planes are those of the largest level within it
    last_job, last = views[-1]
    assert w.frame_seconds(last_job, last) > 0.25 * BUDGET


@pytest.mark.parametrize("costs", [
    FakeCosts(),                                               # cheap slicing
    FakeCosts(slice_fixed=0.06, slice_per_plane=0.001),        # a big mesh: dear projection
    FakeCosts(draw_per_triangle=2e-6, triangles_per_plane=20000),   # dear drawing
    FakeCosts(draw_per_triangle=1e-8, draw_per_plane=0.004),        # bound by filling
])
def test_budget_kept_whatever_the_costs(costs):
    p = Planner(BUDGET)
    w = FakeWorld(p, costs, target=1000)
    w.run_until(4.0, inputs=drag(0.0, 4.0))
    views = frames_of(w, kind="view")
    over = [w.frame_seconds(j, r) for j, r in views[3:] if w.frame_seconds(j, r) > BUDGET]
    assert not over


def test_a_budget_that_cannot_be_kept_gives_the_fewest_planes():
    c = FakeCosts(slice_fixed=0.3)                  # every frame over budget
    p = Planner(BUDGET)
    w = FakeWorld(p, c, target=500)
    w.run_until(3.0, inputs=drag(0.0, 3.0))
    views = frames_of(w, kind="view")
    assert views[-1][1].planes <= 3


# ------------------------------------------------------------ refinement
def test_refinement_adds_midway_planes_level_by_level_then_the_lossless_still():
    p = Planner(BUDGET)
    w = FakeWorld(p, target=400)
    w.run_until(1.0, inputs=drag(0.0, 1.0))
    release = 1.0
    w.run_until(10.0)
    after = [(j, r) for j, r in w.shown() if j.seq > frames_of(w, kind="view")[-1][0].seq]
    kinds = [j.kind for j, _ in after]
    assert kinds and set(kinds) <= {"refine", "still"}
    levels = [r.level for j, r in after if j.kind == "refine"]
    top = frames_of(w, kind="view")[-1][1].level
    assert levels == list(range(top - 1, -1, -1))    # one level at a time, down to 0
    planes = [r.planes for _, r in after]
    assert planes == sorted(planes) and planes[-1] == 400
    assert all(j.encoder == "jpeg" for j, _ in after[:-1])
    assert after[-1][0].state == "still" and after[-1][0].encoder == "png"
    # refinement starts no earlier than the idle time after the last input
    first = next(t0 for t0, _, j, _, ok in w.log if j.kind == "refine")
    assert first >= release + IDLE_SECONDS - 1e-9
    assert p.state(w.t) == "still"
    assert p.next_job(w.t) == (None, None)            # nothing more to do


def test_passes_that_would_make_the_still_late_are_skipped():
    c = FakeCosts(draw_per_triangle=1e-6, triangles_per_plane=5000)   # 400 planes: 2 s a draw
    p = Planner(BUDGET)
    w = FakeWorld(p, c, target=400)
    w.run_until(1.0, inputs=drag(0.0, 1.0))
    w.run_until(20.0)
    views = frames_of(w, kind="view")
    after = [(j, r) for j, r in w.shown() if j.seq > views[-1][0].seq]
    levels = [r.level for j, r in after if j.kind == "refine"]
    assert levels[-1] == 0 and levels == sorted(levels, reverse=True)
    top = views[-1][1].level
    assert len(levels) < top                      # some levels were never drawn
    still_t = next(t1 for _, t1, j, _, ok in w.log if ok and j.state == "still")
    # the still came about when the deadline allows, or straight after the passes
    # that were cheap (the target pass alone takes what it takes); showing every
    # pass would take about twice the target pass
    direct = c.slice(400) + c.draw(400 * 5000, 400) + c.encode["png"]
    assert still_t - 1.0 <= max(STILL_SECONDS, IDLE_SECONDS + direct) * (1 + 2 * CHEAP_PASS)
    every = sum(c.draw(5000 * n, n) for n in (400, 200, 100, 50, 25, 13))
    assert still_t - 1.0 < IDLE_SECONDS + every


def test_a_still_camera_at_the_target_gets_its_lossless_frame_without_slicing():
    p = Planner(BUDGET)
    w = FakeWorld(p, target=5)                      # the first frame is the target
    w.run_until(2.0)
    kinds = [(j.kind, j.encoder) for j, _ in w.shown()]
    assert kinds == [("view", "jpeg"), ("still", "png")]


def test_input_during_refinement_cancels_it_at_once():
    p = Planner(BUDGET)
    w = FakeWorld(p, FakeCosts(slice_per_plane=0.01), target=800)
    w.run_until(0.5, inputs=drag(0.0, 0.5))
    # let refinement run into its dear passes, then move again
    w.run_until(1.2)
    refines = [e for e in w.log if e[2].kind == "refine"]
    assert refines, "refinement did not start"
    t_move = w.t + 0.001
    w.run_until(t_move + 0.6, inputs=drag(t_move, t_move + 0.6))
    moved_v = max(j.view_v for _, _, j, _, _ in w.log)
    # every refinement frame shown belongs to the camera it was made for, and
    # none of an older camera comes after a newer one
    shown = w.shown()
    views = [(j.view_v, j.look_v) for j, _ in shown]
    assert views == sorted(views)
    for j, _ in shown:
        if j.kind == "refine":
            later = [k for k, _ in shown if k.seq > j.seq]
            assert all(k.view_v >= j.view_v for k in later)
    # the first job after the move is an interactive one for the new camera
    after = [e for e in w.log if e[0] >= t_move]
    first = after[0][2]
    assert first.kind in ("view", "refine")
    if first.kind == "refine":      # the pass that was running: cancelled, not shown
        assert after[0][4] is False
        assert after[1][2].kind == "view"
    assert moved_v > refines[-1][2].view_v


def test_a_stale_refinement_is_refused_and_says_so():
    p = Planner(BUDGET)
    w = FakeWorld(p, target=400)
    w.run_until(0.3, inputs=drag(0.0, 0.3))
    w.run_until(0.3 + IDLE_SECONDS + 1e-6)
    job, _ = p.next_job(w.t)
    assert job.kind == "refine" and p.is_current(job)
    p.camera_changed(w.t)                       # the mouse moves while it runs
    assert not p.is_current(job)
    res = w.run_job(job)
    p.done(job, res)
    assert not p.accept(job)


def test_no_frame_of_an_older_request_after_a_newer_one():
    rnd = random.Random(5)
    p = Planner(BUDGET)
    jobs = []
    for _ in range(200):
        if rnd.random() < 0.5:
            p.camera_changed(0.0)
        else:
            p.look_changed(0.0)
        jobs.append(Job(len(jobs) + 1, rnd.choice(["view", "redraw", "refine", "still"]),
                        p.view_v, p.look_v, "interactive"))
    rnd.shuffle(jobs)                           # pushes in any order
    accepted = [j for j in jobs if p.accept(j)]
    assert accepted
    seqs = [j.seq for j in accepted]
    assert seqs == sorted(seqs)
    versions = [(j.view_v, j.look_v) for j in accepted]
    assert versions == sorted(versions)


# ------------------------------------------------------------------- LoD
def _world_at_still(target=600, costs=None, probe=True):
    p = Planner(BUDGET)
    w = FakeWorld(p, costs or FakeCosts(triangles_per_plane=4000), target=target)
    w.run_until(2.0)      # first frame, refinement, still
    assert p.state(w.t) == "still"
    if probe:             # decimation timed once, then the draw probe
        job = p.background_job(w.t)
        assert job.kind == "calibrate"
        p.done(job, Result(True, seconds={"decimate": 0.05, "decimate_triangles": 20000}))
        w.run_until(w.t + 1.0)
        assert p._probe == "done"
    return p, w


def test_edits_redraw_the_slices_made_within_the_budget():
    p, w = _world_at_still()
    for i in range(10):
        p.look_changed(w.t)
        job = w.step([])
        assert job.kind == "redraw"
        res = w.log[-1][3]
        assert w.frame_seconds(job, res) <= BUDGET
        assert res.sliced == 0


def test_decimation_is_bought_only_once_it_pays_off_and_then_used():
    # drawing the 600 target planes costs their triangles, not their pixels
    p, w = _world_at_still(costs=FakeCosts(triangles_per_plane=4000, draw_per_plane=3e-5))
    p.costs.decimate.add(600 * 4000, 600 * 4000 * 2e-6)     # measured: 4.8 s
    price = p.costs.decimate.predict(600 * 4000)
    bought = None
    t_edits = 0.0
    for i in range(400):
        p.look_changed(w.t)
        bg = p.background_job(w.t)
        if bg is not None:
            bought = (bg, p.progress.edit_frames)
            break
        job = w.step([])
        t_edits += w.frame_seconds(job, w.log[-1][3])
    assert bought is not None and bought[0].kind == "decimate"
    # lod.reuse's rule: bought at the first edit frame count that repays the price
    # from the time a level saves per frame against the full slices
    from lod.reuse import break_even_frames
    full = p.costs.redraw(4000 * 600, 600, pixels=p.pixels)
    level = p.costs.redraw(bought[0].triangles, 600, pixels=p.pixels)
    even = break_even_frames(price, full, level)
    assert bought[1] >= even > bought[1] - 1 and bought[1] > 1
    assert w.c.draw(bought[0].triangles, 600) + 0.002 <= BUDGET_FILL * BUDGET * 1.001
    p.done(bought[0], Result(True, 0, 0, 0, 600, bought[0].triangles, 0, {}, None, 0.9))
    p.look_changed(w.t)
    job, _ = p.next_job(w.t)
    assert job.kind == "redraw" and job.lod
    p.done(job, w.run_job(job))
    assert p.accept(job)
    # after the edits: the undecimated target, lossless ("less decimation")
    w.run_until(w.t + 1.0)
    last = w.shown()[-1][0]
    assert last.kind == "still" and last.encoder == "png" and not last.lod


def test_decimation_is_not_bought_when_filling_the_planes_is_the_cost():
    p, w = _world_at_still(costs=FakeCosts(triangles_per_plane=4000, draw_per_triangle=1e-9,
                                           draw_per_plane=0.001))
    p.costs.decimate.add(600 * 4000, 0.001)                # even if it were nearly free
    for i in range(100):
        p.look_changed(w.t)
        assert p.background_job(w.t) is None
        w.step([])


def test_a_moving_camera_never_buys_decimation():
    p = Planner(BUDGET)
    p.costs.decimate.add(1e5, 0.01)       # even if it were cheap
    w = FakeWorld(p, target=600)
    for t in drag(0.0, 2.0):
        w.run_until(t, inputs=[t])
        assert p.background_job(w.t) is None


def test_decimation_cost_is_measured_once_after_a_still_frame_then_the_draw_probe():
    p, w = _world_at_still(probe=False)
    job = p.background_job(w.t)
    assert job is not None and job.kind == "calibrate"
    assert p.background_job(w.t) is None        # one at a time
    p.done(job, Result(True, seconds={"decimate": 0.2, "decimate_triangles": 1000}))
    assert len(p.costs.decimate) == 1
    assert p.background_job(w.t) is None
    n = len(p.costs.draw)
    probe = w.step([])                         # the GL thread draws both samples
    assert probe.kind == "probe" and not w.log[-1][4]       # measured, never shown
    assert len(p.costs.draw) == n + 2 and p._probe == "done"
    assert p.next_job(w.t) == (None, None)


def test_lod_off_never_decimates():
    p = Planner(BUDGET, lod="off")
    w = FakeWorld(p, target=600)
    w.run_until(2.0)
    assert p.background_job(w.t) is None


def _orbit_planes(costs):
    """Planes of a drag's view frames, checked: once the costs are measured, each has
    the planes of the finest ladder level whose frame the true costs fit into the
    budget's fill, unless the growth cap stops it."""
    from slicer.viewer.ladder import Ladder
    from slicer.viewer.scheduler import MAX_GROWTH
    p = Planner(BUDGET)
    w = FakeWorld(p, costs, target=600)
    w.run_until(4.0, inputs=drag(0.0, 4.0))
    views = frames_of(w, kind="view")
    fill = BUDGET_FILL * BUDGET

    def seconds(k):
        tri = k * costs.triangles_per_plane
        return costs.slice(k) + costs.draw(tri, k) + costs.encode["jpeg"]
    prev = views[5][1].planes
    for job, res in views[6:]:
        lad = Ladder.plan(0.0, 1.0, 600, job.max_planes)
        assert res.planes == lad.count(lad.top) and seconds(res.planes) <= BUDGET
        if lad.top > 0:
            finer = lad.count(lad.top - 1)
            assert seconds(finer) > fill * (1 + 1e-9) or \
                finer > int(MAX_GROWTH * prev) + 1, (finer, prev)
        prev = res.planes
    return [r.planes for _, r in views[6:]]


@pytest.mark.parametrize("costs", [
    FakeCosts(slice_fixed=0.05, slice_per_plane=0.0015),   # flat: every tet each frame
    FakeCosts(slice_fixed=0.008, slice_per_plane=0.0015),  # bricked: the planes' bricks
    FakeCosts(draw_per_triangle=1e-8, draw_per_plane=0.004),
])
def test_orbiting_draws_the_most_planes_the_costs_allow(costs):
    """While the camera moves, frames take the most planes the measured costs allow
    (to the ladder's levels, which halve: between half and all of them)."""
    assert _orbit_planes(costs)


def test_cheaper_slicing_buys_planes():
    """A slicing without the fixed pass over the mesh (bricks) buys more planes."""
    flat = _orbit_planes(FakeCosts(slice_fixed=0.05, slice_per_plane=0.0015))
    bricked = _orbit_planes(FakeCosts(slice_fixed=0.008, slice_per_plane=0.0015))
    assert min(bricked) > max(flat)
