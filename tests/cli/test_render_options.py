"""``slicer render --lod``, ``--slicing gpu``, ``--renderer`` and ``--backend``."""

import json

import pytest

from slicer.cli import main


def _render(capsys, *extra):
    code = main(["render", "default", "--regions", "16", "--size", "64x64", "--repeat", "1",
                 "--json", *extra])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 else None), err


def test_lod_reduces_triangles_and_reports_its_time(capsys, gl_context):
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
def test_bad_lod_is_a_one_line_error(capsys, gl_context, bad):
    code, _, err = _render(capsys, "--lod", bad)
    assert code == 1 and err.startswith("slicer: error:") and err.count("\n") == 1


def test_gpu_slicing_gives_the_cpu_triangle_count(capsys, gl_context):
    code, cpu, _ = _render(capsys)
    code2, gpu, _ = _render(capsys, "--slicing", "gpu")
    assert code == code2 == 0
    assert gpu["n_triangles"] == cpu["n_triangles"] and gpu["n_planes"] == cpu["n_planes"]
    code, _, err = _render(capsys, "--slicing", "gpu", "--renderer", "software")
    assert code == 1 and "OpenGL" in err


def test_backend_is_the_kernel_and_renderer_the_image_maker(capsys, gl_context, tmp_path):
    """``--backend jax`` slices as NumPy does (the same PNG); ``--backend gl|software``
    keeps its old meaning, ``--renderer``; a contradiction is a one-line error."""
    png = {}
    for name, extra in (("numpy", ()), ("jax", ("--backend", "jax")),
                        ("software", ("--renderer", "software")),
                        ("old-software", ("--backend", "software"))):
        png[name] = tmp_path / f"{name}.png"
        code, out, err = _render(capsys, *extra, "--out", str(png[name]))
        assert code == 0, err
    assert png["jax"].read_bytes() == png["numpy"].read_bytes()
    assert png["old-software"].read_bytes() == png["software"].read_bytes()
    assert png["software"].read_bytes() != png["numpy"].read_bytes()  # really the other one
    code, _, err = _render(capsys, "--backend", "gl", "--renderer", "software")
    assert code == 1 and "contradicts" in err and err.count("\n") == 1
