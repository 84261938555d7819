"""The lean edge table (slicer.model.edge_table): the same table as ``np.unique`` of the
packed keys whichever way it is built, int32 ids wherever they fit and int64
beyond (tested at the boundary), and meshes whose ids are int64 render the
same images as int32 ones."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from _meshes import box_mesh, delaunay_mesh
from slicer.model import edge_table as et
from slicer.io.structured import hex_split
from slicer.model.mesh import LOCAL_EDGES, TetMesh


def _reference(tets, n):
    """The former construction: np.unique of the packed keys and its inverse."""
    t = np.asarray(tets, np.int64)
    a, b = t[:, LOCAL_EDGES[:, 0]], t[:, LOCAL_EDGES[:, 1]]
    key = np.minimum(a, b) * n + np.maximum(a, b)
    u, inv = np.unique(key.ravel(), return_inverse=True)
    return np.stack([u // n, u % n], 1), inv.reshape(-1, 6)


def _check(table, tets, n):
    edges, te = _reference(tets, n)
    np.testing.assert_array_equal(table.edges, edges)
    np.testing.assert_array_equal(table.tet_edges(), te)
    sel = np.arange(0, len(tets), 3)
    np.testing.assert_array_equal(table.select(sel), te[sel])


@pytest.mark.parametrize("make", [lambda: delaunay_mesh(300, seed=1),
                                  lambda: box_mesh((3, 4, 5), jitter=0.2)])
def test_both_builders_give_the_unique_table(make):
    m = make()
    for implicit in (True, False):
        _check(et.edge_table(m.tets, m.n_points, implicit=implicit), m.tets, m.n_points)
    assert et.edge_table(m.tets, m.n_points).implicit == (m.n_points != 300)


def test_sorted_keys_in_buckets(monkeypatch):
    m = delaunay_mesh(400, seed=2)
    monkeypatch.setattr(et, "SORT_SLOTS", 500)          # many buckets of lo
    _check(et.edge_table(m.tets, m.n_points, implicit=False), m.tets, m.n_points)


def test_the_local_edge_of_a_reordered_tet():
    m = box_mesh((2, 3, 2))
    table = et.edge_table(m.tets, m.n_points)
    te = table.tet_edges()
    perm = [2, 0, 3, 1]
    swapped = table.of(m.tets[:, perm])
    for j, (a, b) in enumerate(LOCAL_EDGES):     # local edge j of the permuted tet
        pa, pb = perm[a], perm[b]
        k = [tuple(e) for e in LOCAL_EDGES.tolist()].index(tuple(sorted((pa, pb))))
        np.testing.assert_array_equal(swapped[:, j], te[:, k])


@settings(max_examples=25, deadline=None)
@given(st.tuples(*[st.integers(2, 6)] * 3), st.sampled_from([5, 6]))
def test_grid_derived_table_is_the_unique_table(dims, tets_per_hex):
    t = hex_split(dims, tets_per_hex)
    n = int(np.prod(dims))
    table = et.edge_table(t, n, grid=(dims, tets_per_hex))
    assert table.implicit
    _check(table, t, n)


def test_index_dtype_boundary():
    assert et.index_dtype(2 ** 31) == np.int32          # ids 0 .. 2^31 - 1
    assert et.index_dtype(2 ** 31 + 1) == np.int64
    assert et.index_dtype(0) == np.int32


def test_edge_table_of_point_ids_past_int32():
    """Point ids up to 2^31 + 9 (no points array needed): int64 edges, and the
    same table as the int64 reference."""
    base = 2 ** 31 - 6
    tets = np.array([[0, 1, 2, 3], [1, 2, 3, base], [2, 3, base, base + 15]], np.int64)
    for n in (2 ** 31 - 4, 2 ** 31 + 16):
        t = tets[:2] if n < 2 ** 31 else tets
        table = et.edge_table(t, n)
        assert table.edges.dtype == (np.int32 if n <= 2 ** 31 else np.int64)
        assert table.tet_edges().dtype == np.int32     # few edges: int32 ids
        _check(table, t, n)


def test_int64_meshes_render_like_int32_ones(default_mesh, monkeypatch, gl_context):
    """With the int32 limit lowered, every index array of a mesh is int64; its
    stacks and images are the same values."""
    import slicer
    v = slicer.View.default(default_mesh, azimuth=30, elevation=10)
    ref = slicer.slice_mesh(default_mesh, v, 20)
    monkeypatch.setattr(et, "INDEX32_LIMIT", 1000)
    m = TetMesh.from_arrays(default_mesh.points, default_mesh.tets, dict(default_mesh.fields))
    assert m.tets.dtype == m.edges.dtype == m.tet_edges.dtype == np.int64
    assert hex_split((3, 3, 3)).dtype == np.int32 and hex_split((11, 11, 11)).dtype == np.int64
    s = slicer.slice_mesh(m, v, 20)
    for k in ("vertices", "scalars", "edge_ids", "weights", "triangles", "vertex_offsets"):
        np.testing.assert_array_equal(getattr(s, k), getattr(ref, k))
    a = slicer.render(default_mesh, v, "viridis", regions=20, size=(64, 64))
    b = slicer.render(m, v, "viridis", regions=20, size=(64, 64))
    c = slicer.render(m, v, "viridis", regions=20, size=(64, 64), stream=True,
                      memory_budget="1MB")
    np.testing.assert_array_equal(a.rgba, b.rgba)
    np.testing.assert_array_equal(a.rgba, c.rgba)


def test_meshes_are_int32_without_int64_copies(default_mesh):
    assert default_mesh.tets.dtype == np.int32
    assert default_mesh.edges.dtype == default_mesh.tet_edges.dtype == np.int32
    assert default_mesh.points.dtype == np.float64


def test_implicit_ends_and_shortest_edge_without_the_edges():
    t = hex_split((5, 4, 6), 5)
    n = 5 * 4 * 6
    pts = np.random.default_rng(3).normal(size=(n, 3))
    table = et.edge_table(t, n, grid=((5, 4, 6), 5))
    ids = np.arange(table.n_edges)
    lo, hi = table.ends(ids)
    assert table._edges is None                      # not made by ends / min_length
    best = table.min_length(pts)
    ref = et.edge_table(t, n, implicit=False)
    np.testing.assert_array_equal(np.c_[lo, hi], ref.edges)
    assert best == float(np.linalg.norm(pts[ref.edges[:, 1]] - pts[ref.edges[:, 0]],
                                        axis=1).min())
    np.testing.assert_array_equal(table.edges, ref.edges)
