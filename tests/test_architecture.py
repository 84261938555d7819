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

#: The longest function allowed in slicer/ and lod/, and how many may pass
#: LONG_FUNCTION_LINES (kernels included: split them into named steps).
MAX_FUNCTION_LINES = 150
LONG_FUNCTION_LINES = 100
MAX_LONG_FUNCTIONS = 3
#: Functions over MAX_FUNCTION_LINES not yet split, with their length today (a
#: listed one may shrink, not grow; once under the cap it must leave the list).
KNOWN_OVER_MAX: dict = {}
#: Every function over LONG_FUNCTION_LINES today: while there are more than
#: MAX_LONG_FUNCTIONS, no other function may pass LONG_FUNCTION_LINES.
KNOWN_LONG_FUNCTIONS: set = set(KNOWN_OVER_MAX)
#: Library modules importing the CLI, as (importer, imported); to be removed.
KNOWN_CLI_IMPORTS: set = set()
#: Private modules used from another package, as (importer, imported); to be removed.
KNOWN_PRIVATE_IMPORTS: set = set()


@pytest.fixture(scope="module")
def graph():
    return ig.graph(ROOT)


# ------------------------------------------------------------------ cycles
def test_the_graph_sees_every_kind_of_import(graph):
    """Module-level, function-level and relative imports are edges, and a package's
    ``__init__`` is its own node (else a cycle could hide)."""
    assert {"slicer", "slicer.renderers", "slicer.slicing", "lod", "lod.levels",
            "slicer.diff", "slicer.diff.composite"} <= set(graph)
    assert "slicer.errors" in graph["slicer.renderers.gl"]               # from ..errors import
    assert "slicer.io.datasets" in graph["slicer.io"]                  # from . import datasets
    assert "slicer.pipeline.frame" in graph["slicer.pipeline.front"]      # inside render()
    assert "slicer.errors" in graph["lod"]                             # absolute, cross-package
    assert "slicer.renderers.gl" in graph["slicer.renderers.protocol"]       # inside drawer()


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


# ------------------------------------------------------------------ layers
def test_every_module_has_a_layer():
    assert not ig.unlayered(ROOT), f"modules in no layer of LAYERS: {ig.unlayered(ROOT)}"


def test_no_import_from_a_lower_layer_to_a_higher_one():
    """The data flow of docs/design.md: foundation -> model -> colour -> io ->
    placement -> slicing -> refinement -> rendering -> orchestration -> interfaces;
    a module imports from its own layer and those below only."""
    bad = ig.layer_violations(ROOT)
    assert not bad, "\n".join(
        f"{m}:{line} imports {t} ({ig.LAYERS[ig.layer_of(m)][0]} -> "
        f"{ig.LAYERS[ig.layer_of(t)][0]})" for m, line, t in bad)


def test_every_allowed_upward_import_still_exists(graph):
    """An allowance that no import needs any more is removed (the list only shrinks)."""
    stale = [pair for pair in ig.ALLOWED_UPWARD if pair[1] not in graph.get(pair[0], ())]
    assert not stale, f"remove from ALLOWED_UPWARD: {stale}"
    for (a, b), why in ig.ALLOWED_UPWARD.items():
        assert ig.layer_of(b) > ig.layer_of(a) and len(why) > 20


def test_the_upward_import_check_can_fail(tmp_path):
    """A lower module importing a higher one is found, at module level or in a
    function; an import under ``if TYPE_CHECKING:`` is no edge; a module no layer
    lists is reported; the bare root entry is only the package's ``__init__``."""
    pkg = tmp_path / "slicer"
    (pkg / "low").mkdir(parents=True)
    (pkg / "high").mkdir()
    for f in ("__init__.py", "low/__init__.py", "high/__init__.py", "high/top.py",
              "high/other.py"):
        (pkg / f).write_text("")
    (pkg / "low" / "a.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..high import other\n"
        "def f():\n    from ..high.top import x\n")
    (pkg / "low" / "b.py").write_text("from ..high import top\nfrom . import a\n")
    (pkg / "stray.py").write_text("from .low import a\n")
    layers = (("low", ("slicer.low",), ""), ("high", ("slicer.high",), ""),
              ("front", ("slicer",), ""))
    found = ig.layer_violations(tmp_path, packages=("slicer",), layers=layers, allowed={})
    assert found == [("slicer.low.a", 5, "slicer.high.top"), ("slicer.low.b", 1, "slicer.high.top")]
    allowed = {("slicer.low.b", "slicer.high.top"): "a reason"}
    assert ig.layer_violations(tmp_path, packages=("slicer",), layers=layers,
                               allowed=allowed) == [("slicer.low.a", 5, "slicer.high.top")]
    assert ig.unlayered(tmp_path, packages=("slicer",), layers=layers) == ["slicer.stray"]
    g = ig.graph(tmp_path, packages=("slicer",))
    assert g["slicer.low.a"] == {"slicer.high.top"}      # not slicer.high.other


# -------------------------------------------------------- third-party layers
def test_third_party_libraries_only_in_their_layer():
    """Only slicer/renderers/gl.py imports moderngl; only slicer/io/ and
    slicer/renderers/peers.py import pyvista or VTK (vtk, vtkmodules)."""
    bad = ig.third_party_violations(ROOT)
    assert not bad, "\n".join(f"{m}:{line} imports {t}" for m, line, t in bad)


def test_the_layer_check_can_fail(tmp_path):
    pkg = tmp_path / "slicer"
    (pkg / "renderers").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "renderers" / "__init__.py").write_text("")
    (pkg / "renderers" / "gl.py").write_text("import moderngl\n")
    (pkg / "mesh.py").write_text("def f():\n    import pyvista as pv\n    return pv\n")
    (pkg / "renderers" / "other.py").write_text("from vtkmodules.vtkCommonCore import vtkPoints\n")
    bad = ig.third_party_violations(tmp_path, packages=("slicer",))
    assert sorted(bad) == [("slicer.mesh", 2, "pyvista"),
                           ("slicer.renderers.other", 1, "vtkmodules.vtkCommonCore")]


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
        "import pytest\nmetrics = pytest.importorskip('slicer.colour.metrics')\n")
    found = ig.guarded_own_imports(["pkg"], own=("slicer", "pkg"), root=tmp_path)
    assert [(line, t) for _, line, t in found] == [(7, "pkg"), (11, "slicer.io"),
                                                   (15, "slicer.colour.metrics")]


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


# -------------------------------------------------------- the CLI on top
def test_no_library_module_imports_the_cli():
    """slicer/cli/ only parses and prints: nothing outside it imports it (but
    ``slicer/__main__.py``). Known offenders are listed; the list only shrinks."""
    found = {(m, t) for m, _, t in ig.cli_imports(ROOT)}
    new = found - KNOWN_CLI_IMPORTS
    assert not new, "library modules importing the CLI: " + ", ".join(
        f"{m} -> {t}" for m, t in sorted(new))
    gone = KNOWN_CLI_IMPORTS - found
    assert not gone, f"fixed, remove from KNOWN_CLI_IMPORTS: {sorted(gone)}"


def test_the_cli_check_can_fail(tmp_path):
    pkg = tmp_path / "slicer"
    (pkg / "cli").mkdir(parents=True)
    for f in ("__init__.py", "cli/__init__.py", "cli/render.py"):
        (pkg / f).write_text("")
    (pkg / "__main__.py").write_text("from .cli import main\n")
    (pkg / "cli" / "view.py").write_text("from .render import x\n")
    (pkg / "viewer.py").write_text("def f():\n    from .cli.render import x, y\n")
    assert ig.cli_imports(tmp_path, packages=("slicer",)) == [
        ("slicer.viewer", 2, "slicer.cli.render")]


# ------------------------------------------------------ private modules
def test_no_private_module_used_across_packages():
    """A module ``_x`` of package ``p`` is imported by ``p``'s modules only.
    Known offenders are listed; the list only shrinks."""
    found = {(m, t) for m, _, t in ig.private_imports(ROOT)}
    new = found - KNOWN_PRIVATE_IMPORTS
    assert not new, "private modules used from another package: " + ", ".join(
        f"{m} -> {t}" for m, t in sorted(new))
    gone = KNOWN_PRIVATE_IMPORTS - found
    assert not gone, f"fixed, remove from KNOWN_PRIVATE_IMPORTS: {sorted(gone)}"


def test_the_private_module_check_can_fail(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "a" / "deep").mkdir(parents=True)
    for f in ("__init__.py", "a/__init__.py", "a/_p.py", "a/deep/__init__.py",
              "__main__.py"):
        (pkg / f).write_text("")
    (pkg / "a" / "deep" / "m.py").write_text("from .._p import x\n")   # inside pkg.a: ok
    (pkg / "a" / "m.py").write_text("from . import _p\nfrom ..__main__ import y\n")  # ok
    (pkg / "b.py").write_text("import pkg.a._p\ndef f():\n    from .a._p import z\n")
    assert ig.private_imports(tmp_path, packages=("pkg",)) == [
        ("pkg.b", 1, "pkg.a._p"), ("pkg.b", 3, "pkg.a._p")]


# ------------------------------------------------------- function length
def test_function_lengths_are_counted(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text(
        "def f():\n    def g():\n        pass\n    return g\n"
        "class C:\n    @property\n    def h(self):\n        'doc'\n\n        return 1\n")
    assert ig.function_lengths(tmp_path, packages=("pkg",)) == {
        "pkg.f": 4, "pkg.f.g": 2, "pkg.C.h": 3}     # h's docstring is left out


def test_no_function_over_the_line_limit():
    """No function of slicer/ or lod/ over MAX_FUNCTION_LINES (``def`` to its last
    line), known offenders excepted; the list only shrinks."""
    over = {f: n for f, n in ig.function_lengths(ROOT).items() if n > MAX_FUNCTION_LINES}
    bad = {f: n for f, n in over.items() if n > KNOWN_OVER_MAX.get(f, MAX_FUNCTION_LINES)}
    assert not bad, f"functions over {MAX_FUNCTION_LINES} lines (split them): {bad}"
    gone = set(KNOWN_OVER_MAX) - set(over)
    assert not gone, f"now under {MAX_FUNCTION_LINES} lines, remove from KNOWN_OVER_MAX: {gone}"


def test_at_most_three_long_functions():
    """At most MAX_LONG_FUNCTIONS functions over LONG_FUNCTION_LINES; while more
    are, they are the listed ones."""
    long = {f for f, n in ig.function_lengths(ROOT).items() if n > LONG_FUNCTION_LINES}
    if len(long) > MAX_LONG_FUNCTIONS:
        new = long - KNOWN_LONG_FUNCTIONS
        assert not new, (f"{len(long)} functions over {LONG_FUNCTION_LINES} lines (at most "
                         f"{MAX_LONG_FUNCTIONS}); new: {sorted(new)}")
    gone = KNOWN_LONG_FUNCTIONS - long
    assert not gone, (f"now under {LONG_FUNCTION_LINES} lines, remove from "
                      f"KNOWN_LONG_FUNCTIONS: {sorted(gone)}")


def test_design_md_shows_the_layers_the_check_uses():
    """docs/design.md's "Layers" table lists :data:`LAYERS` in order, with the same
    modules (foundation's by their short names; the entry point ``__main__`` left out)."""
    import re
    text = (ROOT / "docs" / "design.md").read_text()
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in section.splitlines() if re.match(r"\| \d+ ", r)]
    assert len(rows) == len(ig.LAYERS)
    for row, (name, modules, _) in zip(rows, ig.LAYERS):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[0].split()[1] == name, row
        shown = {m if m.split(".")[0] in ig.PACKAGES else f"slicer.{m}"
                 for m in re.findall(r"`([\w.]+)`", cells[1])}
        assert shown == set(modules) - {"slicer.__main__"}, row
