"""The quality-target study's --quick run: files, columns, and the promise it checks."""

import io
import csv
import json
from pathlib import Path

import pytest

from experiments import quality_target


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("qt")
    assert quality_target.main(["--quick", "--out", str(out)]) == 0
    return out, json.loads(Path(out / "quality_target.json").read_text())


def test_targets_are_met_and_reported(quick):
    out, data = quick
    (res,) = data["results"]
    rows = res["rows"]
    assert {(r["statistic"], r["spacing"]) for r in rows} == {
        ("mean", "uniform"), ("p95", "uniform"), ("mean", "adaptive")}
    for r in rows:
        assert r["measured"] <= quality_target.GOAL_RATIO * r["target"], r
        assert r["planes"] < r["nyquist"] and r["reduction"] == pytest.approx(
            r["nyquist"] / r["planes"])
        assert r["reached"] and r["renderer"] == "software"
        assert r["seconds_wall"] > 0 and r["seconds_pilot"] > 0
    mean = sorted((r for r in rows if r["statistic"] == "mean" and r["spacing"] == "uniform"),
                  key=lambda r: -r["target"])
    assert [r["planes"] for r in mean] == sorted(r["planes"] for r in mean)  # finer, more
    assert res["nyquist_measured"] and res["nyquist_seconds"] > 0
    # the estimator check: nested pilots, the error falling, estimates near the truth
    check = res["check"]
    assert [c["planes"] for c in check] == [7, 15, 31, 63]
    assert all(b["true_mean"] < a["true_mean"] for a, b in zip(check, check[1:]))
    assert 0.5 < check[-1]["m4_mean"] < 2.0 and check[-1]["richardson_mean"] > 1.3


def test_outputs_and_rewrite(quick):
    out, data = quick
    rows = list(csv.DictReader(io.StringIO(Path(out / "quality_target.csv").read_text())))
    assert len(rows) == len(data["results"][0]["rows"])
    assert {"target", "planes", "predicted", "measured", "nyquist", "speedup"} <= set(rows[0])
    md = (out / "quality_target.md").read_text()
    assert "| dataset, view | statistic | spacing | target |" in md and "Richardson" in md
    assert (out / "quality_target.png").stat().st_size > 10_000
    assert "load average" in md
    assert quality_target.main(["--quick", "--out", str(out), "--from-json"]) == 0
    assert (out / "quality_target.md").read_text() == md
