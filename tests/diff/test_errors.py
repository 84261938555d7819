"""Bad input to slicer.diff: one clear line, a SlicerError."""

import jax.numpy as jnp
import numpy as np
import pytest

import slicer
import slicer.diff as sd
from slicer.errors import SlicerError

from _meshes import box_mesh


@pytest.fixture(scope="module")
def renderer():
    return sd.make_renderer(box_mesh((2, 2, 2)), regions=4, size=(12, 10), block=2)


def _one_line(exc_info, *words):
    msg = str(exc_info.value)
    assert isinstance(exc_info.value, SlicerError) and "\n" not in msg
    for w in words:
        assert w in msg


def test_field_of_the_wrong_shape(renderer):
    with pytest.raises(sd.DiffError) as e:
        renderer(jnp.zeros(renderer.n_points + 1), renderer.params)
    _one_line(e, "shape", str(renderer.n_points))
    with pytest.raises(sd.DiffError) as e:
        renderer(jnp.zeros((2, renderer.n_points)), renderer.params)
    _one_line(e, "vmap")


def test_field_with_nan(renderer):
    f = np.array(renderer.field_values)
    f[3] = np.nan
    with pytest.raises(sd.DiffError) as e:
        renderer(f, renderer.params)
    _one_line(e, "NaN", "point 3")


def test_tf_pytree_of_the_wrong_structure(renderer):
    p = renderer.params
    with pytest.raises(sd.DiffError) as e:
        renderer(renderer.field_values, {"colors": p["colors"], "opacity": p["opacity"]})
    _one_line(e, "unit_distance")
    with pytest.raises(sd.DiffError) as e:
        renderer(renderer.field_values, [p["colors"], p["opacity"], p["unit_distance"]])
    _one_line(e, "tf_params")
    with pytest.raises(sd.DiffError) as e:
        renderer(renderer.field_values, dict(p, opacity=jnp.ones(len(p["opacity"]) + 1)))
    _one_line(e, "opacity", "shape")
    with pytest.raises(sd.DiffError) as e:
        renderer(renderer.field_values, dict(p, opacity=-jnp.ones(len(p["opacity"]))))
    _one_line(e, ">= 0")


def test_unsupported_options():
    mesh = box_mesh((2, 2, 2))
    with pytest.raises(sd.DiffError) as e:
        sd.make_renderer(mesh, regions=2, size=(8, 8), mode="cubic")
    _one_line(e, "lut", "linear", "smooth")
    for bad in (0.0, -0.1, float("nan"), float("inf"), "wide", [1], np.ones(2)):
        with pytest.raises(sd.DiffError) as e:
            sd.make_renderer(mesh, regions=2, size=(8, 8), mode="smooth", smoothing=bad)
        _one_line(e, "smoothing", "positive")
    with pytest.raises(sd.DiffError) as e:
        sd.make_renderer(mesh, regions=2, size=(8, 8), mode="lut", smoothing=0.1)
    _one_line(e, "smoothing", "smooth")
    tf = slicer.TransferFunction(((0, "red"), (1, "blue")), ((0, 0.0), (1, 1.0)),
                                 color_space="oklab")
    with pytest.raises(sd.DiffError) as e:
        sd.make_renderer(mesh, regions=2, size=(8, 8), tf=tf)
    _one_line(e, "srgb")
    with pytest.raises(SlicerError):
        sd.make_renderer(mesh, regions=2, size=(8, 8), opacity_model="nope")
    with pytest.raises(sd.DiffError):
        sd.tf_params("viridis")
