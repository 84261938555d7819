"""Every entry point opens a store through the one resolver: ``slicer render X.zarr``
reads the metadata and the brick table at resolve and only its bricks at the frame;
distributed frames, sweeps and animations open the same store; generated datasets
come from their store under ``$SLICER_CACHE``; bad stores give one line at every
command; an interrupted convert leaves nothing that opens."""

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from _meshes import box_mesh
from _stores import vector_steps, write_mesh_store
from slicer.cli import main
from slicer.pipeline.frame import render_frame, resolve
from slicer.store import StoreError, open_store
from slicer.store.lazy import StoreMesh
from slicer.colour.transfer import default_transfer
from slicer.model.view import View

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["--size", "40x32", "--renderer", "software"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    mesh = box_mesh((6, 5, 4), jitter=0.3, seed=5)
    path = tmp_path_factory.mktemp("entry") / "e.zarr"
    write_mesh_store(path, mesh, b=12)
    return mesh, path


@pytest.fixture(scope="module")
def series_store(tmp_path_factory):
    mesh = box_mesh((4, 4, 3), jitter=0.2, seed=2)
    path = tmp_path_factory.mktemp("entry") / "s.zarr"
    write_mesh_store(path, mesh, b=10, steps=vector_steps(mesh.points, 5), times=range(5))
    return mesh, path


def _view(mesh):
    return View.default(mesh, direction=(0.2, -0.3, -1.0), view_up=(0, 1, 0))


def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out) if "--json" in argv else out


def _one_line(capsys, *argv):
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1, err
    return err


# ------------------------------------------------------------- the resolver
def test_resolve_reads_the_brick_table_and_the_depth_bricks_only(store):
    mesh, path = store
    frame = resolve(str(path), _view(mesh), regions=3, size=(40, 32), renderer="software")
    m = frame.mesh
    assert isinstance(m, StoreMesh) and m._whole is None
    s = m.store
    table = sum(s._read(n, count=False).nbytes for n in
                ("bricks/lo", "bricks/hi", "bricks/offsets", "bricks/point_ranges"))
    assert table < s.bytes_read < s.array_bytes          # the table and a few depth bricks
    from slicer.store.depth import store_depth_bricks
    assert 0 < store_depth_bricks(open_store(path), _view(mesh))[2].sum() < s.n_bricks / 2
    # what it resolved is what the whole mesh gives
    whole = resolve(mesh, _view(mesh), regions=3, size=(40, 32), renderer="software")
    assert np.array_equal(frame.regions.bounds, whole.regions.bounds)
    assert np.allclose(m.bounds, mesh.bounds, rtol=0, atol=0)
    assert frame.tf.range == whole.tf.range
    assert m._whole is None


def test_a_store_frame_through_the_resolver_equals_the_meshs(store):
    mesh, path = store
    view, tf = _view(mesh), default_transfer(mesh)
    got = render_frame(resolve(str(path), view, tf, regions=9, size=(40, 32),
                               renderer="software"))
    want = render_frame(resolve(mesh, view, tf, regions=9, size=(40, 32), renderer="software"))
    info = got.meta["store"]
    assert info["tets_read"] == int(np.diff(open_store(path).bricks.offsets)[
        info["touched"]].sum())
    assert np.abs(got.rgba - want.rgba).max() <= 1 / 255
    assert got.n_triangles == want.n_triangles


def test_slicer_render_of_a_store_opens_only_the_bricks_a_thin_frame_needs(capsys, tmp_path):
    path = tmp_path / "t.zarr"
    write_mesh_store(path, box_mesh((12, 10, 8), jitter=0.3, seed=1), b=12)
    d = _cli(capsys, "render", path, "--regions", "1", *SMALL, "--json",
             "--out", tmp_path / "a.png")
    s = open_store(path)
    assert 0 < d["store"]["bricks"]["touched"] < s.n_bricks
    assert d["store"]["bytes_read"] < s.array_bytes
    assert d["store"]["tets_read"] < s.n_tets
    # the frame of the whole mesh (the store read back) is the same image
    from slicer.images import load_png
    mesh_file = tmp_path / "m.vtu"
    import slicer
    slicer.io.to_pyvista(s.load_mesh()).save(mesh_file)
    _cli(capsys, "render", mesh_file, "--regions", "1", *SMALL, "--out", tmp_path / "b.png",
         "-q")
    assert np.abs(load_png(tmp_path / "a.png") - load_png(tmp_path / "b.png")).max() <= 1 / 255


def test_a_step_of_a_series_store_reads_its_values(series_store, capsys, tmp_path):
    mesh, path = series_store
    view = _view(mesh)
    frame = resolve(str(path), view, regions=5, size=(40, 32), renderer="software",
                    time_index=3, field="p")
    s = frame.mesh.store
    assert frame.mesh.step == 3
    assert frame.tf.range == s.field_range("p")                 # over every step
    got = render_frame(frame)
    m3 = s.load_mesh(3)
    want = render_frame(resolve(m3, view, frame.tf, regions=frame.regions, size=(40, 32),
                                renderer="software", field="p"))
    assert np.abs(got.rgba - want.rgba).max() <= 1 / 255
    line = _one_line(capsys, "render", path, "--time-index", "7", *SMALL)
    assert "s.zarr" in line and "out of range" in line


# -------------------------------------------------------------- distributed
def test_a_distributed_store_frame_through_the_resolver(store):
    """Slabs in this process (workers=0): each slab reads only its bricks; the image
    is the single-process one."""
    mesh, path = store
    view, tf = _view(mesh), default_transfer(mesh)
    one = render_frame(resolve(str(path), view, tf, regions=12, size=(40, 32),
                               renderer="software"))
    got = render_frame(resolve(str(path), view, tf, regions=12, size=(40, 32),
                               renderer="software", workers=0, slabs=3))
    d = got.meta["distributed"]
    assert np.abs(got.rgba - one.rgba).max() <= 1 / 255
    assert len(d["slabs"]) == 3
    s = open_store(path)
    assert all(0 < x["touched"] < s.n_bricks for x in d["slabs"])
    assert d["bytes_read"] == sum(x["bytes_read"] for x in d["slabs"])
    assert d["bytes_read_max_worker"] == d["bytes_read"]          # one process


def test_the_cli_distributed_frame_of_a_store_reports_bytes_read(store, capsys, tmp_path):
    mesh, path = store
    d = _cli(capsys, "render", path, "--regions", "8", *SMALL, "--workers", "0", "--slabs",
             "2", "--json")
    assert d["slabs"] == 2 and d["bytes_read"] >= d["bytes_read_max_worker"] > 0
    for key in ("workers", "slab_planes", "bytes_moved", "bytes_to_client"):
        assert key in d
    assert "--worker-memory" in _one_line(capsys, "render", path, "--workers", "2",
                                          "--worker-memory", "lots")
    assert "--worker-memory" in _one_line(capsys, "render", path, "--scheduler",
                                          "tcp://127.0.0.1:1", "--worker-memory", "1GB")


# ----------------------------------------------------- sweeps and animations
def test_a_sweep_of_a_store_renders_the_store_frames(store, capsys, tmp_path):
    from slicer.images import load_png
    mesh, path = store
    out = tmp_path / "sweep"
    code = main(["sweep", str(path), "--vary", "slicing.regions=2,6", "--vary",
                 "image.size=40x32", "--renderer", "software", "--out", str(out),
                 "--workers", "0", "--json", "--no-progress"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    rows = json.loads((out / "results.json").read_text())
    assert len(rows) == 2 and all(r["status"] == "done" for r in rows)
    for r in rows:
        png = tmp_path / f"r{r['render']['n_planes']}.png"
        _cli(capsys, "render", path, "--regions", r["render"]["n_planes"], *SMALL, "--out",
             png, "-q")
        assert np.abs(load_png(out / r["image"]) - load_png(png)).max() <= 1 / 255


def test_an_animation_of_a_series_store_is_its_steps(series_store, capsys, tmp_path):
    from slicer.images import load_png
    mesh, path = series_store
    _cli(capsys, "animate", path, "--time-index", "1:4", "--size", "40x32", "--regions", "6",
         "--renderer", "software", "--field", "p", "--out", f"{tmp_path}/frames/")
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert len(frames) == 3
    for i, k in enumerate((1, 2, 3)):
        png = tmp_path / f"step{k}.png"
        _cli(capsys, "render", path, "--time-index", k, "--size", "40x32", "--regions", "6",
             "--renderer", "software", "--field", "p", "--out", png, "-q")
        assert np.abs(load_png(frames[i]) - load_png(png)).max() <= 1 / 255


# --------------------------------------------------------- generated datasets
def test_default_series_is_built_once_into_the_cache_and_opened_from_it(tmp_path,
                                                                        monkeypatch):
    import slicer
    from slicer.store import write
    monkeypatch.setenv("SLICER_CACHE", str(tmp_path / "cache"))
    writes = []
    real = write.write_store

    def counting(*a, **kw):
        writes.append(a[0])
        return real(*a, **kw)

    monkeypatch.setattr(write, "write_store", counting)
    s1 = slicer.load_series("default-series")
    assert len(writes) == 1 and Path(writes[0]).parent == tmp_path / "cache"
    s2 = slicer.load_series("default-series")
    frame = resolve("default-series", regions=6, size=(40, 32), renderer="software",
                    time_index=4)
    assert len(writes) == 1                                     # built once
    assert isinstance(frame.mesh, StoreMesh)
    assert frame.mesh.store.location == str(tmp_path / "cache" / "default-series.zarr")
    assert frame.scene.source == "default-series"               # the dataset's own scene
    monkeypatch.setenv("SLICER_CACHE", "off")                   # generated, as before
    gen = slicer.load_series("default-series")
    assert not isinstance(gen.source, str) or not gen.source.endswith(".zarr")
    for k in (0, 4, gen.n_steps - 1):
        for name in gen.field_names:
            assert np.array_equal(s2.values(k, name), gen.values(k, name))
    assert np.array_equal(s1.mesh.points, gen.mesh.points)
    assert np.array_equal(s1.mesh.tets, gen.mesh.tets)
    assert s1.field_range() == gen.field_range()
    want = render_frame(resolve("default-series", regions=6, size=(40, 32),
                                renderer="software", time_index=4))
    assert np.abs(render_frame(frame).rgba - want.rgba).max() <= 1 / 255
    assert not list(ROOT.glob("**/*.zarr")) and not list(ROOT.glob("**/*.zarr.lock"))


def test_huge_at_a_stride_and_a_mesh_named_so_are_not_cached(tmp_path, monkeypatch):
    import slicer
    monkeypatch.setenv("SLICER_CACHE", str(tmp_path / "cache"))
    m = slicer.load_mesh("huge", stride=40)
    assert m.source == "huge"
    frame = resolve(m, regions=2, size=(8, 8), renderer="software")   # the mesh given
    assert frame.mesh is m
    assert not (tmp_path / "cache").exists()


# -------------------------------------------------------------- bad stores
def test_bad_stores_give_one_line_at_every_command(store, capsys, tmp_path):
    mesh, good = store
    cut = tmp_path / "cut.zarr"                 # a chunk file cut short
    shutil.copytree(good, cut)
    chunk = cut / "tets" / "c" / "0" / "0"
    chunk.write_bytes(chunk.read_bytes()[:7])
    for argv in (["render", cut, "--regions", "3", *SMALL], ["info", cut]):
        line = _one_line(capsys, *argv)
        assert "cut.zarr" in line and "'tets'" in line
    gone = tmp_path / "gone.zarr"               # a missing chunk, met by a frame
    shutil.copytree(good, gone)
    for f in (gone / "points" / "c").iterdir():
        shutil.rmtree(f) if f.is_dir() else f.unlink()
    line = _one_line(capsys, "render", gone, "--regions", "3", *SMALL)
    assert "gone.zarr" in line and "'points' is missing" in line
    head = tmp_path / "head.zarr"               # the group's metadata cut short
    shutil.copytree(good, head)
    (head / "zarr.json").write_text('{"zarr_format": 3, "node_')
    for argv in (["render", head, *SMALL], ["convert", head, "--out", tmp_path / "o.zarr"],
                 ["animate", head, "--out", tmp_path / "x.gif"]):
        line = _one_line(capsys, *argv)
        assert "head.zarr" in line and "not a Zarr store" in line
    newer = tmp_path / "newer.zarr"
    shutil.copytree(good, newer)
    import zarr
    g = zarr.open_group(str(newer), mode="r+")
    g.attrs["slicer_store"] = dict(g.attrs["slicer_store"], format=2)
    line = _one_line(capsys, "render", newer, *SMALL)
    assert "newer.zarr" in line and "format version 2 is newer" in line
    foreign = tmp_path / "foreign.zarr"
    zarr.open_group(str(foreign), mode="w").create_array("x", shape=(3,), dtype="f8")
    line = _one_line(capsys, "render", foreign, *SMALL)
    assert "foreign.zarr" in line and "not a slicer store" in line


def test_a_convert_interrupted_in_the_mesh_arrays_leaves_nothing_and_resumes(tmp_path,
                                                                            monkeypatch):
    from slicer.store import write
    mesh = box_mesh((3, 3, 3))
    real, calls = write._array, []

    def dying(group, name, data, chunks):
        calls.append(name)
        if name == "tets" and calls.count("tets") == 1:
            raise KeyboardInterrupt
        return real(group, name, data, chunks)

    monkeypatch.setattr(write, "_array", dying)
    out = tmp_path / "m.zarr"
    with pytest.raises(KeyboardInterrupt):
        write_mesh_store(out, mesh, b=6)
    assert not out.exists()
    with pytest.raises(StoreError, match="unfinished"):
        open_store(tmp_path / "m.zarr.partial")
    res = write_mesh_store(out, mesh, b=6)
    assert not (tmp_path / "m.zarr.partial").exists() and not res["up_to_date"]
    back = open_store(out).load_mesh()
    assert np.array_equal(back.points, mesh.points) and np.array_equal(back.tets, mesh.tets)
    assert os.listdir(tmp_path) == ["m.zarr"]


def test_a_slab_in_windows_of_bricks_is_the_slab_drawn_at_once(store):
    """A worker's memory bound: the slab's planes in windows whose bricks fit a
    budget, composited front over back, give the slab's image."""
    from slicer.constants import PLANE_SNAP_RTOL
    from slicer.distributed.store import WINDOW_BYTES_PER_TET, plane_windows, store_slab
    from slicer.renderers.store import prepare_frame
    mesh, path = store
    s = open_store(path)
    view, tf, reg = prepare_frame(s, _view(mesh), default_transfer(mesh), 16, None, 0)
    whole = store_slab(str(path), view, tf, reg, (2, 14), (40, 32), budget=None)
    budget = 150 * WINDOW_BYTES_PER_TET
    got = store_slab(str(path), view, tf, reg, (2, 14), (40, 32), budget=budget)
    assert whole["windows"] == 1 and got["windows"] > 2
    assert np.abs(got["rgba"] - whole["rgba"]).max() <= 1 / 255
    assert got["n_triangles"] == whole["n_triangles"]
    tol = 2 * PLANE_SNAP_RTOL * (reg.z_max - reg.z_min)
    planes = reg.planes[2:14]
    wins = plane_windows(s, view, planes, tol, budget)
    assert wins[0][0] == 0 and wins[-1][1] == len(planes)
    assert all(w0[1] == w1[0] for w0, w1 in zip(wins, wins[1:]))
    sizes = np.diff(s.bricks.offsets)
    for p, q in wins:                       # each window fits, or is one plane
        tets = int(sizes[s.bricks.touched(view, planes[p:q], tol)].sum())
        assert q - p == 1 or tets * WINDOW_BYTES_PER_TET <= budget


def test_a_mesh_read_from_a_store_keeps_the_stores_bricks(store):
    """The whole mesh read back carries the bricks the store is laid out by: those
    build_bricks gives the source (so slicing it does not build them again)."""
    from slicer.model.bricks import build_bricks
    mesh, path = store
    back = open_store(path).load_mesh()
    kept = back.bricks(12)
    want = build_bricks(mesh.points, mesh.tets, 12)
    for name in ("order", "offsets", "lo", "hi", "point_order", "point_ranges"):
        assert np.array_equal(getattr(kept, name), getattr(want, name)), name
    s = open_store(path)
    mask = np.zeros(s.n_bricks, bool)
    mask[[1, 4, 5]] = True
    sub = s.submesh(mask)
    b = sub.bricks(12)
    assert np.array_equal(np.diff(b.offsets), np.diff(s.bricks.offsets)[mask])
    for i in range(3):                  # each brick's box holds its tets
        p = sub.points[sub.tets[b.order[b.offsets[i]:b.offsets[i + 1]]].reshape(-1)]
        assert (p >= b.lo[i]).all() and (p <= b.hi[i]).all()
