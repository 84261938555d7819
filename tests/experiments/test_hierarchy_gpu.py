"""``python -m experiments.hierarchy_gpu --quick``: every bricked GPU image equals the flat
one, the pairs of exact pairs are the flat plan's and brick ranges draw at least those."""

import json

import pytest


def test_quick_run_checks_bricked_gpu_images_against_flat(tmp_path, gl_renderer):
    try:
        gl_renderer((8, 8)).gpu_slicer()
    except Exception as exc:       # RenderError: no OpenGL 4.3 here
        pytest.skip(str(exc))
    from experiments import hierarchy_gpu
    assert hierarchy_gpu.main(["--quick", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "hierarchy_gpu_quick.json").read_text())
    assert [r["planes"] for r in res["rows"]] == [1, 16]
    for r in res["rows"]:
        assert r["equal"]
        assert r["exact_pairs"] == r["flat_pairs"] <= r["ranges_pairs"]
        assert 0 < r["examined_frac"] <= 1
    assert (tmp_path / "hierarchy_gpu_quick.csv").read_text().startswith("dataset,")
