"""Small meshes with known geometry, shared by the core tests."""

import numpy as np

from slicer.io.structured import structured_tets
from slicer.model.mesh import TetMesh


def box_mesh(n=(3, 3, 3), lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0), field=None, jitter=0.0,
             seed=0):
    """A tetrahedralised box: a structured grid of ``n`` hexes, 6 tets each."""
    axes = [np.linspace(lo[i], hi[i], n[i] + 1) for i in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    pts = np.stack([X.ravel(order="F"), Y.ravel(order="F"), Z.ravel(order="F")], axis=1)
    tets = structured_tets(tuple(k + 1 for k in n))
    if jitter:
        from slicer.model.mesh import signed_volumes
        rng = np.random.default_rng(seed)
        h = min((hi[i] - lo[i]) / n[i] for i in range(3))
        interior = np.all((pts > np.array(lo) + 1e-12) & (pts < np.array(hi) - 1e-12), axis=1)
        offsets = rng.uniform(-1, 1, (interior.sum(), 3))
        base = pts.copy()
        while True:  # halve the jitter until no tet is inverted (overlapping cells)
            pts = base.copy()
            pts[interior] += jitter * h * offsets
            if signed_volumes(pts, tets).min() > 0:
                break
            assert jitter > 1e-6, "structured tets are not positively oriented"
            jitter /= 2
    fields = {"s": field(pts) if field is not None else pts[:, 0] + 2 * pts[:, 1] - pts[:, 2]}
    return TetMesh.from_arrays(pts, tets, fields)


def delaunay_mesh(n_points=40, seed=0, field=None):
    """A random convex tet mesh (Delaunay of random points)."""
    from scipy.spatial import Delaunay
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, (n_points, 3))
    tri = Delaunay(pts)
    s = field(pts) if field is not None else np.sin(2 * pts[:, 0]) + pts[:, 1] * pts[:, 2]
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Delaunay may produce slivers that get dropped
        return TetMesh.from_arrays(pts, tri.simplices, {"s": s})


def single_tet(points=None, field=None):
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) if points is None \
        else np.asarray(points, float)
    s = field(p) if field is not None else p.sum(axis=1)
    return TetMesh.from_arrays(p, [[0, 1, 2, 3]], {"s": s})


def random_direction(rng):
    d = rng.normal(size=3)
    return d / np.linalg.norm(d)


def up_for(d):
    """A view-up vector not parallel to ``d``."""
    u = np.array([0.0, 1.0, 0.0])
    if abs(np.dot(u, d)) > 0.9:
        u = np.array([1.0, 0.0, 0.0])
    return u


def convex_section_area(points, edges, d, p, focal):
    """Exact area of the cross-section of a convex body at depth ``p``.

    The body is given by its vertices and edges (e.g. a box's 12 edges or a
    tet's 6); the section is the convex hull of the edge crossings, computed
    independently of the slicer.
    """
    from scipy.spatial import ConvexHull
    depth = (points - focal) @ d
    xs = []
    for a, b in edges:
        za, zb = depth[a], depth[b]
        if (za - p) * (zb - p) < 0:
            t = (p - za) / (zb - za)
            xs.append(points[a] + t * (points[b] - points[a]))
        elif za == p:
            xs.append(points[a])
        elif zb == p:
            xs.append(points[b])
    if len(xs) < 3:
        return 0.0
    xs = np.array(xs)
    u = np.cross(d, up_for(d))
    u /= np.linalg.norm(u)
    v = np.cross(u, d)
    q = np.stack([xs @ u, xs @ v], axis=1)
    try:
        return float(ConvexHull(q).volume)
    except Exception:  # collinear: zero area
        return 0.0


BOX_EDGES = [(0, 1), (0, 2), (0, 4), (1, 3), (1, 5), (2, 3), (2, 6), (3, 7), (4, 5), (4, 6),
             (5, 7), (6, 7)]


def box_corners(lo, hi):
    return np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1],
                      hi[2] if i & 4 else lo[2]] for i in range(8)], float)
