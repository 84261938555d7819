"""The software rasteriser and compositor (the GL path's oracle)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slicer.images import difference_image, load_png, over_background, to_uint8
from slicer.renderers.result import RenderResult
from slicer.renderers.software import rasterize
from slicer.model.view import View

VIEW = View.create(parallel_scale=1.0)


def coverage(xy, tris, size):
    w, h = size
    count = np.zeros(w * h, np.int64)
    for tri, pix, bary in rasterize(np.asarray(xy, float), np.asarray(tris), VIEW, w, h):
        np.add.at(count, pix, 1)
        # weights come from the exact corners, coverage from the snapped ones: a
        # weight may dip below 0 by the snapping error (as on a GPU)
        assert np.allclose(bary.sum(axis=1), 1)
    return count.reshape(h, w)


def pixel_centres_inside_square(size, half):
    c = VIEW.pixel_centers(*size)
    return (np.abs(c[..., 0]) < half) & (np.abs(c[..., 1]) < half)


def test_fan_around_a_pixel_centre_is_covered_once():
    """Edges through pixel centres and a shared vertex on one: no gaps, no doubles."""
    size = (8, 8)  # pixel centres at odd multiples of 1/8
    c = np.array([0.125, 0.125])  # a pixel centre
    ring = np.array([[-0.5, -0.5], [0.125, -0.5], [0.5, -0.5], [0.5, 0.125], [0.5, 0.5],
                     [0.125, 0.5], [-0.5, 0.5], [-0.5, 0.125]])
    xy = np.vstack([c, ring])
    tris = [(0, 1 + i, 1 + (i + 1) % 8) for i in range(8)]
    cov = coverage(xy, tris, size)
    assert cov.max() == 1
    centres = VIEW.pixel_centers(*size)
    strictly = (np.abs(centres[..., 0]) < 0.5) & (np.abs(centres[..., 1]) < 0.5)
    np.testing.assert_array_equal(cov == 1, strictly)


def test_tie_rule_left_and_bottom_edges_are_inside():
    """A square whose corners are pixel centres covers its left and bottom edges
    (image rows counted from the top), as llvmpipe does."""
    size = (4, 4)  # centres at +-0.25, +-0.75
    sq = [(-0.25, -0.25), (0.25, -0.25), (0.25, 0.25), (-0.25, 0.25)]
    cov = coverage(sq, [(0, 1, 2), (0, 2, 3)], size)
    want = np.zeros((4, 4), int)
    want[2, 1] = 1  # centre (-0.25, -0.25): the bottom-left corner
    np.testing.assert_array_equal(cov, want)


def test_orientation_does_not_matter():
    xy = [(-0.3, -0.2), (0.4, -0.1), (0.1, 0.6)]
    np.testing.assert_array_equal(coverage(xy, [(0, 1, 2)], (16, 16)),
                                  coverage(xy, [(0, 2, 1)], (16, 16)))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.sampled_from([(16, 16), (17, 9), (32, 20)]))
def test_random_triangulations_are_watertight(seed, size):
    """A Delaunay triangulation of a square (corners and edge points on pixel-centre
    lines included) covers each pixel centre inside it exactly once."""
    from scipy.spatial import Delaunay
    rng = np.random.default_rng(seed)
    w, h = size
    half = 0.75
    pts = [(-half, -half), (half, -half), (half, half), (-half, half)]
    # points on the pixel-centre grid make exact ties likely
    gx = (rng.integers(0, w, 12) + 0.5) / w * 2 * (w / h) - w / h
    gy = 1 - (rng.integers(0, h, 12) + 0.5) / h * 2
    grid = np.c_[gx, gy]
    grid = grid[(np.abs(grid) < half).all(axis=1)]
    pts = np.unique(np.vstack([pts, grid, rng.uniform(-half, half, (20, 2))]), axis=0)
    tris = Delaunay(pts).simplices
    cov = coverage(pts, tris, size)
    inside = pixel_centres_inside_square(size, half)
    assert cov.max() <= 1
    np.testing.assert_array_equal(cov[inside], 1)


def test_barycentric_interpolation_is_exact_for_linear_fields():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-0.9, 0.9, (3, 2))
    f = lambda p: 0.3 + 2.0 * p[..., 0] - 1.5 * p[..., 1]
    w = h = 32
    centres = VIEW.pixel_centers(w, h).reshape(-1, 2)
    n = 0
    for tri, pix, bary in rasterize(xy, np.array([[0, 1, 2]]), VIEW, w, h):
        np.testing.assert_allclose(bary @ f(xy), f(centres[pix]), atol=1e-12)
        n += len(pix)
    assert n > 10


def test_result_helpers(tmp_path):
    rgba = np.zeros((2, 3, 4))
    rgba[0, 0] = [0.25, 0.0, 0.0, 0.5]
    r = RenderResult(rgba, (0.0, 0.0, 1.0))
    np.testing.assert_allclose(r.image[0, 0], [0.25, 0, 0.5])
    np.testing.assert_allclose(r.image[1, 2], [0, 0, 1])
    assert r.size == (3, 2)
    # save() and _repr_png_ (Jupyter) are the same PNG of the 8-bit image
    path = r.save(tmp_path / "r.png")
    assert Path(path).read_bytes() == r._repr_png_()
    np.testing.assert_array_equal(np.round(load_png(path) * 255), to_uint8(r.image))
    np.testing.assert_allclose(over_background(rgba)[0, 0], [0.25, 0, 0])
    assert to_uint8(np.array([[[0.0, 0.5, 1.2]]])).tolist() == [[[0, 128, 255]]]
    d = difference_image(np.zeros((1, 2, 3)), np.array([[[0, 0, 0], [1, 1, 1]]]))
    assert d[0, 0].tolist() == [0, 0, 0] and d[0, 1].tolist() == [1, 1, 1]


def test_empty_input():
    assert list(rasterize(np.zeros((0, 2)), np.zeros((0, 3), int), VIEW, 4, 4)) == []


@pytest.mark.parametrize("max_pairs", [7, 1000])
def test_chunking_does_not_change_coverage(max_pairs):
    rng = np.random.default_rng(0)
    from scipy.spatial import Delaunay
    pts = rng.uniform(-0.8, 0.8, (40, 2))
    tris = Delaunay(pts).simplices
    ref = sorted(zip(*[np.concatenate(a) for a in zip(*[
        (t, p) for t, p, _ in rasterize(pts, tris, VIEW, 24, 24)])]))
    got = sorted(zip(*[np.concatenate(a) for a in zip(*[
        (t, p) for t, p, _ in rasterize(pts, tris, VIEW, 24, 24, max_pairs=max_pairs)])]))
    assert ref == got
