"""The viewer's only contact with :mod:`lod`: decimate a stack to a triangle
count, or at a reduction. Small on purpose, so a change of the ``lod`` API
(budget-driven levels straight from the records) is a local fix here.
"""

from __future__ import annotations

#: How far the decimation records go when a level is cut for a triangle count
#: (the coarsest default level, so small budgets can be met).
RECORDS_TO = 0.95


def for_triangles(stack, triangles):
    """``(stack, reduction)``: the finest level of ``stack`` with at most
    ``triangles`` triangles (or the coarsest the records reach), and the
    fraction of triangles it removed."""
    import lod
    levels = lod.build_levels(stack, (), records_to=RECORDS_TO)
    level = levels.for_budget(int(triangles)).stack
    n = max(stack.n_triangles, 1)
    return level, 1.0 - level.n_triangles / n


def at_reduction(stack, reduction):
    """``stack`` decimated at ``reduction`` (a fraction in [0, 1) or a level name)."""
    import lod
    return lod.apply_lod(stack, reduction)


def check_level(level):
    """The reduction of a level name or number (:class:`~slicer.errors.LodError` if bad)."""
    import lod
    return lod.resolve_level(level)


__all__ = ["for_triangles", "at_reduction", "check_level", "RECORDS_TO"]
