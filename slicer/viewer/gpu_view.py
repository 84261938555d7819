"""View frames sliced on the GPU (:mod:`slicer.renderers.gpu_slicing`), for the
viewer's GL thread (:class:`.frames.FrameMaker`): where the scheduler's measured
costs say the GPU fits more planes in the budget
(:meth:`.costs.CostModel.slicing_for`). Such a frame keeps no slices; the first
job that needs them (an edit, a refinement pass) slices the view's level on the
CPU (:meth:`.frames.FrameMaker.run`).
"""

from __future__ import annotations

import time

from ..planes.progressive import voronoi_spacing
from .scheduler import Result


class GpuViews:
    """The GPU view job of :class:`.frames.FrameMaker` (a mixin: it uses the maker's
    renderer, mesh and view state)."""

    def _gpu_allowed(self, request):
        """Whether a view of ``request`` may be sliced on the GPU: composite, no fixed
        decimation, not a time series (whose steps re-interpolate kept slices)."""
        return self.series is None and request.blending == "composite" and not (
            isinstance(request.lod, float) and request.lod > 0)

    def _view_gpu(self, job, request, view, ladder, tpp, check):
        """The view job sliced and drawn on the GPU (:mod:`slicer.renderers.gpu_slicing`,
        the same planes and slab widths as the CPU's frame): ``(rgba, result)``, or
        None when this context cannot slice on the GPU."""
        from ..errors import RenderError
        r = self._renderer(request.size)
        try:
            gpu = r.gpu_slicer()
        except RenderError:
            return None
        check()
        level = ladder.top
        regions = ladder.regions(level)
        spacing = voronoi_spacing(regions.planes, ladder.z_min, ladder.z_max) if level \
            else None
        t0 = time.perf_counter()
        out = gpu.slice_and_draw(self.mesh, view, regions, request.tf, field=request.field,
                                 clip=request.clip_depths(ladder),
                                 opacity_model=request.opacity_model, count_triangles=True,
                                 spacing=spacing)
        rgba = r.readback()
        seconds = time.perf_counter() - t0
        self.view_v, self.ladder, self.stack, self.level = job.view_v, ladder, None, level
        self.lod_stack = self.lod_reduction = self.bounds = None
        self.plan_tpp, self.replanned = tpp, False
        self.de_replans, self.de_pred = 0, None
        self.gpu_view, self._rgba = True, rgba
        tri, planes = int(out["n_triangles"]), int(out["n_planes"])
        return rgba, Result(True, level, level, ladder.n, planes, tri, 0, {"gpu": seconds},
                            tri / planes if tri and planes else None, None)
