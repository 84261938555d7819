"""Levels of a stack built and measured: the table of ``slicer lod``, as data.

>>> import slicer, lod.report
>>> mesh = slicer.load_mesh("default")
>>> stack = slicer.slice_mesh(mesh, slicer.View.default(mesh), regions=2)
>>> summary, stacks = lod.report.measure_levels(stack, (0.0, 0.5), budget=5000)
>>> [row.get("selected_by") for row in summary["levels"]]
[None, None, 'budget']
>>> summary["levels"][0]["max_error"], len(stacks)
(0.0, 3)
"""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np

from slicer.constants import LOD_LEVELS
from slicer.model.stack import SliceStack
from slicer.types import PathLike

from .accuracy import scalar_error
from .levels import build_levels

__all__ = ["measure_levels", "save_levels"]


def measure_levels(stack: SliceStack, reductions: Sequence[float] = LOD_LEVELS, *,
                   budget: int | None = None, max_error: float | None = None,
                   progress: bool = False, **options: Any) -> tuple[dict, list[SliceStack]]:
    """Decimate ``stack`` once into the levels ``reductions`` (plus, if given, the
    finest level within ``budget`` triangles and, plane by plane, the coarsest
    within ``max_error`` scalar units) and measure each against ``stack``.

    Parameters
    ----------
    stack : SliceStack
    reductions : sequence of float
    budget : int, optional
    max_error : float, optional
    progress : bool
        Show a progress bar over the levels.
    **options
        ``weight``, ``min_triangles``, ``max_passes``, ``outline`` of
        :func:`lod.build_levels` (None: its default).

    Returns
    -------
    summary : dict
        ``n_planes``, ``n_triangles``, ``weight``, ``decimation_seconds``,
        ``fs_seconds``, ``passes``, ``outline``, ``records_stop``, ``skipped``
        and ``levels``: one row per level (the budget's and the error bound's
        with ``selected_by``).
    stacks : list of SliceStack
        The stack of every row.
    """
    deepest = max(reductions) if reductions else 0.0
    if budget is not None and stack.n_triangles:
        deepest = max(deepest, min(1.0 - budget / stack.n_triangles, 0.95))
    ls = build_levels(stack, reductions, records_to=deepest, progress=progress, **options)
    rows = [(lv, ls.errors(i)) for i, lv in enumerate(ls)]
    extra = []
    if budget is not None:
        extra.append(("budget", ls.for_budget(budget)))
    if max_error is not None:
        extra.append(("max_error", ls.for_error(max_error)))
    for name, lv in extra:
        rows.append((lv, scalar_error(stack, lv.stack)))
    t, volume = stack.n_triangles, stack.volume_estimate
    table = [_row(lv, e, t, volume) for lv, e in rows]
    for (name, _), row in zip(extra, table[len(ls):]):
        row["selected_by"] = name
    dec = ls.decimation
    summary = {
        "n_planes": stack.n_planes,
        "n_triangles": t,
        "weight": dec.weight,
        "decimation_seconds": dec.seconds,
        "fs_seconds": dec.fs_seconds,
        "passes": [list(p) for p in dec.passes],
        "outline": None if dec.outline is None else {"value": dec.outline.value,
                                                     "unit": dec.outline.unit,
                                                     "pixel_size": dec.outline.pixel_size},
        "records_stop": dec.stop,
        "skipped": {k: int(np.count_nonzero(v)) for k, v in dec.skipped.items()},
        "levels": table,
    }
    return summary, [lv.stack for lv, _ in rows]


def _row(lv, e, t, volume):
    """The measures of level ``lv`` (``e``: its scalar errors) of a stack of ``t``
    triangles and estimated volume ``volume``."""
    return {
        "reduction": lv.reduction if lv.reduction == lv.reduction else None,
        "n_triangles": lv.n_triangles,
        "achieved_reduction": 1.0 - lv.n_triangles / t if t else 0.0,
        "max_error": e["max_error"], "rms_error": e["rms_error"],
        "max_error_rel": e["max_error_rel"], "rms_error_rel": e["rms_error_rel"],
        "area_change": e["area_change"], "unlocated": e["unlocated"],
        "undone": lv.undone, "seconds": lv.seconds, "target": lv.target,
        "stop": lv.stop, "why": lv.why, "outline_error": lv.outline_error,
        "volume_change": (lv.stack.volume_estimate - volume) / volume if volume else 0.0,
    }


def save_levels(folder: PathLike, rows: Sequence[dict], stacks: Sequence[SliceStack]) -> None:
    """Write each row's stack (of :func:`measure_levels`) as ``folder/lod_<tag>.npz``,
    the tag its reduction or what selected it."""
    os.makedirs(folder, exist_ok=True)
    for stack, row in zip(stacks, rows):
        tag = row.get("selected_by") or f"{row['reduction']:g}"
        stack.save(os.path.join(folder, f"lod_{tag}.npz"))
