"""Robustness of the core on degenerate geometry, odd parameters and repeat runs."""

import hashlib
import subprocess
import sys
import warnings

import numpy as np
import pytest

from slicer import MeshError, SlicingError, TetMesh, View, slice_mesh
from slicer.model.mesh import LOCAL_EDGES

from _meshes import box_mesh, convex_section_area, delaunay_mesh, random_direction, up_for
from _checks import check_manifold


def tet_soup(n=20, seed=0):
    """Tets sharing no vertices at all."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-2, 2, (n, 1, 3))
    pts = (centres + rng.uniform(-0.4, 0.4, (n, 4, 3))).reshape(-1, 3)
    tets = np.arange(4 * n).reshape(n, 4)
    return TetMesh.from_arrays(pts, tets, {"s": pts[:, 0]})


def test_tet_soup_areas_are_exact_per_tet():
    mesh = tet_soup()
    rng = np.random.default_rng(3)
    d = random_direction(rng)
    view = View.fit(mesh.bounds, direction=d, view_up=up_for(d))
    stack = slice_mesh(mesh, view, 25)
    for i, p in enumerate(stack.plane_depths):
        exact = sum(convex_section_area(mesh.points[t], LOCAL_EDGES, view.direction, p,
                                        view.focal_point) for t in mesh.tets)
        assert stack.plane_areas()[i] == pytest.approx(exact, rel=1e-9, abs=1e-12)
    check_manifold(stack)


def test_non_conforming_mesh_with_hanging_nodes():
    """A coarse box beside a refined one: T-junctions on the shared face."""
    a = box_mesh((1, 1, 1), lo=(0, 0, 0), hi=(1, 1, 1))
    b = box_mesh((2, 2, 2), lo=(1, 0, 0), hi=(2, 1, 1))
    pts = np.vstack([a.points, b.points])
    tets = np.vstack([a.tets, b.tets + a.n_points])
    mesh = TetMesh.from_arrays(pts, tets, {"s": pts[:, 1]})
    view = View.default(mesh, azimuth=25, elevation=15)
    stack = slice_mesh(mesh, view, 30)
    assert stack.volume_estimate == pytest.approx(2.0, rel=2e-3)
    from _meshes import BOX_EDGES, box_corners
    corners = box_corners((0, 0, 0), (2, 1, 1))
    for i, p in enumerate(stack.plane_depths):
        exact = convex_section_area(corners, BOX_EDGES, view.direction, p, view.focal_point)
        assert stack.plane_areas()[i] == pytest.approx(exact, rel=1e-9, abs=1e-12)


def test_duplicate_points_and_a_seam():
    """Coincident but distinct points (an O-grid seam) slice like the welded mesh."""
    a = box_mesh((2, 2, 2), lo=(0, 0, 0), hi=(1, 1, 1))
    b = box_mesh((2, 2, 2), lo=(1, 0, 0), hi=(2, 1, 1))
    pts = np.vstack([a.points, b.points])  # the face x = 1 is duplicated
    tets = np.vstack([a.tets, b.tets + a.n_points])
    mesh = TetMesh.from_arrays(pts, tets, {"s": pts[:, 2]})
    view = View.default(mesh, elevation=40)
    stack = slice_mesh(mesh, view, 16)
    assert stack.volume_estimate == pytest.approx(2.0, rel=5e-3)
    check_manifold(stack, coincident_ok=True)  # the seam: coincident, unconnected


def test_single_layer_and_single_tet_seen_edge_on():
    layer = box_mesh((5, 5, 1), hi=(1.0, 1.0, 0.01))
    for view in (View.default(layer), View.default(layer, elevation=90)):
        stack = slice_mesh(layer, view, 7)
        assert stack.volume_estimate == pytest.approx(0.01, rel=2e-2)
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    one = TetMesh.from_arrays(pts, [[0, 1, 2, 3]], {"s": np.arange(4.0)})
    stack = slice_mesh(one, View.default(one), 1)
    assert stack.n_planes == 1 and stack.n_triangles == 1


def test_inverted_tets_are_reoriented_and_slice_the_same():
    mesh = delaunay_mesh(30, seed=9)
    flipped = mesh.tets[:, [0, 1, 3, 2]]
    other = TetMesh.from_arrays(mesh.points, flipped, {"s": mesh.field("s")})
    view = View.default(mesh, azimuth=10)
    a, b = slice_mesh(mesh, view, 12), slice_mesh(other, view, 12)
    np.testing.assert_allclose(a.plane_areas(), b.plane_areas(), rtol=1e-12)


def test_mesh_of_only_degenerate_cells_is_an_error():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(MeshError, match="empty"):
            TetMesh.from_arrays(pts, [[0, 1, 2, 3]])


@pytest.mark.parametrize("n", [1, 2, 10_000])
def test_region_counts_from_one_to_many(n):
    mesh = box_mesh((2, 2, 2))
    stack = slice_mesh(mesh, View.default(mesh), n)
    assert stack.n_planes == n
    assert stack.volume_estimate == pytest.approx(1.0, rel=1e-9)


def test_absurd_region_counts_fail_early():
    mesh = box_mesh((1, 1, 1))
    with pytest.raises(SlicingError, match="exceeds"):
        slice_mesh(mesh, View.default(mesh), 10 ** 12)


def test_view_parallel_to_faces():
    mesh = box_mesh((3, 3, 3))
    for d in ((1, 0, 0), (0, -1, 0), (0, 0, 1)):
        view = View.fit(mesh.bounds, direction=d, view_up=up_for(np.array(d, float)))
        stack = slice_mesh(mesh, view, 6)  # planes at 1/12, 3/12, ...: between grid layers
        np.testing.assert_allclose(stack.plane_areas(), 1.0, rtol=1e-12)
        check_manifold(stack)


def _digest(stack):
    h = hashlib.sha256()
    for a in (stack.vertices, stack.scalars, stack.edge_ids, stack.weights, stack.triangles,
              stack.vertex_offsets, stack.triangle_offsets):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


DIGEST_SCRIPT = """
import hashlib, numpy as np, slicer
m = slicer.load_mesh("default")
s = slicer.slice_mesh(m, slicer.View.default(m, azimuth=33, elevation=12), 40)
h = hashlib.sha256()
for a in (s.vertices, s.scalars, s.edge_ids, s.weights, s.triangles, s.vertex_offsets,
          s.triangle_offsets):
    h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def test_slicing_is_bit_identical_across_runs_and_processes(default_mesh):
    view = View.default(default_mesh, azimuth=33, elevation=12)
    first = _digest(slice_mesh(default_mesh, view, 40))
    assert _digest(slice_mesh(default_mesh, view, 40)) == first
    out = subprocess.run([sys.executable, "-c", DIGEST_SCRIPT], capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == first


def test_unwritable_output_leaves_nothing_behind(tmp_path):
    from slicer import SliceStack
    from slicer.cli import main
    target = tmp_path / "missing-dir" / "s.npz"  # made, as every output's folder is
    assert main(["slice", "default", "-n", "4", "--out", str(target), "--repeat", "1"]) == 0
    assert SliceStack.load(target).n_planes == 4 and sorted(target.parent.iterdir()) == [target]
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        code = main(["slice", "default", "-n", "4", "--out", str(ro / "s.npz"), "--repeat",
                     "1"])
        if code == 0:  # root ignores permissions: the file must then be complete
            assert SliceStack.load(ro / "s.npz").n_planes == 4
        assert not list(ro.glob("*.tmp*"))
    finally:
        ro.chmod(0o700)
