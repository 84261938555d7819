"""Transfer functions as differentiable JAX functions of their control values.

The positions of the control points, the scalar range and the colour space are
fixed (they shape the function); what varies is the pytree of
:func:`tf_params`: the colour values ``colors`` (kc, 3), the opacity values
``opacity`` (ko,) and the ``unit_distance``. Two modes classify a normalised
scalar ``t``:

* ``"lut"`` (the default): the renderers' own classification (``docs/optics.md``,
  section 2), linear interpolation of the ``n``-node lookup table, whose nodes
  are the control points' piecewise-linear interpolation; the table is a fixed
  linear map of the control values, so the forward image is the software
  compositor's and the gradient is exact for it.
* ``"linear"``: linear interpolation between the control points themselves,
  without the table; the same function except within one LUT cell of a control
  point, with kinks only at the control points (not at every LUT node).
* ``"smooth"``: the ``"linear"`` function convolved with a Gaussian of standard
  deviation ``smoothing`` (in units of the normalised range, default
  :data:`DEFAULT_SMOOTHING`), in closed form: a sum of smoothed ramps
  ``sigma phi(u / sigma) + u Phi(u / sigma)`` (and smoothed steps ``Phi`` where two
  control points coincide). It is infinitely differentiable in ``t`` and linear
  in the control values, so the image's derivatives with respect to the field
  and the TF are continuous; it differs from ``"linear"`` by at most
  ``smoothing / sqrt(2 pi)`` times the sum of the slope changes (and tends to it
  as ``smoothing`` -> 0). It needs no clamp: the control points lie in [0, 1] and
  the function is constant outside them, up to the Gaussian's tail.

``"lut"`` and ``"linear"`` clamp ``t`` to [0, 1].
"""

from __future__ import annotations

from typing import Any, Literal, TypeAlias

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr

from ..constants import LUT_SIZE
from ..colour.transfer import TransferFunction, _piecewise_linear
from .checks import DiffError

#: Classification modes of :class:`TFModel`.
TF_MODES = ("lut", "linear", "smooth")
TFMode: TypeAlias = Literal["lut", "linear", "smooth"]

#: The ``"smooth"`` mode's default Gaussian width, in units of the normalised range.
DEFAULT_SMOOTHING = 0.02

#: Keys of the pytree :func:`tf_params` returns.
TF_KEYS = ("colors", "opacity", "unit_distance")


def tf_params(tf: TransferFunction) -> dict[str, jax.Array]:
    """The differentiable values of a transfer function, as a pytree.

    Parameters
    ----------
    tf : TransferFunction

    Returns
    -------
    dict
        ``colors`` (kc, 3) sRGB-encoded colour control values, ``opacity`` (ko,)
        opacity control values (per unit distance), ``unit_distance`` () — JAX
        arrays of the default float type.
    """
    if not isinstance(tf, TransferFunction):
        raise DiffError(f"tf_params needs a TransferFunction, got {type(tf).__name__}")
    return {"colors": jnp.asarray(tf.color_values), "opacity": jnp.asarray(tf.opacity_values),
            "unit_distance": jnp.asarray(np.asarray(tf.unit_distance, np.float64))}


class TFModel:
    """The fixed part of a transfer function and its JAX classification.

    Parameters
    ----------
    tf : TransferFunction
        With its range set; colours interpolated in sRGB.
    mode : {"lut", "linear", "smooth"}
    lut_size : int
    smoothing : float, optional
        The ``"smooth"`` mode's Gaussian standard deviation in units of the
        normalised range (> 0; default :data:`DEFAULT_SMOOTHING`); only for
        that mode.
    """

    def __init__(self, tf: TransferFunction, mode: TFMode = "lut",
                 lut_size: int = LUT_SIZE, smoothing: float | None = None) -> None:
        if mode not in TF_MODES:
            raise DiffError(f"unknown TF mode {mode!r}; choose from {', '.join(TF_MODES)}")
        if smoothing is not None and mode != "smooth":
            raise DiffError(f"smoothing applies to mode='smooth' only, not mode={mode!r}")
        if mode == "smooth":
            smoothing = DEFAULT_SMOOTHING if smoothing is None else smoothing
            try:
                ok = bool(np.isfinite(smoothing) and smoothing > 0)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise DiffError(f"smoothing must be a positive finite width (a fraction of "
                                f"the TF range), got {smoothing!r}")
            smoothing = float(smoothing)
        self.smoothing = smoothing
        if tf.color_space != "srgb":
            raise DiffError(f"differentiable TFs interpolate colours in srgb; this one uses "
                            f"{tf.color_space!r} (rebuild it with color_space='srgb')")
        self.tf, self.mode, self.lut_size = tf, mode, int(lut_size)
        self.scale, self.offset = tf.scale_offset()
        self.color_positions = tf.color_positions
        self.opacity_positions = tf.opacity_positions
        self.shapes = {"colors": (len(tf.colors), 3), "opacity": (len(tf.opacity),),
                       "unit_distance": ()}
        if mode == "lut":
            nodes = np.linspace(0.0, 1.0, self.lut_size)
            self.color_matrix = _interp_matrix(nodes, self.color_positions)
            self.opacity_matrix = _interp_matrix(nodes, self.opacity_positions)

    def check(self, params: Any) -> None:
        """One clear error for a pytree that is not :func:`tf_params`' shape, and
        (for concrete values) for non-finite or out-of-domain values."""
        if not isinstance(params, dict) or set(params) != set(TF_KEYS):
            got = sorted(params) if isinstance(params, dict) else type(params).__name__
            raise DiffError(f"tf_params must be a dict with keys {', '.join(TF_KEYS)} "
                            f"(slicer.diff.tf_params(tf)), got {got}")
        for key, shape in self.shapes.items():
            s = tuple(jnp.shape(params[key]))
            if s != shape:
                raise DiffError(f"tf_params[{key!r}] has shape {s}; this renderer's TF needs "
                                f"{shape}")
        for key in TF_KEYS:
            v = params[key]
            if isinstance(v, jax.core.Tracer):
                continue
            v = np.asarray(v, np.float64)
            if not np.all(np.isfinite(v)):
                raise DiffError(f"tf_params[{key!r}] has NaN or infinite values")
            if key == "opacity" and np.any(v < 0):
                raise DiffError("tf_params['opacity'] must be >= 0 (per unit distance); "
                                "optimise an unconstrained value through softplus")
            if key == "unit_distance" and v <= 0:
                raise DiffError("tf_params['unit_distance'] must be > 0")

    def classify(self, t: jax.Array, params: dict[str, Any]) -> tuple[jax.Array, jax.Array]:
        """(..., 3) colour and (...) opacity per unit distance at unclamped ``t``."""
        colors = jnp.asarray(params["colors"])
        opacity = jnp.asarray(params["opacity"])
        if self.mode == "smooth":
            dtype = jnp.result_type(colors, t)
            t = jnp.asarray(t, dtype)
            rgb = _smooth_interp(t, self.color_positions, colors.astype(dtype), self.smoothing)
            a = _smooth_interp(t, self.opacity_positions, opacity.astype(dtype)[:, None],
                               self.smoothing)[..., 0]
            return rgb, a
        t = jnp.clip(t, 0.0, 1.0)
        if self.mode == "lut":
            dtype = jnp.result_type(colors, t)
            table = jnp.concatenate(
                [jnp.asarray(self.color_matrix, dtype) @ colors.astype(dtype),
                 (jnp.asarray(self.opacity_matrix, dtype) @ opacity.astype(dtype))[:, None]],
                axis=1)
            v = _lut_lookup(table, t)
            return v[..., :3], v[..., 3]
        rgb = _control_interp(t, self.color_positions, colors)
        a = _control_interp(t, self.opacity_positions, opacity[:, None])[..., 0]
        return rgb, a


def _interp_matrix(t, positions) -> np.ndarray:
    """(n, k) float64: the piecewise-linear interpolation of ``k`` control values
    at ``t`` as a matrix (``transfer._piecewise_linear`` of the identity)."""
    return _piecewise_linear(t, positions, np.eye(len(positions)))


def _lut_lookup(table, t):
    """Linear interpolation of an (n, 4) table at clamped ``t`` (``optics.lut_lookup``)."""
    n = table.shape[0]
    u = t * (n - 1)
    i = jnp.minimum(jnp.floor(u), n - 2).astype(jnp.int32)
    f = (u - i)[..., None]
    return table[i] * (1.0 - f) + table[i + 1] * f


def _control_interp(t, xp, fp):
    """Linear interpolation of control values ``fp`` (k, c) at positions ``xp``
    (static, non-decreasing; an equal pair is a step), constant outside."""
    if len(xp) == 1:
        return jnp.broadcast_to(fp[0], t.shape + fp.shape[1:])
    xp = np.asarray(xp, np.float64)
    i = jnp.clip(jnp.searchsorted(jnp.asarray(xp, t.dtype), t, side="right") - 1, 0,
                 len(xp) - 2)
    x0, x1 = jnp.asarray(xp[:-1], t.dtype)[i], jnp.asarray(xp[1:], t.dtype)[i]
    w = x1 - x0
    f = jnp.where(w > 0, (t - x0) / jnp.where(w > 0, w, 1.0), 1.0)
    f = jnp.clip(f, 0.0, 1.0)[..., None]
    return fp[i] * (1.0 - f) + fp[i + 1] * f


def _smooth_interp(t, xp, fp, sigma):
    """The piecewise-linear interpolation of control values ``fp`` (k, c) at
    positions ``xp`` (static, non-decreasing; an equal pair is a step), constant
    outside, convolved with a Gaussian of standard deviation ``sigma``.

    The interpolant is ``fp[0] + sum_j (fp[j+1] - fp[j]) h_j(t)`` with the
    segment ramps ``h_j = (ramp(t - x_j) - ramp(t - x_{j+1})) / w_j`` (a step
    ``H(t - x_j)`` where ``w_j = 0``); the Gaussian turns ``ramp(u) = max(u, 0)``
    into ``sigma phi(u / sigma) + u Phi(u / sigma)`` and ``H`` into ``Phi``.
    """
    if len(xp) == 1:
        return jnp.broadcast_to(fp[0], t.shape + fp.shape[1:])
    xp = np.asarray(xp, np.float64)
    z = (t[..., None] - jnp.asarray(xp, t.dtype)) / sigma            # (..., k)
    cdf = ndtr(z)
    ramp = sigma * (z * cdf + jnp.exp(-0.5 * z * z) / np.sqrt(2.0 * np.pi))
    w = np.diff(xp)
    step = w <= 0
    h = jnp.where(jnp.asarray(step), cdf[..., :-1],
                  (ramp[..., :-1] - ramp[..., 1:]) / jnp.asarray(np.where(step, 1.0, w),
                                                                 t.dtype))
    return fp[0] + h @ (fp[1:] - fp[:-1])
