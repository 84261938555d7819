"""The front door's blending modes and shading (:func:`slicer.render` with
``blending=`` other than ``"composite"`` or ``shade=True``): which options, and
which paths render them (``docs/optics.md`` sections 8 and 9)."""

from __future__ import annotations

import time

from ..errors import RenderError
from .blending import Lighting, check_blending, check_lighting, triangle_shading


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


def refuse(blending, lighting, **paths):
    """One line for a path that does not render these options yet (``paths``:
    ``name=given``)."""
    what = f"blending={blending!r}" if lighting is None else "shade=True"
    for name, given in paths.items():
        if given:
            raise RenderError(f"{what} is not supported with {name.replace('_', ' ')} yet")


def render_variant(mesh, stack, view, tf, regions, gl, *, size, field, clip, method,
                   backend, lod, memory_budget, stream, blending, lighting, meta,
                   slicing="cpu", **kw):
    """:func:`slicer.render`'s frame in a blending mode or shaded: CPU slicing
    (streamed when the budget asks, for blending), ``lod`` (blending only), then
    the GL or software compositor with the same state and lighting."""
    from ..slicing import slice_mesh
    from .software import composite_stack
    if lighting is not None:
        refuse(blending, lighting, a_SliceStack=stack is not None and mesh is None,
               lod=lod is not None, slicing_gpu=slicing != "cpu")
    if slicing != "cpu":
        if gl is None:
            raise RenderError("slicing='gpu' needs the OpenGL renderer")
        refuse(blending, lighting, lod=lod is not None, a_SliceStack=stack is not None)
        res = gl.render_gpu_variant(mesh, view, regions, tf, blending=blending, field=field,
                                    clip=clip, **kw)
        return res.with_slicing(res.seconds["slice"], **meta)
    if stack is None and lod is None:
        from .stream import plan_stream, render_streamed
        plan = plan_stream(mesh, view, regions, field=field, clip=view.clip_range(clip),
                           method=method, backend=backend, budget=memory_budget, stream=stream)
        if plan.streamed:
            res = render_streamed(plan, gl, tf, size, blending=blending, lighting=lighting,
                                  **kw)
            return res.with_slicing(res.seconds["slice"], **meta, blending=blending)
    t_slice = 0.0
    if stack is None:
        t0 = time.perf_counter()
        if lod is not None:
            from lod.reuse import level_for_render
            stack, _ = level_for_render(mesh, view, regions, lod, field=field, method=method,
                                        clip=view.clip_range(clip), backend=backend)
        else:
            stack = slice_mesh(mesh, view, regions, field=field, method=method,
                               clip=view.clip_range(clip), backend=backend)
        t_slice = time.perf_counter() - t0
    shading, t0 = None, time.perf_counter()
    if lighting is not None:   # each triangle's tet and its lighting: seconds["shade"]
        shading = triangle_shading(stack, mesh, view, tf, lighting, field)
    t_shade = time.perf_counter() - t0
    if gl is not None:
        res = gl.render_stack(stack, view, tf, blending=blending, shading=shading, **kw)
    else:
        res = composite_stack(stack, view, tf, size, blending=blending, shading=shading, **kw)
    res = res.with_slicing(t_slice, stack=stack, blending=blending,
                           shade=lighting is not None, **meta)
    if lighting is not None:
        res.seconds["shade"] = t_shade
        res.seconds["total"] += t_shade
    return res
