"""The benchmark runs end to end (``--quick``) and writes consistent outputs."""

import csv
import json

import pytest

from slicer.errors import RenderError


def test_bench_quick(tmp_path, capsys):
    from slicer.render import gl as render
    try:
        render.get_context()
    except RenderError as exc:
        pytest.skip(f"no OpenGL context: {exc}")
    from experiments import bench
    results = bench.main(["--quick", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    d = results["datasets"]["default"]
    runs = d["slicing"]["runs"]
    # every backend and method slices the same triangles
    tris = {k: r["triangles"] for k, r in runs.items() if r.get("status") == "ok"
            and "triangles" in r}
    assert len(set(tris.values())) == 1 and {"zregion/numpy", "zregion/jax"} <= set(tris)
    assert runs["zregion/numpy"]["ratio_to_numpy"] == 1.0
    assert runs["gpu-plan"]["pairs"] > 0
    for s in ("cpu", "cpu+lut", "gpu"):
        md = d["frames"][s]["median"]
        assert set(md) == {"slice", "upload", "draw", "readback", "total"}
        assert md["total"] >= md["draw"] > 0
        assert d["frames"][s]["triangles"] == tris["zregion/numpy"]
    assert d["memory"]["frame_peak_bytes"] > 0 and d["memory"]["ratio"] > 0
    q = [r for r in d["quality"] if "skipped" not in r]
    assert [r["regions"] for r in q] == [16, 32, 64]
    assert q[0]["delta_e_mean"] > q[-1]["delta_e_mean"]  # more planes, closer to exact
    assert "versions" in results["machine"] and "loadavg_start" in results["machine"]
    # outputs
    saved = json.loads((tmp_path / "bench.json").read_text())
    assert saved["datasets"]["default"]["slicing"]["regions"] == 32
    rows = list(csv.DictReader(open(tmp_path / "bench.csv")))
    assert {r["stage"] for r in rows} >= {"slice", "frame", "quality"}
    md = (tmp_path / "bench.md").read_text()
    assert "zregion/jax" in md and "Whole frame" in md
    assert "slice zregion/numpy" in out
