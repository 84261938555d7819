"""Mesh model: validation errors, derived data, loading through pyvista."""

import warnings

import numpy as np
import pytest

from slicer import FieldError, MeshError, TetMesh, load_mesh
from slicer.io import from_pyvista, to_pyvista

from _meshes import box_mesh, delaunay_mesh, single_tet

UNIT = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)


def test_single_tet_derived_data():
    m = single_tet()
    assert m.n_points == 4 and m.n_tets == 1
    assert m.edges.shape == (6, 2) and np.all(m.edges[:, 0] < m.edges[:, 1])
    assert m.volume == pytest.approx(1 / 6)
    assert m.e_min == pytest.approx(1.0)
    np.testing.assert_array_equal(m.bounds, [[0, 1], [0, 1], [0, 1]])
    # the tet->edge table reproduces each tet's local edges
    e = m.edges[m.tet_edges[0]]
    from slicer.model.mesh import LOCAL_EDGES
    local = np.sort(m.tets[0][LOCAL_EDGES], axis=1)
    np.testing.assert_array_equal(e, local)


def test_edges_are_unique_and_shared():
    m = box_mesh((2, 2, 2))
    # a structured 3x3x3 point grid, Kuhn split: 19 + ... edges; check against brute force
    pairs = set()
    for t in m.tets:
        for i in range(4):
            for j in range(i + 1, 4):
                pairs.add(tuple(sorted((t[i], t[j]))))
    assert len(pairs) == len(m.edges)
    assert m.volume == pytest.approx(1.0)


def test_negative_tets_are_reoriented():
    m = TetMesh.from_arrays(UNIT, [[0, 2, 1, 3]])
    assert m.volumes[0] == pytest.approx(1 / 6)
    from slicer.model.mesh import signed_volumes
    assert signed_volumes(m.points, m.tets)[0] > 0


@pytest.mark.parametrize("points,tets,match", [
    (np.zeros((0, 3)), np.zeros((0, 4), int), "empty"),
    (UNIT, np.zeros((0, 4), int), "empty"),
    (UNIT, [[0, 1, 2, 4]], "outside"),
    (UNIT, [[0, 1, 2, -1]], "outside"),
    (UNIT, [[0, 1, 1, 2]], "repeat"),
    (np.where(np.eye(4, 3) == 1, np.nan, UNIT), [[0, 1, 2, 3]], "NaN"),
    (np.where(np.eye(4, 3) == 1, np.inf, UNIT), [[0, 1, 2, 3]], "NaN or infinite"),
    (UNIT[:, :2], [[0, 1, 2, 3]], "shape"),
    (UNIT, [[0, 1, 2]], "shape"),
    (UNIT, [[0.0, 1.0, 2.5, 3.0]], "integers"),
])
def test_invalid_input_raises_mesh_error(points, tets, match):
    with pytest.raises(MeshError, match=match):
        TetMesh.from_arrays(points, tets)


def test_error_lists_offending_cells():
    tets = [[0, 1, 2, 3], [0, 1, 2, 9], [0, 1, 2, 3], [0, 0, 1, 2]]
    with pytest.raises(MeshError) as err:
        TetMesh.from_arrays(UNIT, tets)
    assert err.value.cells == [1]
    with pytest.raises(MeshError) as err:
        TetMesh.from_arrays(UNIT, [[0, 1, 2, 3], [0, 0, 1, 2]])
    assert err.value.cells == [1] and "cells 1" in str(err.value)
    with pytest.warns(UserWarning, match="dropped 0 zero-volume and 1 invalid cells of 2"):
        m = TetMesh.from_arrays(UNIT, [[0, 1, 2, 3], [0, 0, 1, 2]], drop_invalid=True)
    assert m.n_tets == 1 and m.n_degenerate == 1


def test_zero_volume_tets_are_dropped_and_counted():
    pts = np.vstack([UNIT, [[0.5, 0.5, 0.0]]])  # point 4 in the plane z = 0
    with pytest.warns(UserWarning, match="dropped 1 zero-volume"):
        m = TetMesh.from_arrays(pts, [[0, 1, 2, 3], [0, 1, 2, 4]])
    assert m.n_tets == 1 and m.n_degenerate == 1
    np.testing.assert_array_equal(m.dropped_cells, [1])
    with pytest.raises(MeshError, match="zero volume"):
        TetMesh.from_arrays(pts, [[0, 1, 2, 4]], drop_degenerate=False)
    with pytest.raises(MeshError, match="all 1 cells"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            TetMesh.from_arrays(pts, [[0, 1, 2, 4]])


def test_fields_are_validated_and_named():
    with pytest.raises(MeshError, match="NaN"):
        TetMesh.from_arrays(UNIT, [[0, 1, 2, 3]], {"s": [0, 1, np.nan, 2]})
    with pytest.raises(MeshError, match="shape"):
        TetMesh.from_arrays(UNIT, [[0, 1, 2, 3]], {"s": [0, 1, 2]})
    m = TetMesh.from_arrays(UNIT, [[0, 1, 2, 3]], {"a": [0, 1, 2, 3], "b": [1, 1, 1, 1]})
    assert m.field_name() == "a"
    with pytest.raises(FieldError, match="'a', 'b'"):
        m.field("c")
    with pytest.raises(FieldError, match="no point fields"):
        TetMesh.from_arrays(UNIT, [[0, 1, 2, 3]]).field()
    assert m.field_range("a") == (0.0, 3.0)
    m2 = m.with_field("c", [3, 2, 1, 0])
    assert list(m2.fields) == ["a", "b", "c"]


def test_arrays_are_read_only():
    m = single_tet()
    with pytest.raises(ValueError):
        m.points[0, 0] = 5.0
    with pytest.raises(ValueError):
        m.tets[0, 0] = 1


def test_pyvista_round_trip_and_hex_splitting(tmp_path):
    import pyvista as pv
    m = delaunay_mesh(30, seed=4)
    grid = to_pyvista(m)
    back = from_pyvista(grid)
    np.testing.assert_array_equal(back.tets, m.tets)
    np.testing.assert_allclose(back.field("s"), m.field("s"))
    path = tmp_path / "m.vtu"
    grid.save(path)
    loaded = load_mesh(path)
    assert loaded.n_tets == m.n_tets and loaded.volume == pytest.approx(m.volume)
    # hexahedra are split into tets by pyvista's triangulate
    img = pv.ImageData(dimensions=(3, 4, 2), spacing=(1.0, 0.5, 2.0))
    img.point_data["h"] = np.arange(img.n_points, dtype=float)
    hm = load_mesh(img)
    assert hm.volume == pytest.approx(2 * 1.5 * 2)
    assert hm.n_tets >= 5 * img.n_cells


def test_cell_only_data_is_averaged_to_the_points_by_volume():
    grid = to_pyvista(single_tet())
    grid.point_data.clear()
    grid.cell_data["c"] = [1.0]
    with pytest.warns(UserWarning, match="weighted by cell volume"):
        m = from_pyvista(grid)
    np.testing.assert_allclose(m.field("c"), 1.0)
    m = from_pyvista(grid, cell_to_point=True)
    np.testing.assert_allclose(m.field("c"), 1.0)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "nope.vtu")
    bad = tmp_path / "bad.vtu"
    bad.write_text("this is not a mesh")
    with pytest.raises(MeshError, match="bad.vtu"):
        load_mesh(bad)


def test_default_mesh_meets_its_spec(default_mesh):
    from slicer import View, nyquist_count
    m = default_mesh
    assert 50_000 <= m.n_tets <= 200_000 and m.n_degenerate == 0
    assert m.volumes.max() / m.volumes.min() > 10       # strongly non-uniform
    assert m.edge_lengths.max() / m.e_min > 10
    assert 100 <= nyquist_count(m, View.default(m)) <= 500
    # non-convex: the hull's volume exceeds the mesh's
    from scipy.spatial import ConvexHull
    assert ConvexHull(m.points).volume > 1.5 * m.volume
    lo, hi = m.field_range("scalar")
    assert (lo, hi) == (0.0, 1.0)
