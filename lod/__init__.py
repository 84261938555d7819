"""Levels of detail for slice stacks: progressive decimation with fast-simplification.

The paper's second idea: every slice of a tetrahedral mesh is a 2-manifold
triangle mesh, so it can be decimated progressively. Slices are decimated as
height fields ``(x, y, w * scalar)`` so the quadric error measures the scalar,
with their outlines pinned (``preserve_border``), and every remaining vertex
is an original slice vertex, so its scalar is exact. Levels are cut from one
fast-simplification run per stack.

Modules, one per feature: :mod:`lod.lift` (the height field),
:mod:`lod.topology` (outline, manifoldness), :mod:`lod.collapse` (collapse
records, representatives, fold-over repair), :mod:`lod.decimate` (the run),
:mod:`lod.levels` (levels, budgets, error bounds, :func:`apply_lod`),
:mod:`lod.locate` (point location) and :mod:`lod.accuracy` (errors per level).

>>> import slicer, lod
>>> mesh = slicer.load_mesh("default")
>>> stack = slicer.slice_mesh(mesh, slicer.View.default(mesh), regions=32)
>>> coarse = lod.apply_lod(stack, "low")           # 90 % of the triangles removed
"""

from slicer.errors import LodError

from .accuracy import scalar_error
from .decimate import Decimation, simplify_stack
from .levels import Level, LevelSet, apply_lod, build_levels, decimate, decimate_slice, \
    resolve_level
from .lift import lift

__all__ = ["Decimation", "Level", "LevelSet", "LodError", "apply_lod", "build_levels",
           "decimate", "decimate_slice", "lift", "resolve_level", "scalar_error",
           "simplify_stack"]
