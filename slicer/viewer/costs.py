"""Measured frame costs: what the viewer's scheduler predicts frame times from.

Every stage of a frame is timed when it runs and fitted, per stage, by a
straight line over the most recent samples (``seconds = fixed + per_unit *
units``, all coefficients at least 0): slicing against the planes sliced,
drawing (upload, draw and read-back) against the triangles *and* the planes
drawn (llvmpipe is often bound by filling each plane's pixels, which
decimation does not reduce), encoding against the pixels, decimation against
the triangles decimated; a frame sliced on the GPU (draw plan, geometry
shader, read-back: one stage) against its planes. Nothing is assumed
about this machine; a stage never measured has no prediction (``None``), and
the scheduler then probes (``docs/viewer.md``, "The scheduler").

Where a view is sliced (:meth:`CostModel.slicing_for`): on the CPU until its
frames are known, then once on the GPU to measure it, then on whichever device
the fits say fits more planes in the budget.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

#: Samples each stage's fit remembers (older ones are forgotten, so the fit
#: follows a machine whose load changes).
COST_WINDOW = 24


class LinearCost:
    """``seconds = fixed + per_unit * units`` fitted to recent samples.

    With samples at a single ``units`` value (or one sample) the line goes
    through the origin (all the time is per unit): it over-predicts larger
    frames when a fixed part exists, which errs on the side of the budget
    when the scheduler raises the plane count.
    """

    def __init__(self, window=COST_WINDOW):
        self.samples = deque(maxlen=int(window))
        self._fit = None

    def __len__(self):
        return len(self.samples)

    def add(self, units, seconds):
        """Record one measurement (``units`` >= 0, ``seconds`` >= 0; others are ignored)."""
        u, s = float(units), float(seconds)
        if np.isfinite(u) and np.isfinite(s) and u >= 0 and s >= 0:
            self.samples.append((u, s))
            self._fit = None

    @property
    def coefficients(self):
        """(fixed, per_unit) seconds, or None before any sample."""
        if not self.samples:
            return None
        if self._fit is None:
            u, s = np.array(self.samples).T
            spread = float(u.max() - u.min())
            self._origin = len(u) < 3 or spread <= 0.2 * max(float(u.mean()), 1e-12)
            if self._origin:
                fixed, per = 0.0, float(s.sum() / max(u.sum(), 1e-12))
            else:
                per, fixed = np.polyfit(u, s, 1)
                if fixed < 0:          # no negative fixed cost: through the origin
                    fixed, per = 0.0, float((u * s).sum() / (u * u).sum())
                elif per < 0:          # no negative marginal cost: a constant
                    fixed, per = float(s.mean()), 0.0
            self._fit = (float(fixed), float(per))
        return self._fit

    @property
    def through_origin(self) -> bool:
        """Whether the fit goes through the origin (samples at about one size): it
        then over-predicts every larger size when a fixed part exists."""
        return self.coefficients is not None and self._origin

    @property
    def largest(self) -> float:
        """The largest ``units`` sampled (0 before any sample)."""
        return max((u for u, _ in self.samples), default=0.0)

    def predict(self, units):
        """Predicted seconds for ``units``, or None before any sample."""
        c = self.coefficients
        return None if c is None else c[0] + c[1] * float(units)

    def units_within(self, seconds):
        """The most units predicted to fit in ``seconds`` (inf for a zero
        marginal cost, None before any sample)."""
        c = self.coefficients
        if c is None:
            return None
        fixed, per = c
        if per <= 0:
            return float("inf") if fixed <= seconds else 0.0
        return max((seconds - fixed) / per, 0.0)


class DrawCost:
    """``seconds = fixed + per_triangle * triangles + per_plane * planes``,
    non-negative least squares over recent samples (scipy's ``nnls``).

    With fewer than three samples, or all at about one size, all the time is
    per triangle (through the origin), as :class:`LinearCost` does. Frames of one view
    have about the same triangles per plane, which cannot tell the two costs
    apart: ``pinned`` samples (the probe's: the same planes with fewer
    triangles) are kept in every fit, however many frames follow.
    """

    def __init__(self, window=COST_WINDOW):
        self.samples = deque(maxlen=int(window))
        self.pinned = deque(maxlen=int(window))
        self._fit = None

    def __len__(self):
        return len(self.samples) + len(self.pinned)

    def add(self, triangles, planes, seconds, *, pinned=False):
        t, p, s = float(triangles), float(planes), float(seconds)
        if all(np.isfinite(v) and v >= 0 for v in (t, p, s)):
            (self.pinned if pinned else self.samples).append((t, p, s))
            self._fit = None

    @property
    def coefficients(self):
        """(fixed, per_triangle, per_plane) seconds, or None before any sample."""
        if not len(self):
            return None
        if self._fit is None:
            t, p, s = np.array(list(self.samples) + list(self.pinned)).T
            narrow = all(float(x.max() - x.min()) <= 0.2 * max(float(x.mean()), 1e-12)
                         for x in (t, p))
            self._origin = len(s) < 3 or narrow
            if self._origin:           # one size: all per triangle (errs high for more)
                self._fit = (0.0, float(s.sum() / max(t.sum(), 1e-12)), 0.0)
            else:
                from scipy.optimize import nnls
                a = np.column_stack([np.ones_like(t), t, p])
                scale = np.maximum(a.max(axis=0), 1e-12)
                x, _ = nnls(a / scale, s)
                x = x / scale
                self._fit = (float(x[0]), float(x[1]), float(x[2]))
        return self._fit

    @property
    def through_origin(self) -> bool:
        """Whether the fit is all per triangle through the origin (samples at about
        one size): it then over-predicts every larger frame of the same triangles
        per plane."""
        return self.coefficients is not None and self._origin

    def predict(self, triangles, planes):
        c = self.coefficients
        return None if c is None else c[0] + c[1] * float(triangles) + c[2] * float(planes)

    def triangles_within(self, seconds, planes):
        """The most triangles of ``planes`` planes predicted to draw within
        ``seconds`` (inf for a zero cost per triangle, None before any sample;
        0 when the planes alone take longer)."""
        c = self.coefficients
        if c is None:
            return None
        rest = seconds - c[0] - c[2] * float(planes)
        if rest <= 0:
            return 0.0
        return float("inf") if c[1] <= 0 else rest / c[1]


@dataclass
class CostModel:
    """The stages of a frame, each a :class:`LinearCost`.

    Attributes
    ----------
    slice : LinearCost
        Slicing, against planes sliced (the fixed part is the projection and
        z-region assignment of the whole mesh).
    draw : DrawCost
        Upload, draw and read-back, against triangles and planes drawn.
    encode : dict of LinearCost
        Image encoding per format (``"jpeg"``, ``"png"``), against pixels.
    decimate : LinearCost
        Building LoD records and cutting one level, against input triangles.
    triangles_per_plane : float or None
        Of the most recent stack: predicts the triangles of a plane count.
    gpu : LinearCost
        A view sliced and drawn on the GPU (draw plan, draw, read-back), against
        its planes.
    gpu_available : bool or None
        Whether this renderer can slice on the GPU (None: not tried yet).
    """

    slice: LinearCost = None
    draw: DrawCost = None
    encode: dict = None
    decimate: LinearCost = None
    triangles_per_plane: float | None = None
    gpu: LinearCost = None
    gpu_available: bool | None = None

    def __post_init__(self):
        self.slice = self.slice or LinearCost()
        self.draw = self.draw or DrawCost()
        self.encode = self.encode or {"jpeg": LinearCost(), "png": LinearCost()}
        self.decimate = self.decimate or LinearCost()
        self.gpu = self.gpu or LinearCost()

    @property
    def known(self) -> bool:
        """Whether a whole interactive frame can be predicted."""
        return len(self.slice) > 0 and len(self.draw) > 0 and \
            self.triangles_per_plane is not None

    def frame(self, planes, *, triangles=None, encoder="jpeg", pixels=0, sliced=None):
        """Predicted seconds of a frame of ``planes`` planes (None if unknown).

        ``sliced``: planes that must be sliced (default all; 0 when a stack is reused).
        """
        if not self.known:
            return None
        tri = self.triangles_per_plane * planes if triangles is None else triangles
        sliced = planes if sliced is None else sliced
        t = (self.slice.predict(sliced) if sliced else 0.0) + self.draw.predict(tri, planes)
        enc = self.encode.get(encoder)
        if enc is not None and len(enc):
            t += enc.predict(pixels)
        return t

    def planes_within(self, seconds, *, encoder="jpeg", pixels=0):
        """The most planes a freshly sliced frame may have to take at most
        ``seconds`` (None if unknown)."""
        if not self.known:
            return None
        s0, s1 = self.slice.coefficients
        d0, d1, dp = self.draw.coefficients
        enc = self.encode.get(encoder)
        e = enc.predict(pixels) if enc is not None and len(enc) else 0.0
        per = s1 + d1 * self.triangles_per_plane + dp
        rest = seconds - s0 - d0 - e
        if per <= 0:
            return float("inf") if rest >= 0 else 0.0
        return max(rest / per, 0.0)

    def gpu_planes_within(self, seconds, *, encoder="jpeg", pixels=0):
        """The most planes a frame sliced on the GPU may have to take at most
        ``seconds`` (None before one was measured)."""
        if len(self.gpu) == 0:
            return None
        enc = self.encode.get(encoder)
        e = enc.predict(pixels) if enc is not None and len(enc) else 0.0
        return self.gpu.units_within(seconds - e)

    def slicing_for(self, seconds, *, encoder="jpeg", pixels=0):
        """``(device, planes)``: where a new view is sliced and the most planes
        predicted within ``seconds`` there (planes None: nothing known yet).

        ``"cpu"`` while the GPU cannot slice or the CPU's frames are not known
        yet; ``"gpu"`` once to measure it (at the CPU's plane count); then the
        device whose fits allow more planes (the CPU on a tie)."""
        cpu = self.planes_within(seconds, encoder=encoder, pixels=pixels)
        if self.gpu_available is False or cpu is None:
            return "cpu", cpu
        gpu = self.gpu_planes_within(seconds, encoder=encoder, pixels=pixels)
        if gpu is None:
            return "gpu", cpu
        return ("gpu", gpu) if gpu > cpu else ("cpu", cpu)

    @property
    def bounds_larger(self) -> bool:
        """Whether slicing and drawing were measured at about one size only: their
        fits then bound every larger frame from above (a fixed part they cannot
        see is charged to each plane)."""
        return self.known and self.slice.through_origin and self.draw.through_origin

    def redraw(self, triangles, planes, *, encoder="jpeg", pixels=0):
        """Predicted seconds of a redraw (no slicing), or None."""
        if len(self.draw) == 0:
            return None
        enc = self.encode.get(encoder)
        e = enc.predict(pixels) if enc is not None and len(enc) else 0.0
        return self.draw.predict(triangles, planes) + e

    def triangles_within(self, seconds, planes, *, encoder="jpeg", pixels=0):
        """The most triangles a redraw of ``planes`` planes may have within ``seconds``."""
        if len(self.draw) == 0:
            return None
        enc = self.encode.get(encoder)
        e = enc.predict(pixels) if enc is not None and len(enc) else 0.0
        return self.draw.triangles_within(seconds - e, planes)


__all__ = ["COST_WINDOW", "LinearCost", "DrawCost", "CostModel"]
