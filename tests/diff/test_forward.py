"""Forward images of slicer.diff against the software compositor and OpenGL."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import slicer
import slicer.diff as sd
from slicer.renderers.software import composite_stack
from slicer.model.view import View

from _meshes import box_mesh

TWO_LEVELS = 2 / 255            # the bound
F32_ATOL = 1e-5                 # what float32 vs float64 arithmetic leaves (optics.md 5)
SIZE = (40, 32)


@pytest.fixture(scope="module")
def default_renderer():
    return sd.make_renderer("default", regions=12, size=SIZE, block=4)


def test_equals_the_software_front_door(default_renderer):
    r = default_renderer
    img = np.asarray(r(r.field_values, r.params))
    ref = slicer.render("default", regions=12, size=SIZE, renderer="software").rgba
    assert img.shape == (SIZE[1], SIZE[0], 4)
    assert np.array_equal(img[..., 3] > 0, ref[..., 3] > 0)          # same coverage
    assert np.abs(img - ref).max() <= F32_ATOL < TWO_LEVELS
    assert ref[..., 3].max() > 0.2                                    # not an empty image


def test_equals_the_gl_image(default_renderer, gl_context):
    r = default_renderer
    img = np.asarray(r(r.field_values, r.params))
    gl = slicer.render("default", regions=12, size=SIZE, renderer="gl").rgba
    assert np.abs(img - gl).max() <= TWO_LEVELS
    assert np.abs(img - gl).max() <= F32_ATOL


@pytest.mark.parametrize("mode,atol", [("lut", F32_ATOL), ("linear", TWO_LEVELS)])
@pytest.mark.parametrize("model", ["exponential", "vtk-image"])
def test_perspective_models_and_modes(mode, atol, model):
    """A perspective view (per-pixel ray secant, near plane) and both opacity
    models; the linear mode differs from the LUT only near control points."""
    mesh = box_mesh((3, 3, 3), jitter=0.2)
    view = View.fit(mesh.bounds, direction=(1, 2, -3), projection="perspective",
                    view_angle=40)
    tf = slicer.preset("coolwarm").with_range(*mesh.scalar_range())
    tf = tf.__class__(tf.colors, ((0, 0.0), (0.5, 3.0), (1, 1.5)), tf.range,
                      unit_distance=0.5)
    r = sd.make_renderer(mesh, view, regions=9, size=(30, 26), tf=tf, mode=mode,
                         opacity_model=model, block=3)
    img = np.asarray(r(r.field_values, r.params))
    ref = composite_stack(r.stack, view, tf, (30, 26), opacity_model=model).rgba
    assert ref[..., 3].max() > 0.5
    assert np.abs(img - ref).max() <= atol


def test_another_field_is_the_restacked_image(default_renderer):
    """Rendering other field values equals slicing and compositing them anew."""
    r = default_renderer
    f = np.cos(3 * r.mesh.points[:, 0]) * 0.5 + 0.5
    img = np.asarray(r(jnp.asarray(f), r.params))
    ref = composite_stack(r.stack.with_scalars(r.stack.interpolate(r.mesh, f)), r.view,
                          r.tf, SIZE).rgba
    assert np.abs(img - ref).max() <= F32_ATOL


def test_layers_hold_distinct_pixels(default_renderer):
    fr = default_renderer.fragments
    for row in fr.pixel:
        live = row[row < fr.n_pixels]
        assert len(np.unique(live)) == len(live)
    assert fr.n_fragments == int((fr.pixel < fr.n_pixels).sum())


def test_jit_and_vmap_over_a_batch_of_fields(default_renderer):
    r = default_renderer
    rng = np.random.default_rng(0)
    lo, hi = r.tf.range
    batch = jnp.asarray(rng.uniform(lo, hi, (3, r.n_points)))
    one = [np.asarray(r(batch[i], r.params)) for i in range(3)]
    many = jax.jit(jax.vmap(r, in_axes=(0, None)))(batch, r.params)
    assert many.shape == (3, SIZE[1], SIZE[0], 4)
    for i in range(3):
        assert np.allclose(np.asarray(many[i]), one[i], atol=1e-6)
    assert not np.allclose(one[0], one[1])
    jitted = jax.jit(r)(batch[0], r.params)
    assert np.allclose(np.asarray(jitted), one[0], atol=1e-6)
