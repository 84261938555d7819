"""The ``"smooth"`` TF mode: the control points' piecewise-linear interpolation
convolved with a Gaussian. It stays within its bound of ``"linear"`` (and tends to
it as the width goes to 0), its derivative in ``t`` is continuous where
``"linear"``'s jumps, and its image tends to the linear mode's image."""

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

import slicer
import slicer.diff as sd
from slicer.diff.tf import DEFAULT_SMOOTHING, TFModel
from slicer.colour.transfer import _piecewise_linear

from _meshes import box_mesh

PHI0 = 1.0 / np.sqrt(2.0 * np.pi)        # the standard normal density at 0
FIXTURE = [HealthCheck.function_scoped_fixture]   # x64: set and restored per example's test


def _kinks(xp, fp):
    """(k,) slope changes at the control points (zero slope outside)."""
    s = np.diff(fp) / np.diff(xp)
    return np.diff(np.concatenate([[0.0], s, [0.0]]))


@st.composite
def control_points(draw):
    """Distinct sorted positions in [0, 1] and values of one channel."""
    k = draw(st.sampled_from([3, 6]))        # two shapes: each new shape compiles anew
    gaps = np.array(draw(st.lists(st.floats(0.05, 1.0), min_size=k + 1, max_size=k + 1)))
    xp = np.cumsum(gaps)[:-1] / gaps.sum()
    fp = np.array(draw(st.lists(st.floats(0.0, 3.0), min_size=k, max_size=k)))
    return xp, fp


def _tf(xp, fp):
    grey = [(x, (0.5, 0.5, 0.5)) for x in xp]
    return slicer.TransferFunction(grey, tuple(zip(xp, fp)), (0.0, 1.0))


@settings(max_examples=40, deadline=None, suppress_health_check=FIXTURE)
@given(cp=control_points(), sigma=st.floats(1e-4, 0.1))
def test_within_its_bound_of_linear(x64, cp, sigma):
    """|smooth - linear| <= sigma phi(0) sum |slope changes| everywhere, on and
    beyond [0, 1]: each smoothed ramp exceeds its ramp by at most sigma phi(0)."""
    xp, fp = cp
    t = np.linspace(-0.3, 1.3, 1601)
    params = {"colors": jnp.full((len(xp), 3), 0.5), "opacity": jnp.asarray(fp)}
    _, a = TFModel(_tf(xp, fp), "smooth", smoothing=sigma).classify(jnp.asarray(t), params)
    lin = _piecewise_linear(np.clip(t, 0, 1), xp, fp[:, None])[:, 0]
    bound = sigma * PHI0 * np.abs(_kinks(xp, fp)).sum()
    err = np.abs(np.asarray(a) - lin)
    assert err.max() <= bound * (1 + 1e-9) + 1e-12
    # far from every control point the two agree to the Gaussian's tail
    far = np.min(np.abs(t[:, None] - xp[None]), axis=1) > 10 * sigma
    assert np.all(err[far] <= 1e-12 + 1e-9 * np.abs(lin[far]))


@settings(max_examples=20, deadline=None, suppress_health_check=FIXTURE)
@given(cp=control_points(), sigma=st.floats(1e-3, 0.05))
def test_derivative_is_continuous_where_linear_jumps(x64, cp, sigma):
    """Across each control point the smooth mode's d/dt changes by at most
    2 eps max|f''| (<= 2 eps phi(0) sum|kinks| / sigma); the linear mode's jumps
    by the kink there."""
    xp, fp = cp
    tf = _tf(xp, fp)
    params = {"colors": jnp.full((len(xp), 3), 0.5), "opacity": jnp.asarray(fp)}
    kinks = _kinks(xp, fp)
    eps = 1e-3 * sigma
    for mode, kw in (("smooth", {"smoothing": sigma}), ("linear", {})):
        m = TFModel(tf, mode, **kw)
        t = jnp.asarray(np.stack([xp + eps, xp - eps]))
        d = jax.jvp(lambda u: m.classify(u, params)[1], (t,), (jnp.ones_like(t),))[1]
        inside = (xp > 2 * eps) & (xp < 1 - 2 * eps)     # the linear mode clamps at 0, 1
        jump = np.asarray(d[0] - d[1])
        if mode == "smooth":
            assert np.all(np.abs(jump) <= 2 * eps * PHI0 * np.abs(kinks).sum() / sigma + 1e-9)
        else:
            assert np.allclose(jump[inside], kinks[inside], rtol=1e-6, atol=1e-9)


def test_steps_and_constants(x64):
    """A step (two equal positions) becomes Phi((t - x) / sigma); equal control
    values stay that constant everywhere."""
    tf = slicer.TransferFunction(((0, "red"), (0.4, "red"), (0.4, "blue"), (1, "blue")),
                                 ((0, 0.7), (1, 0.7)), (0.0, 1.0))
    sigma = 0.03
    m = TFModel(tf, "smooth", smoothing=sigma)
    t = jnp.linspace(-0.5, 1.5, 401)
    rgb, a = m.classify(t, sd.tf_params(tf))
    assert np.allclose(np.asarray(a), 0.7, rtol=0, atol=1e-14)
    from scipy.stats import norm
    step = norm.cdf((np.asarray(t) - 0.4) / sigma)
    assert np.allclose(np.asarray(rgb[:, 0]), 1.0 - step, atol=1e-12)   # red -> blue
    assert np.allclose(np.asarray(rgb[:, 2]), step, atol=1e-12)


def test_image_tends_to_the_linear_modes():
    """At a vanishing width the image is the linear mode's (and within 2/255 of the
    software compositor's); at the default width it differs, by a bounded amount."""
    mesh = box_mesh((3, 3, 3), jitter=0.2)
    tf = slicer.TransferFunction(((0, "navy"), (0.5, "gold"), (1, "white")),
                                 ((0, 0.0), (0.5, 3.0), (1, 1.5)), mesh.scalar_range(),
                                 unit_distance=0.5)
    kw = dict(regions=8, size=(24, 20), tf=tf, block=4)
    lin = sd.make_renderer(mesh, mode="linear", **kw)
    ref = np.asarray(lin(lin.field_values, lin.params))
    assert ref[..., 3].max() > 0.3
    diffs = []
    for sigma in (1e-6, 1e-3, DEFAULT_SMOOTHING):
        r = sd.make_renderer(mesh, mode="smooth", smoothing=sigma, **kw)
        assert r.tf_model.smoothing == sigma
        diffs.append(np.abs(np.asarray(r(r.field_values, r.params)) - ref).max())
    assert diffs[0] <= 1e-5
    assert diffs[0] <= diffs[1] <= diffs[2]
    assert 1e-4 < diffs[2] < 0.1
    assert sd.make_renderer(mesh, mode="smooth", **kw).tf_model.smoothing == DEFAULT_SMOOTHING
