"""The GL renderer and the software compositor against closed forms and each other.

Image tests run on both renderers ("gl": moderngl through EGL, "software":
:mod:`slicer.renderers.software`); GL tests skip, with the reason, only when no
OpenGL context can be made (``slicer.testing``'s ``gl_context`` fixture).
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from _meshes import box_mesh
from slicer.images import difference_image, load_png, save_png
from slicer.renderers.software import composite_stack
from _tolerances import ANALYTIC_OPACITY_ATOL, SOFTWARE_GL_ATOL
from slicer.errors import RenderError
from slicer.slicing import slice_mesh
from slicer.model.stack import SliceStack, SliceStats
from slicer.colour.transfer import TransferFunction, default_transfer, slab_alpha
from slicer.model.view import View
from slicer.planes.regions import ZRegions

RENDERERS = [pytest.param("gl", marks=pytest.mark.gl), "software"]


@pytest.fixture
def gl(gl_renderer):
    """A 32 x 32 GL renderer (slicer.testing's factory: skips without a context)."""
    return gl_renderer((32, 32))


def draw(renderer, request, stack, view, tf, size=(32, 32), **kw):
    """``stack`` rendered by ``renderer`` ("gl" only asks for a GL context here, so
    the software half of each test runs without one)."""
    if renderer == "gl":
        r = request.getfixturevalue("gl")
        r.resize(size)
        return r.render_stack(stack, view, tf, **kw)
    return composite_stack(stack, view, tf, size, **kw)


def save_diff(tmp_path, name, a, b):
    """Write both images and their difference heat map (for failures)."""
    save_png(tmp_path / f"{name}_a.png", a)
    save_png(tmp_path / f"{name}_b.png", b)
    save_png(tmp_path / f"{name}_diff.png", difference_image(a, b, gain=50))
    return tmp_path


# --------------------------------------------------------------- fixtures
L = 0.8          # slab thickness (depth extent of the box)
A = 1.7          # opacity per unit distance at the slab's scalar
UNIT = 0.5


def slab(half=0.6, centre=(0.0, 0.0), n=(2, 2, 2)):
    cx, cy = centre
    return box_mesh(n, lo=(cx - half, cy - half, -L / 2), hi=(cx + half, cy + half, L / 2),
                    field=lambda p: np.full(len(p), 0.5))


def slab_tf(opacity=A, unit=UNIT):
    # linear ramp: the LUT reproduces it exactly, so sample(0.5) is A
    return TransferFunction(((0.0, "#000000"), (0.5, (0.2, 0.6, 0.9)), (1.0, "#ffffff")),
                            ((0.0, 0.0), (1.0, 2 * opacity)), range=(0.0, 1.0),
                            unit_distance=unit)


VIEW = View.create(parallel_scale=1.0)  # focal point at the origin, looking down -z


def inside(view, size, x0, x1, y0, y1):
    """(h, w) bool: pixels whose centre is strictly inside the rectangle."""
    c = view.pixel_centers(*size)
    return (c[..., 0] > x0) & (c[..., 0] < x1) & (c[..., 1] > y0) & (c[..., 1] < y1)


# --------------------------------------------------------------- analytic
@pytest.mark.parametrize("renderer", RENDERERS)
@pytest.mark.parametrize("planes", [1, 2, 5, 32, 100])
def test_constant_slab_opacity_is_exact_for_any_plane_count(renderer, planes, request):
    mesh, tf = slab(), slab_tf()
    stack = slice_mesh(mesh, VIEW, ZRegions.uniform_regions(-L / 2, L / 2, planes))
    res = draw(renderer, request, stack, VIEW, tf)
    a = tf.sample(0.5)[1]
    assert abs(a - A) < 1e-6
    want = 1 - np.exp(-a * L / UNIT)
    cover = inside(VIEW, (32, 32), -0.6, 0.6, -0.6, 0.6)
    np.testing.assert_allclose(res.alpha[cover], want, atol=ANALYTIC_OPACITY_ATOL, rtol=0)
    assert np.all(res.alpha[~cover] == 0)
    rgb = tf.sample(0.5)[0]  # premultiplied: colour times total opacity
    np.testing.assert_allclose(res.rgba[cover][:, :3], np.outer(np.full(cover.sum(), want), rgb),
                               atol=ANALYTIC_OPACITY_ATOL, rtol=0)


@pytest.mark.parametrize("renderer", RENDERERS)
@pytest.mark.parametrize("seed", [0, 1])
def test_non_uniform_spacing_renders_the_same_slab(renderer, seed, request):
    rng = np.random.default_rng(seed)
    inner = np.sort(rng.uniform(-L / 2, L / 2, 9 + 10 * seed))
    regions = ZRegions.from_bounds(np.r_[-L / 2, inner, L / 2])
    stack = slice_mesh(slab(), VIEW, regions)
    assert np.ptp(stack.plane_spacing) > 0.01  # really non-uniform
    res = draw(renderer, request, stack, VIEW, slab_tf())
    want = 1 - np.exp(-slab_tf().sample(0.5)[1] * L / UNIT)
    cover = inside(VIEW, (32, 32), -0.6, 0.6, -0.6, 0.6)
    np.testing.assert_allclose(res.alpha[cover], want, atol=ANALYTIC_OPACITY_ATOL, rtol=0)


@pytest.mark.parametrize("renderer", RENDERERS)
def test_each_plane_uses_its_own_spacing(renderer, request):
    """Scalar varying with depth: each plane's opacity differs, so only the right
    pairing of planes with their own slab thickness gives the expected image."""
    mesh = box_mesh((2, 2, 4), lo=(-0.6, -0.6, -L / 2), hi=(0.6, 0.6, L / 2),
                    field=lambda p: 0.5 - p[:, 2])  # depth = -z: s = 0.5 + depth
    bounds = np.r_[-L / 2, -0.37, -0.3, -0.1, 0.25, 0.3, L / 2]
    stack = slice_mesh(mesh, VIEW, ZRegions.from_bounds(bounds))
    assert stack.n_planes == 6
    tf = TransferFunction(((0.0, "#ff0000"), (1.0, "#0000ff")), ((0.0, 0.0), (1.0, 6.0)),
                          range=(0.0, 1.0), unit_distance=UNIT)

    def expected(spacing):
        rgb, a = tf.sample(0.5 + stack.plane_depths)
        alpha = slab_alpha(a, spacing, UNIT)
        out = np.zeros(4)
        for i in range(stack.n_planes)[::-1]:  # back to front
            out = np.r_[rgb[i] * alpha[i], alpha[i]] + (1 - alpha[i]) * out
        return out

    want = expected(stack.plane_spacing)
    assert np.abs(expected(stack.plane_spacing[::-1]) - want).max() > 100 * ANALYTIC_OPACITY_ATOL
    res = draw(renderer, request, stack, VIEW, tf)
    cover = inside(VIEW, (32, 32), -0.6, 0.6, -0.6, 0.6)
    np.testing.assert_allclose(res.rgba[cover], np.tile(want, (cover.sum(), 1)),
                               atol=ANALYTIC_OPACITY_ATOL, rtol=0)


@pytest.mark.parametrize("renderer", RENDERERS)
def test_vtk_image_opacity_model(renderer, request):
    tf = slab_tf(opacity=0.3, unit=0.25)
    for planes in (3, 40):
        stack = slice_mesh(slab(), VIEW, planes)
        res = draw(renderer, request, stack, VIEW, tf, opacity_model="vtk-image")
        a = tf.sample(0.5)[1]
        want = 1 - (1 - a) ** (L / 0.25)
        cover = inside(VIEW, (32, 32), -0.6, 0.6, -0.6, 0.6)
        np.testing.assert_allclose(res.alpha[cover], want, atol=ANALYTIC_OPACITY_ATOL, rtol=0)


@pytest.mark.parametrize("renderer", RENDERERS)
def test_optically_thick_slab_shows_the_tf_colour(renderer, request):
    tf = slab_tf(opacity=40.0, unit=0.05)  # a L / unit = 640: opaque
    stack = slice_mesh(slab(), VIEW, 16)
    bg = (0.9, 0.1, 0.4)
    res = draw(renderer, request, stack, VIEW, tf, background=bg)
    cover = inside(VIEW, (32, 32), -0.6, 0.6, -0.6, 0.6)
    img = res.image
    np.testing.assert_allclose(img[cover], np.tile(tf.sample(0.5)[0], (cover.sum(), 1)),
                               atol=1e-6)
    np.testing.assert_allclose(img[~cover], np.tile(bg, ((~cover).sum(), 1)), atol=1e-7)


@pytest.mark.parametrize("renderer", RENDERERS)
def test_background_shows_through_by_the_transmittance(renderer, request):
    tf = slab_tf()
    stack = slice_mesh(slab(), VIEW, 8)
    bg = np.array([0.3, 0.5, 0.7])
    res = draw(renderer, request, stack, VIEW, tf, background=tuple(bg))
    cover = inside(VIEW, (32, 32), -0.6, 0.6, -0.6, 0.6)
    t = np.exp(-tf.sample(0.5)[1] * L / UNIT)
    want = (1 - t) * tf.sample(0.5)[0] + t * bg
    np.testing.assert_allclose(res.image[cover], np.tile(want, (cover.sum(), 1)),
                               atol=ANALYTIC_OPACITY_ATOL)


@pytest.mark.parametrize("renderer", RENDERERS)
def test_clip_keeps_only_the_planes_inside(renderer, request):
    mesh, tf = slab(), slab_tf()
    regions = ZRegions.uniform_regions(-L / 2, L / 2, 8)
    stack = slice_mesh(mesh, VIEW, regions, clip=(0.0, L / 2))  # planes 4..7 of 8
    assert stack.n_planes == 4
    res = draw(renderer, request, stack, VIEW, tf)
    cover = inside(VIEW, (32, 32), -0.6, 0.6, -0.6, 0.6)
    want = 1 - np.exp(-tf.sample(0.5)[1] * (L / 2) / UNIT)
    np.testing.assert_allclose(res.alpha[cover], want, atol=ANALYTIC_OPACITY_ATOL)
    empty = slice_mesh(mesh, VIEW, regions, clip=(5.0, 6.0))
    assert empty.n_triangles == 0
    assert np.all(draw(renderer, request, empty, VIEW, tf).rgba == 0)


# --------------------------------------------------------------- orientation
@pytest.mark.parametrize("renderer", RENDERERS)
@pytest.mark.parametrize("size", [(32, 32), (48, 24), (21, 33)])
def test_orientation_and_pixel_centres(renderer, size, request):
    """+x appears right of centre, +y above; coverage is exactly the pixels whose
    centre (View.pixel_centers) falls inside the projected box."""
    tf = slab_tf()
    w, h = size
    for centre, right, up in (((0.5, 0.0), True, None), ((0.0, 0.45), None, True)):
        mesh = slab(half=0.23, centre=centre)
        stack = slice_mesh(mesh, VIEW, 4)
        res = draw(renderer, request, stack, VIEW, tf, size=size)
        fg = res.alpha > 0
        cx, cy = centre
        np.testing.assert_array_equal(fg, inside(VIEW, size, cx - 0.23, cx + 0.23,
                                                 cy - 0.23, cy + 0.23))
        rows, cols = np.nonzero(fg)
        if right:
            assert cols.min() >= w / 2
        if up:
            assert rows.max() < h / 2  # row 0 is the top


# --------------------------------------------------------------- ordering
def two_planes(near_rgb, far_rgb, overlap=True):
    """A hand-built stack: two opaque unit squares, plane 0 nearest the camera."""
    sq = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    xy = np.vstack([sq, sq if overlap else sq + [2.0, 0.0]])
    depth = np.r_[np.zeros(4), np.ones(4)]
    s = np.r_[np.zeros(4), np.ones(4)]
    tris = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    stack = SliceStack(np.c_[xy, depth], s, np.zeros(8, np.int64), np.zeros(8), tris,
                       np.array([0, 4, 8]), np.array([0, 2, 4]), np.array([0.0, 1.0]),
                       np.array([1.0, 1.0]), np.array([0, 1]),
                       SliceStats(2, 2, 0, 0, 0.0, 0.0, 0))
    tf = TransferFunction(((0.0, near_rgb), (1.0, far_rgb)), ((0.0, 100.0),), range=(0, 1))
    return stack, tf


@pytest.mark.parametrize("renderer", RENDERERS)
def test_plane_zero_is_in_front(renderer, request):
    stack, tf = two_planes((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    res = draw(renderer, request, stack, VIEW, tf, size=(8, 8))
    np.testing.assert_allclose(res.image[4, 4], [1, 0, 0], atol=1e-6)
    # half-transparent front plane: the back one shows through by its transmittance
    tf2 = replace(tf, opacity=((0.0, -np.log(0.5)), (1.0, 100.0)))
    res = draw(renderer, request, stack, VIEW, tf2, size=(8, 8))
    np.testing.assert_allclose(res.image[4, 4], [0.5, 0, 0.5], atol=1e-5)


@pytest.mark.parametrize("renderer", RENDERERS)
def test_stack_like_objects_are_accepted(renderer, request):
    """Any object with the stack's arrays renders (e.g. a decimated LoD stack)."""
    from types import SimpleNamespace
    stack, tf = two_planes((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), overlap=False)
    like = SimpleNamespace(**{k: getattr(stack, k) for k in (
        "vertices", "scalars", "triangles", "vertex_offsets", "plane_spacing")})
    view = View.create(parallel_scale=1.5)
    a = draw(renderer, request, like, view, tf, size=(16, 8))
    b = draw(renderer, request, stack, view, tf, size=(16, 8))
    np.testing.assert_array_equal(a.rgba, b.rgba)


# --------------------------------------------------------------- GL vs software
@pytest.mark.parametrize("regions, azimuth, elevation, size", [
    (32, 0.0, 0.0, (64, 64)), (50, 30.0, -20.0, (48, 40)), ("nyquist", 0.0, 0.0, (32, 32)),
    (7, 0.0, 0.0, (33, 33)),  # odd size: the sector's straight faces lie on pixel centres
])
def test_gl_matches_software_on_the_default_mesh(default_mesh, gl, tmp_path, regions, azimuth,
                                                  elevation, size):
    view = View.default(default_mesh, azimuth=azimuth, elevation=elevation)
    tf = default_transfer(default_mesh)
    stack = slice_mesh(default_mesh, view, regions)
    gl.resize(size)
    g = gl.render_stack(stack, view, tf)
    s = composite_stack(stack, view, tf, size)
    fg_g, fg_s = g.alpha > 0, s.alpha > 0
    assert fg_g.sum() > 0.2 * fg_g.size
    err = np.abs(g.rgba - s.rgba).max()
    if not (np.array_equal(fg_g, fg_s) and err <= SOFTWARE_GL_ATOL):
        save_diff(tmp_path, "gl_vs_software", g.image, s.image)
        pytest.fail(f"GL vs software: {np.sum(fg_g != fg_s)} coverage differences, max "
                    f"difference {err:.3g} (> {SOFTWARE_GL_ATOL}); images in {tmp_path}")


def test_float16_framebuffer(default_mesh, gl_renderer):
    r = gl_renderer((32, 32), dtype="f2")
    view = View.default(default_mesh)
    tf = default_transfer(default_mesh)
    stack = slice_mesh(default_mesh, view, 16)
    h = r.render_stack(stack, view, tf)
    s = composite_stack(stack, view, tf, (32, 32))
    assert h.rgba.dtype == np.float32
    assert np.abs(h.rgba - s.rgba).max() < 16 * 2.0 ** -11  # half precision, 16 blends


# --------------------------------------------------------------- renderer API
def test_render_one_call_api_and_timings(default_mesh, gl_renderer):
    import slicer
    res = slicer.render(default_mesh, regions=8, size=(40, 30), renderer="gl")
    assert res.rgba.shape == (30, 40, 4) and res.rgba.dtype == np.float32
    assert res.meta["renderer"] == "gl" and res.size == (40, 30)
    # the stages are the parts of the total (each measured, none left out)
    stages = ("slice", "upload", "draw", "readback")
    assert set(res.seconds) == set(stages) | {"total"}
    assert res.seconds["total"] == pytest.approx(sum(res.seconds[k] for k in stages),
                                                 rel=1e-9)
    assert res.seconds["slice"] > 0 and res.seconds["draw"] > 0
    assert res.n_planes == 8 and res.n_triangles == res.meta["stack"].n_triangles
    assert res.meta["tf"].range == default_mesh.field_range("scalar")
    # the same frame as the renderer's own call on the same stack, and the PNG of .save
    direct = gl_renderer((40, 30)).render_stack(res.meta["stack"], res.meta["view"],
                                                res.meta["tf"])
    np.testing.assert_array_equal(res.rgba, direct.rgba)
    assert res._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"


def test_release_is_idempotent_and_final(gl_context):
    from slicer.renderers.gl import Renderer
    with Renderer((8, 8)) as r:
        stack, tf = two_planes((1, 0, 0), (0, 0, 1))
        r.render_stack(stack, VIEW, tf)
    r.release()
    with pytest.raises(RenderError, match="released"):
        r.render_stack(stack, VIEW, tf)


def test_renderers_reuse_buffers(gl_context, default_mesh):
    """Many frames on one renderer allocate nothing new; buffers grow only."""
    from slicer.renderers.gl import Renderer
    view = View.default(default_mesh)
    tf = default_transfer(default_mesh)
    big = slice_mesh(default_mesh, view, 12)
    small = slice_mesh(default_mesh, view, 4)
    with Renderer((16, 16)) as r:
        r.render_stack(big, view, tf)
        vbo = r.vbo
        for stack in (small, big, small):
            r.render_stack(stack, view, tf)
        assert r.vbo is vbo
        a = r.render_stack(small, view, tf).rgba
    with Renderer((16, 16)) as fresh:
        np.testing.assert_array_equal(fresh.render_stack(small, view, tf).rgba, a)


def test_bad_requests_raise_render_errors(gl):
    from slicer.renderers.gl import Renderer
    with pytest.raises(RenderError, match="size"):
        Renderer((0, 10))
    with pytest.raises(RenderError, match="dtype"):
        Renderer((8, 8), dtype="f8")
    stack, tf = two_planes((1, 0, 0), (0, 0, 1))
    bad = replace(stack, triangles=stack.triangles + 10)
    with pytest.raises(RenderError, match="out of range"):
        gl.render_stack(bad, VIEW, tf)
    from slicer.errors import TransferFunctionError
    with pytest.raises(TransferFunctionError, match="opacity model"):
        gl.render_stack(stack, VIEW, tf, opacity_model="linear")


def test_png_is_8bit_srgb_values_row_0_top(tmp_path):
    img = np.zeros((4, 6, 3))
    img[0, :, 0] = 1.0                       # top row red
    img[:, -1, 2] = 0.5                      # right column half blue
    path = save_png(tmp_path / "x.png", img)
    back = load_png(path)
    assert back.shape == (4, 6, 3)
    np.testing.assert_array_equal(np.round(back * 255), np.round(img * 255))
    assert back[3, 5, 2] == 128 / 255


# --------------------------------------------------------------- CLI
def test_cli_render_default_nyquist(tmp_path, capsys, gl_context):
    from slicer.cli import main
    out = tmp_path / "x.png"
    assert main(["render", "default", "--nyquist", "--out", str(out), "--json",
                 "--repeat", "1", "--size", "96x80"]) == 0
    d = json.loads(capsys.readouterr().out)
    # a stack larger than the memory budget is streamed, and the JSON says so
    # (a whole stack says what its bricks opened; a streamed frame has no stack)
    extra = {"streamed", "windows"} if d.get("streamed") else {"bricks", "tets_examined"}
    assert set(d) == {"n_planes", "n_triangles", "spacing", "seconds", "out",
                      "frames_timed"} | extra
    assert d["frames_timed"] == 1
    assert set(d["seconds"]) == {"slice", "upload", "draw", "readback", "total"}
    assert d["n_planes"] == _default_scene_nyquist() and d["out"] == str(out)
    from slicer.io.default_mesh import default_mesh
    assert d["spacing"] < default_mesh().e_min
    img = load_png(out)
    assert img.shape == (80, 96, 3) and img.max() > 0.1


def test_cli_render_software_renderer_matches_gl(tmp_path, capsys, gl_context):
    from slicer.cli import main
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    for path, renderer in ((a, "gl"), (b, "software")):
        assert main(["render", "default", "--regions", "8", "--size", "40x40", "--repeat",
                     "1", "--renderer", renderer, "--out", str(path)]) == 0
    capsys.readouterr()
    # 8-bit images: at most one level apart (rounding of values 1e-5 apart)
    assert np.abs(load_png(a) - load_png(b)).max() <= 1 / 255 + 1e-12


def test_cli_errors_are_one_line(capsys, gl_context):
    from slicer.cli import main
    assert main(["render", "default", "--preset", "jet", "--size", "8x8"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("slicer: error:") and "preset" in err and err.count("\n") == 1
    assert main(["render", "default", "--size", "8y8"]) == 1
    assert "512x512" in capsys.readouterr().err
    assert main(["render", "nope.toml"]) == 1
    assert "no such scene file" in capsys.readouterr().err


def test_cli_demo_writes_its_images(tmp_path, capsys, gl_context):
    from slicer.cli import main
    assert main(["demo", "--out", str(tmp_path), "--size", "48x48", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for name in ("relaxed", "nyquist", "difference", "demo"):
        assert (tmp_path / f"{name}.png").is_file()
    assert d["relaxed"]["n_planes"] == 32
    assert d["nyquist"]["n_planes"] == _default_scene_nyquist()
    assert load_png(tmp_path / "relaxed.png").shape == (48, 48, 3)
    assert 0 < d["difference"]["delta_e_mean"] < 10


def _default_scene_nyquist():
    """Nyquist count of the embedded dataset under its registered default view."""
    from slicer.datasets import load_scene
    from slicer.io.default_mesh import default_mesh
    from slicer.planes.spacing import nyquist_count
    mesh = default_mesh()
    return nyquist_count(mesh, load_scene("default").make_view(mesh))


def test_a_pyvista_plotter_in_the_same_process_does_not_break_rendering(tmp_path):
    """VTK's render window invalidates the process's moderngl context; the front
    door notices and renders on a new one (same image). In a subprocess: the
    invalidation is process-wide."""
    import subprocess
    import sys
    import textwrap
    script = textwrap.dedent("""
        import numpy as np, pyvista as pv, slicer
        a = slicer.render("default", size=(48, 40))
        pl = pv.Plotter(off_screen=True)
        pl.add_mesh(pv.Sphere())
        pl.screenshot(return_img=True)
        pl.close()
        b = slicer.render("default", size=(48, 40))
        from slicer.renderers.gl import Renderer
        Renderer((8, 8)).release()
        print("same" if np.array_equal(a.rgba, b.rgba) else "differ")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300)
    if "no OpenGL" in out.stderr:
        pytest.skip("no OpenGL context")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "same"
