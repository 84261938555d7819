"""The generated ``quake-small`` store (slicer.io.quake.write_quake_store) under a
temporary ``$SLICER_CACHE``, with 4 steps: the paper's counts at 1/64, float16
steps within half an ulp of the float32 field, per-step ranges that are the
stored values' own, resuming, the disk check; and vector fields by magnitude or
component (``velocity:x``), with one error line for a component that does not exist."""

import numpy as np
import pytest

from _stores import vector_steps, write_mesh_store
from _meshes import box_mesh
from slicer.errors import FieldError, SlicerError
from slicer.io import quake
from slicer.store import StoreError, open_store

STEPS = 4


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        root = tmp_path_factory.mktemp("cache")
        mp.setenv("SLICER_CACHE", str(root))
        mp.setenv(quake.STEPS_ENV, str(STEPS))
        yield root


@pytest.fixture(scope="module")
def store(cache):
    from slicer.store import open_cached
    return open_cached("quake-small")


@pytest.fixture(scope="module")
def source(store):
    points, tets = quake.quake_mesh(quake.QUAKE_SMALL)
    return points, tets


def test_counts_names_and_dtype(store, cache):
    assert store.location == str(cache / f"quake-small-s{STEPS}.zarr")
    assert store.n_tets == 1092114 and store.n_points == 193960
    assert abs(store.n_tets * 64 / quake.PAPER_TETS - 1) < 0.01
    assert store.n_steps == STEPS and store.fields == {"velocity": 3}
    assert store.meta["steps_dtype"] == "float16"
    np.testing.assert_allclose(store.times, np.linspace(0, 40, STEPS))


def test_steps_are_the_float32_field_rounded_to_float16(store, source):
    points, _ = source
    field = quake.QuakeField(points)
    pid = store.source_point_ids()
    peak = 0.0
    for k in range(STEPS):
        v32 = field(store.times[k])[pid].astype(np.float64)
        v16 = np.asarray(store._read("steps/velocity", k), np.float64)
        # round to nearest: half an ulp (2^-11 relative), or half the smallest subnormal
        assert (np.abs(v16 - v32) <= np.abs(v32) * 2.0 ** -11 + 2.0 ** -25).all()
        peak = max(peak, float(np.abs(v32).max()))
    assert peak > 1.0                                   # the wave is there


def test_ranges_are_the_stored_values_and_opening_reads_no_step(store, cache):
    for k in range(STEPS):
        v = np.asarray(store._read("steps/velocity", k), np.float64)
        mag = np.linalg.norm(v, axis=1)
        assert store.field_range("velocity:magnitude", k) == (mag.min(), mag.max())
        assert store.field_range("velocity_magnitude", k) == (mag.min(), mag.max())
        for i, c in enumerate("xyz"):
            assert store.field_range(f"velocity:{c}", k) == (v[:, i].min(), v[:, i].max())
    from slicer.io import load_series
    series = load_series("quake-small", "velocity:y")
    s = series.store
    before = s.bytes_read
    lo, hi = series.field_range("velocity:y")          # from the metadata
    assert s.bytes_read == before
    assert (lo, hi) == store.field_range("velocity:y")
    assert series.field_names == ("velocity:y",)
    np.testing.assert_array_equal(series.values(STEPS - 1, "velocity:y"),
                                  _component(s, STEPS - 1, 1))


def _component(store, k, i):
    v = np.empty((store.n_points, 3))
    v[store.source_point_ids()] = store._read("steps/velocity", k)
    return v[:, i]


def test_a_rerun_is_up_to_date(store):
    from slicer.store.cache import cached_store_path
    res = quake.write_quake_store(cached_store_path("quake-small"), "quake-small")
    assert res["up_to_date"] and res["n_steps"] == STEPS


def test_an_interrupted_build_resumes_at_its_step(tmp_path, monkeypatch, store):
    loc = tmp_path / "q.zarr"
    calls = []
    real = quake.QuakeField.__call__

    def dying(self, t, out=None):
        calls.append(t)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, t, out)
    monkeypatch.setattr(quake.QuakeField, "__call__", dying)
    with pytest.raises(KeyboardInterrupt):
        quake.write_quake_store(loc, "quake-small", steps=STEPS)
    with pytest.raises(StoreError, match="unfinished|no store"):
        open_store(loc)
    monkeypatch.setattr(quake.QuakeField, "__call__", real)
    res = quake.write_quake_store(loc, "quake-small", steps=STEPS)
    assert res["resumed"] and not res["up_to_date"]
    got = open_store(loc)
    for k in range(STEPS):
        np.testing.assert_array_equal(got._read("steps/velocity", k),
                                      store._read("steps/velocity", k))
    assert got.meta["ranges"] == store.meta["ranges"]


def test_too_little_disk_is_refused_with_the_estimate(tmp_path, monkeypatch, store):
    import shutil
    from slicer.store import store_bytes
    # the estimate bounds a real store's size
    assert store_bytes(store.location) <= quake.estimate_bytes(quake.QUAKE_SMALL, STEPS)["total"]
    from collections import namedtuple
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10 ** 9, 10 ** 9 - 5000, 5000))
    est = quake.estimate_bytes(quake.QUAKE)
    assert est["total"] > 5e9
    with pytest.raises(StoreError, match=r"not enough disk for the quake store: it needs "
                                         r"about .*\(estimate\)"):
        quake.write_quake_store(tmp_path / "big.zarr", "quake")
    assert not list(tmp_path.iterdir())


def test_bad_step_counts_are_one_line(monkeypatch):
    monkeypatch.setenv(quake.STEPS_ENV, "zero")
    with pytest.raises(SlicerError, match="SLICER_QUAKE_STEPS"):
        quake.steps_for("quake-small")
    monkeypatch.delenv(quake.STEPS_ENV)
    assert quake.steps_for("quake") == 800 and quake.store_name("quake") == "quake"
    assert quake.store_name("quake-small", 6) == "quake-small-s6"


# ---------------------------------------------------------------- vector fields
@pytest.fixture(scope="module")
def vstore(tmp_path_factory):
    mesh = box_mesh((3, 3, 2))
    loc = tmp_path_factory.mktemp("v") / "v.zarr"
    write_mesh_store(loc, mesh, steps=vector_steps(mesh.points, 3), times=[0.0, 1.0, 2.0])
    return open_store(loc), mesh


@pytest.mark.parametrize("spec, comp", [("v", "magnitude"), ("v_magnitude", "magnitude"),
                                        ("v:magnitude", "magnitude"), ("v:x", 0), ("v:y", 1),
                                        ("v:z", 2), ("p", None)])
def test_a_vector_by_magnitude_or_component(vstore, spec, comp):
    store, mesh = vstore
    v = vector_steps(mesh.points, 3)(2)
    want = v["p"] if comp is None else (np.linalg.norm(v["v"], axis=1) if comp == "magnitude"
                                        else v["v"][:, comp])
    m = store.load_mesh(2, field=spec)
    name = store.field_spec(spec)[2]
    np.testing.assert_array_equal(m.field(name), want)
    series = store.load_series(spec)
    np.testing.assert_array_equal(series.values(2, name), want)
    ids = np.array([5, 0, 17, 3])
    np.testing.assert_array_equal(series.values_at(2, name, ids), want[ids])
    lo, hi = series.field_range(name)
    allv = [vector_steps(mesh.points, 3)(k) for k in range(3)]
    vals = np.concatenate([x["p"] if comp is None else
                           (np.linalg.norm(x["v"], axis=1) if comp == "magnitude"
                            else x["v"][:, comp]) for x in allv])
    assert (lo, hi) == (vals.min(), vals.max())


@pytest.mark.parametrize("spec, msg", [("v:w", "field 'v' has no component 'w'; its "
                                                "components are: magnitude, x, y, z"),
                                       ("p:x", "field 'p' is a scalar: it has no component"),
                                       ("q:x", "no point field 'q:x'")])
def test_a_missing_component_is_one_error(vstore, spec, msg):
    store, _ = vstore
    for call in (lambda: store.field_spec(spec), lambda: store.load_series(spec),
                 lambda: store.field_range(spec)):
        with pytest.raises(FieldError) as e:
            call()
        assert msg in str(e.value) and "\n" not in str(e.value)


def test_the_cli_renders_a_component_and_refuses_a_missing_one(vstore, capsys, tmp_path):
    from slicer.cli import main
    store, _ = vstore
    out = tmp_path / "x.png"
    assert main(["render", store.location, "--field", "v:x", "--size", "32x32",
                 "--regions", "6", "--out", str(out)]) == 0
    assert out.exists()
    capsys.readouterr()
    assert main(["render", store.location, "--field", "v:q", "--size", "32x32",
                 "--out", str(tmp_path / "y.png")]) == 1
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and "has no component 'q'" in err[0]


def test_the_cli_convert_is_up_to_date_and_a_bad_component_is_one_line(store, capsys,
                                                                     tmp_path):
    import json
    from slicer.cli import main
    assert main(["convert", "quake-small", "--cache", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["up_to_date"] and d["location"] == store.location and d["n_steps"] == STEPS
    assert main(["animate", "quake-small", "--field", "velocity:w", "--steps", "0:2",
                 "--out", str(tmp_path / "never.gif")]) == 1
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and "field 'velocity' has no component 'w'" in err[0], err
    assert main(["animate", "quake-small", "--steps", "0:9", "--out", str(tmp_path / "never.gif")]) == 1
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and f"steps out of range: the series has {STEPS} steps" in err[0]
    assert not list(tmp_path.iterdir())
