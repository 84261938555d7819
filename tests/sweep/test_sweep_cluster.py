"""Sweeps on running Dask clusters: a worker killed mid-task loses nothing, a task
that kills every worker it runs on is recorded as failed, and a scheduler and
worker started as separate processes at a TCP address (as a real cluster is)
take a sweep, loading the data from the worker's own environment."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from slicer.cli import main
from slicer.sweep.runner import Task, run_tasks
from slicer.sweep.spec import build_sweep
from slicer.sweep.sweep import run_sweep

distributed = pytest.importorskip("distributed")


def test_one_context_per_worker_made_in_its_task_thread(cluster, tmp_path):
    from slicer.sweep.tasks import renderer_info
    cl, client = cluster
    client.wait_for_workers(2, timeout=60)
    spec = build_sweep("default", ["view.azimuth=0:150:30", "image.size=16x16"])
    res = run_sweep(spec, tmp_path, scheduler=cl.scheduler_address, progress=False)
    assert res["done"] == 6
    ran = {}
    for r in res["rows"]:
        ran[r["worker"]] = ran.get(r["worker"], 0) + 1
    info = client.run(renderer_info)
    main_thread = client.run(lambda: __import__("threading").main_thread().ident)
    for addr, n in ran.items():
        assert info[addr]["made"] == 1, (n, info[addr])   # made once, reused by n tasks
        assert info[addr]["thread"] != main_thread[addr]   # not the event loop's thread
    assert sum(ran.values()) == 6


def _executing(dask_worker):
    return [str(ts.key) for ts in dask_worker.state.executing]


def test_worker_killed_mid_task_loses_nothing(cluster, tmp_path):
    cl, client = cluster
    client.wait_for_workers(2, timeout=60)
    # tasks of about a second each, so that one is surely running when it is killed
    spec = build_sweep("default", ["slicing.regions=256,320,384", "view.azimuth=0,90",
                                   "image.size=48x48"])
    result = {}
    t = threading.Thread(target=lambda: result.update(run_sweep(
        spec, tmp_path, scheduler=cl.scheduler_address, progress=False)))
    t.start()
    killed = None
    deadline = time.monotonic() + 60
    while killed is None and time.monotonic() < deadline and t.is_alive():
        running = client.run(_executing)
        for addr, keys in running.items():
            keys = [k for k in keys if k.startswith("render-")]
            if keys:
                pid = client.run(os.getpid, workers=[addr])[addr]
                os.kill(pid, signal.SIGKILL)
                killed = addr, keys[0].removeprefix("render-")
                break
        time.sleep(0.02)
    t.join(120)
    assert killed is not None, "no task was seen running"
    assert not t.is_alive()
    assert (result["tasks"], result["done"], result["failed"]) == (6, 6, 0)
    rows = json.loads((tmp_path / "results.json").read_text())
    assert len(rows) == 6 and len({r["key"] for r in rows}) == 6
    assert {r["status"] for r in rows} == {"done"}
    again = next(r for r in rows if r["key"] == killed[1])
    assert again["worker"] != killed[0]           # rendered again, on another worker
    assert (tmp_path / again["image"]).stat().st_size > 0


def test_task_that_kills_every_worker_is_recorded(cluster):
    _, client = cluster
    client.wait_for_workers(2, timeout=60)
    tasks = [Task("fine-1", sum, ([1, 2],)), Task("dies", os._exit, (3,)),
             Task("fine-2", max, ([4, 5],))]
    seen = []
    out = run_tasks(tasks, client=client, progress=False, on_done=seen.append)
    assert out["fine-1"].value == 3 and out["fine-2"].value == 5
    assert not out["dies"].ok and "KilledWorker" in out["dies"].error
    assert sorted(o.key for o in seen) == ["dies", "fine-1", "fine-2"]   # once each


# ------------------------------------------------------------------ a real cluster
def _start(args, env, cwd):
    return subprocess.Popen([sys.executable, "-m", *args], env=env, cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


@pytest.fixture
def tcp_cluster(tmp_path, gl_context):
    """``dask scheduler`` and one ``dask worker`` (1 thread) as processes of their own;
    the worker's ``$SLICER_DATA`` is the suite's data directory."""
    from slicer.errors import DatasetError
    from slicer.io.datasets import find_files
    try:
        find_files("spx")
    except DatasetError as exc:
        pytest.skip(f"spx is not in the data directory: {exc}")
    file = tmp_path / "scheduler.json"
    env = dict(os.environ)
    procs = [_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                     "--no-dashboard", "--scheduler-file", str(file)], env, tmp_path)]
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        procs.append(_start(["distributed.cli.dask_worker", address, "--nthreads", "1",
                             "--nworkers", "1", "--no-dashboard", "--local-directory",
                             str(tmp_path / "worker")], env, tmp_path))
        yield address
        with distributed.Client(address, timeout=10) as c:
            c.shutdown()                 # scheduler and worker close (quicker than SIGTERM)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_sweep_on_a_scheduler_at_a_tcp_address(tcp_cluster, tmp_path, capsys, monkeypatch):
    assert tcp_cluster.startswith("tcp://127.0.0.1:")
    empty = tmp_path / "no-data"
    empty.mkdir()
    monkeypatch.setenv("SLICER_DATA", str(empty))   # here: no data; the worker has it
    monkeypatch.setenv("XDG_DATA_HOME", str(empty))
    args = ["sweep", "spx", "--vary", "view.azimuth=0,45", "--vary", "image.size=32x32",
            "--json", "--no-progress"]
    rc = main(args + ["--out", str(tmp_path / "here"), "--workers", "0"])
    assert rc == 1 and json.loads(capsys.readouterr().out)["failed"] == 2
    rc = main(args + ["--out", str(tmp_path / "there"), "--scheduler", tcp_cluster])
    res = json.loads(capsys.readouterr().out)
    assert rc == 0 and (res["done"], res["failed"]) == (2, 0)
    rows = json.loads((tmp_path / "there" / "results.json").read_text())
    assert all(r["worker"].startswith("tcp://127.0.0.1:") for r in rows)
    assert all(Path(tmp_path / "there" / r["image"]).stat().st_size > 0 for r in rows)


def test_unreachable_scheduler_is_one_line(capsys, tmp_path, monkeypatch):
    import slicer.sweep.runner as runner
    monkeypatch.setattr(runner, "SWEEP_CONNECT_TIMEOUT", 1.0)
    rc = main(["sweep", "default", "--vary", "view.azimuth=0", "--out", str(tmp_path),
               "--scheduler", "tcp://127.0.0.1:9", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith("slicer: error: no scheduler answers at tcp://127.0.0.1:9")
    assert err.count("\n") == 1
