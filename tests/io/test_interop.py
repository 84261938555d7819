"""pyvista interop: TetMesh from/to pyvista, SliceStack as a MultiBlock of slices,
a rendered image placed in a pyvista scene."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import pyvista as pv

import slicer
from slicer.io import load_mesh


@pytest.fixture(scope="module")
def grid():
    g = pv.ImageData(dimensions=(5, 4, 3), spacing=(0.5, 1, 2)).cast_to_unstructured_grid()
    g["s"] = np.sin(np.arange(g.n_points, dtype=float))
    g["v"] = np.c_[g.points[:, 0], g.points[:, 1], np.zeros(g.n_points)]
    return g


def test_from_pyvista_splits_cells_and_keeps_fields(grid):
    mesh = slicer.TetMesh.from_pyvista(grid)
    assert mesh.n_tets == 5 * grid.n_cells or mesh.n_tets == 6 * grid.n_cells
    assert mesh.volume == pytest.approx(2.0 * 3.0 * 4.0, rel=1e-12)
    np.testing.assert_array_equal(mesh.field("s"), grid["s"])
    np.testing.assert_allclose(mesh.field("v_magnitude"), np.linalg.norm(grid["v"], axis=1))
    same = load_mesh(grid)
    np.testing.assert_array_equal(same.tets, mesh.tets)


def test_to_pyvista_round_trips(default_mesh):
    g = default_mesh.to_pyvista()
    assert isinstance(g, pv.UnstructuredGrid) and g.active_scalars_name == next(
        iter(default_mesh.fields))
    back = slicer.TetMesh.from_pyvista(g)
    np.testing.assert_array_equal(back.points, default_mesh.points)
    np.testing.assert_array_equal(back.tets, default_mesh.tets)
    for name, values in default_mesh.fields.items():
        np.testing.assert_array_equal(back.field(name), values)
    assert g.volume == pytest.approx(default_mesh.volume, rel=1e-12)


def test_slice_stack_to_pyvista(default_mesh):
    """One PolyData per plane; world points lie on their plane and are exactly the
    edge interpolation (1 - w) p[a] + w p[b]; the arrays and areas are the stack's."""
    view = slicer.View.default(default_mesh, azimuth=30, elevation=20)
    stack = slicer.slice_mesh(default_mesh, view, 12)
    blocks = stack.to_pyvista(view)
    local = stack.to_pyvista()
    assert isinstance(blocks, pv.MultiBlock) and blocks.n_blocks == stack.n_planes
    e = default_mesh.edges
    for k, block in enumerate(blocks):
        sl = stack.plane(k)
        assert block.n_cells == sl.n_triangles and block.n_points == len(sl.scalars)
        assert block.field_data["depth"][0] == sl.depth
        assert block.field_data["plane_id"][0] == stack.plane_ids[k]
        np.testing.assert_array_equal(block[stack.field], sl.scalars)
        np.testing.assert_array_equal(block["edge_ids"], sl.edge_ids)
        np.testing.assert_array_equal(block["weights"], sl.weights)
        assert block.active_scalars_name == stack.field
        p = np.asarray(block.points)
        np.testing.assert_allclose(view.depth(p), sl.depth, atol=1e-12)
        a, b = default_mesh.points[e[sl.edge_ids, 0]], default_mesh.points[e[sl.edge_ids, 1]]
        np.testing.assert_allclose(p, (1 - sl.weights[:, None]) * a + sl.weights[:, None] * b,
                                   atol=1e-12)
        np.testing.assert_array_equal(np.asarray(local[k].points), stack.vertices[
            stack.vertex_offsets[k]:stack.vertex_offsets[k + 1]])
        if sl.n_triangles:
            assert block.area == pytest.approx(sl.area, rel=1e-10)


def test_an_image_in_a_pyvista_scene_is_the_image(tmp_path):
    """The image on its focal-plane rectangle, seen by pyvista through the same
    (parallel) camera at the same size, is the image pixel for pixel (run in a
    subprocess with VTK's EGL window, as the VTK peers)."""
    script = textwrap.dedent("""
        import numpy as np, pyvista as pv, slicer, sys
        r = slicer.render("default", renderer="software", size=(96, 64), tf="coolwarm",
                          background=(0.1, 0.2, 0.3))
        view = r.meta["view"]
        tex = r.to_pyvista_texture()
        tex.interpolate = False
        pl = pv.Plotter(off_screen=True, window_size=r.size)
        pl.add_mesh(r.image_plane(), texture=tex, lighting=False)
        pl.camera.position = view.camera_position()
        pl.camera.focal_point = view.focal_point
        pl.camera.up = view.view_up
        pl.enable_parallel_projection()
        pl.camera.parallel_scale = view.parallel_scale
        pl.reset_camera_clipping_range()
        shot = pl.screenshot(return_img=True)
        ours = np.round(np.clip(r.image, 0, 1) * 255).astype(np.uint8)
        np.save(sys.argv[1], np.stack([shot, ours]))
    """)
    out = tmp_path / "imgs.npy"
    env = dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow")
    r = subprocess.run([sys.executable, "-c", script, str(out)], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    shot, ours = np.load(out)
    assert shot.shape == ours.shape == (64, 96, 3)
    np.testing.assert_array_equal(shot, ours)
