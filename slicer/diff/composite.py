"""Compositing in JAX: gather, interpolate, classify and composite the layers of
:class:`~.raster.Fragments`, in blocks of layers under ``jax.checkpoint``.

The layers are composited front to back, ``C += T c alpha``, ``T *= 1 - alpha``
(``A = 1 - T``), which is the back-to-front *over* of ``docs/optics.md``
rearranged: ``C = sum_k c_k alpha_k prod_{j<k} (1 - alpha_j)``. A layer's pixels
are distinct, so its update gathers ``T`` at its fragments and scatter-adds
``(T alpha c, -T alpha)`` there: work in the layer's fragments, not the image's
pixels, forward and backward. Each block of layers is a step of ``lax.scan``
whose body is checkpointed, so a gradient keeps one (h * w, 4) image per block
and recomputes the block's fragments, instead of keeping every fragment's
intermediate values.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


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


def spread_padding(pixel, n_pixels):
    """``pixel`` (..., F) with its padding (``>= n_pixels``) moved to distinct dump
    slots ``n_pixels + slot``, so that every layer's indices are unique (its live
    pixels are distinct, :func:`~.raster.fragments`) and a layer's update is one
    gather and one scatter of its fragments, not of the whole image."""
    pixel = np.asarray(pixel)
    slots = n_pixels + np.arange(pixel.shape[-1], dtype=pixel.dtype)
    return np.where(pixel >= n_pixels, slots, pixel).astype(pixel.dtype)


def composite(vt, frags, tf_model, params, *, n_pixels, opacity_model):
    """Premultiplied (n_pixels, 4) image of blocked fragments.

    Parameters
    ----------
    vt : (v,) float
        Normalised scalar of every slice vertex.
    frags : dict
        ``pixel`` (nb, B, F) int (:func:`spread_padding`: unique within a layer),
        ``corners`` (nb, B, F, 3) int, ``bary`` (nb, B, F, 3) float, ``ds``
        (nb, B, F) float: ``Fragments`` in blocks.
    tf_model : TFModel
    params : dict
        :func:`~.tf.tf_params` pytree.
    n_pixels : int
    opacity_model : {"exponential", "vtk-image"}
    """
    dtype = vt.dtype
    inv_u = 1.0 / jnp.asarray(params["unit_distance"], dtype)
    n_slots = frags["pixel"].shape[-1]
    unique = {"unique_indices": True, "mode": "promise_in_bounds"}

    def layer(image, pix, t, ds):
        # image: (n_pixels + F, 4) rows (C, T); C += T alpha c, T -= T alpha
        rgb, a = tf_model.classify(t, params)
        alpha = slab_alpha(a, ds * inv_u, opacity_model)
        t_alpha = (image.at[pix, 3].get(**unique) * alpha)[:, None]
        return image.at[pix].add(jnp.concatenate([t_alpha * rgb, -t_alpha], axis=1), **unique)

    def step(image, xs):
        return layer(image, *xs), None

    @jax.checkpoint
    def block(image, xs):
        # the block's fragments' scalars in one gather: its transpose (the field's
        # cotangent) is one scatter per block, not one per layer of the scan
        pix, cor, bar, ds = xs
        t = jnp.sum(bar * vt[cor], axis=-1)
        return jax.lax.scan(step, image, (pix, t, ds))[0], None

    init = jnp.zeros((n_pixels + n_slots, 4), dtype).at[:, 3].set(1.0)
    xs = (frags["pixel"], frags["corners"], frags["bary"].astype(dtype),
          frags["ds"].astype(dtype))
    image, _ = jax.lax.scan(block, init, xs)
    return jnp.concatenate([image[:n_pixels, :3], 1.0 - image[:n_pixels, 3:]], axis=1)
