"""The perspective rows of the benchmark run end to end (``--quick``)."""

import json

import pytest

from experiments import bench_perspective


@pytest.fixture(scope="module")
def quick(gl_context, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench_perspective")
    return bench_perspective.main(["--quick", "--out", str(out)]), out


def test_quick_run_measures_the_perspective_rows(quick):
    results, out = quick
    d = results["datasets"]["default"]
    assert d["view"]["projection"] == "perspective" and d["view"]["distance"] > 0
    q = d["quality"]
    assert [r["regions"] for r in q] == [8, 16]
    assert q[1]["delta_e_mean"] < q[0]["delta_e_mean"]      # more planes, closer to exact
    o = d["overhead"]
    assert o["ratio"] == pytest.approx(o["perspective"]["total"] / o["parallel"]["total"])
    assert json.loads((out / "bench_perspective.json").read_text())["datasets"]["default"]
    md = (out / "bench_perspective.md").read_text()
    assert "#### default, perspective" in md and "| ours | 16 |" in md
    assert "Perspective / parallel:" in md


def test_ladder_adds_the_nyquist_rows():
    assert bench_perspective.ladder_for((32, 64), 50) == [32, 50, 64, 200]
    assert bench_perspective.ladder_for((32, 64), 50, nyquist_rows=False) == [32, 64]


def test_peer_rows_and_missing_datasets_render():
    d = {"n_tets": 10, "size": [8, 8], "view": {"view_angle": 30.0, "distance": 2.0},
         "nyquist_regions": 4, "quality": [
             {"regions": 4, "nyquist": True, "frame_s": 0.1, "delta_e_mean": 0.2,
              "delta_e_p95": 0.5, "triangles": 100}],
         "peers": {"zsweep": {"status": "ok", "frame_s": 0.5, "delta_e_mean": 0.9,
                              "delta_e_p95": 2.0},
                   "raycast-partial": {"status": "crashed", "message": "SIGSEGV"}},
         "ratios": {"zsweep": {"speedup": 5.0, "matched_regions": 4}}}
    md = bench_perspective.markdown_dataset("x", d)
    assert "| ours | 4 (Nyquist) |" in md and "ours 5.0x faster at 4 regions" in md
    assert "crashed (SIGSEGV)" in md
    assert "Not measured: nope" in bench_perspective.markdown_dataset("y", {"error": "nope"})
