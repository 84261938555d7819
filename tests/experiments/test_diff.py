"""The differentiable-rendering experiments run end to end (``--quick``): the
benchmark's rows are consistent and its image is the NumPy compositor's, the TF
fit meets its goal, the field fit recovers the field; their docs parts say what
the numbers say."""

import json

import numpy as np
import pytest

from experiments import _util, diff_bench, diff_field_fit, diff_tf_fit


def _run(module, tmp_path, *extra):
    assert module.main(["--quick", "--out", str(tmp_path), *extra]) == 0
    return json.loads((tmp_path / f"{module.__name__.split('.')[-1]}_quick.json").read_text())


@pytest.mark.slow
def test_bench_rows_are_consistent(tmp_path):
    res = _run(diff_bench, tmp_path)
    (row,) = res["rows"]
    assert row["max_abs_diff"] <= 1e-5                  # the software compositor's image
    assert row["jax_forward_s"] == pytest.approx(float(np.median(row["forward_times"])))
    assert row["jax_grad_s"] == pytest.approx(float(np.median(row["grad_times"])))
    assert row["grad_over_forward"] == pytest.approx(row["jax_grad_s"] / row["jax_forward_s"])
    assert row["n_fragments"] > 0 and row["n_layers"] >= row["regions"]
    # checkpointed blocks never need more temporaries than one block of every layer
    assert row["grad_temp_mb"] <= row["grad_temp_mb_one_block"]
    md = diff_bench.markdown(res, "python -m experiments.diff_bench --quick")
    assert md.count("\n| default | 64x64 |") == 1
    ok = "met by the medians" if row["grad_over_forward"] <= diff_bench.GOAL else "not met"
    assert ok in md
    slow = dict(res, rows=[dict(row, grad_over_forward=9.0, grad_over_forward_min=9.0)])
    assert "not met by the medians, not met by the minima" in diff_bench.markdown(slow, "x")


@pytest.mark.slow
def test_tf_fit_meets_its_goal(tmp_path):
    res = _run(diff_tf_fit, tmp_path)
    (fit,) = res["runs"]
    assert fit["mode"] == "lut" and fit["smoothing"] is None
    losses = fit["losses"]
    assert len(losses) == fit["steps"] + 1 and losses[0] == fit["loss_start"]
    assert fit["loss_drop"] >= diff_tf_fit.GOAL_DROP
    assert fit["steps_to_90pct"] is not None and fit["steps_to_90pct"] <= fit["steps"]
    assert losses[fit["steps_to_90pct"]] <= 0.1 * losses[0]
    assert np.all(np.asarray(fit["fit_opacity"]) >= 0)
    assert np.all((np.asarray(fit["fit_colors"]) >= 0) & (np.asarray(fit["fit_colors"]) <= 1))
    assert "steps: met" in diff_tf_fit.markdown(res)
    bad = dict(res, runs=[dict(fit, loss_drop=0.5)])
    assert "steps: not met" in diff_tf_fit.markdown(bad)


@pytest.mark.slow
def test_tf_fit_in_the_smooth_mode(tmp_path):
    """The smooth mode fits its own target as the LUT does (same start, same
    hidden TF), and its row names its width."""
    res = _run(diff_tf_fit, tmp_path, "--modes", "smooth", "--smoothing", "0.05")
    (fit,) = res["runs"]
    assert fit["mode"] == "smooth" and fit["smoothing"] == 0.05
    assert fit["loss_drop"] >= diff_tf_fit.GOAL_DROP
    assert "| smooth (σ 0.05) |" in diff_tf_fit.markdown(res)


@pytest.mark.slow
def test_field_fit_recovers_the_field(tmp_path, monkeypatch):
    doc = tmp_path / "results.md"
    doc.write_text("# R\n\n<!-- diff_field_fit:begin -->\n<!-- diff_field_fit:end -->\n")
    monkeypatch.setattr(diff_field_fit, "RESULTS_MD", doc)
    monkeypatch.delenv("SLICER_ALLOW_LOADED")       # --allow-loaded alone lets it write
    res = _run(diff_field_fit, tmp_path, "--views", "4", "5", "--steps", "30",
               "--update-docs", "--allow-loaded")
    assert [(r["views"], r["steps"], r["size"]) for r in res["runs"]] == [(4, 30, 32), (5, 30, 32)]
    assert {k: v for k, v in res.items() if k in res["runs"][0]} == res["runs"][0]
    part = _util.read_section(doc, "diff_field_fit")
    for r in res["runs"]:
        assert r["loss_end"] < 0.1 * r["loss_start"]
        assert r["field_rms_end"] < 0.5 * r["field_rms_start"]
        assert r["held_out_mse_end"] < r["held_out_mse_start"]
        assert 0 < r["points_seen"] <= r["n_points"]
        assert len(r["losses"]) == r["steps"] + 1
        assert (f"| {r['views']} | {r['steps']} | {r['loss_start']:.2e} | {r['loss_end']:.2e} "
                f"| {r['field_rms_start']:.3f} | {r['field_rms_end']:.3f} |") in part
    # the same held-out view for every count
    assert res["runs"][0]["held_out_mse_start"] == res["runs"][1]["held_out_mse_start"]
    assert part.count("\n| 4 | ") == 1 and part.count("\n| 5 | ") == 1
    assert "data/diff_field_fit_quick.json" in part
