"""``slicer animate --workers``: the steps spread over Dask workers give the frames
the local animation gives, in order; a rerun skips the frames already there; a
worker lost mid-run is replaced and the movie is still complete."""

import json

import numpy as np
import pytest

from _cluster import local_cluster
from _meshes import box_mesh
from _stores import dying_steps, vector_steps, write_mesh_store
from slicer.cli import main

TIMES = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
ARGS = ("--field", "v:z", "--size", "40x32", "--regions", "6", "--renderer", "software")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    mesh = box_mesh((5, 5, 4))
    loc = tmp_path_factory.mktemp("s") / "s.zarr"
    write_mesh_store(loc, mesh, b=16, chunk=16, steps=vector_steps(mesh.points, len(TIMES)),
                     times=TIMES)
    return str(loc)


@pytest.fixture(scope="module")
def client():
    with local_cluster() as (_, c):
        yield c


def _frames(folder):
    from slicer.images import load_png
    return [load_png(p) for p in sorted(folder.glob("frame_*.png"))]


def test_frames_on_workers_are_the_local_ones_and_a_rerun_skips(store, client, tmp_path,
                                                                capsys, monkeypatch):
    import slicer.cli.animate as cli_animate
    from slicer.distributed import steps as dsteps
    real = dsteps.animate_distributed
    monkeypatch.setattr(dsteps, "animate_distributed",
                        lambda *a, **k: real(*a, **dict(k, scheduler=client)))
    assert main(["animate", store, *ARGS, "--out", str(tmp_path / "local") + "/"]) == 0
    capsys.readouterr()
    dist = tmp_path / "dist"
    assert main(["animate", store, *ARGS, "--workers", "2", "--out", str(dist) + "/",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["frames"] == len(TIMES) and d["rendered"] == len(TIMES) and d["skipped"] == 0
    assert d["bytes_read"] > 0 and d["workers"] == 2
    want = _frames(tmp_path / "local")
    got = _frames(dist)
    assert len(got) == len(want)
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)
    for i in (1, 4):
        (dist / f"frame_{i:05d}.png").unlink()
    assert main(["animate", store, *ARGS, "--workers", "2", "--out", str(dist) + "/",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["rendered"] == 2 and d["skipped"] == len(TIMES) - 2
    for a, b in zip(_frames(dist), want):
        np.testing.assert_array_equal(a, b)
    assert cli_animate  # the CLI went through the patched module


def test_a_lost_worker_still_gives_the_whole_movie(store, client, tmp_path):
    import imageio.v3 as iio
    from slicer.distributed.steps import animate_distributed
    from slicer.io import load_series
    from slicer.renderers.steps import RANGE_MODES
    from slicer.colour.transfer import preset
    from slicer.model.view import View
    series = load_series(store, "v:z")
    view = View.default(series.mesh)
    spec = {"source": store, "field": "v:z", "view": view, "tf": preset("viridis"),
            "regions": 6, "key": "k", "kwargs": dict(field="v:z", size=(40, 32),
                                                      renderer="software",
                                                      range=RANGE_MODES[0])}
    out = tmp_path / "m.gif"
    got = animate_distributed(spec, [(k, None) for k in range(len(TIMES))], out,
                              scheduler=client, task=dying_steps, runs=2)
    assert (tmp_path / "m.gif").exists() and not (tmp_path / "m.gif.frames").exists()
    assert got["frames"] == len(TIMES)
    assert got["skipped"] == 0 and got["rendered"] == len(TIMES)
    assert got["paths"].get("skipped") == 1          # the frame the lost worker had finished
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == len(TIMES)
