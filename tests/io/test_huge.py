"""The ``huge`` dataset's generator (slicer.io.huge): deterministic, graded,
non-convex, positive tets, a smooth field, registered with its counts."""

import hashlib

import numpy as np
import pytest

import slicer
from slicer.io import datasets
from slicer.io.huge import HUGE_CELLS, huge_cells, huge_counts, huge_mesh
from slicer.model.mesh import TetMesh, signed_volumes


def _digest(m):
    h = hashlib.sha256()
    for a in (m.points, m.tets, m.field()):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def test_small_huge_shaped_meshes_are_valid():
    m = huge_mesh(huge_cells(2e5))
    assert 1.5e5 < m.n_tets < 2.5e5 and m.tets.dtype == np.int32
    assert signed_volumes(m.points, m.tets).min() > 0 and m.positive
    again = TetMesh.from_arrays(m.points, m.tets, dict(m.fields))
    assert again.n_degenerate == 0
    np.testing.assert_array_equal(again.tets, m.tets)       # nothing to reorient
    assert _digest(m) == _digest(huge_mesh(huge_cells(2e5)))  # deterministic
    # graded: cells vary in size; non-convex: less than its convex hull
    e = np.linalg.norm(np.diff(m.points[m.edges], axis=1)[:, 0], axis=1)
    assert e.max() / e.min() > 10
    from scipy.spatial import ConvexHull
    assert m.volume < 0.8 * ConvexHull(m.points).volume
    s = m.field()
    assert s.min() == 0.0 and s.max() == 1.0
    # smooth: Lipschitz along the edges (a bounded gradient), so finer is smoother
    assert (np.abs(np.diff(s[m.edges], axis=1))[:, 0] / e).max() < 30
    assert m.grid is not None and m.edge_table.implicit


def test_the_registered_huge_dataset():
    assert "huge" in datasets.names()
    info = datasets.get_info("huge")
    assert info.counts == {k: v for k, v in huge_counts(HUGE_CELLS).items()
                           if k != "index_dtype"}
    assert info.counts["n_tets"] >= 10 ** 8
    m = slicer.load_mesh("huge", stride=16)
    nr, nt, nz = (-(-c // 16) for c in HUGE_CELLS)
    assert m.n_tets == 5 * nr * nt * nz and m.source == "huge"
    assert datasets.is_present("huge") and datasets.fetch("huge") == []
    with pytest.raises(slicer.SlicerError, match="do not apply"):
        slicer.load_mesh("huge", tets_per_hex=6)
