"""The sweep benchmark's --quick run: its files and the relations its figures obey."""

import json

from experiments import sweep_bench


def test_quick_benchmark(tmp_path, gl_context):
    assert sweep_bench.main(["--quick", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "sweep_bench_quick.json").read_text())
    assert res["combinations"] == 6 and res["repeat"] == 1
    (one,) = res["per_workers"]
    assert one["workers"] == 1 and one["speedup"] == 1.0 and one["efficiency"] == 1.0
    assert one["start_s"] > 0 and one["warm_s"] > 0 and one["cold_s"] > 0
    assert res["bare_per_task_s"] > 0 and res["in_process_per_task_s"] > 0
    assert abs(one["per_task_s"] * 6 - one["warm_s"]) < 1e-9
    assert (tmp_path / "sweep_bench_quick.csv").read_text().startswith("workers,")
    assert 0 <= res["loadavg"][0] and res["machine"]["cores"] >= 1
