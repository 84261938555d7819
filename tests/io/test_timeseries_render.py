"""Re-interpolate, never re-slice: step k's scalars re-interpolated on a stack
sliced at step 0 equal a fresh slice of step k (positions and topology
identical, scalars within 1e-12), for plain and decimated stacks; the GL
renderer's scalars-only update draws what a full upload draws; a deforming
step is detected and sliced afresh."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import lod
import slicer
from _meshes import random_direction, up_for
from _tolerances import REINTERPOLATED_IMAGE_ATOL, REINTERPOLATION_ATOL
from slicer.errors import RenderError
from slicer.io import TimeSeries
from slicer.io.default_mesh import default_mesh
from slicer.renderers.steps import StepRenderer
from slicer.slicing import slice_mesh
from slicer.colour.transfer import default_transfer

GEOMETRY = ("vertices", "triangles", "edge_ids", "weights", "vertex_offsets",
            "triangle_offsets", "plane_depths", "plane_spacing", "plane_ids")
MESH = default_mesh(8, 16, 6)
TIMES = np.linspace(0.0, 1.0, 6)


def wave(points, t):
    x, y, z = points.T
    return np.sin(4 * x - 3 * t) * np.cos(3 * y + t) + z * t


def series(points=None):
    """A travelling wave on MESH; ``points(k)`` moves the mesh (a deforming series)."""
    return TimeSeries.from_function(MESH, TIMES, lambda k: {"w": wave(MESH.points, TIMES[k])},
                                    points)


SERIES = series()


def same_geometry(a, b):
    for key in GEOMETRY:
        assert np.array_equal(getattr(a, key), getattr(b, key)), key


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), regions=st.integers(1, 40), k=st.integers(1, 5),
       method=st.sampled_from(["zregion", "yagel"]))
def test_reinterpolated_step_equals_a_fresh_slice(seed, regions, k, method):
    rng = np.random.default_rng(seed)
    d = random_direction(rng)
    view = slicer.View.fit(MESH.bounds, d, up_for(d))
    stack0 = slice_mesh(SERIES.mesh_at(0), view, regions, method=method)
    fresh = slice_mesh(SERIES.mesh_at(k), view, regions, method=method)
    same_geometry(stack0, fresh)
    re = stack0.interpolate(SERIES.mesh, SERIES.values(k))
    assert np.abs(re - fresh.scalars).max(initial=0.0) <= REINTERPOLATION_ATOL
    assert not np.allclose(stack0.scalars, fresh.scalars)  # the step is another field


@pytest.mark.parametrize("reduction", [0.5, 0.9])
def test_a_decimated_stack_reinterpolates_the_same_way(reduction):
    view = slicer.View.default(MESH, azimuth=30, elevation=20)
    stack0 = slice_mesh(SERIES.mesh_at(0), view, 24)
    dec = lod.apply_lod(stack0, reduction)
    assert dec.n_triangles < stack0.n_triangles * (1 - reduction / 2)
    k = 4
    fresh = slice_mesh(SERIES.mesh_at(k), view, 24)
    same_geometry(stack0, fresh)
    # every decimated vertex is an original slice vertex: find it in the fresh slice
    plane_of = np.repeat(np.arange(fresh.n_planes), np.diff(fresh.vertex_offsets))
    dplane = np.repeat(np.arange(dec.n_planes), np.diff(dec.vertex_offsets))
    key = {(p, e): i for i, (p, e) in enumerate(zip(plane_of, fresh.edge_ids))}
    assert len(key) == fresh.n_vertices  # (plane, edge) names a slice vertex
    idx = np.array([key[(p, e)] for p, e in zip(dplane, dec.edge_ids)])
    assert np.array_equal(dec.vertices, fresh.vertices[idx])
    assert np.array_equal(dec.weights, fresh.weights[idx])
    re = dec.interpolate(SERIES.mesh, SERIES.values(k))
    assert np.abs(re - fresh.scalars[idx]).max() <= REINTERPOLATION_ATOL


def tf_for(s):
    return default_transfer(s.mesh).with_range(*s.field_range())


def test_step_renderer_uploads_only_the_scalars(gl_renderer):
    gl = gl_renderer((96, 80))
    view = slicer.View.default(MESH, azimuth=20)
    sr = StepRenderer(SERIES, view, tf_for(SERIES), 20, renderer=gl, size=(96, 80))
    first = sr.render(0)
    assert first.meta["path"] == "slice"
    for k in (3, 1, 5):
        r = sr.render(k)
        stack = r.meta["stack"]
        assert r.meta["path"] == "reinterpolate" and r.meta["step"] == k
        assert stack is first.meta["stack"]  # the same stack: no re-slicing
        assert r.meta["uploaded_bytes"] == 4 * stack.n_vertices  # float32 t, nothing else
        assert r.seconds["slice"] == 0.0
        fresh = sr.reslice(k)
        assert fresh.meta["path"] == "slice"
        same_geometry(stack, fresh.meta["stack"])
        assert np.abs(r.rgba - fresh.rgba).max() <= REINTERPOLATED_IMAGE_ATOL
        assert r.rgba[..., 3].max() > 0.05  # not an empty image
    # another stack uploaded in between (the viewer's, a still frame): noticed
    gl.render_stack(slice_mesh(MESH, view, 7), view, tf_for(SERIES))
    r = sr.render(2)
    assert r.meta["uploaded_bytes"] == 4 * r.meta["stack"].n_vertices
    assert np.abs(r.rgba - sr.reslice(2).rgba).max() <= REINTERPOLATED_IMAGE_ATOL


def test_the_corrected_lut_reads_the_new_scalars_too(gl_renderer):
    gl = gl_renderer((64, 64))
    view = slicer.View.default(MESH)
    sr = StepRenderer(SERIES, view, tf_for(SERIES), 16, renderer=gl, size=(64, 64),
                      corrected_lut=True)
    sr.render(0)
    r = sr.render(4)
    assert np.abs(r.rgba - sr.reslice(4).rgba).max() <= REINTERPOLATED_IMAGE_ATOL


def test_software_renderer_steps():
    view = slicer.View.default(MESH, elevation=30)
    sr = StepRenderer(SERIES, view, tf_for(SERIES), 12, renderer="software", size=(40, 32))
    sr.render(0)
    r = sr.render(3)
    assert r.meta["path"] == "reinterpolate" and r.meta["uploaded_bytes"] == 0
    np.testing.assert_allclose(r.rgba, sr.reslice(3).rgba, atol=1e-12)


def test_lod_steps_reinterpolate_the_decimated_stack(gl_renderer):
    gl = gl_renderer((64, 64))
    view = slicer.View.default(MESH, azimuth=-30)
    tf = tf_for(SERIES)
    sr = StepRenderer(SERIES, view, tf, 20, renderer=gl, size=(64, 64), lod=0.75)
    dec = sr.render(0).meta["stack"]
    r = sr.render(5)
    assert r.meta["path"] == "reinterpolate" and r.meta["stack"] is dec
    want = gl.render_stack(dec.with_scalars(dec.interpolate(SERIES.mesh, SERIES.values(5))),
                           view, tf)
    assert np.abs(r.rgba - want.rgba).max() <= REINTERPOLATED_IMAGE_ATOL


def test_a_deforming_series_is_sliced_afresh(gl_renderer):
    gl = gl_renderer((64, 64))

    def points(k):
        return MESH.points * (1.0 + 0.1 * (k == 2))
    s = series(points)
    view = slicer.View.default(MESH)
    sr = StepRenderer(s, view, tf_for(s), 16, renderer=gl, size=(64, 64))
    sr.render(0)
    r1, r2, r3 = sr.render(1), sr.render(2), sr.render(3)
    assert (r1.meta["path"], r2.meta["path"], r3.meta["path"]) == \
        ("reinterpolate", "slice", "reinterpolate")
    assert r2.meta["moves"] and sr.deforming
    assert r2.meta["stack"].plane_depths.min() < r1.meta["stack"].plane_depths.min()
    fresh = slice_mesh(s.mesh_at(2), view, 16)
    assert np.array_equal(r2.meta["stack"].vertices, fresh.vertices)
    assert np.abs(r3.rgba - sr.reslice(3).rgba).max() <= REINTERPOLATED_IMAGE_ATOL


def test_range_step_and_range_all():
    view = slicer.View.default(MESH)
    tf = default_transfer(SERIES.mesh).with_range(0, 1)
    from dataclasses import replace
    unset = replace(tf, range=None)
    all_ = StepRenderer(SERIES, view, unset, 8, renderer="software", size=(16, 16))
    step = StepRenderer(SERIES, view, unset, 8, renderer="software", size=(16, 16),
                        range="step")
    assert all_.tf_for(3).range == SERIES.field_range()
    v = SERIES.values(3)
    assert step.tf_for(3).range == (v.min(), v.max())
    assert StepRenderer(SERIES, view, tf, 8, renderer="software").tf_for(3).range == (0, 1)
    with pytest.raises(slicer.errors.SceneError, match="transfer.range"):
        StepRenderer(SERIES, view, tf, 8, renderer="software", range="frame")


def test_upload_scalars_refuses_what_it_cannot_draw(gl_renderer):
    gl = gl_renderer((32, 32))
    tf = tf_for(SERIES)
    with pytest.raises(RenderError, match="needs a stack uploaded first"):
        gl.upload_scalars(np.zeros(3), tf)
    stack = slice_mesh(MESH, slicer.View.default(MESH), 5)
    gl.upload(stack, tf)
    with pytest.raises(RenderError, match="scalars for a stack of"):
        gl.upload_scalars(np.zeros(stack.n_vertices + 1), tf)
    bad = np.zeros(stack.n_vertices)
    bad[7] = np.nan
    with pytest.raises(RenderError, match="NaN"):
        gl.upload_scalars(bad, tf)


def test_steps_under_a_perspective_view_read_the_new_scalars(gl_renderer):
    """The perspective draw has its own vertex layout (with the eye depth): a
    scalars-only update must reach it too."""
    gl = gl_renderer((64, 64))
    view = slicer.View.default(MESH, azimuth=25, projection="perspective")
    sr = StepRenderer(SERIES, view, tf_for(SERIES), 16, renderer=gl, size=(64, 64))
    first = sr.render(0)
    r = sr.render(4)
    assert r.meta["path"] == "reinterpolate"
    fresh = sr.reslice(4)
    assert np.abs(r.rgba - fresh.rgba).max() <= REINTERPOLATED_IMAGE_ATOL
    assert np.abs(first.rgba - fresh.rgba).max() > 10 * REINTERPOLATED_IMAGE_ATOL  # it moved


@pytest.mark.parametrize("renderer", ["software", "gl"])
def test_a_series_steps_in_a_blending_mode_as_a_fresh_slice_of_the_step(renderer, gl_context):
    """A step re-interpolated in ``maximum`` draws what slicing that step afresh draws
    (the whole stack in its mode); ``shade`` is refused with one line."""
    view = slicer.View.default(MESH, azimuth=20)
    sr = StepRenderer(SERIES, view, tf_for(SERIES), 12, renderer=renderer, size=(48, 40),
                      blending="maximum")
    composite = StepRenderer(SERIES, view, tf_for(SERIES), 12, renderer="software",
                             size=(48, 40))
    sr.render(0)
    r = sr.render(3)
    assert r.meta["path"] == "reinterpolate"
    fresh = sr.reslice(3)
    np.testing.assert_allclose(r.rgba, fresh.rgba, atol=REINTERPOLATED_IMAGE_ATOL)
    assert np.abs(np.asarray(r.rgba, float) - composite.render(3).rgba).max() > 0.05
    with pytest.raises(RenderError, match="blending must be one of"):
        StepRenderer(SERIES, view, tf_for(SERIES), 12, blending="max")
    frame = slicer.resolve("default-series", shade=True, size=(16, 16), regions=4)
    assert frame.image.lighting is not None
    with pytest.raises(RenderError, match="shade=True is not taken by a series"):
        StepRenderer.from_frame(frame)
    frame = slicer.resolve("default-series", blending="minimum", size=(16, 16), regions=4)
    assert StepRenderer.from_frame(frame).draw_kw["blending"] == "minimum"
