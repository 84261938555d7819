"""The LoD study runs end to end in --quick mode and writes what it promises."""

import csv
import json
import os

import pytest


def test_quick_study_writes_tables_plots_and_strips(tmp_path):
    pytest.importorskip("matplotlib")
    from experiments import lod_study
    out = tmp_path / "lod"
    assert lod_study.main(["--quick", "--out", str(out)]) == 0
    data = json.loads((out / "lod_study.json").read_text())
    rows = data["rows"]
    assert {r["spacing"] for r in rows} == {"relaxed 6", "capped 12"}
    for r in rows:
        assert r["unlocated"] == 0 and abs(r["area_change"]) < 1e-12
    for sp in ("relaxed 6", "capped 12"):
        g = [r for r in rows if r["spacing"] == sp]
        assert [r["reduction"] for r in g] == [0.0, 0.5, 0.8]
        assert all(b["n_triangles"] < a["n_triangles"] for a, b in zip(g, g[1:]))
        assert all(b["rms_error_rel"] > a["rms_error_rel"] for a, b in zip(g, g[1:]))
        if "draw_ms" in g[0]:                         # rendered: image errors vs level 0
            assert g[0]["delta_e_mean_full"] == 0.0
            assert g[-1]["delta_e_mean_full"] > 0.0
    with open(out / "lod_study.csv") as fh:
        assert len(list(csv.DictReader(fh))) == len(rows)
    assert data["replay"]["records_s"] > 0 and len(data["weights"]) == 2
    md = (out / "lod_study.md").read_text()
    assert md.startswith("## Levels of detail") and "| default | relaxed 6 | 0.5 |" in md
    if "draw_ms" in rows[0]:
        for f in ("lod_error_vs_triangles.png", "lod_time_vs_triangles.png",
                  "strip_default_relaxed.png", "strip_default_capped.png"):
            assert os.path.getsize(out / f) > 1000


def test_update_docs_replaces_only_its_section(tmp_path):
    from experiments.lod_study import update_docs
    p = tmp_path / "results.md"
    p.write_text("# Results\n\n## A\n\nkeep a\n\n## Levels of detail\n\nold\n\n## B\n\nkeep b\n")
    update_docs(str(p), "## Levels of detail\n\nnew table\n")
    text = p.read_text()
    assert "keep a" in text and "keep b" in text and "new table" in text and "old" not in text
    assert text.index("## A") < text.index("new table") < text.index("## B")
    # a hand-written reading after the marker survives the next update
    from experiments.lod_study import NOTES_MARKER
    p.write_text(text.replace("new table\n", f"new table\n\n{NOTES_MARKER}\nmy notes\n"))
    update_docs(str(p), "## Levels of detail\n\nnewer table\n")
    text = p.read_text()
    assert "newer table" in text and "my notes" in text and "new table\n" not in text
    assert text.index("newer table") < text.index("my notes") < text.index("## B")


def test_missing_dataset_is_skipped_with_a_reason(tmp_path, monkeypatch):
    from experiments.lod_study import load_dataset
    loaded, why = load_dataset("spx", data_dir=str(tmp_path))
    assert loaded is None and "spx: skipped" in why
