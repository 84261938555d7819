"""``slicer render --lod`` and ``--slicing gpu``."""

import json

import pytest

from slicer.cli import main


@pytest.fixture
def gl(gl_context):  # slicer.testing's shared context (skips with a reason without one)
    return gl_context


def _render(capsys, *extra):
    code = main(["render", "default", "--regions", "16", "--size", "64x64", "--repeat", "1",
                 "--json", *extra])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 else None), err


def test_lod_reduces_triangles_and_reports_its_time(capsys, gl):
    code, full, _ = _render(capsys)
    assert code == 0
    code, dec, _ = _render(capsys, "--lod", "0.5")
    assert code == 0
    assert dec["n_planes"] == full["n_planes"]
    assert 0.3 * full["n_triangles"] < dec["n_triangles"] < 0.7 * full["n_triangles"]
    assert dec["seconds"]["lod"] > 0
    code, named, _ = _render(capsys, "--lod", "high")
    assert code == 0 and named["n_triangles"] == dec["n_triangles"]  # high = 0.5


@pytest.mark.parametrize("bad", ["1.5", "-0.1", "bogus"])
def test_bad_lod_is_a_one_line_error(capsys, gl, bad):
    code, _, err = _render(capsys, "--lod", bad)
    assert code == 1 and err.startswith("slicer: error:") and err.count("\n") == 1


def test_gpu_slicing_gives_the_cpu_triangle_count(capsys, gl):
    code, cpu, _ = _render(capsys)
    code2, gpu, _ = _render(capsys, "--slicing", "gpu")
    assert code == code2 == 0
    assert gpu["n_triangles"] == cpu["n_triangles"] and gpu["n_planes"] == cpu["n_planes"]
    code, _, err = _render(capsys, "--slicing", "gpu", "--backend", "software")
    assert code == 1 and "OpenGL" in err
