"""Levels of detail for slice stacks: progressive decimation with fast-simplification.

The paper's second idea: every slice of a tetrahedral mesh is a 2-manifold
triangle mesh, so it can be decimated progressively. Slices are decimated as
height fields ``(x, y, w * scalar)`` so the quadric error measures the scalar,
with their outlines pinned (``preserve_border``) or simplified within a
Hausdorff bound, and every remaining vertex is an original slice vertex, so
its scalar is exact and any other field or time step re-interpolates on it.
Levels are cut from one decimation run per stack.

Modules, one per feature: :mod:`lod.lift` (the height field),
:mod:`lod.topology` (outline, manifoldness), :mod:`lod.collapse` (collapse
records, representatives), :mod:`lod.repair` (cutting a level: fold-over
repair), :mod:`lod.outline` (outline simplification, Hausdorff distance),
:mod:`lod.decimate` (the run), :mod:`lod.levels` (levels, budgets, error
bounds, :func:`apply_lod`), :mod:`lod.spec` (naming a level), :mod:`lod.reuse`
(reuse across frames: the front door's cache, time series, the scheduler's
arithmetic), :mod:`lod.locate` (point location), :mod:`lod.accuracy`
(errors per level) and :mod:`lod.report` (levels built and measured: the
table of ``slicer lod``).
Method and measurements: ``docs/lod.md``.

>>> import slicer, lod
>>> mesh = slicer.load_mesh("default")
>>> stack = slicer.slice_mesh(mesh, slicer.View.default(mesh), regions=32)
>>> coarse = lod.apply_lod(stack, "low")           # 90 % of the triangles removed
"""

from slicer.errors import LodError

from . import accuracy
from .accuracy import colour_error, scalar_error
from .decimate import Decimation, simplify_stack
from .levels import (Level, LevelSet, apply_lod, build_levels, cut_level, decimate,
                     decimate_slice, for_budget, for_error, resolve_level)
from .lift import lift
from .outline import OutlineBound
from .reuse import FieldGather, pays_off, reinterpolate
from .spec import LevelSpec

__all__ = ["Decimation", "FieldGather", "Level", "LevelSet", "LevelSpec", "LodError",
           "OutlineBound", "apply_lod", "build_levels", "colour_error", "cut_level",
           "decimate", "decimate_slice", "for_budget", "for_error", "lift", "pays_off",
           "reinterpolate", "resolve_level", "scalar_error", "simplify_stack"]
