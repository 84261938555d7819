"""The import graph of ``slicer`` and ``lod``: cycles and layering violations.

``python -m experiments.import_graph`` parses every module with :mod:`ast`
(nothing is imported), collects the imports between the packages' modules,
module-level **and** inside functions, relative ones resolved, and prints

* the layers (:data:`LAYERS`, bottom to top) and every import from a lower
  layer to a higher one (:func:`layer_violations`; the few allowed ones are
  :data:`ALLOWED_UPWARD`, each with its reason),
* the graph's cycles (one per strongly connected component), and
* the third-party layering violations: third-party imports a module's place forbids
  (:data:`THIRD_PARTY_RULES`: only ``slicer/renderers/gl.py`` imports moderngl,
  only ``slicer/io/``, ``slicer/renderers/peers.py`` and the ParaView colormap
  reader ``slicer/colour/paraview.py`` import pyvista or VTK)
  and ``except ImportError`` guards around an import of the project's own
  modules (a broken import then silently disables a feature);

and, reported for ``tests/test_architecture.py`` to hold to its lists of known
offenders: imports of the CLI from the library (:func:`cli_imports`), of a
private module ``_x`` from another package (:func:`private_imports`), and the
functions over 100 lines (:func:`function_lengths`).

It exits 1 when it found any. ``tests/test_architecture.py`` calls the same
functions. The rules are the developers' guide's (``docs/design.md``).

Nodes are modules by dotted name; a package's ``__init__.py`` is the node of
the package's own name. ``from a.b import c`` is an edge to ``a.b.c`` when that
is a module, else to ``a.b``; ``import a.b.c`` is an edge to ``a.b.c``. The
packages a module sits in are not edges (Python runs their ``__init__`` first,
but every submodule would then "import" its parents). Imports under ``if
TYPE_CHECKING:`` are annotations, not edges.
"""

from __future__ import annotations

import argparse
import ast
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The packages whose graph must be acyclic.
PACKAGES = ("slicer", "lod")
#: The project's own top-level packages (an ``except ImportError`` around one of
#: these hides a broken module).
OWN = ("slicer", "lod", "experiments")
#: Third-party top-level module -> the modules (by dotted prefix) allowed to import it.
THIRD_PARTY_RULES = {
    "moderngl": ("slicer.renderers.gl",),
    "pyvista": ("slicer.io", "slicer.renderers.peers"),
    "vtk": ("slicer.io", "slicer.renderers.peers", "slicer.colour.paraview"),
    "vtkmodules": ("slicer.io", "slicer.renderers.peers", "slicer.colour.paraview"),
}

#: The layers, bottom to top: ``(name, modules, what)``. A module belongs to the
#: layer of its longest listed prefix (a listed name is the module and the
#: modules under it; the bare ``slicer`` is only the package's ``__init__``).
#: A module may import from its own layer (without a cycle) and those below.
LAYERS = (
    ("foundation", ("slicer.constants", "slicer.errors", "slicer.types", "slicer.validate",
                    "slicer.memory", "slicer.files", "slicer.progress", "slicer.timing",
                    "slicer.extras", "slicer.images"),
     "constants, errors, value checks, memory estimates, files, progress, images"),
    ("model", ("slicer.model",), "the mesh, the view, bricks, the edge table, the slice stack"),
    ("colour", ("slicer.colour",),
     "transfer functions, colour spaces, image metrics, ParaView colormaps"),
    ("io", ("slicer.io", "slicer.store"), "meshes and series from files; the bricked store"),
    ("placement", ("slicer.planes",), "z-regions, Nyquist, relaxed and adaptive spacing"),
    ("slicing", ("slicer.slicing",), "planes through tetrahedra: one 2D mesh per plane"),
    ("refinement", ("slicer.planes.progressive", "slicer.planes.quality", "lod"),
     "progressive refinement, quality targets, decimated slices"),
    ("rendering", ("slicer.renderers",), "compositing slices into images"),
    ("orchestration", ("slicer.pipeline", "slicer.distributed", "slicer.sweep", "slicer.diff"),
     "the Frame and its resolver, scenes, the front door, Dask, differentiable frames"),
    ("interfaces", ("slicer", "slicer.__main__", "slicer.datasets", "slicer.testing",
                    "slicer.cli", "slicer.viewer"),
     "the package, the CLI, the viewer, test helpers"),
)
#: Imports from a lower layer to a higher one that are allowed, with the reason.
ALLOWED_UPWARD = {
    ("slicer.model.mesh", "slicer.io.interop"):
        "TetMesh.from_pyvista / to_pyvista (pyvista's familiar methods) hand over to "
        "the I/O edge at call time",
    ("slicer.model.stack", "slicer.io.interop"):
        "SliceStack.to_pyvista hands over to the I/O edge at call time",
}


@dataclass(frozen=True)
class Import:
    """One import statement's target, where it is, and how it is written."""

    module: str          # importing module (dotted)
    target: str          # imported module (dotted, resolved; may be third-party)
    line: int
    guarded: bool        # inside a ``try`` whose handlers catch ImportError
    typing_only: bool = False  # under ``if TYPE_CHECKING:`` (an annotation, no edge)


def module_files(root=ROOT, packages=PACKAGES) -> dict:
    """``{dotted name: path}`` of every module of ``packages`` under ``root``."""
    out = {}
    for pkg in packages:
        for path in sorted((Path(root) / pkg).rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _catches_import_error(handler) -> bool:
    names = []
    t = handler.type
    if t is None:
        return True  # a bare except
    for node in (t.elts if isinstance(t, ast.Tuple) else [t]):
        if isinstance(node, ast.Name):
            names.append(node.id)
        elif isinstance(node, ast.Attribute):
            names.append(node.attr)
    return bool({"ImportError", "ModuleNotFoundError", "Exception", "BaseException"}
                & set(names))


def _targets(node, module, is_package, known):
    """Dotted targets of an ``Import`` / ``ImportFrom`` node."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.module == "__future__":
        return []
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        prefix = ".".join(base + ([node.module] if node.module else []))
    else:
        prefix = node.module
    out = []
    for alias in node.names:
        sub = f"{prefix}.{alias.name}"
        out.append(sub if sub in known else prefix)
    return out


def _parse(path):
    st = Path(path).stat()
    return _parse_cached(str(path), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=None)
def _parse_cached(path, _mtime_ns, _size):
    return ast.parse(Path(path).read_text(), filename=path)


def imports_of(path, module, known, is_package=False) -> list:
    """Every import in the file ``path`` of ``module`` (a list of :class:`Import`)."""
    tree = _parse(path)
    found = []

    def visit(node, guarded, typing=False):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            for target in _targets(node, module, is_package, known):
                found.append(Import(module, target, node.lineno, guarded, typing))
            return
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.body:
                visit(child, guarded, True)
            for child in node.orelse:
                visit(child, guarded, typing)
            return
        if isinstance(node, ast.Try):
            guard = guarded or any(_catches_import_error(h) for h in node.handlers)
            for child in node.body:
                visit(child, guard, typing)
            for part in (node.handlers, node.orelse, node.finalbody):
                for child in part:
                    visit(child, guarded, typing)
            return
        for child in ast.iter_child_nodes(node):
            visit(child, guarded, typing)

    visit(tree, False)
    return found


def _is_type_checking(test) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def all_imports(root=ROOT, packages=PACKAGES) -> list:
    """The :class:`Import` list of every module of ``packages``."""
    files = module_files(root, packages)
    known = set(files)
    out = []
    for name, path in files.items():
        out += imports_of(path, name, known, is_package=path.name == "__init__.py")
    return out


def graph(root=ROOT, packages=PACKAGES) -> dict:
    """``{module: set of modules it imports}`` within ``packages`` (self-imports dropped)."""
    files = module_files(root, packages)
    g = {name: set() for name in files}
    for imp in all_imports(root, packages):
        if imp.target in files and imp.target != imp.module and not imp.typing_only:
            g[imp.module].add(imp.target)
    return g


def layer_of(module, layers=LAYERS) -> int | None:
    """Index in ``layers`` of ``module``'s layer (its longest listed prefix), or None."""
    best, depth = None, -1
    for i, (_, names, _) in enumerate(layers):
        for n in names:
            whole = module == n
            under = module.startswith(n + ".") and n not in PACKAGES[:1]
            if (whole or under) and len(n) > depth:
                best, depth = i, len(n)
    return best


def unlayered(root=ROOT, packages=PACKAGES, layers=LAYERS) -> list:
    """Modules of ``packages`` that no layer lists."""
    return sorted(m for m in module_files(root, packages) if layer_of(m, layers) is None)


def layer_violations(root=ROOT, packages=PACKAGES, layers=LAYERS, allowed=None) -> list:
    """``(module, line, imported)`` for each import (module-level or in a function,
    annotations left out) from a lower layer to a higher one, but :data:`ALLOWED_UPWARD`."""
    allowed = ALLOWED_UPWARD if allowed is None else allowed
    known = set(module_files(root, packages))
    out = set()
    for i in all_imports(root, packages):
        if i.typing_only or i.target not in known or (i.module, i.target) in allowed:
            continue
        a, b = layer_of(i.module, layers), layer_of(i.target, layers)
        if a is not None and b is not None and b > a:
            out.add((i.module, i.line, i.target))
    return sorted(out)


def cycles(g) -> list:
    """One cycle ``[a, b, ..., a]`` per strongly connected component of ``g`` with
    more than one module (Tarjan's algorithm, then a shortest cycle through the
    component's first module)."""
    index, low, on, stack, comps = {}, {}, set(), [], []

    def strong(v):
        # iterative Tarjan: (node, iterator over its successors)
        work = [(v, iter(sorted(g[v])))]
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        while work:
            node, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(g[w]))))
                    break
                if w in on:
                    low[node] = min(low[node], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == node:
                            break
                    if len(comp) > 1:
                        comps.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            strong(v)
    return [_cycle_through(g, comp[0], set(comp)) for comp in sorted(comps)]


def _cycle_through(g, start, members):
    """A shortest cycle ``[start, ..., start]`` of ``g`` inside ``members`` (BFS)."""
    prev, queue = {start: None}, [start]
    while queue:
        nxt = []
        for u in queue:
            for w in sorted(g[u] & members):
                if w == start:
                    path = [u]
                    while prev[path[-1]] is not None:
                        path.append(prev[path[-1]])
                    return path[::-1] + [start]
                if w not in prev:
                    prev[w] = u
                    nxt.append(w)
        queue = nxt
    raise AssertionError(f"{start} is on no cycle of its component")  # pragma: no cover


def third_party_violations(root=ROOT, packages=PACKAGES, rules=None) -> list:
    """``(module, line, imported)`` for each import :data:`THIRD_PARTY_RULES` forbids."""
    rules = THIRD_PARTY_RULES if rules is None else rules
    out = []
    for imp in all_imports(root, packages):
        top = imp.target.split(".")[0]
        allowed = rules.get(top)
        if allowed is None:
            continue
        if not any(imp.module == a or imp.module.startswith(a + ".") for a in allowed):
            out.append((imp.module, imp.line, imp.target))
    return out


def guarded_own_imports(paths, own=OWN, root=ROOT) -> list:
    """``(file, line, imported)`` for each import of the project's own packages inside
    a ``try`` that catches ImportError, in every ``.py`` file under ``paths`` (relative
    imports count as own). Also ``pytest.importorskip`` of an own module (the same
    guard, written for tests)."""
    out = []
    for base in paths:
        base = Path(root) / base
        for path in sorted(base.rglob("*.py") if base.is_dir() else [base]):
            rel = path.relative_to(root)
            parts = list(rel.with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            module = ".".join(parts[:-1] if is_package else parts)
            for imp in imports_of(path, module, set(), is_package=is_package):
                if imp.guarded and imp.target.split(".")[0] in own:
                    out.append((str(rel), imp.line, imp.target))
            for node in ast.walk(_parse(path)):
                if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                        and node.func.attr == "importorskip" and node.args
                        and isinstance(node.args[0], ast.Constant)
                        and str(node.args[0].value).split(".")[0] in own):
                    out.append((str(rel), node.lineno, node.args[0].value))
    return out


def cli_imports(root=ROOT, packages=PACKAGES, cli="slicer.cli") -> list:
    """``(module, line, imported)`` for each import of the CLI package ``cli`` from a
    library module outside it (the CLI parses and prints; the library never needs
    it). ``slicer/__main__.py``, the CLI's entry point, is not a library module."""
    inside = (lambda m: m == cli or m.startswith(cli + "."))
    return sorted({(i.module, i.line, i.target) for i in all_imports(root, packages)
                   if inside(i.target) and not inside(i.module)
                   and not i.module.endswith(".__main__")})


def private_imports(root=ROOT, packages=PACKAGES) -> list:
    """``(module, line, imported)`` for each import of a private module (a name
    ``_x``, not ``__x__``) from outside the package it is private to: ``a.b._c``
    may be imported by ``a.b`` and the modules under it only."""
    known = set(module_files(root, packages))
    out = set()
    for i in all_imports(root, packages):
        if i.target not in known:
            continue
        parts = i.target.split(".")
        for k, part in enumerate(parts):
            if part.startswith("_") and not part.startswith("__"):
                owner = ".".join(parts[:k])
                if not (i.module == owner or i.module.startswith(owner + ".")):
                    out.add((i.module, i.line, i.target))
                break
    return sorted(out)


def _docstring_lines(fn) -> int:
    body = fn.body
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None),
                                                                ast.Constant) \
            and isinstance(body[0].value.value, str):
        return body[0].end_lineno - body[0].lineno + 1
    return 0


def function_lengths(root=ROOT, packages=PACKAGES) -> dict:
    """``{qualified name: lines}`` of every function and method of ``packages``
    (``module.Class.method``, nested ones ``module.outer.inner``), counted from
    the ``def`` line to the last line of the body, the docstring left out
    (documentation is not code to split)."""
    out = {}
    for name, path in module_files(root, packages).items():
        def visit(node, prefix):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    q = f"{prefix}.{child.name}"
                    if not isinstance(child, ast.ClassDef):
                        out[q] = child.end_lineno - child.lineno + 1 - _docstring_lines(child)
                    visit(child, q)
                else:
                    visit(child, prefix)
        visit(_parse(path), name)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.import_graph",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--edges", action="store_true", help="print every edge of the graph too")
    args = p.parse_args(argv)
    g = graph()
    if args.edges:
        for m in sorted(g):
            print(f"{m} -> {', '.join(sorted(g[m])) or '-'}")
    print("layers, bottom to top:")
    for i, (name, names, what) in enumerate(LAYERS):
        print(f"  {i} {name:<13} {what}: {', '.join(names)}")
    loose = unlayered()
    upward = layer_violations()
    print(f"{len(loose)} module(s) in no layer; {len(upward)} import(s) from a lower layer "
          f"to a higher one ({len(ALLOWED_UPWARD)} allowed, with reasons, not counted)")
    for m in loose:
        print(f"  no layer: {m}")
    for module, line, target in upward:
        print(f"  {module}:{line} imports {target} "
              f"({LAYERS[layer_of(module)][0]} -> {LAYERS[layer_of(target)][0]})")
    found = cycles(g)
    print(f"{len(g)} modules, {sum(map(len, g.values()))} imports between them "
          f"({', '.join(PACKAGES)}); {len(found)} cycle(s)")
    for c in found:
        print("  cycle: " + " -> ".join(c))
    bad = third_party_violations()
    print(f"{len(bad)} third-party layering violation(s)")
    for module, line, target in bad:
        print(f"  {module}:{line} imports {target}")
    guards = guarded_own_imports(OWN + ("tests",))
    print(f"{len(guards)} except-ImportError guard(s) around the project's own modules")
    for path, line, target in guards:
        print(f"  {path}:{line} {target}")
    calls = cli_imports()
    print(f"{len(calls)} import(s) of the CLI from the library")
    for module, line, target in calls:
        print(f"  {module}:{line} imports {target}")
    private = private_imports()
    print(f"{len(private)} import(s) of a private module from another package")
    for module, line, target in private:
        print(f"  {module}:{line} imports {target}")
    long = {f: n for f, n in function_lengths().items() if n > 100}
    print(f"{len(long)} function(s) over 100 lines")
    for f, n in sorted(long.items(), key=lambda kv: -kv[1]):
        print(f"  {f}: {n} lines")
    return 1 if found or bad or guards or loose or upward else 0


if __name__ == "__main__":
    sys.exit(main())
