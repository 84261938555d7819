"""The LoD study runs end to end in --quick mode and writes what it promises."""

import csv
import json

import pytest

from experiments import lod_study
from experiments._util import read_section


@pytest.fixture(scope="module")
def quick(gl_available, tmp_path_factory):
    out = tmp_path_factory.mktemp("lod")
    assert lod_study.main(["--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "lod_study.json").read_text())


def test_levels_errors_and_renders(quick):
    out, data = quick
    rows = data["rows"]
    assert {r["spacing"] for r in rows} == {"relaxed 6", "capped 12"}
    for r in rows:
        assert r["unlocated"] == 0 and abs(r["area_change"]) < 1e-12
    for sp in ("relaxed 6", "capped 12"):
        g = [r for r in rows if r["spacing"] == sp]
        assert [r["reduction"] for r in g] == [0.0, 0.5, 0.8]
        assert g[0]["achieved_reduction"] == 0 and g[0]["n_planes"] == int(sp.split()[1])
        assert all(b["n_triangles"] < a["n_triangles"] for a, b in zip(g, g[1:]))
        assert all(b["rms_error_rel"] > a["rms_error_rel"] for a, b in zip(g, g[1:]))
        # rendered (one GL renderer): image errors against level 0
        assert g[0]["delta_e_mean_full"] == 0.0 and g[0]["draw_speedup"] == 1.0
        assert 0.0 < g[1]["delta_e_mean_full"] < g[2]["delta_e_mean_full"] < 1.0
    with open(out / "lod_study.csv") as fh:
        saved = list(csv.DictReader(fh))
    assert [(r["spacing"], float(r["reduction"]), int(r["n_triangles"])) for r in saved] == \
        [(r["spacing"], r["reduction"], r["n_triangles"]) for r in rows]
    for f in ("lod_error_vs_triangles.png", "lod_time_vs_triangles.png",
              "strip_default_relaxed.png", "strip_default_capped.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_replay_and_weights(quick):
    _, data = quick
    rep = data["replay"]
    assert rep["levels"] == [0.5, 0.8] and all(rep["same_triangle_counts"])
    assert len(rep["records_cut_s"]) == 2
    # two weights, each at the one reduction <= 0.75 of the quick levels
    assert [(w["weight"], w["reduction"]) for w in data["weights"]] == [(0.3, 0.5), (1.0, 0.5)]


def test_markdown_and_docs_section(quick, tmp_path, monkeypatch):
    out, data = quick
    md = (out / "lod_study.md").read_text()
    assert md.startswith("## Levels of detail\n\nCommand: `python -m experiments.lod_study "
                         "--quick`")
    for r in data["rows"]:
        assert (f"| default | {r['spacing']} | {r['reduction']:g} | {r['n_triangles']:,} | "
                in md)
    # --update-docs: the generated part replaced, the hand-written reading kept
    doc = tmp_path / "docs" / "results.md"
    doc.parent.mkdir()
    doc.write_text(f"# R\n\n## Levels of detail\n\nold\n\n{lod_study.NOTES_MARKER}\nreading\n\n"
                   "## Next\n")
    monkeypatch.setattr(lod_study, "RESULTS_MD", doc)
    lod_study.update_docs(md, ["lod_time_vs_triangles.png", "strip_default_relaxed.png"], out)
    assert read_section(doc, lod_study.SECTION) == md.rstrip("\n") + "\n\n"
    assert doc.read_text().endswith(f"{lod_study.NOTES_MARKER}\nreading\n\n## Next\n")
    assert (tmp_path / "docs" / "img" / "lod_strip_default_relaxed.png").read_bytes() == \
        (out / "strip_default_relaxed.png").read_bytes()
    assert (tmp_path / "docs" / "img" / "lod_time_vs_triangles.png").is_file()


def test_missing_dataset_is_skipped_with_a_reason(tmp_path):
    out = tmp_path / "out"
    assert lod_study.main(["--datasets", "spx", "--data-dir", str(tmp_path), "--out",
                           str(out)]) == 0
    data = json.loads((out / "lod_study.json").read_text())
    assert data["rows"] == [] and data["replay"] is None
    assert any(n.startswith("spx: skipped (") for n in data["notes"]), data["notes"]
