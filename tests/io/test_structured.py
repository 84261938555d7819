"""Structured grids split into tets in NumPy (slicer.io.structured): VTK's
5-tet order exactly, conforming (every interior face shared by two tets),
volumes exact, strides, and the readers of ImageData, RectilinearGrid and
StructuredGrid files that never call VTK's triangulate()."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slicer.errors import MeshError
from slicer.io import load_mesh
from slicer.io.structured import hex_split, stride_ids, strided_ids
from slicer.model.mesh import signed_volumes

pv = pytest.importorskip("pyvista")

_FACES = np.array([(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)])


def _grid_points(axes):
    """(n, 3) points of a rectilinear grid, i fastest."""
    x, y, z = axes
    Z, Y, X = np.meshgrid(z, y, x, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)


@pytest.mark.parametrize("dims", [(2, 2, 2), (3, 4, 2), (5, 3, 4), (4, 4, 4)])
def test_five_tet_split_is_vtks(dims):
    """The NumPy split is vtkDataSetTriangleFilter's on structured data, tet for
    tet and vertex for vertex (PLOT3D meshes are unchanged by the switch)."""
    sg = pv.StructuredGrid()
    sg.points = _grid_points([np.arange(d, dtype=float) for d in dims])
    sg.dimensions = dims
    vtk = np.asarray(sg.triangulate().cell_connectivity).reshape(-1, 4)
    np.testing.assert_array_equal(hex_split(dims, 5), vtk)


@settings(max_examples=40, deadline=None)
@given(st.tuples(*[st.integers(2, 7)] * 3), st.sampled_from([5, 6]), st.integers(1, 3),
       st.integers(0, 2 ** 31 - 1))
def test_split_conforms_and_fills_the_box(dims, tets_per_hex, stride, seed):
    """Every face is shared by exactly two tets or lies on the box's boundary (the
    boundary faces tile the box's surface), volumes are exact and positive once
    oriented, over random grid sizes, splits and strides of a graded grid."""
    rng = np.random.default_rng(seed)
    axes = [np.cumsum(rng.uniform(0.5, 2.0, d)) for d in dims]
    new, keep = stride_ids(dims, stride)
    axes = [a[k] for a, k in zip(axes, keep)]
    pts = _grid_points(axes)
    t = hex_split(new, tets_per_hex, oriented=True)
    vol = signed_volumes(pts, t)
    assert vol.min() > 0
    box = np.prod([a[-1] - a[0] for a in axes])
    assert vol.sum() == pytest.approx(box, rel=1e-12)
    faces = np.sort(t[:, _FACES].reshape(-1, 3), axis=1)
    uniq, count = np.unique(faces, axis=0, return_counts=True)
    assert count.max() <= 2
    boundary = uniq[count == 1]
    on = np.zeros(len(boundary), bool)
    p = pts[boundary]                              # (f, 3 corners, 3)
    for ax, a in enumerate(axes):
        for side in (a[0], a[-1]):
            on |= np.all(p[:, :, ax] == side, axis=1)
    assert on.all()                                # no crack inside
    area = 0.0
    for f in p:
        area += 0.5 * np.linalg.norm(np.cross(f[1] - f[0], f[2] - f[0]))
    ext = [a[-1] - a[0] for a in axes]
    surface = 2 * (ext[0] * ext[1] + ext[1] * ext[2] + ext[0] * ext[2])
    assert area == pytest.approx(surface, rel=1e-9)


def test_stride_keeps_the_last_point():
    dims, axes = stride_ids((10, 5, 7), 3)
    assert dims == (4, 3, 3)
    assert [a.tolist() for a in axes] == [[0, 3, 6, 9], [0, 3, 4], [0, 3, 6]]
    ids = strided_ids((10, 5, 7), axes)
    assert ids[0] == 0 and ids[-1] == 10 * 5 * 7 - 1 and len(ids) == 36


def _no_triangulate(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("triangulate() called on a structured grid")
    monkeypatch.setattr(pv.DataSet, "triangulate", refuse, raising=False)
    monkeypatch.setattr(pv.DataObjectFilters, "triangulate", refuse, raising=False) \
        if hasattr(pv, "DataObjectFilters") else None


@pytest.mark.parametrize("kind", ["vti", "vtr", "vts", "legacy"])
def test_structured_files_are_split_in_numpy(tmp_path, monkeypatch, kind):
    img = pv.ImageData(dimensions=(6, 5, 4), spacing=(0.5, 1.0, 2.0), origin=(1.0, -2.0, 0.5))
    img.point_data["s"] = np.arange(img.n_points, dtype=float) ** 0.5
    img.point_data["v"] = np.tile([1.0, 2.0, 2.0], (img.n_points, 1))
    grid = {"vti": img, "legacy": img, "vtr": img.cast_to_rectilinear_grid(),
            "vts": img.cast_to_structured_grid()}[kind]
    path = tmp_path / ("g.vtk" if kind == "legacy" else f"g.{kind}")
    grid.save(str(path))
    _no_triangulate(monkeypatch)
    m = load_mesh(path)
    assert m.n_tets == 5 * img.n_cells and m.tets.dtype == np.int32
    assert m.volume == pytest.approx(2.5 * 4.0 * 6.0, rel=1e-12)
    np.testing.assert_allclose(m.points, img.points, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.field("s"), img.point_data["s"])
    np.testing.assert_allclose(m.field("v_magnitude"), 3.0)
    assert m.grid == ((6, 5, 4), 5) and m.edge_table.implicit
    s = load_mesh(path, stride=2)
    assert s.n_points == 4 * 3 * 3 and s.volume == pytest.approx(m.volume, rel=1e-12)
    with pytest.raises(MeshError, match="stride must be a positive integer"):
        load_mesh(path, stride=0)


def test_stride_on_an_unstructured_mesh_is_an_error(tmp_path):
    from slicer.io.pyvista import to_pyvista
    from _meshes import delaunay_mesh
    path = tmp_path / "u.vtu"
    to_pyvista(delaunay_mesh(30)).save(str(path))
    with pytest.raises(MeshError, match="stride applies to structured grids"):
        load_mesh(path, stride=2)
    with pytest.raises(Exception, match="stride"):
        load_mesh("default", stride=2)


def test_a_grid_larger_than_memory_is_refused_before_vtk_reads_it(tmp_path, monkeypatch):
    from slicer import memory
    img = pv.ImageData(dimensions=(30, 20, 10))
    img.point_data["s"] = np.zeros(img.n_points, np.uint8)
    path = tmp_path / "big.vti"
    img.save(str(path))
    monkeypatch.setattr(memory, "available_bytes", lambda: 500_000)
    read = []
    monkeypatch.setattr(pv, "read", lambda *a, **k: read.append(1))
    with pytest.raises(MeshError) as exc:
        load_mesh(path)
    msg = str(exc.value)
    assert "30 x 20 x 10 grid" in msg and "needs about" in msg and "available" in msg
    assert "--stride" in msg and not read
