"""The differentiable renderer's error type and its input checks."""

from __future__ import annotations

import jax
import numpy as np

from ..errors import SlicerError
from ..types import ArrayLike


class DiffError(SlicerError, ValueError):
    """Bad input to :mod:`slicer.diff`: a field or TF pytree of the wrong shape or
    structure, NaN values, an unsupported option."""


def check_field(values: ArrayLike, n_points: int) -> None:
    """One clear error unless ``values`` is an (n_points,) or (batch, n_points)
    real array with finite values (checked when concrete: inside ``jit`` the
    values are abstract and only the shape is checked)."""
    shape = tuple(np.shape(values))
    if len(shape) != 1 or shape[0] != n_points:
        raise DiffError(f"field_values has shape {shape}; this renderer's mesh needs "
                        f"({n_points},) (vmap the renderer for a batch)")
    if isinstance(values, jax.core.Tracer):
        return
    v = np.asarray(values)
    if not np.issubdtype(v.dtype, np.number) or np.iscomplexobj(v):
        raise DiffError(f"field_values must be real numbers, got dtype {v.dtype}")
    bad = ~np.isfinite(v)
    if bad.any():
        raise DiffError(f"field_values has {int(bad.sum())} NaN or infinite values "
                        f"(first at point {int(np.flatnonzero(bad)[0])})")
