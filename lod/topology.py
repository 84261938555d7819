"""Edge bookkeeping of slice meshes: outline, manifoldness, per plane.

Vertices of a :class:`~slicer.model.stack.SliceStack` belong to one plane each, so
every edge of the packed triangle array lies in one plane and the checks below
run on the whole stack at once.
"""

from __future__ import annotations

import numpy as np

from slicer.model.stack import signed_areas  # noqa: F401  (lod's users take it from here)


def directed_edges(triangles):
    """(3t, 2) int64: the directed edges ``(v0, v1), (v1, v2), (v2, v0)`` of each triangle.

    Row ``j * t + i`` is edge ``j`` of triangle ``i``.
    """
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    return np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])


def _keys(edges, n):
    return edges[:, 0] * np.int64(max(n, 1)) + edges[:, 1]


def boundary_edges(triangles, n_vertices=None):
    """Directed edges used by exactly one triangle and not used reversed: the outline.

    Parameters
    ----------
    triangles : (t, 3) int
    n_vertices : int, optional

    Returns
    -------
    (b, 2) int64
        Sorted by their key, so two outlines compare with ``array_equal``.
    """
    de = directed_edges(triangles)
    if len(de) == 0:
        return np.zeros((0, 2), np.int64)
    n = int(de.max()) + 1 if n_vertices is None else int(n_vertices)
    k = _keys(de, n)
    rk = _keys(de[:, ::-1], n)
    uk, counts = np.unique(k, return_counts=True)
    once = uk[counts == 1]
    b = np.setdiff1d(once, rk, assume_unique=False)
    return np.column_stack([b // n, b % n])


def manifold_defects(triangles, n_vertices, vertex_plane=None, n_planes=None):
    """Count the defects that stop a slice from being an oriented 2-manifold.

    Parameters
    ----------
    triangles : (t, 3) int
    n_vertices : int
    vertex_plane : (n,) int, optional
        Plane of each vertex; defects are then counted per plane.
    n_planes : int, optional

    Returns
    -------
    dict of str to (k,) int64 (or int without ``vertex_plane``)
        ``repeated``: triangles with a repeated corner; ``non_manifold_edges``:
        undirected edges in more than two triangles; ``misoriented_edges``:
        directed edges used twice (neighbours of opposite orientation, or a
        duplicated triangle).
    """
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    n = max(int(n_vertices), 1)
    per = vertex_plane is not None
    k = int(n_planes) if per else 1
    vp = np.asarray(vertex_plane, np.int64) if per else np.zeros(n, np.int64)

    rep = (t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])
    out = {"repeated": np.bincount(vp[t[rep, 0]], minlength=k)}
    de = directed_edges(t[~rep])
    if len(de):
        uk, counts = np.unique(_keys(de, n), return_counts=True)
        out["misoriented_edges"] = np.bincount(vp[uk[counts > 1] // n], minlength=k)
        und = np.sort(de, axis=1)
        uu, cu = np.unique(_keys(und, n), return_counts=True)
        out["non_manifold_edges"] = np.bincount(vp[uu[cu > 2] // n], minlength=k)
    else:
        out["misoriented_edges"] = np.zeros(k, np.int64)
        out["non_manifold_edges"] = np.zeros(k, np.int64)
    if not per:
        out = {key: int(v[0]) for key, v in out.items()}
    return out




class EdgeCensus:
    """Every edge of a triangle list, counted with one sort.

    An undirected edge is interior when it is in two triangles of opposite
    orientation, on the outline when it is in one; anything else (in three
    or more triangles, or twice in the same direction) is a defect.

    Parameters
    ----------
    triangles : (t, 3) int
    n_vertices : int

    Attributes
    ----------
    boundary : (b, 2) int64
        Directed outline edges, sorted by ``(min, max)`` of their ends.
    bad_triangles : (k,) int64
        Triangles with a repeated corner or a defective edge.
    """

    def __init__(self, triangles, n_vertices):
        tri = np.asarray(triangles, np.int64).reshape(-1, 3)
        self.triangles = tri
        self.n = n = np.int64(max(int(n_vertices), 1))
        a = tri.T.ravel()                    # edge j * t + i: corners j, j + 1 of triangle i
        b = tri[:, [1, 2, 0]].T.ravel()
        self.und = np.minimum(a, b) * n + np.maximum(a, b)
        s = np.sort(self.und * 2 + (a > b))
        u = s >> 1
        first = np.r_[True, u[1:] != u[:-1]] if len(u) else np.zeros(0, bool)
        starts = np.flatnonzero(first)
        counts = np.diff(np.r_[starts, len(u)])
        once = starts[counts == 1]
        lo, hi = u[once] // n, u[once] % n
        flip = (s[once] & 1) == 1
        self.boundary = np.column_stack([np.where(flip, hi, lo), np.where(flip, lo, hi)])
        two = starts[counts == 2]
        defect = np.concatenate([u[starts[counts > 2]], u[two[s[two] == s[two + 1]]]])
        self.defective_edges = defect
        t = len(tri)
        rep = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 0] == tri[:, 2])
        bad = np.zeros(t, bool)
        bad[rep] = True
        if len(defect):
            bad[np.flatnonzero(np.isin(self.und, defect)) % t] = True
        self.bad_triangles = np.flatnonzero(bad)

    def triangles_of(self, edges):
        """Triangles holding any of these directed edges ``(k, 2)``."""
        e = np.asarray(edges, np.int64).reshape(-1, 2)
        de = directed_edges(self.triangles)
        hit = np.isin(de[:, 0] * self.n + de[:, 1], e[:, 0] * self.n + e[:, 1])
        return np.unique(np.flatnonzero(hit) % max(len(self.triangles), 1))
