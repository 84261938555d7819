"""The side-by-side study with pyvista runs end to end (``--quick``)."""

import json

import pytest

from experiments import vs_pyvista


@pytest.fixture(scope="module")
def quick(gl_available, tmp_path_factory):
    out = tmp_path_factory.mktemp("vs_pyvista")
    return vs_pyvista.main(["--quick", "--out", str(out)]), out


def test_quick_run_compares_pyvista_and_slicer_with_the_reference(quick):
    results, out = quick
    (scene,) = results["scenes"]
    rows = {r["renderer"].split(" (")[0]: r for r in scene["rows"]}
    assert rows["pyvista ugrid"]["status"] == "ok", rows["pyvista ugrid"]["status"]
    assert rows["pyvista ugrid"]["first_s"] > 0 and rows["pyvista ugrid"]["frame_s"] > 0
    nyq = rows[f"slicer {min(scene['nyquist'], vs_pyvista.MAX_REGIONS)}"]
    assert nyq["delta_e_mean"] < rows["slicer 32"]["delta_e_mean"]  # more planes, nearer exact
    # pyvista's image is of the same scene: near the reference, not an unrelated picture
    assert rows["pyvista ugrid"]["delta_e_mean"] < 5
    saved = json.loads((out / "vs_pyvista.json").read_text())
    assert saved["scenes"][0]["arguments"]["cmap"] == "viridis"
    md = (out / "vs_pyvista.md").read_text()
    assert "| pyvista ugrid |" in md and "| slicer 32 |" in md
    assert (out / "vs_pyvista_default.png").stat().st_size > 0


def test_both_renderers_get_the_same_arguments():
    import slicer
    mesh = slicer.load_mesh("default")
    a = vs_pyvista.arguments("spx", mesh, (64, 32))
    assert a["window_size"] == (64, 32)
    assert a["opacity_unit_distance"] == pytest.approx(0.01 * mesh.diagonal)
    assert set(a) <= set(slicer.pipeline.conventions.PYVISTA_ARGS)
