"""Invariants of slice stacks shared by several test modules."""

import numpy as np


def check_manifold(stack, coincident_ok=False):
    """Each plane: interior edges in exactly two triangles with opposite
    orientation, boundary edges in one; all triangles CCW; no duplicates
    (``coincident_ok``: distinct vertices may share a position, as on a seam)."""
    for i in range(stack.n_planes):
        sm = stack.plane(i)
        if sm.n_triangles == 0:
            continue
        t = sm.triangles
        assert t.min() >= 0 and t.max() < len(sm.vertices)
        # every vertex is used
        assert np.unique(t).size == len(sm.vertices)
        # distinct corners, CCW
        assert np.all((t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2]))
        assert np.all(sm.triangle_areas() >= -1e-15)
        # no two vertices at the same place (welded)
        q = np.round(sm.vertices / (np.abs(sm.vertices).max() + 1e-300), 12)
        assert coincident_ok or len(np.unique(q, axis=0)) == len(q), "duplicate vertices"
        # directed edges: each appears at most once; an undirected edge at most twice
        de = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        assert len(np.unique(de, axis=0)) == len(de), "inconsistent orientation"
        und = np.sort(de, axis=1)
        _, counts = np.unique(und, axis=0, return_counts=True)
        assert counts.max() <= 2, "edge shared by more than two triangles"
        # no duplicate triangles
        assert len(np.unique(np.sort(t, axis=1), axis=0)) == len(t)


def canonical(stack, mesh):
    """Per plane, the set of triangles as sorted tuples of producing (edge id, weight)."""
    out = []
    for i in range(stack.n_planes):
        sm = stack.plane(i)
        keys = []
        for tri in sm.triangles:
            corners = sorted((int(sm.edge_ids[v]) if 0 < sm.weights[v] < 1 else
                              -1 - int(mesh.edges[sm.edge_ids[v], int(sm.weights[v])]),
                              round(float(sm.scalars[v]), 9)) for v in tri)
            keys.append(tuple(corners))
        out.append(sorted(keys))
    return out
