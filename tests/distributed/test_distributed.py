"""One frame across workers (slicer.distributed): slabs of planes rendered apart
and composited with ``over`` give the single-process streamed image to float32
rounding, on GL and the software compositor, in this process and on a Dask
cluster; a slab without cells adds nothing; a worker killed in its slab is
replaced and the image is still exact; a bad scheduler is one clear line."""

import json
import os
import sys
import time

import numpy as np
import pytest

from _tolerances import DISTRIBUTED_ATOL
import slicer
from slicer import View
from slicer.cli import main
from slicer.planes.regions import ZRegions

SIZES = {"gl": (96, 80), "software": (40, 32)}


def _reference(mesh, view, tf, regions, renderer, clip=None):
    return slicer.render(mesh, view, tf, regions=regions, size=SIZES[renderer], clip=clip,
                         renderer=renderer, stream=True)


def _check(res, ref):
    assert res.meta["distributed"] and res.rgba.dtype == np.float32
    assert np.abs(res.rgba.astype(np.float64) - ref.rgba).max() <= DISTRIBUTED_ATOL
    assert np.abs(res.image.astype(int) - ref.image.astype(int)).max() <= 1   # <= 1/255
    assert res.n_triangles == ref.n_triangles and res.n_planes == ref.n_planes


def _graded(mesh, azimuth=35):
    view = View.default(mesh, azimuth=azimuth, elevation=15)
    z = view.depth(mesh.points)
    lo, hi = float(z.min()), float(z.max())
    return view, ZRegions(lo + (hi - lo) * np.linspace(0.0, 1.0, 30) ** 1.7), (lo, hi)


@pytest.mark.parametrize("renderer", ["gl", "software"])
def test_slabs_in_this_process_equal_the_streamed_image(default_mesh, renderer, gl_context):
    _, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts(default_mesh, regions=40)
    ref = _reference(mesh, view, tf, regions, renderer)
    for n in (1, 2, 3, 7):
        res = slicer.render(mesh, view, tf, regions=regions, size=SIZES[renderer],
                            renderer=renderer, slabs=n)
        assert len(res.meta["slabs"]) == n and res.meta["workers"] == 0
        _check(res, ref)
    # non-uniform regions, and a clip range through the middle
    view, graded, (lo, hi) = _graded(mesh)
    assert not graded.uniform
    ref = _reference(mesh, view, tf, graded, renderer)
    for n in (2, 7):
        _check(slicer.render(mesh, view, tf, regions=graded, size=SIZES[renderer],
                             renderer=renderer, slabs=n), ref)
    clip = (lo + 0.3 * (hi - lo), lo + 0.7 * (hi - lo))
    ref = _reference(mesh, view, tf, graded, renderer, clip)
    for n in (1, 3):
        res = slicer.render(mesh, view, tf, regions=graded, size=SIZES[renderer],
                            renderer=renderer, slabs=n, clip=clip)
        assert res.meta["slabs"][0][0] > 0 and res.meta["slabs"][-1][1] < 30   # clipped
        _check(res, ref)


def test_a_slab_without_cells_contributes_nothing(default_mesh, gl_context):
    view = View.default(default_mesh)
    z = view.depth(default_mesh.points)
    lo, hi = float(z.min()), float(z.max())
    d = hi - lo
    # an empty region in front of the mesh and one behind it
    regions = ZRegions(np.r_[lo - 0.5 * d, np.linspace(lo, hi, 21), hi + 0.5 * d])
    _, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts(default_mesh, view, regions=regions)
    ref = _reference(mesh, view, tf, regions, "gl")
    res = slicer.render(mesh, view, tf, regions=regions, size=SIZES["gl"], renderer="gl",
                        slabs=[(0, 1), (1, 21), (21, 22)])
    _check(res, ref)
    front, _, back = res.meta["slab_info"]
    assert front["n_triangles"] == back["n_triangles"] == 0
    assert front["renderer"] is None and back["renderer"] is None    # nothing was drawn
    from slicer.distributed.tasks import slab_task
    spec = {"slab": (0, 1), "index": 0, "view": view, "tf": tf, "regions": regions,
            "field": None, "clip": None, "method": "zregion", "backend": "numpy",
            "budget": None, "renderer": "gl", "size": (8, 6), "opacity_model": "exponential",
            "corrected_lut": False}
    out = slab_task(spec, mesh)
    assert out["rgba"].shape == (6, 8, 4) and not out["rgba"].any()


@pytest.mark.parametrize("renderer", ["gl", "software"])
def test_slabs_on_a_cluster_equal_the_streamed_image(frame_cluster, renderer, default_mesh):
    _, client = frame_cluster
    client.wait_for_workers(2, timeout=60)
    # by dataset name: the workers load the mesh themselves
    _, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts("default", regions=40)
    ref = _reference(mesh, view, tf, regions, renderer)
    nbytes = ref.rgba.shape[0] * ref.rgba.shape[1] * 16
    for n in (2, 3, 7):
        res = slicer.render("default", regions=40, size=SIZES[renderer], renderer=renderer,
                            scheduler=client, slabs=n)
        _check(res, ref)
        assert res.meta["workers"] == 2 and len(res.meta["slab_info"]) == n
        assert len({s["worker"] for s in res.meta["slab_info"]}) == 2 or n == 1
        # the partial images moved: whole images, fewer than one per over
        assert res.meta["bytes_moved"] % nbytes == 0
        assert 0 < res.meta["bytes_moved"] <= 2 * (n - 1) * nbytes
        assert res.meta["bytes_to_client"] == nbytes
        assert set(res.seconds) >= {"load", "slice", "draw", "composite", "total"}
    # a mesh of arrays only: scattered to the workers
    arrays = slicer.TetMesh.from_arrays(default_mesh.points, default_mesh.tets,
                                        dict(default_mesh.fields))
    view, graded, _ = _graded(arrays, azimuth=-60)
    _, arrays, view, tf, graded = slicer.pipeline.front.resolve_parts(arrays, view, regions=graded)
    _check(slicer.render(arrays, view, tf, regions=graded, size=SIZES[renderer],
                         renderer=renderer, scheduler=client, slabs=3),
           _reference(arrays, view, tf, graded, renderer))


def test_a_worker_killed_in_its_slab_is_replaced_and_the_image_is_exact(frame_cluster,
                                                                        tmp_path):
    import cloudpickle
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    _, client = frame_cluster
    client.wait_for_workers(2, timeout=60)
    _, mesh, view, tf, regions = slicer.pipeline.front.resolve_parts("default", regions=40)
    ref = _reference(mesh, view, tf, regions, "gl")
    from slicer.distributed import render_distributed
    flag = str(tmp_path / "died")
    res = render_distributed(mesh, view, tf, regions, scheduler=client, slabs=3,
                             size=SIZES["gl"], renderer="gl",
                             slab_fn=_die_once(flag))
    assert os.path.exists(flag)                  # a worker did die in slab 1
    _check(res, ref)
    client.wait_for_workers(2, timeout=60)      # the nanny restarted it


def _die_once(flag):
    def slab(spec, source, renderer=None):
        from slicer.distributed.tasks import slab_task
        if spec["index"] == 1 and not os.path.exists(flag):
            open(flag, "w").close()
            os._exit(1)                          # the worker process dies in its slab
        return slab_task(spec, source, renderer)
    return slab


def test_cli_distributed_json_and_the_same_png(tmp_path, capsys, gl_context):
    args = ["render", "default", "--json", "--repeat", "1", "--size", "64x48", "--regions",
            "30"]
    assert main(args + ["--workers", "0", "--slabs", "3", "--out", str(tmp_path / "a.png")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["workers"], d["slabs"]) == (0, 3) and len(d["slab_planes"]) == 3
    assert {"load", "slice", "draw", "composite", "total"} <= set(d["seconds"])
    assert d["bytes_moved"] == 0                 # in this process
    assert main(args + ["--memory-budget", "1MB", "--out", str(tmp_path / "b.png")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["n_triangles"] == d["n_triangles"]
    a = slicer.renderers.load_png(tmp_path / "a.png").astype(int)
    b = slicer.renderers.load_png(tmp_path / "b.png").astype(int)
    assert np.abs(a - b).max() <= 1


@pytest.mark.parametrize("extra, message", [
    (["--scheduler", "tcp://127.0.0.1:1"], "no scheduler answers at tcp://127.0.0.1:1"),
    (["--scheduler", "http://nowhere:1"], "not a scheduler address"),
    (["--scheduler", "tcp://127.0.0.1:1", "--workers", "0"], "--workers 0"),
    (["--workers", "-1"], "--workers must be"),
    (["--slabs", "0"], "--slabs must be"),
    (["--workers", "0", "--slicing", "gpu"], "--slicing gpu"),
    (["--workers", "0", "--quality", "2"], "quality target"),
])
def test_bad_distributed_options_are_one_clear_line(extra, message, capsys):
    t0 = time.perf_counter()
    assert main(["render", "default", "--size", "16x16"] + extra) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("slicer: error:") and message in err
    assert time.perf_counter() - t0 < 3.0
