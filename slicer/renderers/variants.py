"""The blending and lighting options of a frame: :func:`variant_options`, what
:func:`slicer.pipeline.frame.resolve` puts in :class:`~slicer.pipeline.frame.Image` (``blending``,
``lighting``); ``docs/optics.md`` sections 8 and 9."""

from __future__ import annotations

from ..errors import RenderError
from .blending import Lighting, check_blending, check_lighting

__all__ = ["variant_options"]


def variant_options(scene, blending=None, shade=None, ambient=None, diffuse=None,
                    specular=None, specular_power=None, gradient_opacity=None,
                    *, prefix="") -> tuple[str, Lighting | None]:
    """``(blending, lighting)``: the arguments over the scene's ``[transfer] blending``
    and ``[light]`` (None: not shaded). One line for a bad mode or lighting value.
    Lighting values without ``shade`` are ignored, as pyvista ignores them."""
    def pick(value, key):
        return value if value is not None or scene is None else getattr(scene, key, None)
    blending = check_blending(pick(blending, "blending") or "composite")
    shade = pick(shade, "shade")
    if shade is not None and not isinstance(shade, bool):
        raise RenderError(f"{prefix}shade must be True or False, got {shade!r}")
    if not shade:
        return blending, None
    return blending, check_lighting(pick(ambient, "ambient"), pick(diffuse, "diffuse"),
                                    pick(specular, "specular"),
                                    pick(specular_power, "specular_power"),
                                    pick(gradient_opacity, "gradient_opacity"),
                                    blending=blending, prefix=prefix)
