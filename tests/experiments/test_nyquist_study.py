"""The Nyquist study's --quick run: files, columns, and the trends it must show."""

import csv
import json



def test_quick_run(tmp_path):
    from experiments.nyquist_study import main
    out = tmp_path / "nq"
    assert main(["--quick", "--out", str(out)]) == 0
    for name in ("nyquist_study.csv", "nyquist_study.json", "nyquist_study.md",
                 "error_vs_planes.png", "grid_small_dataset.png", "grid_small_oblique.png"):
        assert (out / name).is_file(), name
    rows = list(csv.DictReader(open(out / "nyquist_study.csv")))
    need = {"dataset", "view", "kind", "planes", "nyquist", "delta_e_mean", "delta_e_p95", "psnr",
            "ssim", "missed_tets", "triangles", "seconds_total"}
    assert need <= set(rows[0])
    data = json.load(open(out / "nyquist_study.json"))
    assert len(data["results"]) == 2
    for res in data["results"]:
        uni = sorted((r for r in res["rows"] if not r["kind"].startswith("adaptive")),
                     key=lambda r: r["planes"])
        kinds = {r["kind"] for r in res["rows"]}
        assert {"uniform", "nyquist", "above-nyquist", "adaptive"} <= kinds
        # error falls with the plane count (uniform spacing)
        err = [r["delta_e_mean"] for r in uni]
        assert all(b < a for a, b in zip(err, err[1:])), err
        assert err[-1] < 0.5
        # adaptive is no worse than uniform at the budgets both ran
        by = {(r["kind"], r["planes"]): r for r in res["rows"]}
        for r in res["rows"]:
            if r["kind"] == "adaptive" and ("uniform", r["planes"]) in by:
                assert r["delta_e_mean"] <= by[("uniform", r["planes"])]["delta_e_mean"] * 1.05
    md = (out / "nyquist_study.md").read_text()
    assert md.startswith("## Image quality and the Nyquist hypothesis")
    assert "What the data says" in md
