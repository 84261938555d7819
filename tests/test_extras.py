"""Optional features: a missing extra is one line naming it, and the core needs none.

A missing package is simulated with ``sys.modules[name] = None`` (then
``import name`` raises ``ModuleNotFoundError``, as when it is not installed).
"""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from slicer.cli import main
from slicer.errors import MissingExtraError, SlicerError
from slicer.extras import EXTRAS, require, require_extra

ROOT = Path(__file__).resolve().parents[1]
LINE = re.compile(r"^slicer: error: (.+) needs the '(\w+)' extra \((\S+) is not installed\): "
                  r"pip install 'slicer\[(\w+)\]'$")


def hide(monkeypatch, *modules):
    """Make ``modules`` and their submodules unimportable for this test."""
    for name in list(sys.modules):
        if any(name == m or name.startswith(m + ".") for m in modules):
            monkeypatch.delitem(sys.modules, name)
    for m in modules:
        monkeypatch.setitem(sys.modules, m, None)


def one_error_line(capsys, argv, extra):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 1, err
    assert len(err.splitlines()) == 1, err
    m = LINE.match(err)
    assert m, err
    assert m.group(2) == m.group(4) == extra
    return m


def test_require_imports_or_names_the_extra(monkeypatch):
    assert require("numpy.linalg", "formats", "x") is np.linalg
    hide(monkeypatch, "meshio")
    with pytest.raises(MissingExtraError) as info:
        require("meshio", "formats", "reading .msh files")
    assert str(info.value) == ("reading .msh files needs the 'formats' extra (meshio is not "
                               "installed): pip install 'slicer[formats]'")
    assert isinstance(info.value, SlicerError) and isinstance(info.value, ImportError)
    assert info.value.name == "meshio"
    with pytest.raises(ValueError, match="unknown extra 'nope'"):
        require("numpy", "nope", "x")


def test_require_extra_checks_every_module(monkeypatch):
    require_extra("viewer", "the viewer")
    hide(monkeypatch, "trame_rca")
    with pytest.raises(MissingExtraError, match=r"'viewer' extra \(trame_rca is not"):
        require_extra("viewer", "the viewer")


def test_the_extras_are_pyprojects():
    """EXTRAS lists, per extra, the modules of exactly the distributions
    pyproject.toml's extra names (``trame-vuetify`` -> ``trame_vuetify``,
    ``dask[distributed]`` -> dask and distributed); ``all`` is every one."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    for extra, modules in EXTRAS.items():
        found = []
        for req in extras[extra]:
            name = re.match(r"[A-Za-z0-9_.-]+", req).group(0).replace("-", "_").lower()
            found.append(name)
            found += re.findall(r"\[(\w+)\]", req)
        assert sorted(found) == sorted(modules), extra
    assert extras["all"] == [f"slicer[{','.join(EXTRAS)}]"]
    core = " ".join(project["dependencies"])
    for modules in EXTRAS.values():
        for m in modules:
            assert not re.search(rf"\b{m.replace('_', '-')}\b", core), f"{m} is in the core"


def test_the_viewer_without_its_extra(monkeypatch, capsys):
    hide(monkeypatch, "trame")
    m = one_error_line(capsys, ["view", "default", "--port", "0"], "viewer")
    assert m.group(1) == "the viewer" and m.group(3) == "trame"
    import slicer
    with pytest.raises(MissingExtraError, match="'viewer' extra"):
        slicer.show("default")


def test_a_sweep_on_dask_without_its_extra(monkeypatch, capsys, tmp_path):
    hide(monkeypatch, "distributed")
    m = one_error_line(capsys, ["sweep", "default", "--vary", "view.azimuth=0,30",
                                "--out", str(tmp_path / "out"), "--workers", "1",
                                "--no-progress"], "dask")
    assert m.group(1) == "running on Dask" and m.group(3) == "distributed"


@pytest.mark.parametrize("name, hidden", [("movie.mp4", "imageio_ffmpeg"),
                                          ("movie.gif", "imageio")])
def test_a_movie_without_its_extra(monkeypatch, tmp_path, name, hidden):
    from slicer.renderers.movie import MovieWriter
    hide(monkeypatch, hidden)
    out = tmp_path / name
    with pytest.raises(MissingExtraError, match=rf"'animation' extra \({hidden} is not"):
        with MovieWriter(out, fps=10) as w:
            w.add(np.zeros((4, 4, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []  # no movie, no temporary file


def test_a_gmsh_file_without_its_extra(monkeypatch, capsys, tmp_path):
    path = tmp_path / "cube.msh"
    path.write_text("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n")
    hide(monkeypatch, "meshio")
    m = one_error_line(capsys, ["info", str(path)], "formats")
    assert m.group(3) == "meshio"


def test_the_core_needs_no_extra():
    """With every extra's modules unimportable, ``import slicer, lod`` works and
    a frame renders (in a fresh interpreter: nothing imported them before)."""
    hidden = [m for ms in EXTRAS.values() for m in ms] + ["trame_client", "trame_server"]
    code = (f"import sys\nfor m in {hidden!r}: sys.modules[m] = None\n"
            "import slicer, lod\n"
            "r = slicer.render('default', regions=8, size=(32, 32), renderer='software')\n"
            "print(r.n_planes)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["8"]
