"""The Zarr store: round trips equal the source, frames equal the file's and read
only the bricks they open, bad stores give one line, interrupted converts leave
nothing that opens."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from _meshes import box_mesh, delaunay_mesh
from _stores import vector_steps, write_mesh_store
from slicer.cli import main
from slicer.errors import FieldError
from slicer.io import load_mesh, load_series
from slicer.slicing import slice_mesh
from slicer.renderers.store import render_store, slice_store
from slicer.store import StoreError, convert, open_store
from slicer.model.view import View

ROOT = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------- round trips
@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(n=st.integers(8, 60), seed=st.integers(0, 10_000), b=st.sampled_from([1, 3, 16, 256]))
def test_round_trip_equals_the_source(tmp_path_factory, n, seed, b):
    """Points, tets (ids and vertex order), fields: exactly the source's."""
    mesh = delaunay_mesh(n, seed)
    path = tmp_path_factory.mktemp("rt") / "m.zarr"
    write_mesh_store(path, mesh, b=b)
    back = load_mesh(str(path))
    assert np.array_equal(back.points, mesh.points)
    assert np.array_equal(back.tets, mesh.tets) and back.tets.dtype == mesh.tets.dtype
    assert set(back.fields) == set(mesh.fields)
    for k, v in mesh.fields.items():
        assert np.array_equal(back.fields[k], v)
    s = open_store(path)
    assert s.n_bricks == -(-mesh.n_tets // b)
    # every brick's box holds its tets (store rows)
    d = s.read_bricks(np.ones(s.n_bricks, bool))
    p = d.points[d.tets]                                   # (m, 4, 3)
    brick = np.repeat(np.arange(s.n_bricks), np.diff(s.bricks.offsets))
    assert np.all(p.min(axis=1) >= s.bricks.lo[brick]) and np.all(p.max(axis=1) <= s.bricks.hi[brick])


def test_steps_and_vector_fields_round_trip(tmp_path):
    """Every step's scalar and 3-vector values; per-step ranges over the used points."""
    mesh = box_mesh((3, 3, 2), jitter=0.2)
    times = [0.0, 0.5, 1.25]
    steps = vector_steps(mesh.points, len(times))
    write_mesh_store(tmp_path / "s.zarr", mesh, b=5, steps=steps, times=times)
    s = open_store(tmp_path / "s.zarr")
    assert s.fields == {"p": 1, "v": 3} and np.array_equal(s.times, times)
    pid = s.source_point_ids()
    for k in range(3):
        want = steps(k)
        allb = s.read_bricks(np.ones(s.n_bricks, bool), step=k)
        src = pid[allb.point_ids]
        assert np.array_equal(allb.fields["p"], want["p"][src])
        assert np.array_equal(allb.fields["v"], want["v"][src])
        assert s.field_range("p", k) == (want["p"].min(), want["p"].max())
        mag = np.linalg.norm(want["v"], axis=1)
        assert s.field_range("v:magnitude", k) == (mag.min(), mag.max())
        assert s.field_range("v:y", k) == (want["v"][:, 1].min(), want["v"][:, 1].max())
        f = s.step_fields(k)
        assert np.array_equal(f["p"], want["p"]) and np.allclose(f["v_magnitude"], mag)
    lo = min(steps(k)["p"].min() for k in range(3))
    assert s.field_range("p") == (lo, max(steps(k)["p"].max() for k in range(3)))
    with pytest.raises(FieldError, match="no point field 'q'"):
        s.field_range("q")
    # a step out of range (or not an integer) is one StoreError naming the store
    for bad in (3, -1, 1.5, True):
        with pytest.raises(StoreError, match=rf"s.zarr: step {bad!r} is out of range: the "
                                             r"store has 3 steps \(0 to 2\)"):
            s.step_fields(bad)
    assert np.array_equal(s.step_fields(2.0)["p"], steps(2)["p"])


def test_a_series_converts_and_opens_without_a_pass_over_steps(tmp_path):
    src = load_series("default-series", n_steps=4)
    res = convert("default-series", tmp_path / "ds.zarr", chunk_tets=4096, n_steps=4)
    assert res["n_steps"] == 4 and res["n_tets"] == src.mesh.n_tets and res["bytes"] > 0
    series = load_series(str(tmp_path / "ds.zarr"))
    assert np.array_equal(series.times, src.times)
    for k in (0, 3):
        assert np.array_equal(series.values(k, "scalar"), src.values(k, "scalar"))
    # the range over every step is the metadata's: no step is read for it
    series._steps = None
    assert series.field_range("scalar") == src.field_range("scalar")


def test_file_url_and_local_path_open_the_same_store(tmp_path):
    mesh = box_mesh((2, 2, 2))
    write_store_url = f"file://{tmp_path}/u.zarr"
    write_mesh_store(write_store_url, mesh, b=4)
    a = load_mesh(write_store_url)
    b = load_mesh(str(tmp_path / "u.zarr"))
    assert np.array_equal(a.tets, b.tets) and np.array_equal(a.points, mesh.points)
    assert type(open_store(write_store_url)._g.store).__name__ == "FsspecStore"


# ------------------------------------------------------------------ frames
def _triangles(stack):
    """Every triangle as its vertex rows (x, y, depth, scalar), sorted within and
    across triangles (on values rounded to 1e-9): a stack's content independent of
    the order tets were sliced in and of the direction edges were walked (their
    crossings agree to rounding)."""
    v = np.column_stack([stack.vertices, stack.scalars])[stack.triangles]   # (t, 3, 4)
    key = np.round(v, 9)
    o = np.lexsort(key.transpose(2, 0, 1)[::-1], axis=-1)                  # (t, 3)
    v = np.take_along_axis(v, o[..., None], axis=1).reshape(len(v), -1)
    key = np.round(v, 9)
    return v[np.lexsort(key.T[::-1])]


def _same_triangles(a, b):
    ta, tb = _triangles(a), _triangles(b)
    return ta.shape == tb.shape and np.allclose(ta, tb, rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def jittered(tmp_path_factory):
    mesh = box_mesh((6, 5, 4), jitter=0.3, seed=3)
    path = tmp_path_factory.mktemp("frame") / "j.zarr"
    write_mesh_store(path, mesh, b=12)
    return mesh, path


@pytest.mark.parametrize("regions", [1, 3, 9, "nyquist"])
def test_a_frame_from_the_store_is_the_frame_from_the_mesh(jittered, regions):
    mesh, path = jittered
    view = View.default(mesh, direction=(0.3, -0.5, -0.8), view_up=(0, 1, 0))
    stack, info = slice_store(open_store(path), view, regions)
    want = slice_mesh(mesh, view, regions)
    assert np.array_equal(stack.plane_depths, want.plane_depths)
    assert np.array_equal(stack.plane_spacing, want.plane_spacing)
    assert np.array_equal(np.diff(stack.triangle_offsets), np.diff(want.triangle_offsets))
    assert _same_triangles(stack, want)
    assert info["bricks"]["count"] == open_store(path).n_bricks


def test_a_rendered_frame_equals_the_meshs_within_1_255(jittered):
    import slicer
    from slicer.colour.transfer import default_transfer
    mesh, path = jittered
    view = View.default(mesh, direction=(0.2, 0.4, -1.0), view_up=(0, 1, 0))
    tf = default_transfer(mesh)
    want = slicer.render(mesh, view, tf, regions=12, size=(48, 40), renderer="software")
    got = render_store(str(path), view, tf, regions=12, size=(48, 40), renderer="software")
    assert got.meta["store"]["bricks"]["touched"] > 0
    assert np.abs(got.rgba - want.rgba).max() <= 1 / 255


def test_a_frame_reads_only_the_bricks_it_opens(jittered, monkeypatch):
    """Counted at Zarr's store: the tet chunks fetched are exactly the opened
    bricks' (one brick a chunk), and a thin frame opens fewer than all."""
    import zarr.storage
    mesh, path = jittered
    keys = []
    orig = zarr.storage.LocalStore.get

    async def counting_get(self, key, *a, **kw):
        keys.append(key)
        return await orig(self, key, *a, **kw)

    monkeypatch.setattr(zarr.storage.LocalStore, "get", counting_get)
    s = open_store(path)
    assert not [k for k in keys if k.startswith(("tets/c", "points/c", "steps/"))]
    view = View.default(mesh, direction=(0.1, 0.2, -1.0), view_up=(0, 1, 0))
    stack, info = slice_store(s, view, 1)
    opened = np.flatnonzero(info["touched"] | info["depth_bricks"])
    read = sorted({int(k.split("/")[2]) for k in keys if k.startswith("tets/c/")})
    assert read == opened.tolist()
    assert 0 < info["bricks"]["touched"] < s.n_bricks
    assert len(opened) < s.n_bricks
    assert info["tets_read"] == int(np.diff(s.bricks.offsets)[info["touched"]].sum())
    # and what they hold is all the frame needs
    assert _same_triangles(stack, slice_mesh(mesh, view, 1))


def test_the_memory_budget_bounds_a_read(jittered):
    _, path = jittered
    s = open_store(path, memory_budget=4000)
    with pytest.raises(StoreError, match="over the memory budget"):
        s.read_bricks(np.ones(s.n_bricks, bool))
    d = s.read_bricks(np.eye(1, s.n_bricks, 0, dtype=bool)[0])   # one brick fits
    assert len(d.tets) == 12


# --------------------------------------------------------------- bad stores
def _one_line(capsys, *argv):
    code = main(list(argv))
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1, err
    return err


def test_bad_stores_get_one_line(tmp_path, capsys, jittered):
    import shutil
    import zarr
    mesh, good = jittered
    # not there
    err = _one_line(capsys, "info", str(tmp_path / "none.zarr"))
    assert "none.zarr" in err and "no store there" in err
    # a Zarr group of something else
    zarr.open_group(str(tmp_path / "foreign.zarr"), mode="w").attrs["other"] = 1
    err = _one_line(capsys, "info", str(tmp_path / "foreign.zarr"))
    assert "foreign.zarr" in err and "not a slicer store" in err
    # a directory that is not Zarr at all
    (tmp_path / "plain.zarr").mkdir()
    err = _one_line(capsys, "info", str(tmp_path / "plain.zarr"))
    assert "plain.zarr" in err and ("not a Zarr store" in err or "not a slicer store" in err)
    # a newer format
    newer = tmp_path / "newer.zarr"
    shutil.copytree(good, newer)
    g = zarr.open_group(str(newer), mode="r+")
    g.attrs["slicer_store"] = dict(g.attrs["slicer_store"], format=99)
    err = _one_line(capsys, "info", str(newer))
    assert "newer.zarr" in err and "format version 99 is newer" in err
    # a missing chunk
    gap = tmp_path / "gap.zarr"
    shutil.copytree(good, gap)
    os.remove(gap / "tets" / "c" / "3" / "0")
    err = _one_line(capsys, "info", str(gap))
    assert "gap.zarr" in err and "chunk of array 'tets' is missing" in err
    # truncated: an array's metadata gone
    cut = tmp_path / "cut.zarr"
    shutil.copytree(good, cut)
    os.remove(cut / "points" / "zarr.json")
    err = _one_line(capsys, "info", str(cut))
    assert "cut.zarr" in err and "'points'" in err


# ------------------------------------------------------------ interruptions
def test_an_interrupted_convert_leaves_nothing_that_opens_and_resumes(tmp_path):
    mesh = box_mesh((3, 3, 3))
    steps = vector_steps(mesh.points, 4)
    calls, failed = [], []

    def failing(k):
        calls.append(k)
        if k == 2 and not failed:
            failed.append(k)
            raise KeyboardInterrupt
        return steps(k)

    out = tmp_path / "i.zarr"
    with pytest.raises(KeyboardInterrupt):
        write_mesh_store(out, mesh, b=6, steps=failing, times=[0, 1, 2, 3])
    assert not out.exists() and (tmp_path / "i.zarr.partial").is_dir()
    with pytest.raises(StoreError, match="no store there"):
        open_store(out)
    with pytest.raises(StoreError, match="unfinished"):
        open_store(tmp_path / "i.zarr.partial")
    calls.clear()
    res = write_mesh_store(out, mesh, b=6, steps=failing, times=[0, 1, 2, 3])
    assert res["resumed"] and calls[0] == 2           # steps 0 and 1 were kept (step 0 read for its names)
    assert not (tmp_path / "i.zarr.partial").exists()
    s = open_store(out)
    for k in range(4):
        assert np.array_equal(s.step_fields(k)["p"], steps(k)["p"])


@pytest.mark.slow
def test_a_killed_convert_process_leaves_nothing_that_opens(tmp_path):
    """A real kill (SIGKILL) mid-steps: no store; the rerun completes it."""
    out = tmp_path / "k.zarr"
    script = textwrap.dedent(f"""
        import sys, time
        sys.path[:0] = [{str(ROOT)!r}, {str(ROOT / 'tests')!r}, {str(ROOT / 'tests' / 'store')!r}]
        from _meshes import box_mesh
        from _stores import vector_steps, write_mesh_store
        mesh = box_mesh((3, 3, 3))
        steps = vector_steps(mesh.points, 50)
        def slow(k):
            if k >= 2:
                print("step", k, flush=True)
                time.sleep(0.5)
            return steps(k)
        write_mesh_store({str(out)!r}, mesh, b=6, steps=slow, times=list(range(50)))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        for line in proc.stdout:
            if line.startswith("step 4"):
                break
        proc.kill()
    finally:
        proc.wait(timeout=60)
        proc.stdout.close()
    assert not out.exists()
    with pytest.raises(StoreError):
        load_mesh(str(out))
    mesh = box_mesh((3, 3, 3))
    res = write_mesh_store(out, mesh, b=6, steps=vector_steps(mesh.points, 50),
                           times=list(range(50)))
    assert res["resumed"]
    assert np.array_equal(open_store(out).step_fields(49)["p"],
                          vector_steps(mesh.points, 50)(49)["p"])


# --------------------------------------------------------------------- CLI
def test_convert_cli_json_and_a_rerun_is_up_to_date(tmp_path, capsys):
    out = str(tmp_path / "c.zarr")
    assert main(["convert", "default", "--out", out, "--bricks", "512", "--json", "-q"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("bytes", "seconds", "n_points", "n_tets", "n_bricks", "n_steps", "mb_per_s"):
        assert key in d
    assert d["n_tets"] == 110592 and d["n_bricks"] == 216 and not d["up_to_date"]
    assert d["bytes"] == sum(f.stat().st_size for f in Path(out).rglob("*") if f.is_file())
    assert main(["convert", "default", "--out", out, "--json", "--bricks", "512", "-q"]) == 0
    assert json.loads(capsys.readouterr().out)["up_to_date"]
    # another source over it is refused in one line
    err = _one_line(capsys, "convert", "default-series", "--out", out)
    assert "c.zarr" in err and "--overwrite" in err
    # every command opens it
    assert main(["info", out, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_tets"] == 110592


def test_the_cache_is_never_in_the_repository_or_the_data_dir(tmp_path, monkeypatch):
    from slicer.store import cache_dir
    monkeypatch.setenv("SLICER_CACHE", str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    monkeypatch.setenv("SLICER_CACHE", str(ROOT / "cache"))
    with pytest.raises(StoreError, match="inside the repository"):
        cache_dir()
    monkeypatch.setenv("SLICER_DATA", str(tmp_path))
    monkeypatch.setenv("SLICER_CACHE", str(tmp_path / "stores"))
    with pytest.raises(StoreError, match="inside the data directory"):
        cache_dir()
    monkeypatch.delenv("SLICER_CACHE")
    monkeypatch.setenv("SLICER_DATA", str(tmp_path / "d"))
    assert not str(cache_dir()).startswith(str(ROOT))


# ------------------------------------------------------------- distributed
@pytest.mark.slow
def test_a_distributed_frame_of_a_store_is_exact_and_each_worker_reads_its_bricks(jittered):
    """2 worker processes, 2 slabs, a worker killed mid-slab (its slab runs again):
    the single-process image within 1/255; each slab read only its bricks."""
    import slicer
    from _cluster import local_cluster
    from slicer.distributed.store import render_store_distributed
    from slicer.colour.transfer import default_transfer
    mesh, path = jittered
    view = View.default(mesh, direction=(0.2, 0.4, -1.0), view_up=(0, 1, 0))
    tf = default_transfer(mesh)
    want = slicer.render(mesh, view, tf, regions=10, size=(40, 32), renderer="software")
    import cloudpickle
    import _stores
    cloudpickle.register_pickle_by_value(_stores)
    marker = Path(str(path) + ".killed")
    marker.unlink(missing_ok=True)
    with local_cluster() as (_, client):
        got = render_store_distributed(str(path), view, tf, regions=10, size=(40, 32),
                                       client=client, slab_fn=_stores.dying_slab)
    assert marker.exists()                                   # a worker died mid-slab
    d = got.meta["distributed"]
    assert np.abs(got.rgba - want.rgba).max() <= 1 / 255
    s = open_store(path)
    assert len(d["slabs"]) == 2 and all(0 < x["touched"] < s.n_bricks for x in d["slabs"])
    assert d["bytes_read_max_worker"] <= d["bytes_read"]
    assert d["bytes_read"] == sum(x["bytes_read"] for x in d["slabs"])
