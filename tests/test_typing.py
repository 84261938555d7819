"""The public API is annotated and mypy finds no error in it.

mypy runs over the modules ``[tool.mypy] files`` of pyproject.toml lists (what
``slicer/__init__.py`` and ``lod/__init__.py`` export); its cache
(``.mypy_cache``) makes a rerun take about a second.
"""

import inspect
import subprocess
import sys
import typing
from pathlib import Path

import pytest

import lod
import slicer
import slicer.diff
from slicer import constants, types

ROOT = Path(__file__).resolve().parents[1]

#: Exported callables (functions, classes) with unannotated parts, to be
#: annotated; the list only shrinks. ``RenderResult`` and ``StepRenderer``
#: are the next.
KNOWN_UNANNOTATED = {
    "slicer.RenderResult", "slicer.StepRenderer", "slicer.TimeSeries",
    "slicer.ZRegionIndex", "slicer.load_scene",
    "lod.Decimation", "lod.FieldGather", "lod.LevelSpec", "lod.OutlineBound", "lod.cut_level",
    "lod.lift", "lod.pays_off", "lod.reinterpolate", "lod.resolve_level", "lod.simplify_stack",
}


def test_the_literals_are_the_constants():
    for alias, values in [(types.Method, constants.SLICING_METHODS),
                          (types.Backend, constants.BACKENDS),
                          (types.Renderer, constants.RENDERERS),
                          (types.SlicingDevice, constants.SLICING_DEVICES),
                          (types.ColorSpace, constants.COLOR_SPACES),
                          (types.Projection, constants.PROJECTIONS),
                          (types.OpacityModel, constants.OPACITY_MODELS)]:
        assert typing.get_args(alias) == values


def _unannotated(fn):
    """Parameters (and ``return``) of ``fn`` without an annotation."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return []
    missing = [p.name for p in sig.parameters.values()
               if p.name not in ("self", "cls") and p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty and fn.__name__ != "__init__":
        missing.append("return")
    return missing


def _public_callables(module):
    """``(qualified name, function)`` of each exported function, and of each
    exported class's public methods defined in our packages."""
    for name in module.__all__:
        obj = getattr(module, name)
        q = f"{module.__name__}.{name}"
        if inspect.isclass(obj):
            if not (obj.__module__ or "").startswith(("slicer", "lod")) or \
                    issubclass(obj, BaseException):
                continue
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                fn = member.__func__ if isinstance(member, (classmethod, staticmethod)) \
                    else member
                if inspect.isfunction(fn):
                    yield f"{q}.{attr}", fn
        elif inspect.isfunction(obj):
            yield q, obj


def test_the_public_api_is_annotated():
    """Every parameter and return of the exported functions and of the exported
    classes' public methods (of slicer, lod and slicer.diff) is annotated (the known gaps excepted; a listed one
    that is complete must leave the list)."""
    missing, complete = {}, set(KNOWN_UNANNOTATED)
    for module in (slicer, lod, slicer.diff):
        for q, fn in _public_callables(module):
            owner = ".".join(q.split(".")[:2])
            gaps = _unannotated(fn)
            if gaps:
                complete.discard(owner)
                if owner not in KNOWN_UNANNOTATED:
                    missing[q] = gaps
    assert not missing, f"not annotated: {missing}"
    assert not complete, f"annotated now, remove from KNOWN_UNANNOTATED: {sorted(complete)}"


def test_the_annotation_check_can_fail():
    def f(a, b: int = 1):
        return a

    def g(x: int) -> int:
        return x

    assert _unannotated(f) == ["a", "return"]
    assert _unannotated(g) == []


def test_mypy_finds_no_error_in_the_public_api():
    pytest.importorskip("mypy")
    out = subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
