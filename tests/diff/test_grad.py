"""Gradients of slicer.diff against central finite differences, in float64.

Each test draws random directions ``d`` (for the field, for each TF value) and
compares the directional derivative from ``jax.jvp`` and from ``jax.vjp``
(``<grad, d>``) with ``(L(x + h d) - L(x - h d)) / 2h`` of a random linear
functional ``L`` of the image. The TF range is wider than the field's and the
step small, so no fragment crosses the clamp at t = 0, 1 or (with high
probability, fixed seeds) a LUT node, where the image has kinks. The smooth mode
has no kinks: its TF range is the field's own, so fragments sit at t = 0 and 1.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import slicer
import slicer.diff as sd
from slicer.model.view import View

from _meshes import box_mesh

RTOL = 1e-4          # the bound
STEP = 1e-6


def _renderer(mode, model="exponential", perspective=False):
    mesh = box_mesh((3, 3, 2), jitter=0.25, seed=1,
                    field=lambda p: np.sin(3 * p[:, 0]) + p[:, 1] * p[:, 2])
    lo, hi = mesh.scalar_range()
    pad = 0.0 if mode == "smooth" else 0.2 * (hi - lo)
    tf = slicer.TransferFunction(
        ((0, "navy"), (0.3, "teal"), (0.55, "gold"), (0.8, "crimson"), (1, "white")),
        ((0, 0.2), (0.4, 2.0), (0.7, 0.6), (1, 1.5)), (lo - pad, hi + pad),
        unit_distance=0.4)
    view = View.fit(mesh.bounds, direction=(0.3, -0.5, -1.0), projection="perspective"
                    if perspective else "parallel")
    return sd.make_renderer(mesh, view, regions=6, size=(18, 16), tf=tf, mode=mode,
                            opacity_model=model, block=4)


class Derivatives:
    """A loss, its jvp and its vjp, each compiled once."""

    def __init__(self, loss):
        self.loss = jax.jit(loss)
        self.jvp = jax.jit(lambda x, d: jax.jvp(loss, (x,), (d,))[1])
        self.vjp = jax.jit(lambda x: jax.vjp(loss, x)[1](jnp.ones(()))[0])


def _check(der, x, d):
    """Relative error of jvp and vjp against the central difference along d."""
    loss = der.loss
    fd = (loss(jax.tree.map(lambda a, b: a + STEP * b, x, d))
          - loss(jax.tree.map(lambda a, b: a - STEP * b, x, d))) / (2 * STEP)
    jvp = der.jvp(x, d)
    g = der.vjp(x)
    vjp = sum(jnp.vdot(a, b) for a, b in zip(jax.tree.leaves(g), jax.tree.leaves(d)))
    assert abs(float(fd)) > 1e-3           # a direction the image depends on
    for name, v in (("jvp", jvp), ("vjp", vjp)):
        rel = abs(float(v) - float(fd)) / abs(float(fd))
        assert rel <= RTOL, (name, float(v), float(fd), rel)


CONFIGS = [("lut", "exponential", False), ("linear", "vtk-image", True),
           ("smooth", "exponential", True)]


@pytest.fixture(scope="module", params=CONFIGS, ids=["lut-exponential-parallel",
                                                    "linear-vtkimage-perspective",
                                                    "smooth-exponential-perspective"])
def case(request):
    """A renderer in float64 and the derivatives of a random linear functional of
    its image with respect to (field, tf_params), compiled once for the module's
    tests (x64 is restored after the module)."""
    before = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    try:
        r = _renderer(*request.param)
        w = jnp.asarray(np.random.default_rng(7).normal(size=(16, 18, 4)))
        yield r, Derivatives(lambda x: jnp.sum(w * r(x[0], x[1])))
    finally:
        jax.config.update("jax_enable_x64", before)


def _zeros(x):
    return jax.tree.map(jnp.zeros_like, x)


@pytest.mark.slow
def test_field_gradient(case):
    r, der = case
    rng = np.random.default_rng(1)
    x = (jnp.asarray(r.field_values), r.params)
    assert x[1]["colors"].dtype == jnp.float64
    for _ in range(3):
        _check(der, x, (jnp.asarray(rng.normal(size=r.n_points)), _zeros(x[1])))


@pytest.mark.slow
def test_tf_gradient(case):
    r, der = case
    rng = np.random.default_rng(11)
    x = (jnp.asarray(r.field_values), r.params)
    for key in ("colors", "opacity", "unit_distance"):
        for _ in range(2):
            d = _zeros(x[1])
            d[key] = jnp.asarray(rng.normal(size=np.shape(x[1][key])))
            _check(der, x, (jnp.zeros(r.n_points), d))
    d = jax.tree.map(lambda v: jnp.asarray(rng.normal(size=np.shape(v))), x)
    _check(der, x, d)                     # field and TF at once


@pytest.mark.slow
def test_gradients_of_a_jitted_batch(x64):
    """grad through jit and vmap is the sum of the per-field gradients."""
    r = _renderer("lut")
    rng = np.random.default_rng(3)
    batch = jnp.asarray(r.field_values)[None] + 0.05 * jnp.asarray(
        rng.normal(size=(2, r.n_points)))
    loss = lambda fs: jnp.sum(jax.vmap(r, in_axes=(0, None))(fs, r.params) ** 2)  # noqa
    g = jax.jit(jax.grad(loss))(batch)
    one = jax.jit(jax.grad(lambda f: jnp.sum(r(f, r.params) ** 2)))
    for i in range(2):
        gi = one(batch[i])
        assert np.allclose(np.asarray(g[i]), np.asarray(gi), rtol=1e-10, atol=1e-12)
    assert float(jnp.abs(g).max()) > 0
