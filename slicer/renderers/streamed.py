"""A frame rendered window by window within a memory budget: the renderer of
:mod:`.stream` (:class:`.protocol.Renderer`)."""

from __future__ import annotations

from .result import RenderResult
from .stream import plan_stream, render_streamed

__all__ = ["StreamedRenderer", "plan_for"]


class StreamedRenderer:
    """A frame sliced, drawn and freed window by window (:mod:`.stream`)."""

    name = "streamed"

    def __init__(self, d, plan):
        self.drawer, self.plan = d, plan

    def render(self, frame) -> RenderResult:
        res = render_streamed(self.plan, self.drawer, frame.tf, frame.image.size,
                              background=frame.image.background,
                              opacity_model=frame.image.opacity_model,
                              corrected_lut=frame.execution.corrected_lut,
                              blending=frame.image.blending, lighting=frame.image.lighting)
        return res.with_meta(tf=frame.tf, view=frame.view, regions=frame.regions,
                             scene=frame.scene)


def plan_for(frame):
    """The streaming plan of ``frame`` (:func:`.stream.plan_stream`)."""
    ex = frame.execution
    return plan_stream(frame.mesh, frame.view, frame.regions, field=frame.field,
                       clip=frame.view.clip_range(frame.clip), method=frame.method,
                       backend=ex.backend, budget=ex.memory_budget, stream=ex.stream)


