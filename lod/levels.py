"""Progressive levels of detail of a slice stack, and choosing one.

>>> import slicer, lod
>>> mesh = slicer.load_mesh("default")
>>> stack = slicer.slice_mesh(mesh, slicer.View.default(mesh), regions=32)
>>> levels = lod.build_levels(stack)              # reductions 0, .5, .75, .9, .95
>>> levels.n_triangles                            # doctest: +SKIP
>>> coarse = levels.for_budget(50_000).stack      # a SliceStack, renders unchanged
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field as dc_field

import numpy as np

from slicer.constants import LOD_LEVELS, LOD_NAMED_LEVELS, LOD_RECORD_MARGIN
from slicer.stack import SliceMesh, SliceStack, SliceStats

from .decimate import Decimation, check_reduction, simplify_stack
from slicer.errors import LodError


@dataclass(frozen=True, eq=False)
class Level:
    """One level of detail.

    Attributes
    ----------
    stack : SliceStack
        The decimated stack (same class as the input; renders unchanged).
    reduction : float
        Requested fraction of the input's triangles removed (NaN for a budget
        or error-bound level).
    prefix : int
        How many of the recorded collapses it starts from.
    active : (c,) bool
        The collapses applied (the prefix minus those undone).
    undone : int
        Collapses undone because they folded a triangle over.
    rounds : int
        Repair rounds.
    seconds : float
        Time to cut this level from the records.
    """

    stack: SliceStack
    reduction: float
    prefix: int
    active: np.ndarray
    undone: int
    rounds: int
    seconds: float

    @property
    def n_triangles(self) -> int:
        return self.stack.n_triangles


@dataclass(frozen=True, eq=False)
class LevelSet:
    """Levels of detail of one stack, cut from one decimation run.

    Index it like a list (``levels[0]`` is the finest); ``levels.level(r)``
    finds a reduction or a named level.
    """

    decimation: Decimation
    levels: tuple
    _errors: dict = dc_field(default_factory=dict, repr=False)

    @property
    def stack(self) -> SliceStack:
        return self.decimation.stack

    def __len__(self):
        return len(self.levels)

    def __getitem__(self, i) -> Level:
        return self.levels[i]

    def __iter__(self):
        return iter(self.levels)

    @property
    def reductions(self) -> list:
        return [lv.reduction for lv in self.levels]

    @property
    def n_triangles(self) -> list:
        return [lv.n_triangles for lv in self.levels]

    def level(self, level) -> Level:
        """The stored level with this reduction (or name), else a new one cut for it."""
        r = resolve_level(level)
        for lv in self.levels:
            if lv.reduction == r:
                return lv
        return cut_level(self.decimation, r)

    def errors(self, i) -> dict:
        """:func:`lod.error.scalar_error` of level ``i`` (cached)."""
        from .accuracy import scalar_error
        if i not in self._errors:
            self._errors[i] = scalar_error(self.stack, self.levels[i].stack)
        return self._errors[i]

    def for_budget(self, n_triangles) -> Level:
        """The finest level of the recorded collapses within a triangle budget.

        Slices decimate unevenly: fast-simplification removes the cheapest
        collapses of the whole stack first, so slices where the scalar varies
        little lose more triangles. If the budget is below what the records
        reach, the coarsest recorded level is returned (check ``n_triangles``).
        """
        n_triangles = int(n_triangles)
        if n_triangles < 0:
            raise LodError(f"triangle budget must be >= 0, got {n_triangles}")
        return cut_level(self.decimation, float("nan"), n_triangles=n_triangles)

    def for_error(self, max_error, *, measure="max") -> Level:
        """Per plane, the coarsest stored level whose scalar error is within the bound.

        Parameters
        ----------
        max_error : float
            Bound on the error at the original vertices, in scalar units.
        measure : {"max", "rms"}
            Per-plane maximum or RMS error.

        Returns
        -------
        Level
            Mixes levels plane by plane, so planes with little scalar
            variation come out coarser (``reduction`` is NaN).
        """
        if measure not in ("max", "rms"):
            raise LodError(f"measure must be 'max' or 'rms', got {measure!r}")
        bound = float(max_error)
        if not bound >= 0:
            raise LodError(f"error bound must be >= 0, got {max_error!r}")
        t0 = time.perf_counter()
        dec = self.decimation
        key = "plane_max_error" if measure == "max" else "plane_rms_error"
        k = self.stack.n_planes
        choice = np.full(k, -1, np.int64)        # -1: full resolution
        order = np.argsort([lv.n_triangles for lv in self.levels])[::-1]  # fine -> coarse
        for i in order:
            ok = self.errors(int(i))[key] <= bound
            choice = np.where(ok, int(i), choice)
        cplane = _collapse_planes(self.stack, dec.collapses)
        active = np.zeros(dec.n_collapses, bool)
        for i in np.unique(choice[choice >= 0]):
            sel = choice[cplane] == i
            active |= sel & self.levels[int(i)].active
        stack, applied, rounds = dec.cut(active)
        return Level(stack, float("nan"), int(active.sum()), applied,
                     int(active.sum() - applied.sum()), rounds, time.perf_counter() - t0)


def _collapse_planes(stack, collapses):
    vplane = np.repeat(np.arange(stack.n_planes), np.diff(stack.vertex_offsets))
    return vplane[collapses[:, 0]] if len(collapses) else np.zeros(0, np.int64)


def resolve_level(level) -> float:
    """A reduction from a float or a level name (``LOD_NAMED_LEVELS``)."""
    if isinstance(level, str):
        key = level.strip().lower()
        if key in LOD_NAMED_LEVELS:
            return float(LOD_NAMED_LEVELS[key])
        try:
            value = float(key)
        except ValueError:
            names = ", ".join(LOD_NAMED_LEVELS)
            raise LodError(f"unknown LoD level {level!r}; give a reduction in [0, 1) or one "
                           f"of {names}") from None
        return check_reduction(value)
    if isinstance(level, bool):
        raise LodError(f"LoD level must be a reduction or a name, got {level!r}")
    return check_reduction(level)


def cut_level(dec: Decimation, reduction, *, n_triangles=None, max_tries=8) -> Level:
    """Cut one level from the records: a prefix, then fold-over repair.

    The prefix is where fast-simplification would stop for the level's
    triangle count; repair gives some triangles back, so the prefix is
    lengthened (up to ``max_tries`` times) until the repaired level fits the
    count or the records run out.
    """
    t0 = time.perf_counter()
    t = dec.stack.n_triangles
    if n_triangles is None:
        r = check_reduction(reduction)
        if r > dec.max_reduction + 1e-12:
            raise LodError(f"reduction {r} is coarser than the records go "
                           f"({dec.max_reduction}); build the levels with it")
        n_triangles = int(np.ceil((1.0 - r) * t - 1e-9))
    goal = int(n_triangles)
    for _ in range(max(1, int(max_tries))):
        prefix = dec.prefix_for(goal)
        active = np.arange(dec.n_collapses) < prefix
        stack, applied, rounds = dec.cut(active)
        if stack.n_triangles <= n_triangles or prefix >= dec.n_collapses or goal <= 0:
            break
        # repair gave back about this many; aim a little further
        goal = max(goal - int(np.ceil(1.2 * (stack.n_triangles - n_triangles))), 0)
    return Level(stack, float(reduction), int(prefix), applied,
                 int(active.sum() - applied.sum()), rounds, time.perf_counter() - t0)


def build_levels(stack, reductions=LOD_LEVELS, *, weight=None, aggressiveness=None,
                 min_triangles=None, records_to=None, progress=False) -> LevelSet:
    """Levels of detail of ``stack``: one decimation run, one cut per level.

    Parameters
    ----------
    stack : SliceStack
    reductions : sequence of float or str
        Fractions of the stack's triangles to remove (or level names); the run
        goes ``LOD_RECORD_MARGIN`` past the largest (to the coarsest default
        level when ``reductions`` is empty, so budgets can be met later).
    weight, aggressiveness, min_triangles : optional
        See :func:`lod.decimate.simplify_stack` (defaults from
        :mod:`slicer.constants`).
    records_to : float, optional
        Run the decimation at least this far (a reduction), e.g. so that a
        later :meth:`LevelSet.for_budget` can go coarser than the levels.
    progress : bool
        Show a progress bar over the levels.

    Returns
    -------
    LevelSet
        Levels sorted from finest to coarsest.
    """
    rs = sorted({resolve_level(r) for r in reductions})
    kw = {k: v for k, v in dict(weight=weight, aggressiveness=aggressiveness,
                                min_triangles=min_triangles).items() if v is not None}
    # a little past the coarsest level, so its cut can make up for repairs
    top = min(max(rs) + LOD_RECORD_MARGIN, 0.99) if rs else max(LOD_LEVELS)
    if records_to is not None:
        top = max(top, min(check_reduction(records_to) + LOD_RECORD_MARGIN, 0.99))
    dec = simplify_stack(stack, top, **kw)
    it = rs
    if progress:
        from tqdm import tqdm
        it = tqdm(rs, desc="lod levels", unit="level", leave=False)
    return LevelSet(dec, tuple(cut_level(dec, r) for r in it))


def apply_lod(stack, level, **kwargs) -> SliceStack:
    """``stack`` at one level of detail: a reduction in [0, 1) or a name.

    Names: ``full`` (0), ``high`` (0.5), ``medium`` (0.75), ``low`` (0.9),
    ``lowest`` (0.95). Level 0 returns ``stack`` itself.

    Parameters
    ----------
    stack : SliceStack
    level : float or str
    **kwargs
        Passed to :func:`build_levels` (``weight``, ``aggressiveness``,
        ``min_triangles``).

    Returns
    -------
    SliceStack
    """
    r = resolve_level(level)
    if not isinstance(stack, SliceStack):
        raise LodError(f"expected a SliceStack, got {type(stack).__name__}")
    if r == 0.0:
        return stack
    return build_levels(stack, (r,), **kwargs)[0].stack


def decimate(stack, reduction=None, *, target_count=None, **kwargs) -> SliceStack:
    """A decimated copy of ``stack`` (one level; see :func:`lod.build_levels` for several).

    Parameters
    ----------
    stack : SliceStack
    reduction : float in [0, 1), optional
        Fraction of the triangles to remove.
    target_count : int, optional
        Triangle budget for the whole stack instead.
    **kwargs
        ``weight``, ``aggressiveness``, ``min_triangles``
        (:func:`simplify_stack`).

    Returns
    -------
    SliceStack
    """
    if (reduction is None) == (target_count is None):
        raise LodError("give exactly one of reduction and target_count")
    if target_count is not None:
        return build_levels(stack, (), **kwargs).for_budget(target_count).stack
    return build_levels(stack, (check_reduction(reduction),), **kwargs)[-1].stack


def decimate_slice(slice_mesh, reduction=None, *, target_count=None, **kwargs):
    """Decimate one :class:`~slicer.stack.SliceMesh` (a one-plane stack underneath).

    Returns
    -------
    SliceMesh
    """
    sm = slice_mesh
    if not isinstance(sm, SliceMesh):
        raise LodError(f"expected a SliceMesh, got {type(sm).__name__}")
    nv, nt = len(sm.vertices), len(sm.triangles)
    one = SliceStack(
        vertices=np.column_stack([sm.vertices, np.full(nv, sm.depth)]),
        scalars=np.asarray(sm.scalars, np.float64), edge_ids=np.asarray(sm.edge_ids),
        weights=np.asarray(sm.weights, np.float64),
        triangles=np.asarray(sm.triangles, np.int64).reshape(-1, 3),
        vertex_offsets=np.array([0, nv]), triangle_offsets=np.array([0, nt]),
        plane_depths=np.array([sm.depth]), plane_spacing=np.array([sm.spacing]),
        plane_ids=np.zeros(1, np.int64), stats=SliceStats(0, 1, 0, 0, 0.0, 0.0, 0))
    if target_count is not None and reduction is None:
        out = decimate(one, target_count=target_count, **kwargs)
    else:
        out = decimate(one, reduction, target_count=target_count, **kwargs)
    return out.plane(0)
