"""Compositing in JAX: gather, interpolate, classify and composite the layers of
:class:`~.raster.Fragments`, in blocks of layers under ``jax.checkpoint``.

The layers are composited front to back, ``C += T c alpha``, ``T *= 1 - alpha``
(``A = 1 - T``), which is the back-to-front *over* of ``docs/optics.md``
rearranged: ``C = sum_k c_k alpha_k prod_{j<k} (1 - alpha_j)``. Each block of
layers is a step of ``lax.scan`` whose body is checkpointed, so a gradient keeps
one (h * w, 4) image per block and recomputes the block's fragments, instead of
keeping every fragment's intermediate values.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def slab_alpha(opacity, r, model):
    """Per-fragment slab opacity, ``r = ds / unit_distance`` (``transfer.slab_alpha``)."""
    if model == "exponential":
        return -jnp.expm1(-opacity * r)
    opaque = opacity >= 1.0
    safe = jnp.where(opaque, 0.0, opacity)
    return jnp.where(opaque & (r > 0), 1.0, 1.0 - jnp.power(1.0 - safe, r))


def vertex_t(field_values, edge_a, edge_b, weight, scale, offset):
    """(v,) normalised, unclamped scalar of every slice vertex: the field
    interpolated along the vertex's edge, ``(1 - w) f[a] + w f[b]``."""
    s = (1.0 - weight) * field_values[edge_a] + weight * field_values[edge_b]
    return s * scale + offset


def composite(vt, frags, tf_model, params, *, n_pixels, opacity_model):
    """Premultiplied (n_pixels, 4) image of blocked fragments.

    Parameters
    ----------
    vt : (v,) float
        Normalised scalar of every slice vertex.
    frags : dict
        ``pixel`` (nb, B, F) int, ``corners`` (nb, B, F, 3) int, ``bary``
        (nb, B, F, 3) float, ``ds`` (nb, B, F) float: ``Fragments`` in blocks.
    tf_model : TFModel
    params : dict
        :func:`~.tf.tf_params` pytree.
    n_pixels : int
    opacity_model : {"exponential", "vtk-image"}
    """
    dtype = vt.dtype
    inv_u = 1.0 / jnp.asarray(params["unit_distance"], dtype)

    def layer(carry, pix, cor, bar, ds):
        C, T = carry
        t = jnp.sum(bar * vt[cor], axis=-1)
        rgb, a = tf_model.classify(t, params)
        alpha = slab_alpha(a, ds * inv_u, opacity_model)
        dense_a = jnp.zeros(n_pixels + 1, dtype).at[pix].add(alpha)
        dense_c = jnp.zeros((n_pixels + 1, 3), dtype).at[pix].add(rgb * alpha[:, None])
        return C + T[:, None] * dense_c, T * (1.0 - dense_a)

    def step(carry, xs):
        return layer(carry, *xs), None

    @jax.checkpoint
    def block(carry, xs):
        return jax.lax.scan(step, carry, xs)[0], None

    init = (jnp.zeros((n_pixels + 1, 3), dtype), jnp.ones(n_pixels + 1, dtype))
    xs = (frags["pixel"], frags["corners"], frags["bary"].astype(dtype),
          frags["ds"].astype(dtype))
    (C, T), _ = jax.lax.scan(block, init, xs)
    return jnp.concatenate([C[:n_pixels], 1.0 - T[:n_pixels, None]], axis=1)
