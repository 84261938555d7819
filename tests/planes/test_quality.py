"""Quality targets (``slicer.planes.quality``): the count chosen for a CIEDE2000 target
delivers it against the exact reference; pilots are reused; ceilings are
reported; absurd targets are refused.

Images are small and rendered by the software compositor (no GL context
needed), except one GL case; references are cached in pytest's cache.
"""

import json
import math
import re
from dataclasses import replace

import numpy as np
import pytest

import slicer
from _meshes import box_mesh
from slicer.errors import RenderError, SceneError, SlicerError, SlicingError
from slicer.io.default_mesh import default_mesh
from slicer.planes.quality import (NestedStack, PlaneLattice, _factor, check_target,
                            next_pass_delta_e, pilot_delta_e, render_to_target)
from slicer.renderers.software import composite_stack
from slicer.planes.spacing import depth_range
from slicer.colour.transfer import TransferFunction, default_transfer

SIZE = (64, 64)
#: The issue's promise: measured mean ΔE at most this times the target.
RATIO = 1.5


@pytest.fixture(scope="module")
def small():
    return default_mesh(8, 16, 8)


def _tfs(mesh):
    base = default_transfer(mesh)
    band = TransferFunction(((0, "#2040ff"), (0.5, "#ffffff"), (1, "#ff4020")),
                            ((0, 0.0), (0.45, 0.0), (0.5, 0.9), (0.55, 0.0), (1, 0.0)))
    return {"viridis": base, "coolwarm": default_transfer(mesh, name="coolwarm"),
            "dense": replace(base, unit_distance=base.unit_distance / 4), "band": band}


VIEWS = {"front": {}, "oblique": {"azimuth": 40, "elevation": 25},
         "side": {"azimuth": 95, "elevation": -10}}
CASES = [("viridis", "oblique"), ("viridis", "side"), ("coolwarm", "front"),
         ("coolwarm", "oblique"), ("dense", "oblique"), ("dense", "side"), ("band", "side")]


@pytest.fixture(scope="module")
def reference(small, request, tmp_path_factory):
    """``reference(tf name, view name) -> (view, tf, exact RenderResult)``, cached on disk
    (in pytest's cache folder when the cache plugin runs, else for this session)."""
    from experiments._util import cached_reference
    cache = (request.config.cache.mkdir("quality-references")
             if getattr(request.config, "cache", None) is not None
             else tmp_path_factory.mktemp("quality-references"))
    tfs, done = _tfs(small), {}

    def get(tname, vname):
        if (tname, vname) not in done:
            view = slicer.View.default(small, **VIEWS[vname])
            tf = tfs[tname].for_mesh(small)
            ref = cached_reference(small, view, tf, SIZE, name=f"q_{tname}_{vname}", cache=cache)
            done[tname, vname] = view, tf, ref
        return done[tname, vname]
    return get


def _soft(mesh, view, tf, **kw):
    return slicer.render(mesh, view, tf, size=SIZE, renderer="software", **kw)


# ------------------------------------------------------------------ delivered quality
@pytest.mark.parametrize("tname,vname", CASES)
@pytest.mark.parametrize("target", [1.0, 0.4])
def test_measured_mean_delta_e_is_within_the_promise(small, reference, tname, vname, target):
    view, tf, ref = reference(tname, vname)
    r = _soft(small, view, tf, quality=target)
    q = r.meta["quality"]
    c = slicer.compare(ref.rgba, r.rgba, mask="foreground")
    assert q["reached"] and q["message"] is None
    assert c.delta_e_mean <= RATIO * target, (q, c.delta_e_mean)
    # the prediction is an honest estimate of the image delivered, not a bound far off
    assert c.delta_e_mean / 3 <= q["predicted_delta_e"] <= 2.5 * max(c.delta_e_mean, 0.05)
    assert q["predicted_delta_e"] <= target * (1 + 1e-9)
    assert r.n_planes == q["n_planes"] == r.meta["stack"].n_planes


@pytest.mark.parametrize("target", [1.0, 0.4])
def test_a_shaded_target_is_met_against_the_shaded_reference(small, target, tmp_path_factory):
    from experiments._util import cached_reference
    from slicer.renderers.blending import Lighting
    view = slicer.View.default(small, **VIEWS["oblique"])
    tf = _tfs(small)["viridis"].for_mesh(small)
    ref = cached_reference(small, view, tf, SIZE, name="q_shaded", lighting=Lighting(),
                           cache=tmp_path_factory.getbasetemp() / "q-shaded")
    r = _soft(small, view, tf, quality=target, shade=True)
    q = r.meta["quality"]
    c = slicer.compare(ref.rgba, r.rgba, mask="foreground")
    assert q["reached"] and c.delta_e_mean <= RATIO * target, (q, c.delta_e_mean)
    assert c.delta_e_mean / 3 <= q["predicted_delta_e"] <= 2.5 * max(c.delta_e_mean, 0.05)
    # the lit image, not the composite one at the same planes
    plain = _soft(small, view, tf, regions=r.n_planes)
    assert slicer.compare(plain.rgba, r.rgba).delta_e_mean > 1.0


@pytest.mark.parametrize("tname,vname", [("viridis", "oblique"), ("dense", "side")])
def test_p95_targets_bound_the_worst_pixels(small, reference, tname, vname):
    view, tf, ref = reference(tname, vname)
    r = _soft(small, view, tf, quality_p95=2.0)
    c = slicer.compare(ref.rgba, r.rgba, mask="foreground")
    q = r.meta["quality"]
    assert q["quality"] is None and q["quality_p95"] == 2.0
    assert c.delta_e_p95 <= RATIO * 2.0, (q, c.delta_e_p95)
    both = _soft(small, view, tf, quality=0.3, quality_p95=2.0)  # both must hold
    assert both.n_planes >= r.n_planes


def test_adaptive_spacing_meets_the_target_too(small, reference):
    view, tf, ref = reference("dense", "oblique")
    r = _soft(small, view, tf, quality=0.5, adaptive=True)
    c = slicer.compare(ref.rgba, r.rgba, mask="foreground")
    assert r.meta["quality"]["adaptive"] and c.delta_e_mean <= RATIO * 0.5
    d = np.diff(r.meta["stack"].plane_depths)
    assert d.min() > 0 and d.max() / d.min() > 1.5  # really non-uniform


def test_gl_renders_meet_the_target(small, reference, gl_renderer):
    view, tf, ref = reference("viridis", "oblique")
    r = slicer.render(small, view, tf, size=SIZE, renderer=gl_renderer(SIZE), quality=0.5)
    c = slicer.compare(ref.rgba, r.rgba, mask="foreground")
    assert r.meta["renderer"] == "gl" and c.delta_e_mean <= RATIO * 0.5


# ------------------------------------------------------------------ the estimator
def test_the_nested_difference_factor_on_a_model_quadrature():
    """The derivation of 1 / sqrt(m^2p - 1) on its own: lattice rules (planes at
    j / n, Voronoi weights) of integrands with jumps at random depths (inside the
    range, as where rays enter and leave cells), per 'pixel'. The RMS error of
    the finer rule is the RMS difference of two nested rules times the factor,
    for m = 2 and 4 (p = 1)."""
    rng = np.random.default_rng(1)
    pixels, jumps = 4000, 5
    c = rng.uniform(0.1, 0.9, (pixels, jumps))
    a = rng.normal(0, 1, (pixels, jumps))
    exact = np.sum(a * (1 - c), axis=1)

    def rule(n):
        z = np.arange(1, n) / n
        w = np.full(n - 1, 1.0 / n)
        w[[0, -1]] = 1.5 / n
        f = np.sum(a[:, None, :] * (z[None, :, None] >= c[:, None, :]), axis=2)
        return f @ w

    i16, i32, i64 = rule(16), rule(32), rule(64)
    rms = lambda x: float(np.sqrt(np.mean(x * x)))  # noqa: E731
    truth = rms(i64 - exact)
    assert rms(i32 - i64) * _factor(2, 1.0) == pytest.approx(truth, rel=0.08)
    assert rms(i16 - i64) * _factor(4, 1.0) == pytest.approx(truth, rel=0.08)
    # classical Richardson (error of the finer = the difference, for p = 1) is 1.7x off
    assert rms(i32 - i64) > 1.5 * truth


def test_next_pass_prediction_for_a_viewer(small, reference):
    """The viewer's hook: from two passes (n, 2n), the ΔE of the next one (4n)."""
    view, tf, ref = reference("coolwarm", "oblique")
    z0, z1 = depth_range(small, view)
    nested = NestedStack(small, view, PlaneLattice.uniform(z0, z1), 32)
    a = composite_stack(nested.stack, view, tf, SIZE)
    b = composite_stack(nested.refine(2), view, tf, SIZE)
    c = composite_stack(nested.refine(2), view, tf, SIZE)
    predicted = next_pass_delta_e(a, b)
    measured = slicer.compare(ref.rgba, c.rgba, mask="foreground").delta_e_mean
    assert measured / 1.5 <= predicted <= measured * 1.5
    assert next_pass_delta_e(a, b, statistic="p95") > predicted
    with pytest.raises(SlicingError):
        next_pass_delta_e(a, b, statistic="max")
    assert pilot_delta_e(a, a).max() == 0.0


# ------------------------------------------------------------------ lattices and reuse
def test_lattice_planes_and_nesting():
    lat = PlaneLattice.uniform(-1.0, 3.0)
    for n, phase in ((8, 0.0), (8, 0.5), (5, 1 / 3)):
        planes = lat.regions(n, phase).planes
        j = np.arange(-1, n + 1) + phase
        want = -1.0 + 4.0 * j[(j > 0) & (j < n)] / n
        np.testing.assert_allclose(planes, want, rtol=0, atol=1e-12)
    mesh = box_mesh((2, 2, 3), hi=(1.0, 2.0, 1.5))
    view = slicer.View.default(mesh, azimuth=0)
    z0, z1 = depth_range(mesh, view)
    nested = NestedStack(mesh, view, PlaneLattice.uniform(z0, z1), 4)
    first = nested.stack.plane_depths.copy()
    for r in (2, 3):
        st = nested.refine(r)
        assert st.n_planes == nested.n - 1 == nested.planes_sliced
        np.testing.assert_allclose(st.plane_depths, z0 + (z1 - z0) * np.arange(1, nested.n)
                                   / nested.n, rtol=0, atol=1e-12)
        assert st.plane_spacing.sum() == pytest.approx(z1 - z0, rel=1e-12)
        assert st.volume_estimate == pytest.approx(mesh.volume, rel=1e-12)
    assert np.isin(first, st.plane_depths).all()


def test_pilot_slices_are_reused_not_recut(small, reference, monkeypatch):
    """Every plane of the final stack is sliced once: the pilots' slices are in it
    bit for bit, and the renders are the pilots' plus at most one."""
    import slicer.slicing as slicing
    view, tf, _ = reference("viridis", "side")
    sliced, stacks = [], []
    real = slicing.slice_mesh

    def counting(mesh, v, regions, **kw):
        sliced.append(regions.num_regions)
        return real(mesh, v, regions, **kw)

    def draw(st):
        stacks.append(st)
        return composite_stack(st, view, tf, SIZE)

    monkeypatch.setattr(slicing, "slice_mesh", counting)
    res, rep = render_to_target(small, view, tf, draw, quality=0.4, order=1.0)
    final = res.meta["stack"]
    assert rep.n_planes > rep.pilot_planes[-1]  # a final render beyond the pilots
    assert sum(sliced) == final.n_planes == res.meta["planes_sliced"]
    assert [s.n_planes for s in stacks] == list(rep.pilot_planes) + [final.n_planes]
    for pilot in stacks[:-1]:
        idx = np.searchsorted(final.plane_depths, pilot.plane_depths)
        np.testing.assert_array_equal(final.plane_depths[idx], pilot.plane_depths)
        for i, k in enumerate(idx[::3]):
            a, b = pilot.plane(3 * i), final.plane(k)
            np.testing.assert_array_equal(a.triangles, b.triangles)
            np.testing.assert_array_equal(a.vertices, b.vertices)
    assert res.seconds["pilot"] > 0 and res.seconds["slice"] > 0
    assert res.seconds["total"] == pytest.approx(
        sum(res.seconds[k] for k in ("slice", "upload", "draw", "readback")))


def test_a_target_the_pilots_meet_needs_no_final_render(small, reference):
    view, tf, _ = reference("viridis", "front")
    calls = []

    def draw(st):
        calls.append(st.n_planes)
        return composite_stack(st, view, tf, SIZE)

    res, rep = render_to_target(small, view, tf, draw, quality=20.0)
    assert calls == list(rep.pilot_planes) and rep.n_planes == calls[-1]
    assert rep.predicted_delta_e < 20.0 and rep.reached


# ------------------------------------------------------------------ ceilings
def test_a_ceiling_that_prevents_the_target_is_reported(small, reference):
    view, tf, ref = reference("dense", "side")
    r = _soft(small, view, tf, quality=0.05, max_planes=40)
    q = r.meta["quality"]
    assert not q["reached"] and r.n_planes <= 40 and q["limit"] == 40
    assert re.fullmatch(r"target not reachable within 40 planes; predicted ΔE [0-9.]+",
                        q["message"]), q["message"]
    assert q["predicted_delta_e"] > 0.05
    measured = slicer.compare(ref.rgba, r.rgba, mask="foreground").delta_e_mean
    assert measured > 0.05  # the report is right: the target is missed


def test_the_memory_budget_is_a_ceiling(small, reference):
    view, tf, _ = reference("viridis", "side")
    res, rep = render_to_target(small, view, tf,
                                lambda st: composite_stack(st, view, tf, SIZE),
                                quality=0.01, available_bytes=20e6)
    assert not rep.reached and rep.limit_reason == "memory"
    assert "(the memory budget)" in rep.message and rep.n_planes <= rep.limit


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("bad", [0, 0.0, -1.0, float("nan"), float("inf"), True, "1", None,
                                 101.0])
def test_absurd_targets_are_refused(bad):
    with pytest.raises(SlicingError) as e:
        check_target(bad)
    assert "\n" not in str(e.value) and "quality" in str(e.value)


def test_absurd_targets_through_every_door(small, tmp_path):
    view = slicer.View.default(small)
    for kw in ({"quality": 0}, {"quality": float("nan")}, {"quality_p95": -2},
               {"quality": 1, "max_planes": 2}):
        with pytest.raises(SlicerError):
            _soft(small, view, None, **kw)
    with pytest.raises(SceneError, match=r"\[slicing\] quality must be"):
        slicer.Scene.from_dict({"slicing": {"quality": -1}})
    with pytest.raises(SceneError, match="not both"):
        slicer.Scene.from_dict({"slicing": {"quality": 1, "regions": 32}})
    for kw, what in (({"regions": 16}, "regions"), ({"lod": 0.5}, "lod")):
        with pytest.raises(RenderError, match=what):
            _soft(small, view, None, quality=1, **kw)
    with pytest.raises(RenderError, match="needs a quality target"):
        _soft(small, view, None, adaptive=True)


# ------------------------------------------------------------------ scene and CLI
def test_scene_key_quality(small, tmp_path):
    scene = slicer.datasets.load_scene("default").override(quality=0.8, size=SIZE)
    assert scene.regions is None and scene.quality == 0.8
    path = scene.save(tmp_path / "q.toml")
    back = slicer.Scene.load(path)
    assert back.quality == 0.8 and back.to_dict()["slicing"]["quality"] == 0.8
    r = slicer.render(path, renderer="software")
    assert r.meta["quality"]["quality"] == 0.8 and r.n_planes == r.meta["quality"]["n_planes"]
    assert back.override(regions=16).quality is None  # regions replace the target
    plain = slicer.render(path, renderer="software", regions=16)  # explicit regions win
    assert plain.n_planes == 16 and "quality" not in plain.meta


def _cli(capsys, *args):
    from slicer.cli import main
    code = main(["render", "default", "--size", "48x48", "--renderer", "software",
                 "--repeat", "1", "--json", *args])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 else None), err


def test_cli_json_keys(capsys, tmp_path):
    code, out, err = _cli(capsys, "--quality", "1.0", "--out", str(tmp_path / "q.png"))
    assert code == 0, err
    for key in ("quality", "predicted_delta_e", "pilot_planes", "n_planes"):
        assert key in out
    assert out["quality"] == 1.0 and out["seconds"]["pilot"] > 0 and out["quality_reached"]
    assert out["predicted_delta_e"] <= 1.0 and out["n_planes"] >= out["pilot_planes"][-1]
    assert (tmp_path / "q.png").exists()
    code, plain, _ = _cli(capsys, "--regions", "8")
    assert code == 0 and not {"quality", "predicted_delta_e", "pilot_planes"} & set(plain)
    assert "pilot" not in plain["seconds"]


def test_cli_ceiling_note_and_errors(capsys):
    code, out, err = _cli(capsys, "--quality", "0.01", "--max-planes", "20")
    assert code == 0 and not out["quality_reached"] and out["n_planes"] <= 20
    assert re.search(r"slicer: note: target not reachable within 20 planes; predicted ΔE",
                     err)
    for bad in (["--quality", "0"], ["--quality", "nan"], ["--quality-p95", "-1"],
                ["--quality", "1", "--regions", "16"], ["--max-planes", "50"],
                ["--adaptive"], ["--quality", "1", "--max-planes", "1"]):
        code, _, err = _cli(capsys, *bad)
        assert code == 1 and err.startswith("slicer: error:") and err.count("\n") == 1, bad
    code, _, err = _cli(capsys, "--quality", "abc")  # a usage error: one line, exit 2
    assert code == 2 and err.startswith("slicer: error: argument --quality") \
        and err.count("\n") == 1


def test_factor_matches_classical_limits():
    assert _factor(2, 1.0) == pytest.approx(1 / math.sqrt(3))
    assert _factor(4, 1.0) == pytest.approx(1 / math.sqrt(15))
    assert _factor(2, 2.0) == pytest.approx(1 / math.sqrt(15))
