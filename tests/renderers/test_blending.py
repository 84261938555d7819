"""Blending modes (maximum, minimum, average, additive) and shading: closed forms on a
box with a linear field, every path against the software compositor, slicing against
the exact reference (docs/optics.md sections 8 and 9)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as hst

import slicer
from _tolerances import SOFTWARE_GL_ATOL
from slicer.constants import BLEND_MODES
from slicer.errors import RenderError, SceneError
from slicer.io.structured import structured_tets
from slicer.model.mesh import TetMesh
from slicer.renderers.blending import Lighting, check_blending, check_lighting, resolve, \
    tet_gradients, triangle_tets
from slicer.renderers.reference import render_reference
from slicer.renderers.software import composite_stack
from slicer.slicing import slice_mesh
from slicer.colour.transfer import TransferFunction
from slicer.model.view import View

MODES = [m for m in BLEND_MODES if m != "composite"]
LO, HI = np.array([-1.0, -1.0, -0.5]), np.array([1.0, 1.0, 0.5])
G = np.array([0.4, 0.3, 0.6])          # the linear field's gradient


def _box(n=(5, 5, 4), field=None):
    axes = [np.linspace(a, b, k) for a, b, k in zip(LO, HI, n)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    pts = g.transpose(2, 1, 0, 3).reshape(-1, 3)
    f = pts @ G if field is None else field(pts)
    return TetMesh.from_arrays(pts, structured_tets(n), {"s": f})


def _view(direction=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0)):
    return View(direction=np.array(direction), view_up=np.array(up),
                focal_point=np.zeros(3), parallel_scale=1.25)


def _ramp_tf(lo=-1.0, hi=1.0, unit=0.5):
    """Grey colours and opacity a(t) = t (exactly linear in the LUT)."""
    return TransferFunction(((0, "#000000"), (1, "#ffffff")), ((0, 0.0), (1, 1.0)),
                            range=(lo, hi), unit_distance=unit)


def _inside(view, size):
    """(h*w,) bool: pixel centres strictly inside the box's footprint, and the centres."""
    xy = view.pixel_centers(*size).reshape(-1, 2)
    return (np.abs(xy[:, 0]) < 0.999) & (np.abs(xy[:, 1]) < 0.999), xy


# ------------------------------------------------------------------ bad input
def test_unknown_mode_is_one_line_with_a_suggestion():
    with pytest.raises(RenderError, match="did you mean 'maximum'") as e:
        check_blending("maximun")
    assert "\n" not in str(e.value)
    with pytest.raises(RenderError, match="blending must be one of"):
        slicer.render(_box(), _view(), _ramp_tf(), regions=4, size=(8, 8),
                      renderer="software", blending="mip")


@pytest.mark.parametrize("kw, match", [({"ambient": 1.5}, "ambient must be"),
                                       ({"diffuse": -0.1}, "diffuse must be"),
                                       ({"specular_power": 500}, "specular_power must be"),
                                       ({"specular": float("nan")}, "specular must be"),
                                       ({"gradient_opacity": 0}, "gradient_opacity must be")])
def test_lighting_out_of_range_is_one_line(kw, match):
    with pytest.raises(RenderError, match=match):
        check_lighting(**kw)


def test_shade_with_a_projection_mode_is_refused():
    with pytest.raises(RenderError, match="'composite' only"):
        slicer.render(_box(), _view(), _ramp_tf(), regions=4, size=(8, 8),
                      renderer="software", blending="maximum", shade=True)


# ------------------------------------------------------------------ closed forms
@pytest.mark.parametrize("direction, up", [((0, 0, -1), (0, 1, 0)), ((0, 0, 1), (0, 1, 0)),
                                           ((1, 0, 0), (0, 0, 1))])
def test_reference_mip_and_average_have_the_closed_form(direction, up):
    """On a box with s = G . p, the ray through a pixel enters and leaves at known
    depths; its maximum (minimum) is s at the far (near) end where G points, and the
    average of a(t) t = t^2 along it is (t0^2 + t0 t1 + t1^2) / 3."""
    mesh, view, tf = _box(), _view(direction, up), _ramp_tf()
    size = (12, 10)
    basis = np.asarray(view.basis, np.float64)
    xy = view.pixel_centers(*size).reshape(-1, 2)
    pts = xy[:, :1] * basis[0] + xy[:, 1:] * basis[1]      # on the focal plane (world)
    d = basis[2]
    axis = int(np.argmax(np.abs(d)))
    others = [a for a in range(3) if a != axis]
    inside = np.all(np.abs(pts[:, others]) < 0.999 * HI[others], axis=1)
    ends = []
    for bound in (LO[axis], HI[axis]):
        p = pts.copy()
        p[:, axis] = bound
        ends.append(p @ G)
    t_ends = np.clip((np.stack(ends, 1) + 1.0) / 2.0, 0, 1)    # range (-1, 1)
    L = HI[axis] - LO[axis]
    lut = tf.lut()
    for mode in MODES:
        ref = render_reference(mesh, view, tf, size, blending=mode).rgba.reshape(-1, 4)
        t0, t1 = t_ends[:, 0], t_ends[:, 1]
        if mode == "maximum":
            state = np.column_stack([np.maximum(t0, t1), np.ones_like(t0)])
        elif mode == "minimum":
            state = np.column_stack([1 - np.minimum(t0, t1), np.ones_like(t0)])
        else:
            integral = L * (t0 * t0 + t0 * t1 + t1 * t1) / 3.0
            state = np.column_stack([integral, np.full_like(t0, L)])
        want = resolve(mode, state, lut, tf.unit_distance)
        np.testing.assert_allclose(ref[inside], want[inside], atol=1e-12, err_msg=mode)
        assert inside.sum() >= 30


def test_shaded_constant_slab_has_the_closed_form_intensity():
    """Constant colour c and opacity a, linear field with gradient G under the
    headlight: every renderer gives (c (ka + kd nl) + ks nl^p)(1 - exp(-a k L / u)),
    nl = |G . d| / |G|, k the gradient-opacity factor, for any plane count."""
    mesh, view = _box(), _view()
    tf = TransferFunction(((0, "#996633"), (1, "#996633")), ((0, 0.8), (1, 0.8)),
                          range=(-1.0, 1.0), unit_distance=0.5)
    light = Lighting(ambient=0.1, diffuse=0.6, specular=0.25, specular_power=7.0,
                     gradient_opacity=0.5)
    nl = abs(G[2]) / np.linalg.norm(G)
    c = np.array(tf.lut()[0, :3])
    lit = c * (0.1 + 0.6 * nl) + 0.25 * nl ** 7.0
    k = min(1.0, np.linalg.norm(G) * 0.5 / 0.5)     # |grad t| = |G| / (hi - lo) * 1
    alpha = 1 - np.exp(-0.8 * k * 1.0 / 0.5)
    want = np.r_[lit * alpha, alpha]
    size = (12, 12)
    inside, _ = _inside(view, size)
    ref = render_reference(mesh, view, tf, size, lighting=light).rgba.reshape(-1, 4)
    np.testing.assert_allclose(ref[inside], np.broadcast_to(want, ref[inside].shape), atol=1e-12)
    for planes in (1, 3, 16):
        res = slicer.render(mesh, view, tf, regions=planes, size=size, renderer="software",
                            shade=True, ambient=0.1, diffuse=0.6, specular=0.25,
                            specular_power=7.0, gradient_opacity=0.5)
        np.testing.assert_allclose(res.rgba.reshape(-1, 4)[inside], np.broadcast_to(want, (inside.sum(), 4)), atol=1e-12)


def test_gradients_are_exact_and_triangles_find_their_tets():
    mesh = _box(n=(4, 5, 3))
    np.testing.assert_allclose(tet_gradients(mesh), np.tile(G, (mesh.n_tets, 1)), atol=1e-12)
    view = _view((0.3, -0.5, -0.8), (0, 1, 0))
    stack = slice_mesh(mesh, view, 9)
    tet = triangle_tets(stack, mesh)
    assert (tet >= 0).all()
    # every triangle's centroid lies in the tet it names
    vs = view.project(mesh.points)
    cen = stack.vertices[stack.triangles].mean(axis=1)
    T = vs[mesh.tets[tet]]
    lam = np.linalg.solve(np.transpose(T[:, 1:] - T[:, :1], (0, 2, 1)),
                          (cen - T[:, 0])[:, :, None])[:, :, 0]
    assert lam.min() > -1e-9 and lam.sum(axis=1).max() < 1 + 1e-9


def _tets_by_vertex_sets(stack, mesh):
    """The tet of every slice triangle by sorted vertex sets (the slow, obvious way)."""
    edges = np.asarray(mesh.edges, np.int64)
    tris = np.asarray(stack.triangles).reshape(-1, 3)
    e = edges[np.asarray(stack.edge_ids)[tris]]
    w = np.asarray(stack.weights)[tris]
    a = np.where(w == 1.0, e[..., 1], e[..., 0])
    b = np.where(w == 0.0, e[..., 0], e[..., 1])
    by_set = {tuple(sorted(t)): i for i, t in enumerate(np.asarray(mesh.tets).tolist())}
    out = []
    for row in np.concatenate([a, b], axis=1).tolist():
        named = tuple(sorted(set(row)))
        out.append(by_set.get(named, -1) if len(named) == 4 else -1)
    return np.array(out, np.int64)


@settings(max_examples=15, deadline=None)
@given(seed=hst.integers(0, 10_000), regions=hst.integers(1, 12), collide=hst.booleans())
def test_triangle_tets_equal_the_vertex_set_lookup(seed, regions, collide):
    from _meshes import delaunay_mesh, random_direction, up_for
    from slicer.renderers import blending
    mesh = delaunay_mesh(60, seed=seed)
    d = random_direction(np.random.default_rng(seed))
    stack = slice_mesh(mesh, _view(d, up_for(d)), regions)
    if collide:    # every point the same code: every lookup collides and is resolved exactly
        codes = blending._tet_codes(mesh)
        codes.code = np.ones_like(codes.code)
    want = _tets_by_vertex_sets(stack, mesh)
    np.testing.assert_array_equal(triangle_tets(stack, mesh), want)
    assert (want >= 0).all()


def test_triangle_tets_on_welded_planes():
    mesh = _box(n=(4, 4, 4))        # planes through grid vertices: welded corners
    view = _view()
    stack = slice_mesh(mesh, view, 3)
    tet = triangle_tets(stack, mesh)
    np.testing.assert_array_equal(tet, _tets_by_vertex_sets(stack, mesh))


# ------------------------------------------------------------------ paths agree
@pytest.fixture(scope="module")
def default_scene():
    from slicer import datasets
    from slicer.io import load_mesh
    mesh = load_mesh("default")
    scene = datasets.load_scene("default")
    view = scene.make_view(mesh)
    tf = scene.make_tf(mesh)
    return mesh, view, tf


@pytest.mark.parametrize("mode", MODES)
def test_every_path_equals_the_software_compositor(default_scene, gl_context, mode):
    """GL (blend equations), GPU slicing, distributed slabs and streamed windows
    (software and GL) give the software compositor's image."""
    mesh, view, tf = default_scene
    size = (48, 40)
    stack = slice_mesh(mesh, view, 12)
    sw = composite_stack(stack, view, tf, size, blending=mode).rgba
    assert sw[..., 3].max() > 0.05
    gl = slicer.render(stack, view, tf, size=size, renderer="gl", blending=mode).rgba
    np.testing.assert_allclose(gl, sw, atol=SOFTWARE_GL_ATOL)
    gpu = slicer.render(mesh, view, tf, regions=12, size=size, renderer="gl", slicing="gpu",
                        blending=mode)
    assert gpu.n_triangles == stack.n_triangles
    np.testing.assert_allclose(gpu.rgba, sw, atol=SOFTWARE_GL_ATOL)
    for renderer in ("software", "gl"):       # slabs in this process: states combined
        sl = slicer.render(mesh, view, tf, regions=12, size=size, renderer=renderer,
                           blending=mode, slabs=3)
        assert len(sl.meta["slabs"]) == 3
        np.testing.assert_allclose(sl.rgba, sw, atol=SOFTWARE_GL_ATOL if renderer == "gl"
                                   else 1e-12)
        st = slicer.render(mesh, view, tf, regions=12, size=size, renderer=renderer,
                           blending=mode, stream=True, memory_budget="1MB")
        assert st.meta.get("streamed") and st.meta["windows"] > 1
        np.testing.assert_allclose(st.rgba, sw, atol=SOFTWARE_GL_ATOL if renderer == "gl"
                                   else 1e-12)


def test_shaded_paths_equal_software(default_scene, gl_context):
    """GL, streamed windows and distributed slabs shade as the software compositor."""
    mesh, view, tf = default_scene
    size = (48, 40)
    for v in (view, view.with_projection("perspective")):
        sw = slicer.render(mesh, v, tf, regions=10, size=size, renderer="software", shade=True)
        gl = slicer.render(mesh, v, tf, regions=10, size=size, renderer="gl", shade=True)
        np.testing.assert_allclose(gl.rgba, sw.rgba, atol=SOFTWARE_GL_ATOL)
        plain = slicer.render(mesh, v, tf, regions=10, size=size, renderer="software")
        assert np.abs(plain.rgba - sw.rgba).max() > 0.01  # shading changed something
        for renderer in ("software", "gl"):   # streamed windows, slabs (float32 over)
            st = slicer.render(mesh, v, tf, regions=10, size=size, renderer=renderer,
                               shade=True, stream=True, memory_budget="1MB")
            assert st.meta["windows"] > 1
            np.testing.assert_allclose(st.rgba, sw.rgba, atol=SOFTWARE_GL_ATOL)
            sl = slicer.render(mesh, v, tf, regions=10, size=size, renderer=renderer,
                               shade=True, slabs=3)
            np.testing.assert_allclose(sl.rgba, sw.rgba, atol=SOFTWARE_GL_ATOL)


def test_composite_is_unchanged(default_scene):
    """blending='composite' (the default) is the composite image, bit for bit."""
    mesh, view, tf = default_scene
    a = slicer.render(mesh, view, tf, regions=8, size=(32, 32), renderer="software")
    b = slicer.render(mesh, view, tf, regions=8, size=(32, 32), renderer="software",
                      blending="composite", shade=False)
    assert np.array_equal(a.rgba, b.rgba)


# ------------------------------------------------------------------ convergence
@pytest.mark.slow
@pytest.mark.parametrize("mode", ["maximum", "average", "shade"])
def test_slicing_converges_to_the_reference(mode):
    """A curved field on a jittered box: the error against the exact reference falls
    as planes are added (max/min: the samples approach the ray's extremes; average:
    the midpoint rule; shade: the composite integral with exact per-tet lighting)."""
    mesh = _box(n=(6, 6, 5), field=lambda p: np.sin(2 * p[:, 0]) + p[:, 1] * p[:, 2] + p[:, 2])
    view = _view((0.2, -0.3, -0.9), (0, 1, 0))
    tf = TransferFunction(((0, "#2040ff"), (0.5, "#20ff40"), (1, "#ff4020")),
                          ((0, 0.2), (1, 2.0)), range=(-1.5, 1.5), unit_distance=0.5)
    size = (24, 24)
    kw = {"shade": True} if mode == "shade" else {"blending": mode}
    ref = render_reference(mesh, view, tf, size,
                           **({"lighting": Lighting()} if mode == "shade" else kw)).rgba
    errs = []
    for planes in (4, 16, 64):
        img = slicer.render(mesh, view, tf, regions=planes, size=size, renderer="software",
                            **kw).rgba
        both = (img[..., 3] > 0) & (ref[..., 3] > 0)
        errs.append(np.abs(img - ref)[both].mean())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.25 * errs[0]


# ------------------------------------------------------------------ scenes and CLI
def test_scene_keys_round_trip():
    from slicer.pipeline.scene import Scene
    s = Scene.from_dict({"mesh": {"source": "default"}, "transfer": {"blending": "maximum"},
                         "light": {"shade": True, "ambient": 0.2, "specular_power": 20}})
    assert s.blending == "maximum" and s.shade is True and s.ambient == 0.2
    assert s.transfer is None            # [transfer] with blending alone keeps the TF
    back = Scene.from_dict(s.to_dict())
    assert (back.blending, back.shade, back.ambient, back.specular_power) == \
        ("maximum", True, 0.2, 20)
    with pytest.raises(SceneError, match=r"\[transfer\] blending"):
        Scene.from_dict({"transfer": {"blending": "maximal"}})
    with pytest.raises(SceneError, match=r"\[light\] diffuse"):
        Scene.from_dict({"light": {"diffuse": 3}})


def test_scene_blending_reaches_the_image():
    from slicer.pipeline.scene import Scene
    mesh, view, tf = _box(), _view(), _ramp_tf()
    scene = Scene(source="arrays", blending="maximum")
    a = slicer.render(mesh, view, tf, regions=6, size=(10, 10), renderer="software",
                      blending="maximum")
    from slicer.renderers.variants import variant_options
    assert variant_options(scene) == ("maximum", None)
    assert a.meta["blending"] == "maximum"


@pytest.mark.parametrize("args, match", [
    (["--blending", "maximun"], "did you mean 'maximum'"),
    (["--blending", "maximum", "--shade"], "--shade applies to blending 'composite' only"),
    (["--shade", "--ambient", "2"], "--ambient must be a number in \\[0, 1\\]"),
    (["--specular-power", "-1"], "--specular-power must be")])
def test_cli_bad_input_is_one_line(capsys, args, match):
    from slicer.cli import main
    code = main(["render", "default", "--regions", "4", "--size", "16x16", "--renderer",
                 "software", "--repeat", "1", "--json", *args])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert pytest.importorskip("re").search(match, err), err


def test_cli_renders_and_saves_the_modes(capsys, tmp_path):
    import json

    from slicer.cli import main
    from slicer.pipeline.scene import Scene
    scene = tmp_path / "s.toml"
    code = main(["render", "default", "--regions", "4", "--size", "16x16", "--renderer",
                 "software", "--repeat", "1", "--json", "--blending", "minimum",
                 "--save-scene", str(scene), "--out", str(tmp_path / "a.png")])
    assert code == 0 and json.loads(capsys.readouterr().out)["n_planes"] == 4
    assert Scene.load(scene).blending == "minimum"
    code = main(["render", "default", "--regions", "4", "--size", "16x16", "--renderer",
                 "software", "--repeat", "1", "--json", "--shade", "--diffuse", "0.5",
                 "--save-scene", str(scene)])
    assert code == 0
    s = Scene.load(scene)
    assert s.shade is True and s.diffuse == 0.5


def test_the_frame_carries_blending_and_lighting_from_the_scene_and_the_arguments():
    """``slicer.resolve``: the scene's ``[transfer] blending`` and ``[light]`` reach
    ``frame.image``; an argument wins over the scene; the key tells the frames apart;
    a scene in a mode renders as the mesh with ``blending=``."""
    from slicer.pipeline.scene import Scene
    scene = Scene(source="default", blending="minimum", shade=None, size=(12, 10),
                  regions=4)
    f = slicer.resolve(scene)
    assert (f.image.blending, f.image.lighting) == ("minimum", None)
    assert slicer.resolve(scene, blending="composite").image.blending == "composite"
    lit = Scene(source="default", shade=True, ambient=0.2, specular_power=20.0, regions=4)
    g = slicer.resolve(lit)
    assert g.image.lighting == Lighting(ambient=0.2, specular_power=20.0)
    assert slicer.resolve(lit, diffuse=0.5).image.lighting.diffuse == 0.5
    assert slicer.resolve(lit, shade=False).image.lighting is None
    keys = {str(slicer.resolve(scene, **kw).key()) for kw in
            ({}, {"blending": "maximum"}, {"blending": "composite"},
             {"blending": "composite", "shade": True})}
    assert len(keys) == 4
    a = slicer.render(scene, renderer="software")
    b = slicer.render(f.mesh, f.view, f.tf, regions=f.regions, size=(12, 10),
                      renderer="software", blending="minimum")
    np.testing.assert_array_equal(a.rgba, b.rgba)
    with pytest.raises(RenderError, match="shade=True cannot be combined with lod"):
        slicer.resolve(lit, lod=0.5)
    with pytest.raises(RenderError, match="quality target cannot be combined with blending"):
        slicer.render(scene, regions=None, quality=2.0, renderer="software")
