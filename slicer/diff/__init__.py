"""Differentiable rendering with JAX (``docs/differentiable.md``).

>>> import jax, slicer.diff as sd
>>> render = sd.make_renderer("default", regions=16, size=(64, 64))
>>> image = render(render.field_values, render.params)          # (64, 64, 4) RGBA
>>> g = jax.grad(lambda f: render(f, render.params).sum())(render.field_values)

The slice stack and each plane's pixel coverage are computed once in NumPy;
``render(field_values, tf_params)`` is then a JAX function (gather,
interpolate, classify, composite) that ``jit``, ``grad``, ``vjp``, ``jvp`` and
``vmap`` take, exact for the fixed geometry.
"""

from .checks import DiffError
from .raster import Fragments, fragments
from .renderer import DiffRenderer, make_renderer
from .tf import TF_MODES, TFMode, TFModel, tf_params

__all__ = ["make_renderer", "tf_params", "DiffRenderer", "DiffError", "TFModel", "TFMode", "TF_MODES",
           "Fragments", "fragments"]
