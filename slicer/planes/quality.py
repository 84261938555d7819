"""Quality targets: the plane count predicted to give a mean (or 95th-percentile)
CIEDE2000 of at most ``DE`` against the exact image, without computing that image.

The renderer predicts its own error. Pilot renders use nested plane lattices
(planes at ``Z(j / n)``, ``j = 1 .. n - 1``; ``Z`` maps ``[0, 1]`` onto the depth
range, linearly or with the adaptive spacing): a lattice of ``2n`` is the one of
``n`` plus a copy shifted by half a spacing, so each pilot slices only its new
planes and the final render only the planes the pilots lack. The CIEDE2000
between the pilots at ``n`` and ``2n``, with the convergence order ``p`` (the
study's 1.0, or measured from a third pilot), gives the error of the finer one,
``ΔE(2n) = ΔE(n, 2n) / sqrt(4^p - 1)``, and the count for the target follows
from ``ΔE ∝ n^-p``. Derivation and validation: ``docs/quality.md`` (Quality targets).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..constants import DEFAULT_BACKGROUND, QUALITY_COMPARE_LEVELS, QUALITY_MAX_REFINE, \
    QUALITY_MAX_TARGET, QUALITY_ORDER, QUALITY_ORDER_ASYMPTOTIC, QUALITY_ORDER_RANGE, \
    QUALITY_PEAK_STACKS, QUALITY_PILOT_START
from ..errors import SlicingError

__all__ = ["PlaneLattice", "NestedStack", "QualityReport", "check_target", "render_to_target",
           "pilot_delta_e", "predicted_delta_e", "next_pass_delta_e", "STATISTICS"]

#: The statistics a target can bound: mean and 95th percentile of CIEDE2000.
STATISTICS = ("mean", "p95")


# ------------------------------------------------------------------ inputs
def check_target(value, name="quality"):
    """A CIEDE2000 target as a float.

    Raises
    ------
    SlicingError
        For anything but a finite number in ``(0, QUALITY_MAX_TARGET]``.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise SlicingError(f"{name} must be a CIEDE2000 difference (a positive number; about "
                           f"1 is just noticeable), got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise SlicingError(f"{name} must be a positive, finite CIEDE2000 difference (about 1 "
                           f"is just noticeable), got {value!r}")
    if v > QUALITY_MAX_TARGET:
        raise SlicingError(f"{name} {v:g} is above {QUALITY_MAX_TARGET:g}, the CIEDE2000 of "
                           f"black against white: every image meets it")
    return v


def check_max_planes(value, name="max_planes"):
    """A plane ceiling as an int (None: no ceiling but memory)."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < 3:
        raise SlicingError(f"{name} must be an integer of at least 3 (two pilot renders), "
                           f"got {value!r}")
    return int(value)


def _check_order(order):
    """None (default), "measure" or a number in QUALITY_ORDER_RANGE."""
    if order is None or order == "measure":
        return order
    if isinstance(order, (bool, np.bool_)) or not isinstance(order, (int, float, np.number)) \
            or not QUALITY_ORDER_RANGE[0] <= float(order) <= QUALITY_ORDER_RANGE[1]:
        lo, hi = QUALITY_ORDER_RANGE
        raise SlicingError(f"the convergence order must be None, 'measure' or a number in "
                           f"[{lo:g}, {hi:g}], got {order!r}")
    return float(order)


# ------------------------------------------------------------------ lattices
@dataclass(frozen=True)
class PlaneLattice:
    """Nested plane sets over a depth range: at resolution ``n``, the planes
    ``Z(j / n)`` for ``j = 1 .. n - 1``, with ``Z`` a piecewise-linear increasing
    map of ``[0, 1]`` onto ``[z_lo, z_hi]`` (extrapolated linearly outside).

    Attributes
    ----------
    u, z : (k,) float64
        Knots of ``Z``: ``u`` from 0 to 1, ``z`` from ``z_lo`` to ``z_hi``, both
        strictly increasing. Two knots: uniform spacing.
    """

    u: np.ndarray
    z: np.ndarray

    @classmethod
    def uniform(cls, z_lo, z_hi) -> "PlaneLattice":
        z_lo, z_hi = float(z_lo), float(z_hi)
        if not z_hi > z_lo:
            z_hi = z_lo + max(abs(z_lo), 1.0) * 1e-9  # a flat mesh seen edge-on
        return cls(np.array([0.0, 1.0]), np.array([z_lo, z_hi]))

    @classmethod
    def from_bounds(cls, bounds) -> "PlaneLattice":
        """The lattice whose resolution ``len(bounds) - 1`` has planes at the
        interior ``bounds`` (e.g. :func:`slicer.planes.adaptive.adaptive_regions`')."""
        b = np.asarray(bounds, np.float64)
        return cls(np.linspace(0.0, 1.0, len(b)), b)

    @property
    def z_lo(self) -> float:
        return float(self.z[0])

    @property
    def z_hi(self) -> float:
        return float(self.z[-1])

    def depth(self, u) -> np.ndarray:
        """``Z(u)``, linear beyond the end knots."""
        u = np.asarray(u, np.float64)
        u_k, z_k = self.u, self.z
        out = np.interp(u, u_k, z_k)
        first = (z_k[1] - z_k[0]) / (u_k[1] - u_k[0])
        last = (z_k[-1] - z_k[-2]) / (u_k[-1] - u_k[-2])
        out = np.where(u < 0, z_k[0] + first * u, out)
        return np.where(u > 1, z_k[-1] + last * (u - 1.0), out)

    def regions(self, n, phase):
        """The z-regions whose planes (region centres) are ``Z((j + phase) / n)``
        for every integer ``j`` with ``0 < (j + phase) / n < 1``: one shifted copy
        of the lattice of resolution ``n``. Exact for a linear ``Z``; within a
        second-order term of it across a knot of an adaptive one."""
        from .regions import ZRegions
        j = np.arange(-1, n + 1, dtype=np.float64)
        c = (j + phase) / n
        c = c[(c > 0) & (c < 1)]
        half = 0.5 / n
        bounds = self.depth(np.concatenate([c - half, c[-1:] + half]))
        return ZRegions.from_bounds(bounds)


class NestedStack:
    """A slice stack on a :class:`PlaneLattice` that refines by slicing only its
    new planes (``slicer.planes.progressive``'s reuse, on a lattice that also refines
    the two end gaps).

    Attributes
    ----------
    n : int
        Resolution: the stack has ``n - 1`` planes.
    stack : SliceStack
    planes_sliced : int
        Planes sliced so far (equals ``stack.n_planes``: none twice).
    """

    def __init__(self, mesh, view, lattice, n, *, field=None, method="zregion",
                 backend="numpy", bricks=None):
        if n < 2:
            raise SlicingError(f"a nested stack needs a resolution of at least 2, got {n}")
        from ..slicing.bricked import check_bricks, current_bricks
        self.mesh, self.view, self.lattice = mesh, view, lattice
        # the bricks setting of its making (its refinements may come later, elsewhere)
        self.kw = {"field": field, "method": method, "backend": backend,
                   "bricks": check_bricks(current_bricks() if bricks is None else bricks)}
        self.n = int(n)
        self.stack = self._slice(self.n, 0.0)
        self.planes_sliced = self.stack.n_planes

    def _slice(self, n, phase):
        from ..slicing import slice_mesh
        return slice_mesh(self.mesh, self.view, self.lattice.regions(n, phase), **self.kw)

    def refine(self, r=2):
        """Raise the resolution ``r``-fold: slice the ``r - 1`` shifted copies
        ``Z((j + k / r) / n)`` and merge them with the planes already sliced."""
        from .progressive import merge_many
        r = int(r)
        if r < 2:
            return self.stack
        new = [self._slice(self.n, k / r) for k in range(1, r)]
        self.planes_sliced += sum(s.n_planes for s in new)
        self.stack = merge_many([self.stack] + new, self.lattice.z_lo, self.lattice.z_hi)
        self.n *= r
        return self.stack


# ------------------------------------------------------------------ prediction
def pilot_delta_e(a, b, *, background=DEFAULT_BACKGROUND) -> np.ndarray:
    """(k,) float64: CIEDE2000 between two renders at the pixels where either
    shows something (the study's ``mask="foreground"``).

    Parameters
    ----------
    a, b : RenderResult or (h, w, 4) float
        Premultiplied RGBA (a :class:`RenderResult` brings its background).
    """
    from ..colour.metrics import delta_e
    bg = getattr(a, "background", background)
    ra, rb = (np.asarray(getattr(x, "rgba", x), np.float64) for x in (a, b))
    fg = (ra[..., 3] > 0) | (rb[..., 3] > 0)
    if not fg.any():
        return np.zeros(0)
    return delta_e(ra[fg][:, None, :], rb[fg][:, None, :], background=bg).ravel()


def _statistic(d, statistic):
    if d.size == 0:
        return 0.0
    return float(d.mean()) if statistic == "mean" else float(np.percentile(d, 95))


def _factor(m, order):
    """ΔE of the finer of two pilots whose resolutions differ ``m``-fold per unit
    of their mutual ΔE: ``1 / sqrt(m^(2p) - 1)`` (docs/quality.md)."""
    return 1.0 / math.sqrt(float(m) ** (2.0 * order) - 1.0)


def predicted_delta_e(pilot_difference, m=2, ratio=1.0, order=QUALITY_ORDER) -> float:
    """Predicted ΔE of a render ``ratio`` times as fine as the finer of two
    nested pilots ``m`` times as fine as each other whose mutual ΔE statistic
    is ``pilot_difference``."""
    return float(pilot_difference) * _factor(m, order) * float(ratio) ** -order


def next_pass_delta_e(coarse, fine, *, order=QUALITY_ORDER, statistic="mean",
                      background=DEFAULT_BACKGROUND) -> float:
    """Predicted ΔE (against the exact image) of the *next* refinement pass, from
    the renders of the last two (each pass doubling the planes, the finer
    keeping the coarser's planes): what a viewer compares with its target.

    Parameters
    ----------
    coarse, fine : RenderResult or (h, w, 4) float
    order : float
        Convergence order ``p`` (default the study's 1.0).
    statistic : {"mean", "p95"}
    """
    if statistic not in STATISTICS:
        raise SlicingError(f"statistic must be one of {', '.join(STATISTICS)}, got "
                           f"{statistic!r}")
    d = _statistic(pilot_delta_e(coarse, fine, background=background), statistic)
    return predicted_delta_e(d, 2, 2.0, order)


@dataclass(frozen=True)
class QualityReport:
    """What :func:`render_to_target` chose, and why.

    Attributes
    ----------
    quality, quality_p95 : float or None
        The targets (mean and 95th percentile of CIEDE2000).
    predicted_delta_e, predicted_delta_e_p95 : float
        Predicted ΔE of the final image (mean, p95).
    pilot_planes : tuple of int
        Planes of each pilot render.
    pilot_delta_e : tuple of float
        Mean ΔE between consecutive pilots.
    n_planes : int
        Planes of the final image.
    wanted_planes : int
        The count predicted to meet the targets exactly (before rounding up
        to the lattice and before the ceiling).
    order : float
        The convergence order used.
    order_measured : float or None
        The order the last three pilots measured (None with fewer).
    reached : bool
        False when the ceiling prevents the targets (``limit`` planes, for
        ``limit_reason`` "max_planes" or "memory").
    seconds_pilot : float
        Wall time before the final image's own slicing and render.
    """

    quality: float | None
    quality_p95: float | None
    predicted_delta_e: float
    predicted_delta_e_p95: float
    pilot_planes: tuple
    pilot_delta_e: tuple
    n_planes: int
    wanted_planes: int
    order: float
    order_measured: float | None
    reached: bool
    limit: int
    limit_reason: str
    adaptive: bool
    seconds_pilot: float

    @property
    def message(self) -> str | None:
        """``"target not reachable within N planes; predicted ΔE x"``, or None."""
        if self.reached:
            return None
        x = (self.predicted_delta_e if self.quality is not None
             else self.predicted_delta_e_p95)
        what = "" if self.quality is not None else " p95"
        budget = " (the memory budget)" if self.limit_reason == "memory" else ""
        return (f"target not reachable within {self.limit} planes{budget}; "
                f"predicted ΔE{what} {x:.3g}")

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["pilot_planes"], d["pilot_delta_e"] = list(self.pilot_planes), list(self.pilot_delta_e)
        d["message"] = self.message
        return d


def _memory_limit(stack, available=None):
    """Most planes whose final stack fits the memory budget, from the bytes per
    plane of ``stack`` (``QUALITY_PEAK_STACKS`` copies live at the peak: the
    merged stack, its parts, the GL buffers)."""
    from ..constants import MEMORY_FRACTION
    from ..memory import available_bytes
    per_plane = stack.nbytes / max(stack.n_planes, 1)
    avail = available_bytes() if available is None else available
    if per_plane <= 0:
        return 10 ** 9
    return max(1, int(MEMORY_FRACTION * avail / (QUALITY_PEAK_STACKS * per_plane)))


def render_to_target(mesh, view, tf, render_stack, *, quality=None, quality_p95=None,
                     max_planes=None, adaptive=False, order=None,
                     start=QUALITY_PILOT_START, field=None, method="zregion",
                     backend="numpy", clip=None, available_bytes=None, bricks=None):
    """Render at the plane count predicted to meet a CIEDE2000 target.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    tf : TransferFunction
        Its range set.
    render_stack : callable
        ``render_stack(stack) -> RenderResult`` (the renderer, its size,
        background and opacity model bound; the front door passes one).
    quality, quality_p95 : float, optional
        Targets for the mean and the 95th percentile of CIEDE2000 over the
        foreground (at least one).
    max_planes : int, optional
        Ceiling on the planes; the memory budget is always one.
    adaptive : bool
        Space the planes with :func:`slicer.planes.adaptive.adaptive_regions`' density
        (for ``tf``) instead of uniformly.
    order : None, "measure" or float
        Convergence order ``p`` of ``ΔE ∝ planes^-p``. None: the study's 1.0,
        or the order the last three pilots measure when that is lower (they
        are not yet in the asymptotic regime: more pilots follow while it is
        below QUALITY_ORDER_ASYMPTOTIC). "measure": the measured order. A
        number: that order.
    start : int
        Resolution of the first pilot (``start - 1`` planes).
    clip : (near, far), optional
        Slice only depths in ``[near, far]``.
    bricks : "auto", 0 or int, optional
        The pilots' and the final render's slicing (:func:`slicer.slicing.slice_mesh`'s
        ``bricks``; None: the setting in force, :func:`slicer.slicing.bricks_setting`).

    Returns
    -------
    result : RenderResult
        The final image; ``seconds`` adds ``pilot``, ``meta["stack"]`` is its stack.
    report : QualityReport
    """
    from .spacing import depth_range
    t0 = time.perf_counter()
    targets = {}
    if quality is not None:
        targets["mean"] = check_target(quality, "quality")
    if quality_p95 is not None:
        targets["p95"] = check_target(quality_p95, "quality_p95")
    if not targets:
        raise SlicingError("a quality target needs quality or quality_p95")
    max_planes = check_max_planes(max_planes)
    fixed = _check_order(order)
    z_lo, z_hi = depth_range(mesh, view)
    if clip is not None:
        z_lo, z_hi = max(z_lo, float(clip[0])), min(z_hi, float(clip[1]))
        if not z_hi > z_lo:
            raise SlicingError(f"the clip range [{clip[0]}, {clip[1]}] leaves no depth of "
                               "the mesh to slice")
    lattice = _adaptive_lattice(mesh, view, tf, field, z_lo, z_hi) if adaptive \
        else PlaneLattice.uniform(z_lo, z_hi)
    ceiling = max_planes if max_planes is not None else 10 ** 9
    start = int(start)
    while 2 * start - 1 > ceiling and start > 2:
        start //= 2

    nested = NestedStack(mesh, view, lattice, start, field=field, method=method,
                         backend=backend, bricks=bricks)
    pilots = _Pilots(render_stack(nested.stack), nested.n)
    while True:
        ts = time.perf_counter()
        nested.refine(2)
        t_new = time.perf_counter() - ts
        pilots.add(render_stack(nested.stack), nested.n)
        n_f = nested.n
        measured = pilots.order()
        if isinstance(fixed, float):
            p = fixed
        elif fixed == "measure":
            p = measured or QUALITY_ORDER
        else:
            p = min(measured or QUALITY_ORDER, QUALITY_ORDER)
        est, m = pilots.estimate(p)
        need = max(n_f * (est[s] / t) ** (1.0 / p) if est[s] > 0 else 1.0
                   for s, t in targets.items())
        limit, reason = _limit(nested.stack, ceiling, max_planes, available_bytes)
        if 2 * n_f - 1 > limit:
            break
        few = len(pilots.n) <= QUALITY_COMPARE_LEVELS
        early = not isinstance(fixed, float) and measured is not None \
            and measured < QUALITY_ORDER_ASYMPTOTIC
        if few or need > QUALITY_MAX_REFINE * n_f or early and need > n_f:
            continue
        break
    r = max(1, math.ceil(need / n_f - 1e-9))
    r = min(r, max(1, (limit + 1) // n_f))
    reached = r * n_f >= need * (1 - 1e-9)
    if r > 1:
        t_pilot = time.perf_counter() - t0
        ts = time.perf_counter()
        nested.refine(r)
        t_new = time.perf_counter() - ts
        result = render_stack(nested.stack)
    else:  # the last pilot is the final image: its slicing and render are the final's
        result = pilots.last
        t_pilot = time.perf_counter() - t0 - t_new - result.seconds.get("total", 0.0)
    report = QualityReport(
        quality=targets.get("mean"), quality_p95=targets.get("p95"),
        predicted_delta_e=est["mean"] * r ** -p, predicted_delta_e_p95=est["p95"] * r ** -p,
        pilot_planes=tuple(n - 1 for n in pilots.n),
        pilot_delta_e=tuple(pilots.pair(i - 1, i)["mean"] for i in range(1, len(pilots.n))),
        n_planes=nested.stack.n_planes, wanted_planes=max(1, math.ceil(need) - 1),
        order=p, order_measured=measured, reached=bool(reached), limit=int(limit),
        limit_reason=reason, adaptive=bool(adaptive), seconds_pilot=max(t_pilot, 0.0))
    sec = dict(result.seconds)
    sec["slice"] = t_new
    sec["total"] = t_new + sum(sec.get(k, 0.0) for k in ("upload", "draw", "readback"))
    sec["pilot"] = report.seconds_pilot
    result = replace(result, seconds=sec,
                     meta=dict(result.meta, stack=nested.stack, quality=report.to_dict(),
                               planes_sliced=nested.planes_sliced))
    return result, report


class _Pilots:
    """The pilot renders (the last few kept), their resolutions and the ΔE
    statistics between pairs of them."""

    def __init__(self, first, n):
        self.renders, self.n, self._pairs = {0: first}, [n], {}

    @property
    def last(self):
        return self.renders[len(self.n) - 1]

    def add(self, render, n):
        self.renders[len(self.n)] = render
        self.n.append(n)
        for k in [k for k in self.renders if k < len(self.n) - 1 - QUALITY_COMPARE_LEVELS]:
            del self.renders[k]

    def pair(self, i, j) -> dict:
        """ΔE statistics between pilots ``i`` and ``j`` (computed once)."""
        if (i, j) not in self._pairs:
            d = pilot_delta_e(self.renders[i], self.renders[j])
            self._pairs[i, j] = {s: _statistic(d, s) for s in STATISTICS}
        return self._pairs[i, j]

    def order(self):
        """The order measured by the last three pilots (n, 2n, 4n): ``log2`` of the
        ratio of their consecutive ΔE, clipped to QUALITY_ORDER_RANGE; None with
        fewer pilots or no difference."""
        f = len(self.n) - 1
        if f < 2:
            return None
        d1, d2 = self.pair(f - 2, f - 1)["mean"], self.pair(f - 1, f)["mean"]
        if not (d1 > 0 and d2 > 0):
            return None
        lo, hi = QUALITY_ORDER_RANGE
        return float(np.clip(math.log2(d1 / d2), lo, hi))

    def estimate(self, order):
        """(ΔE statistics of the finest pilot, the resolution ratio used): from its
        difference with the pilot QUALITY_COMPARE_LEVELS doublings coarser (fewer
        when there are not as many)."""
        f = len(self.n) - 1
        c = max(0, f - QUALITY_COMPARE_LEVELS)
        m = self.n[f] / self.n[c]
        return {s: v * _factor(m, order) for s, v in self.pair(c, f).items()}, m


def _limit(stack, ceiling, max_planes, available):
    """(planes, reason): the tighter of ``max_planes`` and the memory budget."""
    from .regions import MAX_REGIONS
    mem = min(_memory_limit(stack, available), MAX_REGIONS)
    if max_planes is not None and max_planes <= mem:
        return max_planes, "max_planes"
    return min(mem, ceiling), "memory"


def _adaptive_lattice(mesh, view, tf, field, z_lo, z_hi):
    """The lattice of :func:`slicer.planes.adaptive.adaptive_regions`' spacing for
    ``tf`` (its shape at a budget of ``QUALITY_ADAPTIVE_BUDGET`` planes, without
    the Nyquist floor), over ``[z_lo, z_hi]``."""
    from .adaptive import adaptive_regions
    from ..constants import QUALITY_ADAPTIVE_BUDGET
    from .spacing import depth_range
    z0, z1 = depth_range(mesh, view)
    budget = QUALITY_ADAPTIVE_BUDGET
    regions = adaptive_regions(mesh, view, budget, tf=tf, field=field, bins=4 * budget,
                               min_spacing=(z1 - z0) / (16 * budget))
    b = regions.bounds
    if z_lo > z0 or z_hi < z1:  # clipped: the part of the map inside the clip range
        u = np.linspace(0.0, 1.0, len(b))
        ua, ub = np.interp([z_lo, z_hi], b, u)
        keep = (b > z_lo) & (b < z_hi)
        b = np.concatenate([[z_lo], b[keep], [z_hi]])
        return PlaneLattice((np.concatenate([[ua], u[keep], [ub]]) - ua) / (ub - ua), b)
    return PlaneLattice.from_bounds(b)
