"""experiments.memory_probe --planes-sweep on a small generated mesh: every point in a
fresh interpreter, its outputs, and what its peaks must hold (not timed)."""

import csv
import json

import pytest

import slicer
from experiments import memory_probe
from experiments._util import STAMP, read_section

MESH = "default:4x8x4"   # the default mesh's generator at 768 tets
COUNTS = (8, 24)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("memory_planes")
    doc = tmp / "docs" / "results.md"
    doc.parent.mkdir()
    doc.write_text("# R\n\n<!-- memory-planes:begin -->\nold\n<!-- memory-planes:end -->\n")
    out = tmp / "out"
    code = memory_probe.main(["--planes-sweep", "--datasets", MESH, "--counts",
                              ",".join(map(str, COUNTS)), "--brute-up-to", "8", "--out",
                              str(out), "--update-docs", "--allow-loaded", "--doc", str(doc)])
    assert code == 0
    return json.loads((out / "memory_planes.json").read_text()), out, doc


def test_every_method_slices_the_same_stack_as_in_process(sweep):
    res, _, _ = sweep
    mesh, view, field = memory_probe.sweep_mesh(MESH)
    by = {(r["method"], r["planes"]): r for r in res["rows"]}
    assert set(by) == {(m, k) for m, *_ in memory_probe.SWEEP_METHODS for k in COUNTS} \
        - {("brute", 24)}
    assert res["skipped"] == [{"dataset": MESH, "method": "brute", "planes": 24,
                               "why": "brute force beyond 8 planes"}]
    for k in COUNTS:
        stack = slicer.slice_mesh(mesh, view, k, field=field)
        for m, *_ in memory_probe.SWEEP_METHODS:
            r = by.get((m, k))
            if r is None:
                continue
            assert (r["cut_pairs"], r["stack_bytes"], r["n_triangles"]) == \
                (stack.stats.cut_pairs, stack.nbytes, stack.n_triangles), (m, k)
            assert r["n_tets"] == mesh.n_tets and r["n_planes"] == k
    assert by[("brute", 8)]["examined_pairs"] == 8 * mesh.n_tets
    assert by[("zregion", 8)]["examined_pairs"] < 8 * mesh.n_tets
    assert by[("zregion-bricked", 8)]["bricks"] > 0
    assert by[("zregion", 8)]["bricks"] == 0


def test_peaks_hold_at_least_the_stack(sweep):
    res, _, _ = sweep
    for r in res["rows"]:
        assert r["traced_peak_bytes"] >= r["stack_bytes"] > 0
        assert r["traced_over_stack"] == pytest.approx(r["traced_peak_bytes"] / r["stack_bytes"])
        assert r["rss_peak_bytes"] >= 0 and r["peak_reset"] is True
        assert r["per_mesh_bytes"] > 0 and r["tracemalloc_own_bytes"] > 0
    by = {(r["method"], r["planes"]): r for r in res["rows"]}
    # more planes, a larger stack and a larger peak
    for m in ("zregion", "yagel"):
        assert by[(m, 24)]["stack_bytes"] > by[(m, 8)]["stack_bytes"]
        assert by[(m, 24)]["traced_peak_bytes"] > by[(m, 8)]["traced_peak_bytes"]
    ratios = memory_probe.yagel_ratios(res)[MESH]
    assert ratios[8][0] == pytest.approx(by[("yagel", 8)]["traced_peak_bytes"]
                                         / by[("zregion", 8)]["traced_peak_bytes"])


def test_outputs_and_the_docs_section(sweep):
    res, out, doc = sweep
    with open(out / "memory_planes.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == memory_probe.SWEEP_CSV_COLUMNS
        rows = list(reader)
    assert [(r["method"], int(r["planes"]), int(r["traced_peak_bytes"])) for r in rows] == \
        [(r["method"], r["planes"], r["traced_peak_bytes"]) for r in res["rows"]]
    md = (out / "memory_planes.md").read_text()
    assert md == memory_probe.sweep_markdown(res, res["command"]) + "\n"
    assert res["command"].startswith("python -m experiments.memory_probe --planes-sweep")
    for r in res["rows"]:
        assert f"{r['traced_peak_bytes'] / 1e6:.1f} / {r['rss_peak_bytes'] / 1e6:.1f}" in md
    from PIL import Image
    with Image.open(out / memory_probe.SWEEP_FIGURE) as im:
        assert im.size[0] > 400 and im.size[1] > 300
    section = read_section(doc, "memory-planes")
    assert section.startswith(md)
    last = section.rstrip("\n").split("\n")[-1]
    assert last.startswith(STAMP) and "(data/memory_planes.json)" in last
    assert (doc.parent / "img" / memory_probe.SWEEP_FIGURE).is_file()
    assert (doc.parent / "data" / "memory_planes.csv").is_file()
