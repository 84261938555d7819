"""The command line: JSON keys, figures, errors and exit codes."""

import json
import subprocess
import sys

import pytest

from slicer.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_info_default_json(capsys, default_mesh):
    code, out, _ = run(capsys, "info", "default", "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("n_points", "n_tets", "n_degenerate", "fields", "bounds", "e_min", "volume",
                "nyquist_regions"):
        assert key in d
    assert d["n_tets"] == default_mesh.n_tets and d["n_degenerate"] == 0
    assert d["fields"]["scalar"] == [0.0, 1.0]
    assert d["e_min"] == pytest.approx(default_mesh.e_min)
    assert d["volume"] == pytest.approx(default_mesh.volume)
    assert len(d["bounds"]) == 3 and all(len(b) == 2 for b in d["bounds"])


def test_slice_default_nyquist_json(capsys, default_mesh):
    code, out, _ = run(capsys, "slice", "default", "--nyquist", "--json", "--repeat", "1")
    assert code == 0
    d = json.loads(out)
    for key in ("n_planes", "spacing", "n_triangles", "n_vertices", "avg_slices_per_tet",
                "cut_planes_per_tet", "volume_estimate", "seconds", "missed_tets"):
        assert key in d
    code, out2, _ = run(capsys, "info", "default", "--json")
    assert d["n_planes"] == json.loads(out2)["nyquist_regions"]
    assert d["spacing"] < default_mesh.e_min
    assert d["volume_estimate"] == pytest.approx(default_mesh.volume, rel=1e-3)
    assert d["missed_tets"] == 0 and d["seconds"] > 0


def test_slice_methods_agree(capsys):
    res = {}
    for method in ("zregion", "brute"):
        code, out, _ = run(capsys, "slice", "default", "--regions", "20", "--azimuth", "30",
                           "--method", method, "--json", "--repeat", "1")
        assert code == 0
        res[method] = json.loads(out)
    for key in ("n_triangles", "n_vertices", "avg_slices_per_tet", "cut_planes_per_tet"):
        assert res["zregion"][key] == res["brute"][key]


def test_slice_writes_stack(capsys, tmp_path):
    out_path = tmp_path / "s.npz"
    code, out, _ = run(capsys, "slice", "default", "-n", "8", "--out", str(out_path),
                       "--json", "--repeat", "1")
    assert code == 0 and out_path.exists()
    from slicer import SliceStack
    assert SliceStack.load(out_path).n_planes == 8


@pytest.mark.parametrize("argv,needle", [
    (["info", "/no/such/file.vtu"], "no such file"),
    (["info", "default", "--field", "nope"], "'scalar', 'radius'"),
    (["slice", "default", "--regions", "0"], "--regions must be an integer in [1, "),
    (["slice", "default", "--spacing", "-1"], "positive"),
    (["slice", "default", "--repeat", "0"], "--repeat"),
])
def test_errors_are_one_line_with_exit_code_1(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    assert err.startswith("slicer: error:") and needle in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_help_and_usage_errors():
    r = subprocess.run([sys.executable, "-m", "slicer", "--help"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "slice" in r.stdout and "info" in r.stdout
    r = subprocess.run([sys.executable, "-m", "slicer", "slice"], capture_output=True,
                       text=True)
    assert r.returncode == 2
