"""The benchmark runs end to end (``--quick``) and writes consistent outputs."""

import io
from pathlib import Path
import csv
import json

import pytest

import slicer
from experiments import bench
from experiments._util import STAMP, dataset_scene, read_section


@pytest.fixture(scope="module")
def quick(gl_available, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    return bench.main(["--quick", "--out", str(out)]), out


def test_every_backend_and_method_slices_the_same_triangles(quick):
    results, _ = quick
    runs = results["datasets"]["default"]["slicing"]["runs"]
    ok = {k: r for k, r in runs.items() if r["status"] == "ok" and "triangles" in r}
    assert {"zregion/numpy", "zregion/jax", "yagel/numpy"} <= set(ok)
    assert len({(r["triangles"], r["vertices"]) for r in ok.values()}) == 1
    for k, r in ok.items():
        assert r["median_s"] == pytest.approx(sorted(r["times"])[len(r["times"]) // 2])
        assert r["ratio_to_numpy"] == pytest.approx(
            r["median_s"] / runs["zregion/numpy"]["median_s"])


def test_gpu_plan_draws_the_pairs_the_cpu_kernel_cuts(quick):
    results, _ = quick
    d = results["datasets"]["default"]
    ds = dataset_scene("default")
    stack = slicer.slice_mesh(ds.mesh, ds.view, d["slicing"]["regions"])
    assert d["slicing"]["runs"]["gpu-plan"]["pairs"] == stack.stats.cut_pairs
    assert d["slicing"]["examined"] == stack.stats.examined_pairs
    assert d["slicing"]["nyquist_regions"] == slicer.nyquist_count(ds.mesh, ds.view)


def test_frames_by_stage(quick):
    results, _ = quick
    d = results["datasets"]["default"]
    tris = d["slicing"]["runs"]["zregion/numpy"]["triangles"]
    for s in bench.FRAME_VARIANTS:
        f = d["frames"][s]
        assert f["triangles"] == tris  # the GPU's primitive query counts the same
        assert len(f["runs"]) == 2 * 2  # --quick: 2 runs before and 2 after the peers
        assert {r["when"] for r in f["runs"]} == {"before peers", "after peers"}
        for r in f["runs"]:
            parts = r["slice"] + r["upload"] + r["draw"] + r["readback"]
            if s == "gpu":  # slicing and drawing overlap in one pass; total is the wall time
                assert r["total"] >= parts - 1e-9
            else:           # CPU slicing: the stages follow each other
                assert r["total"] == pytest.approx(parts, rel=1e-9, abs=1e-12)


def test_memory_peak_holds_at_least_the_stack(quick):
    results, _ = quick
    d = results["datasets"]["default"]
    ds = dataset_scene("default")
    stack = slicer.slice_mesh(ds.mesh, ds.view, d["slicing"]["regions"])
    mem = d["memory"]
    assert mem["frame_peak_bytes"] >= stack.nbytes
    assert mem["ratio"] == pytest.approx(mem["frame_peak_bytes"] / ds.mesh.nbytes)
    assert mem["mesh_nbytes"] == ds.mesh.nbytes


def test_quality_improves_with_planes(quick):
    results, _ = quick
    q = [r for r in results["datasets"]["default"]["quality"] if "skipped" not in r]
    assert [r["regions"] for r in q] == [16, 32, 64]
    err = [r["delta_e_mean"] for r in q]
    # more planes, closer to exact (foreground mean ΔE: 0.60 at 64 planes, 96x96, measured)
    assert err[0] > err[1] > err[2] and err[2] < 0.8
    assert all(r["delta_e_p95"] >= r["delta_e_mean"] for r in q)


def test_outputs_and_the_docs_section(quick, tmp_path, monkeypatch):
    results, out = quick
    saved = json.loads((out / "bench.json").read_text())
    assert saved["datasets"]["default"]["slicing"]["regions"] == 32
    assert {"versions", "loadavg_start", "gl", "gpu", "git"} <= set(saved["machine"])
    rows = list(csv.DictReader(io.StringIO(Path(out / "bench.csv").read_text())))
    assert tuple(rows[0]) == bench.CSV_COLUMNS
    slices = {(r["method"], r["backend"]): r for r in rows if r["stage"] == "slice"}
    runs = results["datasets"]["default"]["slicing"]["runs"]
    for (method, backend), r in slices.items():
        key = "gpu-plan" if method == "gpu-plan" else f"{method}/{backend}"
        assert float(r["median_s"]) == pytest.approx(runs[key]["median_s"])
    assert sorted(int(r["regions"]) for r in rows if r["stage"] == "quality") == [16, 32, 64]
    md = (out / "bench.md").read_text()
    for k in ("zregion/numpy", "zregion/jax", "yagel/numpy", "gpu-plan"):
        assert f"| {k} | {bench.fmt_s(runs[k]['median_s'])} |" in md
    # --update-docs puts bench.md between the bench markers, the rest untouched
    doc = tmp_path / "results.md"
    doc.write_text("# R\n\n## Performance\n\n<!-- bench:begin -->\nold\n<!-- bench:end -->\n\n"
                   "## Next\n")
    monkeypatch.setattr(bench, "RESULTS_MD", doc)
    bench.update_docs(out)
    section = read_section(doc, "bench")
    # bench.md, the figures it writes, and the provenance line last
    assert section.startswith(md.rstrip("\n") + "\n")
    assert all(f"](img/{name})" in section for name in bench.FIGURES)
    assert section.rstrip("\n").split("\n")[-1].startswith(STAMP)
    assert doc.read_text().startswith("# R\n\n## Performance\n\n<!-- bench:begin -->\n")
    assert doc.read_text().endswith("<!-- bench:end -->\n\n## Next\n")


def test_kernel_table_over_plane_counts(tmp_path):
    """``--kernel``: z-region, Yagel and the floor side by side; the ratios are the
    medians' ratios, the stacks' sizes the kernel's, skips say why."""
    kernel = bench.main(["--kernel", "--datasets", "default", "--kernel-counts",
                         "8,nyquist", "--repeat", "1", "--max-stack-gb", "0.03",
                         "--kernel-jax-up-to", "0", "--out", str(tmp_path)])
    d = kernel["default"]
    ds = dataset_scene("default")
    view = slicer.View.default(ds.mesh)
    assert d["nyquist"] == slicer.nyquist_count(ds.mesh, view)
    rows = d["rows"]
    assert [r["count"] for r in rows] == [8, "nyquist", "largest"]
    assert "skipped" in rows[1] and rows[2]["planes"] < d["nyquist"]
    for r in (rows[0], rows[2]):
        stack = slicer.slice_mesh(ds.mesh, view, r["planes"])
        assert (r["n_vertices"], r["n_triangles"]) == (stack.n_vertices, stack.n_triangles)
        assert r["stack_bytes"] == stack.nbytes <= 0.03e9 or r["count"] == 8
        t = r["times"]  # one round: the paired ratios are the ratios of that round
        assert r["yagel_over_zregion"] == pytest.approx(t["yagel"][0] / t["zregion"][0])
        assert r["zregion_over_floor"] == pytest.approx(r["zregion_s"] / r["floor_s"])
        assert r["zregion_cpu_s"] > 0 and r["yagel_over_zregion_cpu"] > 0
        assert len(r["times"]["zregion"]) == 1 and "jax" not in r["times"]
    pm = d["per_mesh"]
    assert pm["n_tets"] == ds.mesh.n_tets and pm["kernel_arrays_bytes"] > 0
    text = (tmp_path / "bench_kernel.md").read_text()
    assert "| 8 |" in text and "(Nyquist) | skipped" in text and "largest under" in text
    assert json.loads((tmp_path / "bench_kernel.json").read_text())["default"]["nyquist"] \
        == d["nyquist"]
