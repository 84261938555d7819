"""Perspective views from slicing to reference, against closed forms and each other.

Planes stay planes of constant view depth; the renderers project them with the
view's perspective matrix and give each fragment the slab ``ds / cos(theta)``;
the reference casts diverging rays from the eye. Image tests run on both
renderers (GL skips without a context, with the reason).
"""

import numpy as np
import pytest

from _meshes import box_mesh
from _tolerances import ANALYTIC_OPACITY_ATOL, SOFTWARE_GL_ATOL
import slicer
from slicer.renderers.reference import ray_segments, render_reference
from slicer.renderers.software import composite_stack
from slicer.slicing import slice_mesh
from slicer.colour.transfer import TransferFunction, default_transfer
from slicer.model.view import View
from slicer.planes.regions import ZRegions

RENDERERS = [pytest.param("gl", marks=pytest.mark.gl), "software"]

L = 0.8          # slab thickness (depth extent)
A = 1.7          # opacity per unit distance at the slab's scalar
UNIT = 0.5
D = 2.0          # eye to focal point


@pytest.fixture
def gl(gl_renderer):
    return gl_renderer((32, 32))


def draw(renderer, request, stack, view, tf, size=(32, 32), **kw):
    if renderer == "gl":
        r = request.getfixturevalue("gl")
        r.resize(size)
        return r.render_stack(stack, view, tf, **kw)
    return composite_stack(stack, view, tf, size, **kw)


def slab_tf(opacity=A, unit=UNIT):
    return TransferFunction(((0.0, "#000000"), (0.5, (0.2, 0.6, 0.9)), (1.0, "#ffffff")),
                            ((0.0, 0.0), (1.0, 2 * opacity)), range=(0.0, 1.0),
                            unit_distance=unit)


def persp(view_angle=60.0, distance=D, **kw):
    """Looking down -z at the origin from z = distance."""
    return View.create(projection="perspective", view_angle=view_angle, distance=distance, **kw)


def wide_slab(half=3.0, n=(2, 2, 2), depth0=-L / 2):
    """A constant slab between view depths ``depth0`` and ``depth0 + L`` wide
    enough that every pixel's ray crosses both faces (corners included)."""
    return box_mesh(n, lo=(-half, -half, -depth0 - L), hi=(half, half, -depth0),
                    field=lambda p: np.full(len(p), 0.5))


def secants(view, size):
    return view.ray_secant(view.pixel_centers(*size))


# --------------------------------------------------------------- analytic
@pytest.mark.parametrize("renderer", RENDERERS)
@pytest.mark.parametrize("planes", [1, 2, 5, 32, 100])
@pytest.mark.parametrize("size", [(32, 32), (40, 24)])
def test_constant_slab_is_exact_per_pixel_angle(renderer, planes, size, request):
    """Every pixel is 1 - exp(-a L / (u cos theta)) with its own theta, corners as the centre."""
    view, tf = persp(), slab_tf()
    mesh = wide_slab()
    stack = slice_mesh(mesh, view, ZRegions.uniform_regions(-L / 2, L / 2, planes))
    res = draw(renderer, request, stack, view, tf, size=size)
    a = tf.sample(0.5)[1]
    sec = secants(view, size)
    want = 1 - np.exp(-a * L * sec / UNIT)
    np.testing.assert_allclose(res.alpha, want, atol=ANALYTIC_OPACITY_ATOL, rtol=0)
    rgb = tf.sample(0.5)[0]
    np.testing.assert_allclose(res.rgba[..., :3], want[..., None] * rgb,
                               atol=ANALYTIC_OPACITY_ATOL, rtol=0)
    # the corners' rays are 27-40% longer than the centre's: the test can tell
    corner, centre = want[0, 0], want[size[1] // 2, size[0] // 2]
    assert sec[0, 0] > 1.25 and corner - centre > 100 * ANALYTIC_OPACITY_ATOL


@pytest.mark.parametrize("renderer", RENDERERS)
def test_non_uniform_spacing_and_vtk_image_model(renderer, request):
    rng = np.random.default_rng(3)
    regions = ZRegions.from_bounds(np.r_[-L / 2, np.sort(rng.uniform(-L / 2, L / 2, 11)), L / 2])
    view, tf = persp(view_angle=45.0), slab_tf(opacity=0.6)
    stack = slice_mesh(wide_slab(), view, regions)
    sec = secants(view, (32, 32))
    a = tf.sample(0.5)[1]
    res = draw(renderer, request, stack, view, tf)
    np.testing.assert_allclose(res.alpha, 1 - np.exp(-a * L * sec / UNIT),
                               atol=ANALYTIC_OPACITY_ATOL, rtol=0)
    res = draw(renderer, request, stack, view, tf, opacity_model="vtk-image")
    np.testing.assert_allclose(res.alpha, 1 - (1 - a) ** (L * sec / UNIT),
                               atol=ANALYTIC_OPACITY_ATOL, rtol=0)


def test_reference_constant_slab_per_pixel_angle():
    view, tf = persp(), slab_tf()
    mesh = wide_slab(n=(5, 4, 3))
    r = render_reference(mesh, view, tf, (24, 16))
    assert r.meta["stats"]["anomalies"] == 0
    want = 1 - np.exp(-tf.sample(0.5)[1] * L * secants(view, (24, 16)) / UNIT)
    np.testing.assert_allclose(r.rgba[..., 3], want, rtol=1e-13)


# --------------------------------------------------------------- geometry
def square(cx, cy, depth, half, thickness=0.02):
    """A thin square slab of half side ``half`` centred at (cx, cy), view depth ``depth``."""
    return box_mesh((1, 1, 1), lo=(cx - half, cy - half, -depth - thickness / 2),
                    hi=(cx + half, cy + half, -depth + thickness / 2),
                    field=lambda p: np.full(len(p), 0.5))


def projected_box(view, size, cx, cy, depth, half):
    """(h, w) bool: pixels whose centre lies inside the square's perspective image."""
    c = view.pixel_centers(*size)
    k = view.distance / view.eye_depth(depth)
    return ((np.abs(c[..., 0] - cx * k) < half * k) & (np.abs(c[..., 1] - cy * k) < half * k))


@pytest.mark.parametrize("renderer", RENDERERS)
@pytest.mark.parametrize("size", [(48, 48), (64, 40)])
def test_orientation_and_foreshortening(renderer, size, request):
    """+x right, +y up; a far square of the same size is smaller by D / (D + depth),
    and the covered pixels are those inside its projected outline."""
    view, tf = persp(view_angle=50.0), slab_tf(opacity=20.0)
    w, h = size
    for (cx, cy, depth, half) in ((0.45, 0.0, -0.6, 0.2), (0.0, 0.35, 0.9, 0.2),
                                  (-0.5, -0.3, 0.9, 0.2)):
        mesh = square(cx, cy, depth, half)
        stack = slice_mesh(mesh, view, ZRegions.uniform_regions(depth - 0.01, depth + 0.01, 1))
        fg = draw(renderer, request, stack, view, tf, size=size).alpha > 0
        want = projected_box(view, size, cx, cy, depth, half)
        assert want.sum() > 4
        # pixel centres within rounding of the outline may go either way
        c = view.pixel_centers(*size)
        k = view.distance / view.eye_depth(depth)
        edge = np.minimum(np.abs(np.abs(c[..., 0] - cx * k) - half * k),
                          np.abs(np.abs(c[..., 1] - cy * k) - half * k)) < 1e-9
        np.testing.assert_array_equal(fg[~edge], want[~edge])
        rows, cols = np.nonzero(fg)
        if cx > 0:
            assert cols.min() >= w / 2
        if cx < 0:
            assert cols.max() < w / 2 and rows.min() >= h / 2   # left, below
        if cy > 0:
            assert rows.max() < h / 2                           # row 0 is the top
    # the same square near and far: its width in pixels is 2 half D / (D + depth) / pixel
    pixel = 2 * view.half_extent(*size)[1] / h
    widths = []
    for depth in (-0.6, 0.9):
        stack = slice_mesh(square(0.0, 0.0, depth, 0.2), view,
                           ZRegions.uniform_regions(depth - 0.01, depth + 0.01, 1))
        cols = np.nonzero((draw(renderer, request, stack, view, tf, size=size).alpha > 0)
                          .any(axis=0))[0]
        widths.append(len(cols))
        assert abs(len(cols) - 2 * 0.2 * D / (D + depth) / pixel) <= 1
    assert widths[0] > 1.5 * widths[1]    # (2.07 before rounding to pixels)


def test_parallel_views_render_as_before(default_mesh):
    """A view made the old way equals one with the projection spelled out."""
    v0 = View.default(default_mesh)
    v1 = View.default(default_mesh, projection="parallel", view_angle=30.0)
    assert v0.to_dict() == v1.to_dict() and set(v0.to_dict()) == {
        "direction", "view_up", "focal_point", "parallel_scale"}
    tf = default_transfer(default_mesh)
    stack = slice_mesh(default_mesh, v0, 16)
    np.testing.assert_array_equal(composite_stack(stack, v0, tf, (24, 24)).rgba,
                                  composite_stack(stack, v1, tf, (24, 24)).rgba)


# --------------------------------------------------------------- GL vs software
@pytest.mark.parametrize("regions, azimuth, elevation, angle, size", [
    (32, 0.0, 0.0, 30.0, (64, 64)), (50, 30.0, -20.0, 45.0, (48, 40)),
    ("nyquist", 0.0, 0.0, 60.0, (32, 32)), (7, 10.0, 5.0, 20.0, (33, 33)),
])
def test_gl_matches_software_on_the_default_mesh(default_mesh, gl, regions, azimuth, elevation,
                                                  angle, size):
    view = View.default(default_mesh, azimuth=azimuth, elevation=elevation,
                        projection="perspective", view_angle=angle)
    tf = default_transfer(default_mesh)
    stack = slice_mesh(default_mesh, view, regions)
    gl.resize(size)
    g = gl.render_stack(stack, view, tf)
    s = composite_stack(stack, view, tf, size)
    fg_g, fg_s = g.alpha > 0, s.alpha > 0
    assert fg_g.sum() > 0.1 * fg_g.size
    assert np.array_equal(fg_g, fg_s), np.sum(fg_g != fg_s)
    assert np.abs(g.rgba - s.rgba).max() <= SOFTWARE_GL_ATOL


def test_gpu_slicing_matches_cpu_slicing(default_mesh, gl_renderer):
    from slicer.errors import RenderError
    r = gl_renderer((64, 64))
    try:
        r.gpu_slicer()
    except RenderError as exc:
        pytest.skip(str(exc))
    tf = default_transfer(default_mesh)
    for view in (View.default(default_mesh, azimuth=25, projection="perspective"),
                 View.create(focal_point=(0.0, 0.0, 0.2), projection="perspective",
                             distance=0.4, view_angle=70)):           # camera inside
        cpu = r.render(default_mesh, view, tf, 40)
        gpu = r.render(default_mesh, view, tf, 40, slicing="gpu")
        assert gpu.n_triangles == cpu.n_triangles and gpu.n_planes == cpu.n_planes
        d = np.abs(gpu.rgba - cpu.rgba).max(axis=2)
        assert np.mean(d > 1e-5) <= 2e-3, d.max()
        assert cpu.alpha.max() > 0.1


# --------------------------------------------------------------- camera inside
def inside_scene():
    """A box whose back half (behind the camera) is bright: drawn inverted, it would show."""
    mesh = box_mesh((6, 6, 6), lo=(-1, -1, -1), hi=(1, 1, 1),
                    field=lambda p: np.where(p[:, 2] > 0.3, 1.0, 0.2) + 0.1 * p[:, 0])
    view = View.create(focal_point=(0.1, 0.0, -0.2), projection="perspective", distance=0.3,
                       view_angle=70)   # eye at z = 0.1, inside the box
    tf = TransferFunction(((0.0, "#2040ff"), (0.5, "#20ff40"), (1.0, "#ff2020")),
                          ((0.0, 0.4), (0.6, 0.4), (1.0, 3.0)), range=(0.0, 1.2),
                          unit_distance=0.5)
    return mesh, view, tf


@pytest.mark.parametrize("renderer", RENDERERS)
def test_camera_inside_the_bounds_draws_no_plane_behind_the_eye(renderer, request):
    mesh, view, tf = inside_scene()
    size = (32, 32)
    # the front door slices only in front of the near plane
    res = slicer.render(mesh, view, tf, regions=160, size=size,
                        renderer=request.getfixturevalue("gl") if renderer == "gl"
                        else "software")
    stack = res.meta["stack"]
    assert stack.n_planes < 160 and np.all(view.eye_depth(stack.plane_depths)
                                           > view.near_distance)
    # a stack sliced without the near plane renders the same: the renderer drops the rest
    full = slice_mesh(mesh, view, 160)
    assert np.any(view.eye_depth(full.plane_depths) < 0)
    again = draw(renderer, request, full, view, tf, size=size)
    np.testing.assert_allclose(again.rgba, res.rgba, atol=1e-6, rtol=0)
    # and it is the exact image: the bright part behind the eye is nowhere
    ref = render_reference(mesh, view, tf, size)
    assert ref.meta["stats"]["anomalies"] == 0
    d = slicer.compare(ref.image, res.image, mask="all")
    assert d.delta_e_mean < 0.5, d.delta_e_mean
    assert res.image[..., 0].max() < 0.5   # red (s = 1.2) lies behind the eye only


def test_reference_inside_the_bounds_integrates_from_the_near_plane():
    """Ray length inside the box from the near plane to the exit, camera inside."""
    mesh = box_mesh((6, 6, 6), lo=(-1, -1, -1), hi=(1, 1, 1), jitter=0.3)
    view = View.create((0.3, 0.2, -1), (0, 1, 0), focal_point=(0.1, 0.2, 0.0),
                       projection="perspective", distance=0.5, view_angle=60)
    w = h = 24
    seg = ray_segments(mesh, view, (w, h))
    lengths = seg.path_lengths(w * h).reshape(h, w)
    xy = view.pixel_centers(w, h)
    chords = np.array([[_chord(view, xy[j, i], (-1, -1, -1), (1, 1, 1), near=True)
                        for i in range(w)] for j in range(h)])
    np.testing.assert_allclose(lengths, chords, atol=1e-12)
    assert np.all(seg.tet < mesh.n_tets)


# --------------------------------------------------------------- reference exactness
def _chord(view, xy, lo, hi, near=False):
    """Length of the ray from the eye through focal-plane point ``xy`` inside [lo, hi]
    (from the near plane on when ``near``)."""
    eye = view.camera_position()
    d = view.focal_point + xy[0] * view.right + xy[1] * view.view_up - eye
    d = d / np.linalg.norm(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (np.asarray(lo, float) - eye) / d
        t1 = (np.asarray(hi, float) - eye) / d
    tmin = max(np.nanmax(np.minimum(t0, t1)), 0.0)
    if near:
        tmin = max(tmin, view.near_distance / np.dot(d, view.direction))
    return max(np.nanmin(np.maximum(t0, t1)) - tmin, 0.0)


@pytest.mark.parametrize("jitter", [0.0, 0.3])
@pytest.mark.parametrize("az, el, angle", [(0, 0, 50), (30, 20, 30), (-100, 50, 80),
                                           (180, -60, 10)])
def test_reference_rays_are_watertight(jitter, az, el, angle):
    """Total ray length inside a tetrahedralised box is its analytic chord for rays
    from the eye: none lost or counted twice at shared faces, edges and vertices."""
    lo, hi = (-1, -0.5, 0), (1, 0.5, 0.6)
    mesh = box_mesh((5, 4, 3), lo, hi, jitter=jitter)
    view = View.fit(mesh.bounds, azimuth=az, elevation=el, projection="perspective",
                    view_angle=angle)
    w = h = 20
    seg = ray_segments(mesh, view, (w, h))
    lengths = seg.path_lengths(w * h).reshape(h, w)
    xy = view.pixel_centers(w, h)
    chords = np.array([[_chord(view, xy[j, i], lo, hi) for i in range(w)] for j in range(h)])
    np.testing.assert_allclose(lengths, chords, atol=1e-12)
    assert np.count_nonzero(chords) > 50


def test_reference_rays_through_vertices_and_edges():
    """The eye on a grid line of the Kuhn split: the central rays run exactly through
    grid vertices and along edges and faces."""
    mesh = box_mesh((8, 8, 4), lo=(-1, -1, 0), hi=(1, 1, 1))
    view = View.create(focal_point=(0.0, 0.0, 0.5), projection="perspective", distance=2.5,
                       view_angle=40)
    seg = ray_segments(mesh, view, (33, 33))
    lengths = seg.path_lengths(33 * 33).reshape(33, 33)
    xy = view.pixel_centers(33, 33)
    chords = np.array([[_chord(view, xy[j, i], (-1, -1, 0), (1, 1, 1)) for i in range(33)]
                       for j in range(33)])
    np.testing.assert_allclose(lengths, chords, atol=1e-12)


def test_reference_segments_meet_bit_exactly():
    mesh = box_mesh((6, 6, 6), jitter=0.3, field=lambda p: np.sin(3 * p[:, 0]) + p[:, 2])
    view = View.fit(mesh.bounds, azimuth=25, elevation=35, projection="perspective",
                    view_angle=60)
    seg = ray_segments(mesh, view, (24, 24))
    same = seg.pixel[1:] == seg.pixel[:-1]
    assert same.sum() > 1000
    np.testing.assert_array_equal(seg.z1[:-1][same], seg.z0[1:][same])
    np.testing.assert_array_equal(seg.s1[:-1][same], seg.s0[1:][same])


def test_reference_scalar_is_perspective_correct():
    """A linear field: the scalar at each segment end equals the field at that point."""
    field = lambda p: 0.3 + p[:, 0] - 2 * p[:, 1] + 0.5 * p[:, 2]  # noqa: E731
    mesh = box_mesh((4, 4, 4), jitter=0.2, field=field)
    view = View.fit(mesh.bounds, azimuth=40, elevation=-25, projection="perspective",
                    view_angle=70)
    seg = ray_segments(mesh, view, (16, 12))
    xy = view.pixel_centers(16, 12).reshape(-1, 2)[seg.pixel]
    sec = view.ray_secant(xy)
    for z, s in ((seg.z0, seg.s0), (seg.z1, seg.s1)):
        depth = z / sec                                   # distance along the ray -> depth
        k = view.eye_depth(depth) / view.distance
        p = (view.focal_point + (xy[:, :1] * k[:, None]) * view.right
             + (xy[:, 1:] * k[:, None]) * view.view_up + depth[:, None] * view.direction)
        np.testing.assert_allclose(s, field(p), atol=1e-12)


# --------------------------------------------------------------- convergence
def _convergence(mesh, view, tf, size, counts):
    ref = render_reference(mesh, view, tf, size)
    out = []
    for k in counts:
        img = slicer.render(mesh, view, tf, regions=k, size=size).image
        out.append(slicer.compare(ref.image, img, mask="foreground").delta_e_mean)
    return out


@pytest.mark.parametrize("name, top", [("spx", 4), ("default", 1)])
def test_slicer_converges_to_the_reference(name, top, dataset):
    """Mean Delta E falls as the planes grow and is <= 0.2 at 4x Nyquist on Spx (at the
    Nyquist count on the embedded mesh, which needs no data: 4x would be 10 M triangles)."""
    mesh = dataset(name)
    scene = slicer.load_scene(name)
    view = scene.override(projection="perspective").make_view(mesh)
    assert view.perspective
    tf = scene.make_tf(mesh)
    n = slicer.nyquist_count(mesh, view)
    counts = [max(top * n // 16, 2), top * n // 4, top * n // 2, top * n]
    de = _convergence(mesh, view, tf, (64, 64), counts)
    assert all(b < a for a, b in zip(de, de[1:])), de
    assert de[-1] <= 0.2, de
    assert de[0] > 4 * de[-1], de
