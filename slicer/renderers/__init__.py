"""Images from meshes and slice stacks (the front door, :func:`slicer.render`, is
:mod:`slicer.pipeline.front`).

Renderers: :mod:`.gl` (OpenGL through moderngl, headless EGL; the only
module that imports moderngl, shaders in ``shaders/``), :mod:`.software` (the
NumPy compositor, its test oracle), :mod:`.reference` (the exact ray-cast
integral, the judge) and :mod:`.peers` (VTK's mappers, for comparison). All
return a :class:`RenderResult`. The optical model is ``docs/optics.md``.
"""

from __future__ import annotations

from ..images import load_png, save_png
from .result import RenderResult

__all__ = ["RenderResult", "save_png", "load_png"]
