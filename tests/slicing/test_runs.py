"""The run-expansion kernel gives the stacks of the kernel before it, bit for bit.

``_zregion_before`` is that kernel, frozen (pair by pair: per-pair case codes,
radix sorts, gathers): vertex order, triangle order, every value and every
statistic must be the same, over random meshes, views, region counts,
clipping, non-uniform regions, planes exactly through vertices (welded
crossings), chunked runs, block sizes and index types.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import _zregion_before as before
from _meshes import box_mesh, delaunay_mesh, random_direction, up_for
from slicer import View, ZRegions
from slicer.slicing import CASE_TRIANGLES, slice_projected
from slicer.slicing._cases import oriented_case_table, plane_range
from slicer.slicing._mesh import project
from slicer.slicing.runs import block_size, corner_table, rank_dtype, tet_runs
from slicer.slicing.zregion import slice_zregion
from slicer.planes.spacing import depth_range

SETTINGS = settings(max_examples=30, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
ARRAYS = ("vertices", "scalars", "edge_ids", "weights", "triangles", "vertex_offsets",
          "triangle_offsets", "plane_depths", "plane_spacing", "plane_ids")


def assert_identical(a, b):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.stats == b.stats and a.field == b.field


def both(mesh, view, regions, clip=None, max_pairs=before.DEFAULT_MAX_PAIRS, block=None):
    """The new kernel's stack and the old one's, from the same projected mesh."""
    _, pm = project(mesh, view, regions)
    k = plane_range(regions, clip)
    new = slice_zregion(pm, regions, k, max_pairs, "s", block=block)
    old = before.slice_zregion(pm, regions, k, max_pairs, "s")
    return new, old


def random_view(mesh, rng):
    d = random_direction(rng)
    return View.fit(mesh.bounds, direction=d, view_up=up_for(d))


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 300), pts=st.integers(8, 80),
       clip=st.booleans(), chunked=st.booleans())
def test_runs_equal_the_kernel_before(seed, n, pts, clip, chunked):
    rng = np.random.default_rng(seed)
    mesh = delaunay_mesh(pts, seed=seed)
    view = random_view(mesh, rng)
    regions = ZRegions.uniform_regions(*depth_range(mesh, view), n)
    c = None
    if clip:
        near, far = np.sort(rng.uniform(regions.z_min, regions.z_max, 2))
        c = (near, far)
    mp = int(rng.integers(1, 400)) if chunked else before.DEFAULT_MAX_PAIRS
    assert_identical(*both(mesh, view, regions, c, mp))


@SETTINGS
@given(seed=st.integers(0, 10_000), n=st.integers(1, 120))
def test_runs_equal_the_kernel_before_with_non_uniform_regions(seed, n):
    rng = np.random.default_rng(seed)
    mesh = delaunay_mesh(40, seed=seed)
    view = random_view(mesh, rng)
    z0, z1 = depth_range(mesh, view)
    inner = np.sort(rng.uniform(z0, z1, n))
    bounds = np.unique(np.concatenate([[z0], inner, [z1]]))
    assert_identical(*both(mesh, view, ZRegions.from_bounds(bounds)))


def grid_setup(n=(4, 3, 4)):
    """A grid whose vertex depths are integers: planes can sit exactly on them."""
    mesh = box_mesh(n, hi=tuple(float(k) for k in n))
    view = View.create((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), focal_point=(0.0, 0.0, 0.0))
    return mesh, view


@pytest.mark.parametrize("bounds", [
    np.concatenate([[0.0], np.arange(4) + 0.5, [4.0]]),          # planes 1, 2, 3 on vertices
    np.concatenate([[0.0], np.arange(4) + 0.5, [3.7, 3.9, 4.0]]),  # welded and free planes
    np.linspace(0.0, 4.0, 9),                                      # no plane on a vertex
    [0.0, 8.0],                                                    # one plane, at zmax
])
@pytest.mark.parametrize("max_pairs", [1, 13, 10_000])
@pytest.mark.parametrize("clip", [None, (1.0, 3.0)])
def test_welded_planes_and_chunks_equal_the_kernel_before(bounds, max_pairs, clip):
    mesh, view = grid_setup()
    regions = ZRegions.from_bounds(bounds)
    new, old = both(mesh, view, regions, clip, max_pairs)
    assert_identical(new, old)


@pytest.mark.parametrize("block", [1, 2, 3, 5, 8, 64])
def test_every_block_size_gives_the_same_stack(block, default_mesh):
    view = View.default(default_mesh, azimuth=33, elevation=12)
    regions = ZRegions.uniform_regions(*depth_range(default_mesh, view), 140)
    new, old = both(default_mesh, view, regions, max_pairs=20_000, block=block)
    assert_identical(new, old)


@pytest.mark.parametrize("n", [32, 130, 1000])
def test_runs_equal_the_kernel_before_on_the_default_mesh(n, default_mesh):
    """8-, 16-bit and wider plane keys; many chunks at 1,000 planes."""
    for az, el in ((0, 0), (70, -20)):
        view = View.default(default_mesh, azimuth=az, elevation=el)
        regions = ZRegions.uniform_regions(*depth_range(default_mesh, view), n)
        assert_identical(*both(default_mesh, view, regions))


@pytest.mark.parametrize("n", [254, 255, 40_000, 70_000])
def test_many_planes_equal_the_kernel_before(n):
    """Rank keys of 8, 16 and 32 bits (the kernel before: SWAR lanes and its generic path)."""
    mesh = delaunay_mesh(12, seed=4)
    view = View.default(mesh, azimuth=20)
    regions = ZRegions.uniform_regions(*depth_range(mesh, view), n)
    assert_identical(*both(mesh, view, regions, max_pairs=50_000))


@pytest.mark.parametrize("index", [np.int32, np.int64])
def test_index_types_give_identical_stacks(index, default_mesh):
    """int32 or int64 ``tets``, ``tet_edges``, edge ends: the same stack."""
    view = View.default(default_mesh, azimuth=25, elevation=35)
    regions = ZRegions.uniform_regions(*depth_range(default_mesh, view), 64)
    vs = view.project(default_mesh.points)
    m = default_mesh
    ref = slice_projected(vs, m.fields["scalar"], m.tets, m.tet_edges, m.edges, regions,
                          field="scalar", tet_sign=-1)
    edges = m.edges.astype(index)
    got = slice_projected(vs, m.fields["scalar"], m.tets.astype(index),
                          np.asarray(m.tet_edges).astype(index), (edges[:, 0], edges[:, 1]),
                          regions, field="scalar", tet_sign=-1)
    assert_identical(ref, got)


# --------------------------------------------------------- building blocks
@pytest.mark.parametrize("nk", [5, 126, 127, 300, 32766, 40000])
@pytest.mark.parametrize("packed", [True, False])
def test_tet_runs_are_the_sorted_ranks_and_the_cases_of_their_runs(nk, packed):
    """Sorted ranks and regions of every tet; each run's code is the direct
    above/below code (rank > k) of any plane k of the run."""
    rng = np.random.default_rng(nk)
    rank = rng.integers(0, nk + 1, 500)
    region = np.maximum(rank - rng.integers(0, 2, 500), 0) if packed else \
        rng.integers(0, nk, 500)
    tets = rng.integers(0, 500, (300, 4))
    runs, r0, r1 = tet_runs(rank, region, tets, nk, np.ascontiguousarray(tets.T) if packed
                            else None)
    r = rank[tets]
    np.testing.assert_array_equal(np.stack([runs.s0, runs.s1, runs.s2, runs.s3], 1),
                                  np.sort(r, axis=1))
    np.testing.assert_array_equal(r0, region[tets].min(axis=1))
    np.testing.assert_array_equal(r1, region[tets].max(axis=1))
    weights = np.array([1, 2, 4, 8])
    for j, s in enumerate((runs.s0, runs.s1, runs.s2)):
        code = (runs.key.astype(np.int64) >> (4 * j)) & 15
        np.testing.assert_array_equal(code, ((r > s[:, None]) * weights).sum(axis=1))


def test_corner_table_lists_the_case_triangles_of_the_three_runs():
    for sign in (1, -1, None):
        table = corner_table(sign).reshape(4096, 4, 3)
        oriented = oriented_case_table(1 if sign is None else sign)
        for key in (0x8EC, 0x1E7, 0x4DB, 0x2A9):
            c0, c1, c2 = key & 15, (key >> 4) & 15, key >> 8
            np.testing.assert_array_equal(
                table[key], oriented[[2 * c0, 2 * c1, 2 * c1 + 1, 2 * c2]])
        # the orientation flips only the order of a triangle's corners
        np.testing.assert_array_equal(np.sort(corner_table(1), axis=1),
                                      np.sort(corner_table(-1), axis=1))
    assert set(CASE_TRIANGLES[CASE_TRIANGLES >= 0].ravel()) == set(range(6))


def test_block_size_and_rank_dtype():
    assert block_size(0, 0) == block_size(10**6, 1) == 64 and block_size(1, 10**9) == 1
    assert block_size(1000, 300_000) == 9   # Blunt fin at 1,000 planes
    assert block_size(32, 10_000) == 9 and block_size(32, 140_000) == 2   # Spx, Blunt fin
    assert rank_dtype(255) == np.uint8 and rank_dtype(256) == rank_dtype(2**16 - 1) == np.uint16
    assert rank_dtype(2**16) == np.int32


def test_split_welded_isolates_runs_of_welded_planes():
    from slicer.slicing.zregion import split_welded
    assert split_welded([(0, 10)], np.array([], int)) == [(0, 10)]
    assert split_welded([(0, 10)], np.array([0, 3, 4, 9])) == [(0, 1), (1, 3), (3, 5), (5, 9),
                                                             (9, 10)]
    assert split_welded([(0, 4), (4, 8)], np.array([3, 4, 12])) == [(0, 3), (3, 4), (4, 5),
                                                                  (5, 8)]
