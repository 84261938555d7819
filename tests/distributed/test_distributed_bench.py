"""The distributed benchmark's --quick run: its files and the relations its figures obey."""

import json

from experiments import distributed_bench


def test_quick_benchmark(tmp_path, gl_context):
    assert distributed_bench.main(["--quick", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "distributed_bench_quick.json").read_text())
    here, one = res["rows"]
    assert here["workers"] == "here" and one["workers"] == 1 and one["slabs"] == 1
    assert one["speedup_vs_1"] == 1.0 and one["bytes_moved"] == 0   # one slab: no over
    assert one["bytes_to_client"] == 64 * 64 * 16 and one["composite_s"] == 0.0
    assert here["triangles"] == one["triangles"] > 0
    assert one["frame_s"] > 0 and one["cold_s"] > 0 and one["start_s"] > 0
    assert (tmp_path / "distributed_bench_quick.csv").read_text().startswith("dataset,")
