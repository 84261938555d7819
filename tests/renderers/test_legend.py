"""Colour legends: the image is never covered, the bar shows the transfer function's own
colours at their scalar values, and the figure names the field and the planes."""

import numpy as np
import pytest

import slicer
from slicer.renderers.legend import legend_panel
from slicer.renderers.result import RenderResult


@pytest.fixture(scope="module")
def result():
    return slicer.render("default", size=(160, 300), renderer="software", regions=8)


def test_with_legend_appends_a_panel_and_leaves_the_image(result):
    out = result.with_legend()
    h, w = result.image.shape[:2]
    assert out.shape[0] == h and out.shape[1] > w
    np.testing.assert_array_equal(out[:, :w], result.image)


@pytest.mark.parametrize("f", [0.1, 0.3, 0.5, 0.7, 0.9])
def test_the_bar_shows_the_colours_at_their_scalars(result, f):
    tf = result.meta["tf"]
    h = 400
    panel = legend_panel(tf, h, field="T", background=(0, 0, 0))
    w = panel.shape[1]
    col = int(round((0.10 + 0.17 / 2) * w))
    row = int(round(h - (0.10 + 0.76 * f) * h))
    lo, hi = tf.range
    lut = tf.lut(256)[:, :3]
    want = lut[int(round(f * 255))]
    np.testing.assert_allclose(panel[row, col], np.clip(want, 0, 1), atol=6 / 255)


def test_a_light_background_gets_dark_text(result):
    tf = result.meta["tf"]
    dark = legend_panel(tf, 300, background=(0, 0, 0))
    light = legend_panel(tf, 300, background=(1, 1, 1))
    # the text and frame pixels: the panel outside the bar is mostly background, its
    # extreme pixels are the text colour
    assert dark.max() == pytest.approx(1.0, abs=0.02) and light.min() < 0.1
    assert np.median(light) > 0.9 and np.median(dark) < 0.1


def test_figure_has_a_colour_bar_named_after_the_field_and_a_title(result):
    fig = result.figure(units="K")
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "scalar [K]" in labels
    assert fig.axes[0].get_title().startswith("8 planes")
    assert result.figure(title="mine").axes[0].get_title() == "mine"
    assert len(result.figure(legend=False).axes) == 1


def test_a_legend_needs_the_transfer_function():
    bare = RenderResult(np.zeros((4, 4, 4)))
    with pytest.raises(slicer.SlicerError, match="needs the transfer function"):
        bare.with_legend()
