"""The package's shape: no import cycle, third-party libraries only where their
layer is, modules of readable length, no import guards around our own modules.

The checks are :mod:`experiments.import_graph` (``python -m
experiments.import_graph`` prints the same findings); the rules are the
developers' guide's (``docs/design.md``). Known offenders are listed here, each
with an ``xfail(strict=True)`` test that passes once it is fixed; any *other*
offender fails the main test at once.
"""

from pathlib import Path

import pytest

from experiments import import_graph as ig

ROOT = Path(__file__).resolve().parents[1]
#: Longest module allowed in slicer/ and lod/ (the guide's "about 600 lines").
MAX_MODULE_LINES = 650

#: Cycles of the import graph not yet broken, as sets of modules.
KNOWN_CYCLES = []
#: Modules over MAX_MODULE_LINES not yet split.
KNOWN_LONG = set()
#: Files with an ``except ImportError`` (or broader) around an import of slicer,
#: lod or experiments, not yet removed.
KNOWN_GUARDED = set()


@pytest.fixture(scope="module")
def graph():
    return ig.graph(ROOT)


# ------------------------------------------------------------------ cycles
def test_the_graph_sees_every_kind_of_import(graph):
    """Module-level, function-level and relative imports are edges, and a package's
    ``__init__`` is its own node (else a cycle could hide)."""
    assert {"slicer", "slicer.render", "slicer.slicing", "lod", "lod.levels"} <= set(graph)
    assert "slicer.errors" in graph["slicer.render.gl"]               # from ..errors import
    assert "slicer.io.datasets" in graph["slicer.io"]                  # from . import datasets
    assert "slicer.frame" in graph["slicer.render"]                    # inside render()
    assert "slicer.errors" in graph["lod"]                             # absolute, cross-package
    assert "slicer.render.gl" in graph["slicer.render.protocol"]       # inside drawer()


def test_cycles_are_found_and_printed(tmp_path):
    g = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    assert ig.cycles(g) == [["a", "b", "c", "a"]]
    assert ig.cycles({"x": {"y"}, "y": set()}) == []
    # on disk: a relative module-level import one way, a function-level one back,
    # and a package __init__ importing its own submodule (not a cycle by itself)
    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    (tmp_path / "pkg" / "__init__.py").write_text("from .sub import b\n")
    (tmp_path / "pkg" / "a.py").write_text("from .sub import b\n")
    (tmp_path / "pkg" / "sub" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "sub" / "b.py").write_text("def f():\n    from ..a import x\n")
    g = ig.graph(tmp_path, packages=("pkg",))
    assert g["pkg"] == {"pkg.sub.b"} and g["pkg.sub"] == set()
    assert ig.cycles(g) == [["pkg.a", "pkg.sub.b", "pkg.a"]]


def test_no_import_cycle_in_slicer_or_lod(graph):
    """Every strongly connected component of the import graph is one module
    (known cycles excepted: see the xfail below)."""
    found = ig.cycles(graph)
    new = [c for c in found if set(c) not in KNOWN_CYCLES]
    assert not new, "import cycles:\n" + "\n".join(" -> ".join(c) for c in new)


# -------------------------------------------------------- third-party layers
def test_third_party_libraries_only_in_their_layer():
    """Only slicer/render/gl.py imports moderngl; only slicer/io/ and
    slicer/render/peers.py import pyvista or VTK (vtk, vtkmodules)."""
    bad = ig.third_party_violations(ROOT)
    assert not bad, "\n".join(f"{m}:{line} imports {t}" for m, line, t in bad)


def test_the_layer_check_can_fail(tmp_path):
    pkg = tmp_path / "slicer"
    (pkg / "render").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "render" / "__init__.py").write_text("")
    (pkg / "render" / "gl.py").write_text("import moderngl\n")
    (pkg / "mesh.py").write_text("def f():\n    import pyvista as pv\n    return pv\n")
    (pkg / "render" / "other.py").write_text("from vtkmodules.vtkCommonCore import vtkPoints\n")
    bad = ig.third_party_violations(tmp_path, packages=("slicer",))
    assert sorted(bad) == [("slicer.mesh", 2, "pyvista"),
                           ("slicer.render.other", 1, "vtkmodules.vtkCommonCore")]


# ------------------------------------------------------------- module length
def long_modules():
    out = {}
    for pkg in ig.PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            n = len(path.read_text().splitlines())
            if n > MAX_MODULE_LINES:
                out[str(path.relative_to(ROOT))] = n
    return out


def test_no_module_over_the_line_limit():
    new = {p: n for p, n in long_modules().items() if p not in KNOWN_LONG}
    assert not new, f"modules over {MAX_MODULE_LINES} lines: {new}"


# ------------------------------------------------------------------ exports
def test_every_exported_name_exists():
    """``__all__`` of every module of slicer and lod names what the module has
    (``from slicer import *`` works)."""
    import importlib
    missing = []
    for name in sorted(ig.module_files(ROOT)):
        if name.endswith("__main__"):
            continue
        mod = importlib.import_module(name)
        missing += [f"{name}.{n}" for n in getattr(mod, "__all__", ()) if not hasattr(mod, n)]
    assert not missing, f"names in __all__ that do not exist: {missing}"


# ------------------------------------------------------------- import guards
def test_guards_are_found(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text(
        "try:\n    import numpy\nexcept ImportError:\n    numpy = None\n"        # third-party: ok
        "def f():\n    try:\n        from . import sibling\n"                  # relative: own
        "    except (ValueError, ImportError):\n        pass\n"
        "try:\n    from slicer.io import datasets\nexcept Exception:\n    pass\n"
        "import pytest\nmetrics = pytest.importorskip('slicer.metrics')\n")
    found = ig.guarded_own_imports(["pkg"], own=("slicer", "pkg"), root=tmp_path)
    assert [(line, t) for _, line, t in found] == [(7, "pkg"), (11, "slicer.io"),
                                                   (15, "slicer.metrics")]


def test_no_import_guard_around_our_own_modules():
    """No ``except ImportError`` (nor a broader except, nor ``pytest.importorskip``)
    around an import of slicer, lod or experiments: a broken module must fail,
    not silently switch a feature off or make an assertion pass."""
    found = ig.guarded_own_imports(["slicer", "lod", "experiments", "tests"], root=ROOT)
    new = [f for f in found if f[0] not in KNOWN_GUARDED]
    assert not new, "\n".join(f"{p}:{line} {t}" for p, line, t in new)


def test_the_script_reports_what_the_tests_check(capsys, graph):
    code = ig.main([])
    out = capsys.readouterr().out
    found = ig.cycles(graph)
    guards = ig.guarded_own_imports(ig.OWN + ("tests",), root=ROOT)
    assert f"{len(graph)} modules" in out and f"{len(found)} cycle(s)" in out
    for c in found:
        assert "cycle: " + " -> ".join(c) in out
    assert f"{len(guards)} except-ImportError guard(s)" in out
    assert code == (1 if found or ig.third_party_violations(ROOT) or guards else 0)
