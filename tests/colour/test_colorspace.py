"""sRGB <-> CIELAB, Oklab, CAM16-UCS in one place (slicer.colour.colorspace): D65, inverses,
agreement with colour-science's own sRGB route."""

import warnings

import colour
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slicer.colour import colorspace, metrics, transfer
from slicer.constants import COLOR_SPACES
from slicer.errors import TransferFunctionError


def test_white_point_is_d65():
    np.testing.assert_array_equal(colorspace.srgb_white(), [0.3127, 0.3290])
    # the standard's 4-decimal matrix puts RGB (1, 1, 1) a hair off D65 (see the module)
    np.testing.assert_allclose(colorspace.srgb_to_lab([1.0, 1.0, 1.0]),
                               [100.0, 0.00772827, 0.00353528], atol=1e-7)
    np.testing.assert_allclose(colorspace.srgb_to_lab([0.0, 0.0, 0.0]), 0.0, atol=1e-12)


def test_agrees_with_colour_science_srgb_route():
    """The same numbers as colour.sRGB_to_XYZ -> colour.XYZ_to_Lab (default D65)."""
    rgb = np.random.default_rng(0).random((500, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        xyz = colour.sRGB_to_XYZ(rgb)
        np.testing.assert_allclose(colorspace.srgb_to_xyz(rgb), xyz, rtol=0, atol=1e-14)
        np.testing.assert_allclose(colorspace.srgb_to_lab(rgb), colour.XYZ_to_Lab(xyz),
                                   rtol=0, atol=1e-11)
        np.testing.assert_allclose(colorspace.to_space(rgb, "oklab"), colour.XYZ_to_Oklab(xyz),
                                   rtol=0, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=3, max_size=3), st.sampled_from(COLOR_SPACES))
def test_round_trips(rgb, space):
    rgb = np.array(rgb)
    np.testing.assert_allclose(colorspace.from_space(colorspace.to_space(rgb, space), space),
                               rgb, atol=1e-9)
    np.testing.assert_allclose(colorspace.lab_to_srgb(colorspace.srgb_to_lab(rgb)), rgb,
                               atol=1e-9)


def test_one_conversion_for_metrics_and_transfer():
    rgb = np.random.default_rng(1).random((50, 3))
    np.testing.assert_array_equal(metrics.srgb_to_lab(rgb), transfer.to_space(rgb, "cielab"))
    with pytest.raises(TransferFunctionError, match="colour space"):
        colorspace.to_space(rgb, "hsv")
