"""pyvista's volume arguments mean what they mean in pyvista: each convention is
checked against the real library (pyvista's own arrays, the VTK property a real
``Plotter.add_volume`` builds, a real plotter's camera)."""

import numpy as np
import pytest
import pyvista as pv
from hypothesis import assume, given, settings, strategies as st

import slicer
from slicer.pipeline import conventions as cv
from slicer.errors import SlicerError, TransferFunctionError, ViewError
from slicer.pipeline.front import resolve_parts as resolve


@pytest.fixture(scope="module")
def grid():
    g = pv.ImageData(dimensions=(4, 5, 6), spacing=(1, 0.5, 0.3),
                     origin=(1, -2, 3)).cast_to_unstructured_grid().triangulate()
    g["s"] = np.linspace(-2, 3, g.n_points) ** 3
    g["t"] = np.cos(np.arange(g.n_points, dtype=float))
    return g


@pytest.fixture(scope="module")
def mesh(grid):
    return slicer.TetMesh.from_pyvista(grid)


def _nodes(f, k):
    out = []
    for i in range(f.GetSize()):
        v = [0.0] * k
        f.GetNodeValue(i, v)
        out.append(v)
    return np.array(out)


def _pyvista_property(grid, **kw):
    """The colour and opacity nodes (x, r, g, b / x, a) and the scalar range of the
    VTK property a real ``add_volume`` builds (nothing is rendered)."""
    pl = pv.Plotter(off_screen=True)
    actor = pl.add_volume(grid, **kw)
    ctf = _nodes(actor.prop.GetRGBTransferFunction(0), 6)[:, :4]
    otf = _nodes(actor.prop.GetScalarOpacity(0), 4)[:, :2]
    out = ctf, otf, tuple(actor.mapper.scalar_range), actor.prop.GetScalarOpacityUnitDistance()
    pl.close()
    return out


# ------------------------------------------------------------------ opacity
@pytest.mark.parametrize("n", [2, 7, 256, 1000])
@pytest.mark.parametrize("name", cv.OPACITY_PRESETS)
def test_every_opacity_preset_equals_pyvistas_array(name, n):
    np.testing.assert_array_equal(cv.opacity_table(name, n),
                                  pv.opacity_transfer_function(name, n))


def test_the_presets_are_exactly_pyvistas():
    """Names pyvista rejects are rejected (sigmoid_1_r, foreground_r), with a suggestion."""
    for bad in ("sigmoid_1_r", "sigmoid_2_r", "sigmoid_15_r", "foreground_r", "sigmod"):
        with pytest.raises(ValueError):
            pv.opacity_transfer_function(bad, 16)
        with pytest.raises(TransferFunctionError, match="unknown opacity"):
            cv.opacity_table(bad, 16)
    with pytest.raises(TransferFunctionError, match="did you mean 'sigmoid'"):
        cv.opacity_table("sigmod")


@settings(max_examples=60, deadline=None)
@given(values=st.lists(st.floats(-2, 3, allow_nan=False), min_size=1, max_size=40),
       n=st.integers(41, 300), kind=st.sampled_from(["linear", "quadratic", "cubic", "nearest"]))
def test_opacity_arrays_equal_pyvistas(values, n, kind):
    """Lists shorter than n_colors: normalised when outside [0, 1], interpolated with
    scipy's interp1d of that kind (linear below its minimum size), truncated to uint8.
    (A constant list outside [0, 1] is 0/0 in pyvista, NaN cast to uint8: we give 0.)"""
    assume(min(values) < max(values) or 0 <= values[0] <= 1)
    np.testing.assert_array_equal(cv.opacity_table(values, n, kind=kind),
                                  pv.opacity_transfer_function(values, n, kind=kind))


def test_full_length_arrays_are_the_table_and_fractions_are_refused():
    table = np.linspace(0, 255, 256)
    np.testing.assert_array_equal(cv.opacity_table(table, 256), table.astype(np.uint8))
    with pytest.raises(TransferFunctionError, match="multiply by 255"):
        cv.opacity_table(np.linspace(0, 1, 256), 256)  # pyvista would make these all 0
    with pytest.raises(TransferFunctionError, match="more than n_colors"):
        cv.opacity_table([0.1] * 300, 256)


@pytest.mark.parametrize("kw", [
    dict(cmap="magma", opacity="sigmoid"),
    dict(cmap="coolwarm", opacity="geom_r", clim=5.0, n_colors=17),
    dict(cmap="viridis", opacity=[0, 0.2, 0.9, 0.6, 0.3], clim=[-3, 10]),
    dict(cmap="jet", opacity=[0.1, 0.9], n_colors=64),
    dict(cmap=["red", "green", "blue"], opacity="linear_r"),
    dict(cmap="plasma", opacity=0.4),
    dict(cmap="magma", opacity=np.linspace(0, 255, 256)),
    dict(cmap="turbo", opacity="foreground", n_colors=5),
    dict(cmap="magma", opacity="linear", scalars="t"),
])
def test_the_transfer_function_is_the_one_add_volume_gives_vtk(grid, mesh, kw):
    """Every colour and opacity node (position, 8-bit colour, opacity clipped at
    0.998) equals the ones of the VTK property a real add_volume builds."""
    ctf, otf, rng, unit = _pyvista_property(grid, **dict({"scalars": "s"}, **kw))
    _, _, _, tf, _ = resolve(mesh, pyvista=dict({"scalars": "s"}, **kw))
    assert tf.range == pytest.approx(rng, abs=0)
    lo, hi = tf.range
    np.testing.assert_allclose(lo + tf.color_positions * (hi - lo), ctf[:, 0], atol=1e-12)
    np.testing.assert_array_equal(tf.color_values, ctf[:, 1:])
    np.testing.assert_allclose(lo + tf.opacity_positions * (hi - lo), otf[:, 0], atol=1e-12)
    np.testing.assert_array_equal(tf.opacity_values, otf[:, 1])
    assert tf.color_space == "srgb" and unit == 1.0  # VTK's default, which pyvista leaves


# ----------------------------------------------------------------- clim
@pytest.mark.parametrize("clim", [None, 2.5, 7, (-1.0, 4.0), [0, 0]])
def test_clim_rules_equal_pyvistas(grid, mesh, clim):
    _, _, rng, _ = _pyvista_property(grid, scalars="s", clim=clim)
    _, _, _, tf, _ = resolve(mesh, pyvista=dict(scalars="s", clim=clim))
    assert tf.range == pytest.approx(rng, abs=0)
    assert cv.clim_range(clim, (-8.0, 27.0)) == pytest.approx(rng)


@pytest.mark.parametrize("bad", [(3, 1), "wide", (1, 2, 3), -2.0, (0, np.inf)])
def test_bad_clim_is_one_clear_error(mesh, bad):
    with pytest.raises(TransferFunctionError, match="clim"):
        resolve(mesh, pyvista=dict(clim=bad))


def test_cmap_accepts_matplotlib_objects_and_our_names(mesh):
    import matplotlib
    a = resolve(mesh, pyvista=dict(cmap=matplotlib.colormaps["magma"]))[3]
    b = resolve(mesh, pyvista=dict(cmap="magma"))[3]
    assert a == b
    cw = resolve(mesh, pyvista=dict(cmap="Cool to Warm", n_colors=9))[3]
    assert len(cw.colors) == 9 and cw.color_values[4] == pytest.approx([0.862745] * 3, abs=3e-3)
    with pytest.raises(TransferFunctionError, match="did you mean 'magma'"):
        resolve(mesh, pyvista=dict(cmap="magam"))


# ---------------------------------------------------------------- camera
def _pyvista_camera(grid, form, window_size, parallel):
    pl = pv.Plotter(off_screen=True, window_size=window_size)
    pl.add_volume(grid, scalars="s")
    if isinstance(form, str) and form.startswith("-"):
        getattr(pl, "view_" + form[1:])(negative=True)
    else:
        pl.camera_position = form
    if parallel:
        pl.enable_parallel_projection()
    c = pl.camera
    c.OrthogonalizeViewUp()
    out = (np.array(c.focal_point), np.array(c.position), np.array(c.GetViewUp()),
           c.parallel_scale, c.view_angle, bool(c.GetParallelProjection()))
    pl.close()
    return out


FORMS = ["xy", "xz", "yz", "yx", "zx", "zy", "iso", "-xy", "-zx", (1.0, 2.0, 3.0),
         [(10, 11, 12), (1, 0, 4), (0, 0, 1)], [(0, -9, 0), (2, 0, 3), (0.3, 0.2, 1)]]


@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("window_size", [(400, 300), (300, 400)])
@pytest.mark.parametrize("form", FORMS, ids=str)
def test_camera_position_gives_pyvistas_camera(grid, mesh, form, window_size, parallel):
    """Focal point, direction, view-up (orthogonalised), distance, view angle and,
    for parallel views, the scale of a real plotter's camera after the same calls
    (``camera_position = form`` then ``enable_parallel_projection()``); wide and
    tall windows (VTK's ResetCamera fits the horizontal angle of a tall one)."""
    focal, position, up, ps, angle, par = _pyvista_camera(grid, form, window_size, parallel)
    _, _, view, _, _ = resolve(mesh, pyvista=dict(camera_position=form,
                                                  window_size=window_size,
                                                  parallel_projection=parallel))
    d = focal - position
    np.testing.assert_allclose(view.focal_point, focal, atol=1e-12)
    np.testing.assert_allclose(view.direction, d / np.linalg.norm(d), atol=1e-12)
    np.testing.assert_allclose(view.view_up, up, atol=1e-12)
    assert view.distance == pytest.approx(np.linalg.norm(d), rel=1e-12)
    assert view.view_angle == angle and view.perspective == (not par)
    if parallel:
        assert view.parallel_scale == pytest.approx(ps, rel=1e-12)


def test_camera_position_replaces_the_datasets_camera():
    """The default dataset registers azimuth and elevation: camera_position="xy" is
    still exactly pyvista's xy view (looking down -z, +y up)."""
    _, mesh, view, _, _ = resolve("default", pyvista=dict(camera_position="xy"))
    np.testing.assert_allclose(view.direction, [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(view.view_up, [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(view.focal_point, mesh.center, atol=1e-15)


def test_a_view_up_along_the_view_is_replaced_as_vtk_does(mesh):
    with pytest.warns(UserWarning, match="parallel to the view direction"):
        view = cv.camera_view((0, 0, 1), mesh.bounds)
    np.testing.assert_allclose(view.view_up, [-1, 0, 0], atol=1e-15)


@pytest.mark.parametrize("bad", ["xw", "--xy", "-iso", (0, 0, 0), (1, 2), [[1, 2, 3]] * 2,
                                 "diagonal"])
def test_bad_camera_position_is_one_clear_error(bad):
    with pytest.raises(ViewError, match="camera_position"):
        cv.parse_camera_position(bad)


def test_parallel_projection_toggles_an_explicit_view(mesh):
    v = slicer.View.default(mesh)
    p = resolve(mesh, v, pyvista=dict(parallel_projection=False))[2]
    assert p.perspective and p.distance == pytest.approx(v.parallel_scale / np.tan(np.pi / 12))
    back = resolve(mesh, p, pyvista=dict(parallel_projection=True))[2]
    assert not back.perspective and back.parallel_scale == v.parallel_scale
    np.testing.assert_array_equal(back.direction, v.direction)
    with pytest.raises(ViewError, match="view or camera_position"):
        resolve(mesh, v, pyvista=dict(camera_position="xy"))


# ------------------------------------------------------------ the front door
def test_render_takes_pyvistas_arguments(mesh):
    r = slicer.render(mesh, scalars="t", cmap="magma", opacity="sigmoid_5", clim=1,
                      opacity_unit_distance=0.5, window_size=(40, 30), background="white",
                      camera_position="xz", renderer="software")
    tf, scene = r.meta["tf"], r.meta["scene"]
    assert r.size == (40, 30) and scene.field == "t" and r.background == (1.0, 1.0, 1.0)
    assert tf.range == (-1.0, 1.0) and tf.unit_distance == 0.5 and tf.name == "magma"
    np.testing.assert_allclose(r.meta["view"].direction, [0, 1, 0], atol=1e-15)
    same = slicer.render(mesh, r.meta["view"], tf, field="t", size=(40, 30),
                         background=(1, 1, 1), renderer="software")
    np.testing.assert_array_equal(r.rgba, same.rgba)


def test_arguments_are_checked_with_suggestions(mesh):
    with pytest.raises(TypeError, match="did you mean 'cmap'"):
        slicer.render(mesh, cmpa="magma", renderer="software")
    with pytest.raises(SlicerError, match="scalars and field"):
        resolve(mesh, field="s", pyvista=dict(scalars="t"))
    with pytest.raises(SlicerError, match="window_size"):
        slicer.render(mesh, window_size=(0, 10), renderer="software")
    with pytest.raises(ViewError, match="parallel_projection"):
        resolve(mesh, pyvista=dict(parallel_projection="yes"))
    assert cv.pyvista_arguments({"rng": 3, "colormap": "magma"}).clim == 3  # pyvista's aliases
    with pytest.raises(TransferFunctionError, match="give cmap or opacity with it"):
        resolve(mesh, pyvista=dict(n_colors=8))


def test_a_slice_stack_takes_the_transfer_arguments(mesh):
    view = slicer.View.default(mesh)
    stack = slicer.slice_mesh(mesh, view, 8)
    tf = slicer.TransferFunction.for_mesh(slicer.colour.transfer.preset("viridis"), mesh)
    r = slicer.render(stack, view, tf, cmap="magma", clim=2, size=(16, 16), renderer="software")
    assert r.meta["tf"].range == (-2.0, 2.0) and r.meta["tf"].name == "magma"
    with pytest.raises(SlicerError, match="camera_position"):
        slicer.render(stack, view, tf, camera_position="xy", renderer="software")
