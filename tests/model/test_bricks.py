"""Brick bookkeeping (slicer.model.bricks): every tet in exactly one brick, boxes contain their tets,
point ranges contain their points, and culling never drops a tet a plane cuts."""

import numpy as np
from hypothesis import given, settings, strategies as st

from slicer.model.bricks import build_bricks, morton_codes
from slicer.model.view import View

from _meshes import delaunay_mesh


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(8, 120), b=st.integers(1, 40),
       az=st.floats(-180, 180), el=st.floats(-80, 80), k=st.integers(1, 12))
def test_bricks_partition_and_cull(seed, n, b, az, el, k):
    mesh = delaunay_mesh(n, seed)
    br = build_bricks(mesh.points, mesh.tets, b)
    m = len(mesh.tets)
    assert np.array_equal(np.sort(br.order), np.arange(m))
    assert (br.sizes[:-1] == b).all() and 1 <= br.sizes[-1] <= b
    owner = br.brick_of()
    p = mesh.points[mesh.tets]
    assert (p.min(axis=1) >= br.lo[owner]).all() and (p.max(axis=1) <= br.hi[owner]).all()
    rank = np.empty(len(mesh.points), np.int64)
    rank[br.point_order] = np.arange(len(mesh.points))
    r = rank[mesh.tets]
    assert (r.min(axis=1) >= br.point_ranges[owner, 0]).all()
    assert (r.max(axis=1) < br.point_ranges[owner, 1]).all()
    view = View.default(mesh, azimuth=az, elevation=el)
    z = view.depth(mesh.points)
    planes = np.sort(np.random.default_rng(seed).uniform(z.min(), z.max(), k))
    tz = z[mesh.tets]
    cut = ((tz.min(axis=1)[:, None] < planes) & (tz.max(axis=1)[:, None] >= planes)).any(axis=1)
    kept = br.tets(br.touched(view, planes))
    assert np.isin(np.flatnonzero(cut), kept).all()
    assert np.all(np.diff(kept) > 0)


def test_morton_codes_order_a_line():
    t = np.linspace(0, 1, 50)
    xyz = np.stack([t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    codes = morton_codes(xyz, (0, 0, 0), (1, 1, 1))
    assert np.all(np.diff(codes.astype(np.int64)) >= 0) and codes[-1] > codes[0]
