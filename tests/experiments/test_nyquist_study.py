"""The Nyquist study's --quick run: files, columns, and the trends it must show."""

import io
import csv
import json
from pathlib import Path

import pytest

import slicer
from experiments import nyquist_report, nyquist_study
from experiments._util import STAMP, read_section


@pytest.fixture(scope="module")
def quick(gl_available, tmp_path_factory):
    out = tmp_path_factory.mktemp("nq")
    assert nyquist_study.main(["--quick", "--out", str(out)]) == 0
    return out, json.loads(Path(out / "nyquist_study.json").read_text())


def test_error_falls_with_planes_and_adaptive_helps(quick):
    _, data = quick
    assert [(r["dataset"], r["view"]) for r in data["results"]] == [("small", "dataset"),
                                                                    ("small", "oblique")]
    for res in data["results"]:
        assert res["nyquist"] == slicer.nyquist_count(
            *_small_scene(res["view"]))
        uni = sorted((r for r in res["rows"] if not r["kind"].startswith("adaptive")),
                     key=lambda r: r["planes"])
        kinds = {r["kind"] for r in res["rows"]}
        assert {"uniform", "nyquist", "above-nyquist", "adaptive", "adaptive-fine"} <= kinds
        assert [r["planes"] for r in uni if r["kind"] != "uniform"] == [res["nyquist"],
                                                                       2 * res["nyquist"]]
        # error falls with the plane count (uniform spacing)
        err = [r["delta_e_mean"] for r in uni]
        assert all(b < a for a, b in zip(err, err[1:])), err
        assert err[-1] < 0.5
        # adaptive is no worse than uniform at the budgets both ran
        by = {(r["kind"], r["planes"]): r for r in res["rows"]}
        pairs = [(r, by[("uniform", r["planes"])]) for r in res["rows"]
                 if r["kind"] == "adaptive" and ("uniform", r["planes"]) in by]
        assert pairs
        for a, u in pairs:
            assert a["delta_e_mean"] <= u["delta_e_mean"] * 1.05
        for r in res["rows"]:
            assert r["renderer"] == "gl" and r["missed_tets"] <= r["n_tets"]
            assert r["delta_e_p95"] >= r["delta_e_mean"]


def _small_scene(vname):
    from slicer.io.default_mesh import default_mesh
    mesh = default_mesh(8, 16, 8)
    return mesh, slicer.View.default(mesh, **nyquist_study.VIEWS[vname])


def test_csv_is_the_json_rows(quick):
    out, data = quick
    rows = list(csv.DictReader(io.StringIO(Path(out / "nyquist_study.csv").read_text())))
    flat = [r for res in data["results"] for r in res["rows"]]
    assert list(rows[0]) == list(flat[0]) and "renderer" in rows[0]
    assert [(r["kind"], int(r["planes"]), float(r["delta_e_mean"])) for r in rows] == \
        [(r["kind"], r["planes"], r["delta_e_mean"]) for r in flat]
    assert data["meta"]["renderer"] == "gl"
    assert data["meta"]["machine"]["cpus"] == data["meta"]["machine"]["cores"]


def test_markdown_is_regenerated_from_the_json(quick, tmp_path, monkeypatch):
    out, data = quick
    md = (out / "nyquist_study.md").read_text()
    assert md.startswith("## Image quality and the Nyquist hypothesis")
    assert "What the data says" in md and ", OpenGL (" in md
    for r in data["results"][0]["rows"]:
        assert f"| small | dataset | {r['kind']} | {r['planes']} | {r['multiple']:.2f} |" in md
    # --from-json --update-docs: the same Markdown, into the section of results.md
    links = nyquist_report.doc_rel(out)
    doc = tmp_path / "docs" / "results.md"
    doc.parent.mkdir()
    doc.write_text(f"# R\n\n## A\n\na\n\n{nyquist_study.SECTION}\n\nold\n\n## B\n\nb\n")
    monkeypatch.setattr(nyquist_study, "DOCS", doc)
    assert nyquist_study.main(["--quick", "--from-json", "--update-docs",
                               "--out", str(out)]) == 0
    again = (out / "nyquist_study.md").read_text()
    # the same numbers and words; only the figure links point into docs/img now
    assert again.replace("](img/nyquist", "](X") == md.replace(f"]({links}", "](X")
    assert again != md
    section = read_section(doc, nyquist_study.SECTION)
    body, stamp = section.rstrip("\n").rsplit("\n\n", 1)     # the provenance line last
    assert body + "\n" == again.rstrip("\n") + "\n" and stamp.startswith(STAMP)
    assert doc.read_text().startswith("# R\n\n## A\n\na\n\n")
    assert doc.read_text().endswith("\n## B\n\nb\n")
    assert (tmp_path / "docs" / "img" / "nyquist" / "error_vs_planes.png").is_file()
