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
from typing import TYPE_CHECKING, Any, Literal, Mapping, Sequence, TypeAlias, cast

import numpy as np

from slicer.constants import LOD_LEVELS, LOD_RECORD_MARGIN
from slicer.errors import LodError
from slicer.model.stack import SliceMesh, SliceStack, SliceStats

from .decimate import STOP_REASONS, Decimation, assemble, check_reduction, simplify_stack
from .repair import Cut
from .spec import LevelSpec, resolve_level

if TYPE_CHECKING:
    from slicer.colour.transfer import TransferFunction

#: A level of detail: a reduction in [0, 1), a name (``"low"``), a scene's
#: ``{"level": ..., "outline": ...}`` table or a :class:`LevelSpec`.
LevelLike: TypeAlias = "float | str | Mapping[str, Any] | LevelSpec"
#: The error measures of :meth:`LevelSet.for_error`.
Measure: TypeAlias = Literal["max", "rms", "delta_e"]

#: Why a level has more triangles than it asked for (besides the run's STOP_REASONS).
LEVEL_STOPS = {
    "reached": "met its triangle target",
    "repair": "fold-over repair gave back triangles the records could not make up for",
    "mixed": "chosen plane by plane among the stored levels",
}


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
    target : int
        Triangles it asked for.
    stop : str
        ``reached``, or why not: a key of :data:`LEVEL_STOPS` or of
        :data:`lod.decimate.STOP_REASONS` (the records ended there).
    outline_error : float
        Bound on the Hausdorff distance of its outline to the original (view
        units; 0 with the outline pinned).
    """

    stack: SliceStack
    reduction: float
    prefix: int
    active: np.ndarray
    undone: int
    rounds: int
    seconds: float
    target: int = -1
    stop: str = "reached"
    outline_error: float = 0.0

    @property
    def n_triangles(self) -> int:
        return self.stack.n_triangles

    @property
    def reached(self) -> bool:
        return self.stop == "reached"

    @property
    def why(self) -> str:
        """``stop`` in words."""
        return LEVEL_STOPS.get(self.stop) or STOP_REASONS.get(self.stop, self.stop)


@dataclass(frozen=True, eq=False)
class LevelSet:
    """Levels of detail of one stack, cut from one decimation run.

    Index it like a list (``levels[0]`` is the finest); ``levels.level(r)``
    finds a reduction or a named level. ``decimation.seconds`` is the
    measured cost of the run, ``level.seconds`` that of cutting one level.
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

    def level(self, level: LevelLike) -> Level:
        """The stored level with this reduction (or name), else a new one cut for it."""
        r = resolve_level(level)
        for lv in self.levels:
            if lv.reduction == r:
                return lv
        return cut_level(self.decimation, r)

    def errors(self, i: int) -> dict:
        """:func:`lod.accuracy.scalar_error` of level ``i`` (cached)."""
        from .accuracy import scalar_error
        if i not in self._errors:
            self._errors[i] = scalar_error(self.stack, self.levels[i].stack)
        return self._errors[i]

    def colour_errors(self, i: int, tf: TransferFunction) -> dict:
        """:func:`lod.accuracy.colour_error` of level ``i`` through ``tf`` (cached)."""
        from .accuracy import colour_error
        key = (i, id(tf))
        if key not in self._errors:
            self._errors[key] = (tf, colour_error(self.stack, self.levels[i].stack, tf,
                                                  values=self.errors(i)["values"]))
        return self._errors[key][1]

    def for_budget(self, n_triangles: int) -> Level:
        """The finest level of the recorded collapses within a triangle budget.

        A cut from the records, no new decimation (:func:`cut_level`).
        Slices decimate unevenly: fast-simplification removes the cheapest
        collapses of the whole stack first, so slices where the scalar varies
        little lose more triangles. If the budget is below what the records
        reach, the coarsest recorded level is returned (see ``stop``).
        """
        if isinstance(n_triangles, bool) or not isinstance(n_triangles, (int, np.integer)):
            raise LodError(f"triangle budget must be an integer, got {n_triangles!r}")
        if n_triangles < 0:
            raise LodError(f"triangle budget must be >= 0, got {n_triangles}")
        return cut_level(self.decimation, float("nan"), n_triangles=int(n_triangles))

    def for_error(self, max_error: float, *, measure: Measure = "max",
                  tf: TransferFunction | None = None) -> Level:
        """Per plane, the coarsest stored level whose error is within the bound.

        Parameters
        ----------
        max_error : float
            The bound: scalar units (``max``, ``rms``), or CIEDE2000 (``delta_e``).
        measure : {"max", "rms", "delta_e"}
            Per plane: the largest or RMS scalar error at the original
            vertices, or the mean colour error through ``tf``
            (:func:`lod.accuracy.colour_error`, a proxy of the image's mean
            ΔE that needs no rendering).
        tf : TransferFunction
            For ``delta_e``.

        Returns
        -------
        Level
            Planes taken from the stored levels as they are (planes are
            independent, so the mix is valid and needs no repair);
            ``reduction`` is NaN.
        """
        if measure not in ("max", "rms", "delta_e"):
            raise LodError(f"measure must be 'max', 'rms' or 'delta_e', got {measure!r}")
        if measure == "delta_e" and tf is None:
            raise LodError("for_error(..., measure='delta_e') needs the transfer function")
        try:
            bound = float(max_error)
        except (TypeError, ValueError):
            raise LodError(f"error bound must be a number >= 0, got {max_error!r}") from None
        if not bound >= 0:
            raise LodError(f"error bound must be >= 0, got {max_error!r}")
        t0 = time.perf_counter()
        k = self.stack.n_planes
        choice = np.full(k, -1, np.int64)        # -1: full resolution
        order = np.argsort([lv.n_triangles for lv in self.levels])[::-1]  # fine -> coarse
        for i in order:
            i = int(i)
            if measure == "delta_e":
                e = self.colour_errors(i, cast("TransferFunction", tf))["plane_mean"]
            else:
                e = self.errors(i)["plane_max_error" if measure == "max" else "plane_rms_error"]
            choice = np.where(e <= bound, i, choice)
        return mix_levels(self, choice, seconds_from=t0)


def mix_levels(levels: LevelSet, choice, *, seconds_from=None) -> Level:
    """Plane ``p`` from stored level ``choice[p]`` (-1: full resolution).

    Planes share no vertex, so any mix is a valid stack; it is assembled from
    the stored levels' triangles, with no new cut.
    """
    t0 = time.perf_counter() if seconds_from is None else seconds_from
    full = levels.stack
    dec = levels.decimation
    choice = np.asarray(choice, np.int64)
    tris, planes = [], []
    tplane_full = full.triangle_planes()
    vplane = _vertex_planes(full)
    rep = np.arange(full.n_vertices)
    for i in np.unique(choice):
        sel = choice == i
        if i < 0:
            m = sel[tplane_full]
            tris.append(full.triangles[m])
            planes.append(tplane_full[m])
        else:
            st = levels.levels[int(i)].stack
            src = st.meta["lod_source_vertices"]
            tp = st.triangle_planes()
            m = sel[tp]
            tris.append(src[st.triangles[m]])
            planes.append(tp[m])
            cl = st.meta.get("lod_cluster")
            if cl is not None:
                v = sel[vplane] & (cl >= 0)
                rep[v] = src[cl[v]]
    tri = np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
    tp = np.concatenate(planes) if planes else np.zeros(0, np.int64)
    o = np.argsort(tp, kind="stable")
    stack = assemble(full, tri[o], tp[o], rep)
    cplane = _vertex_planes(full)[dec.collapses[:, 0]] if dec.n_collapses else \
        np.zeros(0, np.int64)
    active = np.zeros(dec.n_collapses, bool)
    undone = 0
    for i in np.unique(choice[choice >= 0]):
        lv = levels.levels[int(i)]
        on = choice[cplane] == i
        active |= on & lv.active
        undone += int(np.count_nonzero(on & (np.arange(dec.n_collapses) < lv.prefix)
                                       & ~lv.active))
    return Level(stack, float("nan"), int(active.sum()) + undone, active, undone, 0,
                 time.perf_counter() - t0, stack.n_triangles, "mixed",
                 _outline_error(dec, active))


def _vertex_planes(stack):
    return np.repeat(np.arange(stack.n_planes), np.diff(stack.vertex_offsets))


def _outline_error(dec, active):
    a, b = dec.outline_records
    on = active[a:b]
    return float(dec.deviation[on].max()) if on.any() else 0.0


def cut_level(dec: Decimation, reduction, *, n_triangles=None, max_tries=8) -> Level:
    """Cut one level from the records: a prefix, then fold-over repair.

    The prefix is where fast-simplification would stop for the level's
    triangle count; repair gives some triangles back, so the prefix is
    lengthened (up to ``max_tries`` times, repairing only what the new
    records touch) until the repaired level fits the count or the records
    run out.
    """
    t0 = time.perf_counter()
    t = dec.stack.n_triangles
    if n_triangles is None:
        r = check_reduction(reduction)
        if r > dec.max_reduction + 1e-12:
            raise LodError(f"reduction {r} is coarser than the records go "
                           f"({dec.max_reduction}); build the levels with it")
        n_triangles = int(np.ceil((1.0 - r) * t - 1e-9))
    target = int(n_triangles)
    c = dec.n_collapses
    goal = target
    prefix = dec.prefix_for(goal)
    cut = Cut(dec.context, np.arange(c) < prefix).repair()
    for _ in range(max(1, int(max_tries)) - 1):
        if cut.n_triangles <= target or prefix >= c or goal <= 0:
            break
        # repair gave back about this many; aim a little further (the same as a
        # fresh cut of the longer prefix, repaired where the new records touch)
        goal = max(goal - int(np.ceil(1.2 * (cut.n_triangles - target))), 0)
        longer = dec.prefix_for(goal)
        if longer > prefix:
            cut.repair(cut.extend(longer))
            prefix = longer
    stack = assemble(dec.stack, cut.triangles(), cut.alive, cut.rep[cut.roots])
    if stack.n_triangles <= target:
        stop = "reached"
    elif prefix >= c:
        stop = dec.stop.get("reason", "refused")
        stop = "repair" if stop == "target" else stop
    else:
        stop = "repair"
    applied = cut.active
    return Level(stack, float(reduction), int(prefix), applied,
                 int(prefix - np.count_nonzero(applied[:prefix])), cut.rounds,
                 time.perf_counter() - t0, target, stop, _outline_error(dec, applied))


def build_levels(stack: SliceStack, reductions: Sequence[float | str] = LOD_LEVELS, *,
                 weight: float | None = None, aggressiveness: float | None = None,
                 min_triangles: int | None = None, max_passes: int | None = None,
                 outline: Any = None, records_to: float | None = None,
                 progress: bool = False) -> LevelSet:
    """Levels of detail of ``stack``: one decimation run, one cut per level.

    Parameters
    ----------
    stack : SliceStack
    reductions : sequence of float or str
        Fractions of the stack's triangles to remove (or level names); the run
        goes ``LOD_RECORD_MARGIN`` past the largest (to the coarsest default
        level when ``reductions`` is empty, so budgets can be met later).
    weight, aggressiveness, min_triangles, max_passes, outline : optional
        See :func:`lod.decimate.simplify_stack` (defaults from
        :mod:`slicer.constants`; ``outline`` None pins it).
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
                                min_triangles=min_triangles, max_passes=max_passes).items()
          if v is not None}
    deepest = max(rs) if rs else max(LOD_LEVELS)
    if records_to is not None:
        deepest = max(deepest, check_reduction(records_to))
    # a little past the coarsest level, so its cut can make up for repairs
    top = min(1.0 - (1.0 - deepest) * (1.0 - LOD_RECORD_MARGIN), 0.995)
    dec = simplify_stack(stack, max(top, deepest), outline=outline, **kw)
    it = rs
    if progress:
        from tqdm import tqdm
        it = tqdm(rs, desc="lod levels", unit="level", leave=False)
    return LevelSet(dec, tuple(cut_level(dec, r) for r in it))


def for_budget(levels: LevelSet | SliceStack, n_triangles: int, **kwargs: Any) -> Level:
    """The finest level within ``n_triangles``: :meth:`LevelSet.for_budget`.

    ``levels`` is a :class:`LevelSet` (answered from its records in
    milliseconds) or a stack (levels are built first: a decimation run).
    """
    return _levels(levels, kwargs).for_budget(n_triangles)


def for_error(levels: LevelSet | SliceStack, max_error: float, *, measure: Measure = "delta_e",
              tf: TransferFunction | None = None, **kwargs: Any) -> Level:
    """Per plane the coarsest level within the error: :meth:`LevelSet.for_error`.

    Default measure: the colour error through ``tf`` (ΔE, CIEDE2000).
    """
    return _levels(levels, kwargs).for_error(max_error, measure=measure, tf=tf)


def _levels(levels, kwargs):
    if isinstance(levels, LevelSet):
        if kwargs:
            raise LodError(f"options {sorted(kwargs)} only apply when levels are built")
        return levels
    if isinstance(levels, SliceStack):
        return build_levels(levels, **kwargs)
    raise LodError(f"expected a LevelSet or a SliceStack, got {type(levels).__name__}")


def apply_lod(stack: SliceStack, level: LevelLike, **kwargs: Any) -> SliceStack:
    """``stack`` at one level of detail: a reduction in [0, 1) or a name.

    Names: ``full`` (0), ``high`` (0.5), ``medium`` (0.75), ``low`` (0.9),
    ``lowest`` (0.95). Level 0 returns ``stack`` itself.

    Parameters
    ----------
    stack : SliceStack
    level : float, str, dict or lod.LevelSpec
        A reduction or a name, or ``{"level": ..., "outline": bound}``.
    **kwargs
        Passed to :func:`build_levels` (``weight``, ``aggressiveness``,
        ``min_triangles``, ``outline``).

    Returns
    -------
    SliceStack
    """
    if isinstance(level, (dict, LevelSpec)):
        spec = LevelSpec.of(level)
        level, kwargs = spec.level, dict(kwargs, outline=spec.outline)
    r = resolve_level(level)
    if not isinstance(stack, SliceStack):
        raise LodError(f"expected a SliceStack, got {type(stack).__name__}")
    if r == 0.0:
        return stack
    return build_levels(stack, (r,), **kwargs)[0].stack


def decimate(stack: SliceStack, reduction: float | None = None, *,
             target_count: int | None = None, **kwargs: Any) -> SliceStack:
    """A decimated copy of ``stack`` (one level; see :func:`lod.build_levels` for several).

    Parameters
    ----------
    stack : SliceStack
    reduction : float in [0, 1), optional
        Fraction of the triangles to remove.
    target_count : int, optional
        Triangle budget for the whole stack instead.
    **kwargs
        ``weight``, ``aggressiveness``, ``min_triangles``, ``outline``
        (:func:`simplify_stack`).

    Returns
    -------
    SliceStack
    """
    if (reduction is None) == (target_count is None):
        raise LodError("give exactly one of reduction and target_count")
    if target_count is not None:
        t = max(stack.n_triangles, 1) if isinstance(stack, SliceStack) else 1
        to = min(max(1.0 - int(target_count) / t, 0.0), 0.99)
        return build_levels(stack, (), records_to=to, **kwargs).for_budget(
            int(target_count)).stack
    return build_levels(stack, (check_reduction(reduction),), **kwargs)[-1].stack


def decimate_slice(slice_mesh: SliceMesh, reduction: float | None = None, *,
                   target_count: int | None = None, **kwargs: Any) -> SliceMesh:
    """Decimate one :class:`~slicer.model.stack.SliceMesh` (a one-plane stack underneath).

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
