"""The viewer's ΔE quality: the planes predicted for a mean CIEDE2000 target, from
the refinement's own passes (a mixin of :class:`~slicer.viewer.frames.FrameMaker`).

Each pass keeps the previous pass's planes and adds as many between them, so
two passes are nested pilots as in :mod:`slicer.planes.quality`: their mean ΔE ``d``
gives the finer one's, ``d / sqrt(m^(2p) - 1)`` for ``m`` times the planes, and
``ΔE ∝ n^-p`` the planes for the target (``docs/viewer.md``, ``docs/quality.md``).
"""

from __future__ import annotations

import numpy as np

from ..constants import QUALITY_ORDER, QUALITY_PILOT_START

#: Pixels (at most) of the two passes compared to predict a ΔE target's planes.
DELTA_E_PIXELS = 65_536

#: Re-plans a ΔE target may make in one view (each slices the new ladder's top).
DELTA_E_REPLANS = 3


class DeltaETarget:
    """``de_want`` (planes the target needs, the last prediction) and ``de_pred``
    ((predicted ΔE, planes) of a pass of the current view), kept by the frame maker."""

    de_want = None
    de_pred = None
    de_replans = 0

    def _still_pilot(self, job, request, check):
        """No two passes of this view told its ΔE (the passes were skipped): draw
        the target slices and every other plane of them, and predict from those."""
        lad = self.ladder
        if lad.n < 2 * QUALITY_PILOT_START or self.bounds is not None:
            return
        last = self.last
        if last is not None and last[:3] == (job.look_v, 0, False):
            fine = last[5]
        else:
            self._draw(self.stack, request, request.view, check)
            fine = self._rgba
        half = self._every(2)
        self._draw(half, request, request.view, check)
        self._predict_delta_e(self._rgba, fine, half.n_planes, self.stack.n_planes, request)

    def _predict_delta_e(self, coarse, fine, n0, n1, request):
        """A ΔE target's planes from two passes of one view (the finer keeping the
        coarser's planes): their mean CIEDE2000 gives the finer one's error,
        ``ΔE = d / sqrt(m^(2p) - 1)`` for ``m`` times the planes, and ``ΔE ∝ n^-p``
        the planes for the target (:mod:`slicer.planes.quality`, ``docs/quality.md``);
        stored in :attr:`de_want` (the next refinement re-plans to it); the
        still's predicted ΔE is :meth:`de_still`."""
        from ..planes.quality import pilot_delta_e, predicted_delta_e
        if n0 < QUALITY_PILOT_START or n1 <= n0:
            return
        h, w = fine.shape[:2]
        k = max(1, int(np.ceil(np.sqrt(h * w / DELTA_E_PIXELS))))
        d = pilot_delta_e(coarse[::k, ::k], fine[::k, ::k], background=request.background)
        de = predicted_delta_e(float(d.mean()) if d.size else 0.0, n1 / n0, 1.0,
                               QUALITY_ORDER)
        want = n1 * (de / request.delta_e) ** (1.0 / QUALITY_ORDER) if de > 0 else n1
        self.de_want = max(2, int(np.ceil(want)))
        self.de_pred = (de, n1)

    def de_still(self):
        """Predicted mean ΔE of the view's still (its ladder's ``n`` planes), or None."""
        pred, lad = self.de_pred, self.ladder
        if pred is None or lad is None:
            return None
        return pred[0] * (pred[1] / lad.n) ** QUALITY_ORDER


__all__ = ["DeltaETarget", "DELTA_E_PIXELS", "DELTA_E_REPLANS"]
