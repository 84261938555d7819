"""experiments.tables: --quick end to end, every output and its columns, and
the helpers that turn measurements into the paper's tables."""

import csv
import json

import numpy as np
import pytest

import slicer
from experiments import tables, tables_report
from experiments._util import read_section


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("tables")
    code = tables.main(["--quick", "--out", str(out), "--no-progress"])
    assert code == 0
    return out


def read_csv(path):
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        return r.fieldnames, list(r)


def test_outputs_are_the_measured_numbers(quick):
    """tables.md is the Markdown of tables.json; the long CSV is its rows."""
    d = json.loads((quick / "tables.json").read_text())
    assert (quick / "tables.md").read_text() == tables_report.markdown(d)
    _, rows = read_csv(quick / "tables_long.csv")
    assert len(rows) == len(d["rows"])
    for r, j in zip(rows, d["rows"]):
        assert (r["regions"], r["method"], r["status"]) == (j["regions"], j["method"],
                                                            j["status"])
        if j.get("slice_s") is not None:
            assert float(r["slice_s"]) == j["slice_s"] and int(r["triangles"]) == j["triangles"]
    from PIL import Image
    with Image.open(quick / "tables_time.png") as im:
        assert im.format == "PNG" and im.size[0] > im.size[1] > 200


def test_avg_slices_per_tet_is_the_brute_force_count(quick, default_mesh):
    """The paper's "avg slices/tet" (regions a tet spans) and the planes that cut
    each tet, counted against every region and plane, tet by tet."""
    _, rows = read_csv(quick / "tables_long.csv")
    view = slicer.View.default(default_mesh)
    z = view.depth(default_mesh.points)[default_mesh.tets]
    zmin, zmax = z.min(1)[:, None], z.max(1)[:, None]
    for k, label in ((16, "16"), (32, "32"), (246, "nyquist")):
        reg = slicer.make_regions(default_mesh, view, regions=k)
        lo, hi = reg.bounds[:-1].copy(), reg.bounds[1:].copy()
        hi[-1] = np.inf                         # regions are [lo, hi), the last one closed
        spans = ((lo <= zmax) & (hi > zmin)).sum(1).mean()
        cuts = ((reg.planes >= zmin) & (reg.planes <= zmax)).sum(1).mean()
        for r in rows:
            if r["regions"] == label and r["status"] == "ok":
                assert float(r["avg_slices_per_tet"]) == spans, (label, r["method"])
                assert float(r["cut_planes_per_tet"]) == pytest.approx(cuts, rel=1e-12)


def test_long_csv_columns_and_values(quick, default_mesh):
    cols, rows = read_csv(quick / "tables_long.csv")
    assert tuple(cols) == tables.LONG_COLUMNS
    # default mesh, 16 / 32 / Nyquist (246) regions, three methods each
    assert {(r["regions"], r["method"]) for r in rows} == {
        (k, m) for k in ("16", "32", "nyquist") for m in tables_report.METHODS}
    ok = [r for r in rows if r["status"] == "ok"]
    assert {r["method"] for r in ok} >= {"zregion", "yagel"}
    assert all(r["status"] == "ok" for r in rows if r["method"] != "brute")
    assert any(r["method"] == "brute" for r in ok)  # brute runs at 16 planes at least
    for r in ok:
        assert int(r["n_tets"]) == default_mesh.n_tets
        assert int(r["n_runs"]) == 1  # --quick: one timed run
        assert float(r["slice_s"]) == float(r["slice_s_min"]) == float(r["slice_s_max"])
        assert r["same_as_zregion"] == "True"
        assert float(r["examined_per_tet"]) >= float(r["cut_planes_per_tet"])
    nyq = [r for r in rows if r["regions"] == "nyquist"]
    assert all(int(r["n_planes"]) == 246 for r in nyq)
    # the same triangles and counts from every method that ran
    for k in ("16", "32", "nyquist"):
        same = {(r["triangles"], r["vertices"], r["avg_slices_per_tet"], r["cut_planes_per_tet"])
                for r in ok if r["regions"] == k}
        assert len(same) == 1
    # brute force at Nyquist exceeds the quick budget: skipped, and says so
    b = next(r for r in nyq if r["method"] == "brute")
    assert b["status"].startswith("skipped: predicted") and "--brute-budget" in b["status"]
    assert b["slice_s"] == ""
    # memory probes ran for the largest count (fresh processes)
    for r in nyq:
        if r["method"] != "brute":
            assert int(r["traced_peak_bytes"]) >= int(r["stack_bytes"]) > 0
            assert int(r["rss_peak_bytes"]) >= int(r["rss_before_bytes"]) > 0
            # the probe's own peak, not its parent's (ru_maxrss survives fork + exec)
            growth = int(r["rss_peak_bytes"]) - int(r["rss_before_bytes"])
            assert growth <= 2 * int(r["traced_peak_bytes"]) + 100e6
            if r["method"] == "zregion":  # r0, r1 and the bucket order per tet, k + 1 offsets
                assert int(r["struct_bytes"]) == 3 * 8 * default_mesh.n_tets + 8 * (246 + 1)
            else:
                assert int(r["struct_bytes"]) > 0


def test_wide_csv_ratios_are_the_measured_ones(quick):
    cols, rows = read_csv(quick / "tables.csv")
    assert tuple(cols) == tables_report.WIDE_COLUMNS
    _, long_rows = read_csv(quick / "tables_long.csv")
    t = {(r["regions"], r["method"]): r["slice_s"] for r in long_rows}
    assert len(rows) == 3
    for r in rows:
        tz, ty = float(t[r["regions"], "zregion"]), float(t[r["regions"], "yagel"])
        assert float(r["zregion_s"]) == tz and float(r["yagel_s"]) == ty
        assert float(r["speed_ratio_zregion_yagel"]) == pytest.approx(ty / tz)
        if t[r["regions"], "brute"]:
            tb = float(t[r["regions"], "brute"])
            assert float(r["speed_ratio_zregion_brute"]) == pytest.approx(tb / tz)
        else:  # skipped (always at Nyquist; on a loaded machine maybe earlier): said so
            assert r["speed_ratio_zregion_brute"] == "" and "brute: skipped" in r["notes"]
        assert float(r["avg_slices_per_tet_trunc2"]) == tables_report.trunc2(
            float(r["avg_slices_per_tet"]))


def test_json_has_datasets_drift_and_view_check(quick, default_mesh):
    d = json.loads((quick / "tables.json").read_text())
    for key in ("machine", "config", "datasets", "rows", "wide", "skipped_datasets", "notes"):
        assert key in d
    info = d["datasets"]["default"]
    assert info["nyquist_regions"] == 246 and info["n_tets"] == default_mesh.n_tets
    drift = info["drift"]
    assert drift["n_planes"] == 246 and drift["max_increments"] > 0
    # within the stated bound: (increments + 4) ulps
    assert drift["max_dxy_ulps"] <= drift["max_increments"] + 4
    labels = [v["view"] for v in info["view_check"]]
    assert labels[0] == "-z (default)" and len(labels) >= 6


def test_markdown_has_the_paper_layout(quick):
    md = (quick / "tables.md").read_text()
    for part in ("**Table 1** (numRegions = 32)", "**Table 5**", "**Nyquist counts**",
                 "**Nyquist slicing**", "| Dataset, planes |",
                 "**Peak memory**", "**View check**", "**Drift", "zregion/yagel"):
        assert part in md, part
    assert "246*" in md  # the Nyquist row is starred, as in the paper


# ------------------------------------------------------------- helpers
def test_trunc2_truncates_like_the_paper():
    # the paper's 2.34, 4.04 are our 2.346, 4.047 truncated (rounding gives 2.35, 4.05)
    assert tables_report.trunc2(2.3465) == 2.34 and tables_report.trunc2(4.0469) == 4.04
    assert tables_report.trunc2(2.0) == 2.0 and tables_report.trunc2(5.25) == 5.25


def test_spx_paper_figures_against_our_counts():
    """Where the dataset is present: the -z view reproduces the paper's avg
    slices/tet for Spx at 32, 50, 72 and 100 regions (truncated to 2 decimals)."""
    ds, why = tables.load("spx", tables.default_data_dir())
    if ds is None:
        pytest.skip(f"Spx not available: {why}")
    mesh = ds.mesh
    rows = tables.view_check(mesh, "spx")
    z = rows[0]
    assert z["view"] == "-z (default)" and z["matches_truncated"]
    assert not all(r.get("matches_truncated") for r in rows)  # the view matters
    hyp = tables.nyquist_hypotheses(mesh, slicer.View.default(mesh))
    assert hyp[0]["n_planes"] == 166
    assert np.isclose(hyp[2]["trunc2"], 8.02)  # spacing e_min, 164 regions
    paper = tables_report.PAPER["spx"]["rows"]
    assert [tables_report.trunc2(z[f"avg_{k}"]) for k in (32, 50, 72, 100)] == [
        paper[k][1] for k in (32, 50, 72, 100)]


def test_update_docs_writes_the_tables_between_the_markers(quick, tmp_path, monkeypatch):
    d = json.loads((quick / "tables.json").read_text())
    doc = tmp_path / "docs" / "results.md"
    doc.parent.mkdir()
    doc.write_text("# R\n\n## Tables\n\nintro\n\n<!-- tables:begin -->\nold\n"
                   "<!-- tables:end -->\n\ndiscussion\n")
    monkeypatch.setattr(tables, "RESULTS_MD", doc)
    monkeypatch.setattr(tables, "ROOT", tmp_path)
    tables.update_docs(d, quick)
    section = read_section(doc, "tables")
    assert section.startswith(tables_report.markdown(d))
    assert "](img/tables_time.png)" in section
    for r in d["wide"]:
        assert f"| {r['triangles']:,} |" in section
    assert doc.read_text().endswith("<!-- tables:end -->\n\ndiscussion\n")
    assert (tmp_path / "docs" / "img" / "tables_time.png").read_bytes() == \
        (quick / "tables_time.png").read_bytes()
