"""The LoD study runs end to end in --quick mode and writes what it promises."""

import csv
import json

import pytest

from experiments import lod_study
from experiments._util import STAMP, read_section


@pytest.fixture(scope="module")
def quick(gl_available, tmp_path_factory):
    out = tmp_path_factory.mktemp("lod")
    assert lod_study.main(["--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "lod_study.json").read_text())


def test_levels_errors_and_renders(quick):
    out, data = quick
    rows = data["rows"]
    assert {r["spacing"] for r in rows} == {"relaxed 6", "capped 12"}
    assert {r["outline"] for r in rows} == {"pinned", "outline"}
    for r in rows:
        assert r["unlocated"] == 0 and r["stop"] == "reached"
        if r["outline"] == "pinned":
            assert abs(r["area_change"]) < 1e-12 and abs(r["volume_change"]) < 1e-12
            assert r["outline_error_px"] == 0.0
        assert r["outline_error_px"] <= 1.0 + 1e-9
    for sp in ("relaxed 6", "capped 12"):
        g = [r for r in rows if r["spacing"] == sp and r["outline"] == "pinned"]
        assert [r["reduction"] for r in g] == [0.0, 0.5, 0.8]
        assert g[0]["achieved_reduction"] == 0 and g[0]["n_planes"] == int(sp.split()[1])
        assert all(b["n_triangles"] < a["n_triangles"] for a, b in zip(g, g[1:]))
        assert all(b["rms_error_rel"] > a["rms_error_rel"] for a, b in zip(g, g[1:]))
        assert all(b["colour_p95"] >= a["colour_p95"] for a, b in zip(g, g[1:]))
        # side by side with fast-simplification's own replay of the same records
        assert all(r["fs_replay_s"] > 0 and r["cut_ratio"] > 0 and r["cut_cpu_ratio"] > 0
                   for r in g[1:])
        # rendered (one GL renderer): image errors against level 0
        assert g[0]["delta_e_mean_full"] == 0.0 and g[0]["draw_speedup"] == 1.0
        assert 0.0 < g[1]["delta_e_mean_full"] < g[2]["delta_e_mean_full"] < 1.0
    with open(out / "lod_study.csv") as fh:
        saved = list(csv.DictReader(fh))
    assert [(r["spacing"], r["outline"], float(r["reduction"]), int(r["n_triangles"]))
            for r in saved] == [(r["spacing"], r["outline"], r["reduction"], r["n_triangles"])
                                for r in rows]
    for f in ("lod_error_default.png", "lod_time_vs_triangles.png",
              "strip_default_relaxed.png", "strip_default_capped.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_and_replay_against_fast_simplification(quick):
    _, data = quick
    assert [s["spacing"] for s in data["stacks"]] == ["relaxed 6", "capped 12"]
    for s in data["stacks"]:
        assert s["fs_run_s"] > 0 and s["lod_run_s"] >= s["lod_fs_s"] > 0
        assert s["run_ratio"] == pytest.approx(s["lod_run_s"] / s["fs_run_s"])
        assert s["run_cpu_ratio"] == pytest.approx(s["lod_run_cpu_s"] / s["fs_run_cpu_s"])
        assert s["budget_ms"] > 0 and s["for_error_ms"] > 0
        assert 0 < s["records_reach"] <= s["outline_records_reach"] + 1e-12


def test_fewer_planes_time_series_options_and_weights(quick):
    _, data = quick
    fewer = data["fewer_planes"]
    # halvings of the largest count, without the counts studied anyway (6)
    assert [(f["spacing"], f["n_planes"]) for f in fewer] == [("capped 12", 3)]
    assert all("delta_e_mean_full" in f and f["n_triangles"] > 0 for f in fewer)
    ts = data["timeseries"]
    assert [r["method"] for r in ts] == ["re-slice every step", "re-interpolate the full stack",
                                        "re-interpolate level 0.75", "re-interpolate level 0.9"]
    assert all(r["steps"] == 3 and r["fps"] > 0 for r in ts)
    assert ts[1]["n_triangles"] > ts[2]["n_triangles"] > ts[3]["n_triangles"]
    assert [o["option"] for o in data["fs_options"]] == ["agg 7", "lossless"]
    assert [(w["weight"], w["reduction"]) for w in data["weights"]] == \
        [(0.3, 0.5), (0.3, 0.75), (1.0, 0.5), (1.0, 0.75)]


def test_markdown_and_docs_section(quick, tmp_path, monkeypatch):
    out, data = quick
    md = (out / "lod_study.md").read_text()
    assert md.startswith("## Levels of detail\n\nCommand: `python -m experiments.lod_study "
                         "--quick`")
    for r in data["rows"]:
        assert (f"| default | {r['spacing']} | {r['outline']} | {r['reduction']:g} | "
                f"{r['n_triangles']:,} | " in md)
    for part in ("**lod against fast-simplification alone**", "**Time series**",
                 "**fast-simplification's options**", "**Lifting weight**"):
        assert part in md
    # --update-docs: the generated part replaced, the hand-written reading kept
    doc = tmp_path / "docs" / "results.md"
    doc.parent.mkdir()
    doc.write_text(f"# R\n\n## Levels of detail\n\nold\n\n{lod_study.NOTES_MARKER}\nreading\n\n"
                   "## Next\n")
    monkeypatch.setattr(lod_study, "RESULTS_MD", doc)
    lod_study.update_docs(md, ["lod_time_vs_triangles.png", "strip_default_relaxed.png"], out)
    assert read_section(doc, lod_study.SECTION).startswith(md.rstrip("\n") + "\n\n" + STAMP)
    assert doc.read_text().endswith(f"{lod_study.NOTES_MARKER}\nreading\n\n## Next\n")
    assert (tmp_path / "docs" / "img" / "lod_strip_default_relaxed.png").read_bytes() == \
        (out / "strip_default_relaxed.png").read_bytes()
    assert (tmp_path / "docs" / "img" / "lod_time_vs_triangles.png").is_file()


def test_missing_dataset_is_skipped_with_a_reason(tmp_path):
    out = tmp_path / "out"
    assert lod_study.main(["--datasets", "spx", "--data-dir", str(tmp_path), "--out",
                           str(out)]) == 0
    data = json.loads((out / "lod_study.json").read_text())
    assert data["rows"] == [] and data["stacks"] == []
    assert any(n.startswith("spx: skipped (") for n in data["notes"]), data["notes"]
