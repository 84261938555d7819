"""Robustness of rendering: odd image sizes, sizes above the GL maximum, bad
``--size`` strings, non-finite stacks, output paths that cannot be written or
already exist (no partial files, ever), and bit-identical images across runs.
"""

import hashlib
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from _meshes import box_mesh
from slicer.images import load_png, save_png
from slicer.renderers.software import composite_stack
from _tolerances import ANALYTIC_OPACITY_ATOL, SOFTWARE_GL_ATOL
from slicer.errors import RenderError
from slicer.slicing import slice_mesh
from slicer.colour.transfer import TransferFunction
from slicer.model.view import View
from slicer.planes.regions import ZRegions

L, A, UNIT = 0.8, 1.7, 0.5
VIEW = View.create(parallel_scale=1.0)  # looking down -z at the origin


@pytest.fixture
def gl(gl_renderer):
    """An 8 x 8 GL renderer (slicer.testing's factory: skips without a context)."""
    return gl_renderer((8, 8))


def slab_stack(planes=7, half=0.6):
    """A constant-scalar slab |x|, |y| <= half, |z| <= L/2, and a TF whose
    opacity at its scalar is A: every covered pixel has alpha 1 - exp(-A L / UNIT)."""
    mesh = box_mesh((2, 2, 2), lo=(-half, -half, -L / 2), hi=(half, half, L / 2),
                    field=lambda p: np.full(len(p), 0.5))
    tf = TransferFunction(((0.0, "#000000"), (0.5, (0.2, 0.6, 0.9)), (1.0, "#ffffff")),
                          ((0.0, 0.0), (1.0, 2 * A)), range=(0.0, 1.0), unit_distance=UNIT)
    return slice_mesh(mesh, VIEW, ZRegions.uniform_regions(-L / 2, L / 2, planes)), tf


WANT = 1 - np.exp(-A * L / UNIT)


# ------------------------------------------------------------ image sizes
@pytest.mark.parametrize("size", [(1, 1), (1, 9), (9, 1), (2, 3), (3, 2)])
def test_tiny_and_thin_images_are_correct(gl, size):
    """1x1 and one-pixel-wide images: the analytic slab opacity where the pixel
    centre is inside the slab, zero outside, and GL equal to the software oracle."""
    stack, tf = slab_stack()
    gl.resize(size)
    res = gl.render_stack(stack, VIEW, tf)
    soft = composite_stack(stack, VIEW, tf, size)
    assert res.rgba.shape == (size[1], size[0], 4)
    c = VIEW.pixel_centers(*size)
    cover = (np.abs(c[..., 0]) < 0.6) & (np.abs(c[..., 1]) < 0.6)
    assert cover.any()  # the image centre is inside the slab at every size
    np.testing.assert_allclose(res.alpha[cover], WANT, atol=ANALYTIC_OPACITY_ATOL, rtol=0)
    assert np.all(res.alpha[~cover] == 0)
    np.testing.assert_allclose(res.rgba, soft.rgba, atol=SOFTWARE_GL_ATOL, rtol=0)


def test_size_at_the_gl_maximum_renders_and_above_it_is_a_render_error(gl):
    from slicer.renderers import gl as render
    wmax, hmax = render.gl_max_size()
    assert wmax >= 1024 and hmax >= 1024
    stack, tf = slab_stack(planes=2)
    gl.resize((wmax, 1))  # the widest image this context makes: one row
    row = gl.render_stack(stack, VIEW, tf).alpha[0]
    c = VIEW.pixel_centers(wmax, 1)[0, :, 0]
    np.testing.assert_allclose(row[np.abs(c) < 0.6], WANT, atol=ANALYTIC_OPACITY_ATOL)
    for size in ((wmax + 1, 8), (8, hmax + 1), (10 ** 6, 10 ** 6)):
        with pytest.raises(RenderError, match="size"):
            render.Renderer(size)
        with pytest.raises(RenderError, match="size"):
            gl.resize(size)
    assert gl.size == (wmax, 1)  # a refused resize leaves the renderer usable
    gl.resize((4, 4))
    assert gl.render_stack(stack, VIEW, tf).rgba.shape == (4, 4, 4)


def test_the_gl_limit_comes_from_the_context(gl, monkeypatch):
    """A context with a smaller maximum than the software bound (16384): the
    GL query decides, and the message says what the maximum is."""
    from slicer.renderers import gl as render
    monkeypatch.setattr(render, "gl_max_size", lambda ctx=None: (64, 32))
    with pytest.raises(RenderError, match="maximum of 64x32"):
        gl.resize((65, 8))
    with pytest.raises(RenderError, match="maximum of 64x32"):
        gl.resize((8, 33))
    gl.resize((64, 32))
    assert gl.size == (64, 32)


def test_a_frame_that_cannot_fit_in_memory_is_refused_before_allocating(gl, monkeypatch):
    from slicer import memory
    from slicer.renderers.gl import Renderer
    monkeypatch.setattr(memory, "available_bytes", lambda: 10_000_000)  # 10 MB
    with pytest.raises(RenderError, match=r"2048x2048 frame needs about 201\.3 MB.*10\.0 MB"):
        Renderer((2048, 2048))
    gl.resize((16, 16))  # 12 kB: fine


@pytest.mark.parametrize("size", [(0, 1), (1, 0), (-3, 4), (4, -3), (1.5, 2), (True, 4),
                                  ("a", 4), (4,), (1, 2, 3), None, "64x64"])
def test_bad_image_sizes_are_render_errors(size):
    """Both renderers refuse sizes that are not two positive integers (the
    software compositor without any GL context)."""
    stack, tf = slab_stack(planes=1)
    with pytest.raises(RenderError, match="size"):
        composite_stack(stack, VIEW, tf, size if size is not None else (0, 0))


@pytest.mark.parametrize("text", ["0x0", "0x5", "-5x5", "5x-5", "axb", "512x", "x512",
                                  "5x5x5", "", " ", "1_0x4", "\u0661\u0662x12", "+3x4",
                                  "3.5x4", "1e3x4", "512*512"])
def test_bad_size_strings_are_one_line_errors(text, capsys):
    from slicer.cli import main
    assert main(["render", "default", "-n", "2", f"--size={text}", "--repeat", "1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("slicer: error: --size") and err.count("\n") == 1


@pytest.mark.parametrize("text, size", [("1x1", (1, 1)), ("7", (7, 7)), ("3X5", (3, 5)),
                                        (" 4 x 6 ", (4, 6))])
def test_good_size_strings(text, size, tmp_path, capsys, gl):
    from slicer.cli import main
    out = tmp_path / "x.png"
    assert main(["render", "default", "-n", "2", "--size", text, "--repeat", "1", "--out",
                 str(out)]) == 0
    capsys.readouterr()
    assert load_png(out).shape == (size[1], size[0], 3)


# ------------------------------------------------------- non-finite input
@pytest.mark.parametrize("what", ["vertices", "scalars", "plane_spacing", "huge"])
def test_non_finite_stacks_are_render_errors_not_blank_images(gl, what):
    stack, tf = slab_stack(planes=3)
    if what == "vertices":
        v = stack.vertices.copy()
        v[5, 0] = np.nan
        bad = replace(stack, vertices=v)
    elif what == "scalars":
        s = stack.scalars.copy()
        s[2] = np.inf
        bad = replace(stack, scalars=s)
    elif what == "plane_spacing":
        bad = replace(stack, plane_spacing=np.r_[stack.plane_spacing[:-1], np.nan])
    else:  # finite in float64, infinite in the float32 vertex buffer
        v = stack.vertices.copy()
        v[0, 1] = 1e300
        bad = replace(stack, vertices=v)
    with pytest.raises(RenderError, match="NaN or infinite"):
        gl.render_stack(bad, VIEW, tf)
    if what != "huge":
        with pytest.raises(RenderError, match="NaN or infinite"):
            composite_stack(bad, VIEW, tf, (8, 8))


def test_empty_stacks_render_the_background(gl):
    """No plane inside the clip range, or planes with no triangles: a transparent
    image over the background, on both backends."""
    mesh = box_mesh((2, 2, 2))
    view = View.default(mesh)
    empty = slice_mesh(mesh, view, 8, clip=(1e6, 2e6))
    assert empty.n_planes == 0
    stack, tf = slab_stack()
    tf_ = replace(tf, range=(0.0, 1.0))
    outside = slice_mesh(mesh, view, ZRegions.uniform_regions(50.0, 60.0, 4))
    assert outside.n_planes == 4 and outside.n_triangles == 0
    for s in (empty, outside):
        gl.resize((6, 5))
        res = gl.render_stack(s, view, tf_, background=(0.2, 0.4, 0.6))
        assert np.all(res.rgba == 0)
        np.testing.assert_allclose(res.image, np.broadcast_to([0.2, 0.4, 0.6], (5, 6, 3)))
        assert np.all(composite_stack(s, view, tf_, (6, 5)).rgba == 0)


# ------------------------------------------------------------ output paths
def _no_temp_files(folder):
    return [p.name for p in folder.rglob("*") if ".tmp" in p.name]


@pytest.mark.parametrize("option", ["--out", "--save-scene"])
def test_unwritable_outputs_fail_before_the_work(option, tmp_path, capsys, monkeypatch):
    """A directory, a file where a parent folder must be, a name that is too long:
    one-line errors, raised before anything is sliced, and nothing written.
    (Tests run as root, where permission bits do not stop a write; these do.)"""
    from slicer import slicing
    from slicer.cli import main

    def no_slicing(*a, **k):
        raise AssertionError("sliced before checking the output path")
    monkeypatch.setattr(slicing, "slice_mesh", no_slicing)
    blocker = tmp_path / "file.txt"
    blocker.write_text("keep me")
    suffix = ".png" if option == "--out" else ".toml"
    for target, needle in ((tmp_path, "is a directory"),
                           (blocker / f"x{suffix}", "not a directory"),
                           (blocker / "deeper" / f"x{suffix}", "not a directory"),
                           (tmp_path / ("n" * 300 + suffix), "too long")):
        code = main(["render", "default", "-n", "2", "--size", "8x8", "--repeat", "1",
                     option, str(target)])
        err = capsys.readouterr().err
        assert code == 1 and needle in err and err.count("\n") == 1, err
    assert blocker.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_existing_outputs_are_replaced_whole(tmp_path, capsys, gl):
    from slicer.cli import main
    from slicer.pipeline.scene import Scene
    out, scene = tmp_path / "x.png", tmp_path / "s.toml"
    out.write_bytes(b"old image" * 1000)
    scene.write_text("old scene " * 1000)
    assert main(["render", "default", "-n", "3", "--size", "12x10", "--repeat", "1",
                 "--out", str(out), "--save-scene", str(scene)]) == 0
    capsys.readouterr()
    assert load_png(out).shape == (10, 12, 3)
    assert Scene.load(scene).size == (12, 10)
    assert _no_temp_files(tmp_path) == []


def test_a_failing_write_leaves_the_old_file_intact(tmp_path, capsys, gl, monkeypatch):
    """Disk full half-way through the PNG / the scene: the old files are kept
    byte for byte and no temporary file is left."""
    import errno

    import PIL.Image

    from slicer.cli import main
    out, scene = tmp_path / "x.png", tmp_path / "s.toml"
    old_png, old_toml = b"old image" * 100, "old scene\n" * 100
    out.write_bytes(old_png)
    scene.write_text(old_toml)

    def half_then_full(self, fp, *a, **k):
        with open(fp, "wb") as f:
            f.write(b"\x89PNG partial")
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(PIL.Image.Image, "save", half_then_full)
    assert main(["render", "default", "-n", "2", "--size", "8x8", "--repeat", "1",
                 "--out", str(out)]) == 1
    assert "No space left" in capsys.readouterr().err
    assert out.read_bytes() == old_png and _no_temp_files(tmp_path) == []
    monkeypatch.undo()

    def fail_replace(src, dst):
        raise OSError(errno.EIO, "Input/output error")
    monkeypatch.setattr(os, "replace", fail_replace)
    assert main(["render", "default", "-n", "2", "--size", "8x8", "--repeat", "1",
                 "--save-scene", str(scene)]) == 1
    monkeypatch.undo()
    assert "Input/output error" in capsys.readouterr().err
    assert scene.read_text() == old_toml and _no_temp_files(tmp_path) == []


def test_save_png_of_bad_images_writes_nothing(tmp_path):
    target = tmp_path / "x.png"
    nan = np.zeros((3, 3, 3))
    nan[1, 1, 0] = np.nan
    for bad in (np.zeros((4, 4, 7)), np.zeros((0, 4, 3)), np.zeros(5), np.zeros((4, 4)), nan):
        with pytest.raises(RenderError, match="image"):
            save_png(target, bad)
        assert list(tmp_path.iterdir()) == []


def test_demo_output_folder_problems_fail_before_rendering(tmp_path, capsys, monkeypatch):
    from slicer import slicing
    from slicer.cli import main
    monkeypatch.setattr(slicing, "slice_mesh", lambda *a, **k: (_ for _ in ()).throw(
        AssertionError("rendered before checking --out")))
    f = tmp_path / "afile"
    f.write_text("x")
    for target in (f, f / "sub"):
        assert main(["demo", "--out", str(target), "--size", "8x8"]) == 1
        err = capsys.readouterr().err
        assert err.startswith("slicer: error: --out") and err.count("\n") == 1
    assert f.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_demo_figure_write_failure_leaves_no_partial_file(tmp_path, capsys, gl,
                                                          monkeypatch):
    import matplotlib.figure

    from slicer.cli import main

    def broken(self, fname, *a, **k):
        with open(fname, "wb") as f:
            f.write(b"partial")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    assert main(["demo", "--out", str(tmp_path), "--size", "16x16"]) == 1
    assert "No space left" in capsys.readouterr().err
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "demo.png" not in names and "difference.png" not in names
    assert _no_temp_files(tmp_path) == []
    for name in names:  # what was written before the failure is complete
        assert load_png(tmp_path / name).shape == (16, 16, 3)


# ------------------------------------------------------------ determinism
PNG_SCRIPT = """
import hashlib, io, sys
import numpy as np
import slicer
from slicer.renderers.gl import Renderer
from slicer.colour.transfer import default_transfer
m = slicer.load_mesh("default")
v = slicer.View.default(m, azimuth=27, elevation=14)
with Renderer((64, 48)) as r:
    res = r.render(m, v, default_transfer(m), 40)
print(hashlib.sha256(np.ascontiguousarray(res.rgba).tobytes()).hexdigest())
"""


def _rgba_digest(res):
    return hashlib.sha256(np.ascontiguousarray(res.rgba).tobytes()).hexdigest()


def test_images_are_bit_identical_across_renders_renderers_and_processes(default_mesh, gl,
                                                                         tmp_path):
    """The same stack and view give the same float framebuffer bit for bit:
    twice on one renderer, on a fresh renderer, in a fresh process (a new GL
    context), and the PNGs are byte-identical."""
    from slicer.renderers.gl import Renderer
    from slicer.colour.transfer import default_transfer
    view = View.default(default_mesh, azimuth=27, elevation=14)
    tf = default_transfer(default_mesh)
    gl.resize((64, 48))
    first = gl.render(default_mesh, view, tf, 40)
    again = gl.render(default_mesh, view, tf, 40)
    with Renderer((64, 48)) as fresh:
        other = fresh.render(default_mesh, view, tf, 40)
    digest = _rgba_digest(first)
    assert first.alpha.max() > 0.1
    assert _rgba_digest(again) == digest and _rgba_digest(other) == digest
    a, b = save_png(tmp_path / "a.png", first.image), save_png(tmp_path / "b.png", other.image)
    assert Path(a).read_bytes() == Path(b).read_bytes()
    out = subprocess.run([sys.executable, "-c", PNG_SCRIPT], capture_output=True, text=True,
                         check=True, timeout=300).stdout.strip()
    assert out == digest


def test_software_images_are_bit_identical(default_mesh):
    view = View.default(default_mesh, azimuth=-40, elevation=30)
    stack = slice_mesh(default_mesh, view, 12)
    from slicer.colour.transfer import default_transfer
    tf = default_transfer(default_mesh)
    a = composite_stack(stack, view, tf, (24, 20))
    b = composite_stack(slice_mesh(default_mesh, view, 12), view, tf, (24, 20))
    assert a.alpha.max() > 0.1 and _rgba_digest(a) == _rgba_digest(b)
