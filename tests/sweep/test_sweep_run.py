"""``slicer sweep`` end to end: in-process and on a LocalCluster of 2 worker
processes (byte-identical PNGs, the same table), reruns, failures, the outputs."""

import json

import pytest
from PIL import Image

from slicer.cli import main

#: 6 combinations, small images: seconds in-process.
VARY = ["--vary", "view.azimuth=0,90,180", "--vary", "slicing.regions=8,16",
        "--vary", "image.size=32x24"]
#: Columns that depend on the run, not on the combination.
RUN_COLUMNS = {"status", "worker", "seconds_task"}


def sweep(capsys, out, *extra):
    rc = main(["sweep", "default", *VARY, "--out", str(out), "--json", *extra])
    cap = capsys.readouterr()
    lines = cap.out.strip().splitlines()
    assert len(lines) == 1, cap.out          # stdout: the JSON and nothing else
    return rc, json.loads(lines[0]), cap.err


def table(out):
    """results.json without what depends on the run (times, worker, status)."""
    rows = json.loads((out / "results.json").read_text())
    for r in rows:
        for k in RUN_COLUMNS:
            r.pop(k)
        r["render"].pop("seconds")
    return rows


@pytest.fixture(scope="module")
def serial(tmp_path_factory, gl_context):
    """The sweep run in this process (--workers 0), once for the module."""
    out = tmp_path_factory.mktemp("serial")
    rc = main(["sweep", "default", *VARY, "--out", str(out), "--workers", "0", "--json",
               "--no-progress"])
    assert rc == 0
    return out


def test_serial_outputs(serial, capsys):
    rows = json.loads((serial / "results.json").read_text())
    assert len(rows) == 6 and {r["status"] for r in rows} == {"done"}
    assert len({r["key"] for r in rows}) == 6
    assert [(r["values"]["view.azimuth"], r["values"]["slicing.regions"]) for r in rows] == [
        (a, n) for a in (0, 90, 180) for n in (8, 16)]
    for r in rows:
        assert r["render"]["n_planes"] == r["values"]["slicing.regions"]
        assert r["render"]["out"] == r["image"] == f"renders/{r['key']}.png"
        with Image.open(serial / r["image"]) as im:
            assert im.size == (32, 24)
        assert r["metrics"] is None and r["error"] is None
    header = (serial / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["key", "view.azimuth", "slicing.regions", "image.size"]
    assert {"status", "error", "n_planes", "seconds_total", "delta_e_mean", "ssim"} <= set(header)
    # the contact sheet: 3 rows of 2 (the last key has 2 values), 2.2 x 2.5 inches at 100 dpi
    with Image.open(serial / "contact_sheet.png") as im:
        assert im.size == (440, 750)


def test_scene_file_reproduces_the_image(serial, capsys, tmp_path):
    row = json.loads((serial / "results.json").read_text())[3]
    png = tmp_path / "again.png"
    assert main(["render", str(serial / row["scene"]), "--out", str(png), "--repeat", "1"]) == 0
    assert png.read_bytes() == (serial / row["image"]).read_bytes()


def test_rerun_skips_complete_and_redoes_damaged(serial, capsys):
    rc, res, _ = sweep(capsys, serial, "--workers", "0", "--no-progress")
    assert rc == 0
    assert res == {"tasks": 6, "done": 0, "skipped": 6, "failed": 0, "out": str(serial),
                   "table": str(serial / "results.csv")}
    rows = json.loads((serial / "results.json").read_text())
    assert {r["status"] for r in rows} == {"skipped"} and rows[0]["render"]["n_planes"] == 8
    # a truncated PNG is not complete: that combination alone is done again
    victim = serial / rows[2]["image"]
    good = victim.read_bytes()
    victim.write_bytes(good[:100])
    (serial / f"renders/{rows[4]['key']}.json").unlink()     # an interrupted write
    rc, res, _ = sweep(capsys, serial, "--workers", "0", "--no-progress")
    assert (res["done"], res["skipped"], res["failed"]) == (2, 4, 0)
    assert victim.read_bytes() == good
    assert not list(serial.rglob("*.tmp*"))


def test_local_cluster_matches_in_process(serial, capsys, tmp_path):
    """2 worker processes (one thread and one GL context each): the same PNGs, byte
    for byte, and the same table; Dask's progress bar on stderr."""
    rc, res, err = sweep(capsys, tmp_path, "--workers", "2")
    assert rc == 0 and (res["done"], res["failed"]) == (6, 0)
    assert "100% Completed" in err
    assert table(tmp_path) == table(serial)
    for r in json.loads((serial / "results.json").read_text()):
        assert (tmp_path / r["image"]).read_bytes() == (serial / r["image"]).read_bytes()
    workers = {r["worker"] for r in json.loads((tmp_path / "results.json").read_text())}
    assert all(w.startswith("tcp://") for w in workers)


def test_failures_are_recorded_and_the_rest_complete(capsys, tmp_path, gl_context):
    missing = tmp_path / "missing.off"
    rc = main(["sweep", "default", "--vary", f"mesh.source=default,{missing}",
               "--vary", "image.size=16x16", "--out", str(tmp_path / "o"), "--workers", "0",
               "--json", "--no-progress"])
    cap = capsys.readouterr()
    assert rc == 1
    assert json.loads(cap.out)["failed"] == 1 and json.loads(cap.out)["done"] == 1
    assert "slicer: error: 1 of 2 combinations failed" in cap.err
    rows = json.loads((tmp_path / "o" / "results.json").read_text())
    assert rows[0]["status"] == "done"
    assert rows[1]["status"] == "failed" and "no such file" in rows[1]["error"]
    assert rows[1]["image"] is None
    # the failed one is not complete: a rerun tries it again (and only it)
    rc = main(["sweep", "default", "--vary", f"mesh.source=default,{missing}",
               "--vary", "image.size=16x16", "--out", str(tmp_path / "o"), "--workers", "0",
               "--json", "--no-progress"])
    res = json.loads(capsys.readouterr().out)
    assert rc == 1 and (res["skipped"], res["failed"]) == (1, 1)


def test_reference_metrics(capsys, tmp_path, gl_context):
    """--reference: one exact reference per view (cached), the error falls with the
    plane count, and a rerun with more counts reuses the cached references."""
    args = ["sweep", "default", "--vary", "view.azimuth=0,40", "--vary", "image.size=24x24",
            "--out", str(tmp_path), "--workers", "0", "--reference", "--json", "--no-progress"]
    assert main(args + ["--vary", "slicing.regions=4,32"]) == 0
    capsys.readouterr()
    refs = sorted(p.name for p in (tmp_path / "references").iterdir())
    assert len(refs) == 4          # 2 views: .npz and .png each
    rows = json.loads((tmp_path / "results.json").read_text())
    for a in (0, 40):
        coarse, fine = [r for r in rows if r["values"]["view.azimuth"] == a]
        assert coarse["reference"] == fine["reference"]
        assert fine["metrics"]["delta_e_mean"] < coarse["metrics"]["delta_e_mean"]
        assert fine["metrics"]["ssim"] > coarse["metrics"]["ssim"]
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "references").iterdir()}
    assert main(args + ["--vary", "slicing.regions=4,32,64"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert (res["done"], res["skipped"]) == (2, 4)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "references").iterdir()} == stamp


def test_bad_specs_run_nothing(capsys, tmp_path):
    for vary in (["view.azimut=0"], ["slicing.regions=9:1:1"], ["view.azimuth=north"]):
        rc = main(["sweep", "default", "--vary", *vary, "--out", str(tmp_path / "x"),
                   "--workers", "0"])
        err = capsys.readouterr().err
        assert rc == 1 and err.startswith("slicer: error: --vary") and err.count("\n") == 1
    assert not (tmp_path / "x").exists()
    assert main(["sweep", "default", "--vary", "view.azimuth=0", "--out", str(tmp_path),
                 "--workers", "0", "--scheduler", "tcp://127.0.0.1:1"]) == 1
    assert "--workers 0 runs in this process" in capsys.readouterr().err
    assert main(["sweep", "default", "--vary", "view.azimuth=0", "--out", str(tmp_path),
                 "--workers", "-1"]) == 1


def test_gl_tasks_in_a_second_thread_get_a_clear_error(gl_context):
    """The process's GL context belongs to the thread of its first task: a second
    task thread (a worker started with several threads) is told what to do."""
    import threading

    from slicer.errors import RenderError
    from slicer.sweep.tasks import render_task, thread_renderer
    thread_renderer((8, 8))                        # this thread's, as a first task would
    out = {}
    spec = {"key": "k", "scene": {"mesh": {"source": "default"}, "image": {"size": [8, 8]}},
            "renderer": "gl", "data_dir": None}
    t = threading.Thread(target=lambda: out.update(render_task(spec)))
    t.start()
    t.join()
    assert out["status"] == "failed" and "--nthreads 1" in out["error"]
    assert out["error"].startswith(RenderError.__name__)
    assert render_task(spec)["status"] == "ok"     # this thread goes on
