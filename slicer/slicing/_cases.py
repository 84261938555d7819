"""What every slicing method shares: the case tables of a tet against a plane,
depth snapping and plane ranges.

See ``docs/design.md`` (Cutting) for the conventions.
"""

from __future__ import annotations

import numpy as np

from ..errors import SlicingError
from ..model.mesh import LOCAL_EDGES


def _case_tables():
    """Triangles of each of the 16 above/below cases, as local edge ids."""
    local = {}
    for j, (a, b) in enumerate(LOCAL_EDGES):
        local[(a, b)] = local[(b, a)] = j
    tris = np.full((16, 2, 3), -1, np.int64)
    count = np.zeros(16, np.int64)
    for code in range(16):
        above = [i for i in range(4) if code >> i & 1]
        below = [i for i in range(4) if not code >> i & 1]
        if len(above) in (1, 3):
            v = above[0] if len(above) == 1 else below[0]
            others = [i for i in range(4) if i != v]
            tris[code, 0] = [local[(v, u)] for u in others]
            count[code] = 1
        elif len(above) == 2:
            (a, b), (c, d) = below, above
            ac, ad, bd, bc = local[(a, c)], local[(a, d)], local[(b, d)], local[(b, c)]
            tris[code, 0] = [ac, ad, bd]
            tris[code, 1] = [ac, bd, bc]
            count[code] = 2
    return tris, count


#: (16, 2, 3) int64: local edges of the triangles of each case (bit ``i`` of the
#: case: vertex ``i`` is above the plane); -1 where there is no triangle.
#: (16,) int64: how many triangles each case has (0, 1 or 2).
CASE_TRIANGLES, CASE_COUNT = _case_tables()


def _orientation_table():
    """(16, 2) int: orientation of each case triangle for a positive tet.

    For a tet whose vertices, in (x, y, depth) coordinates, are positively
    oriented (``det[b - a, c - a, d - a] > 0``), the triangle
    ``CASE_TRIANGLES[code, i]`` is counter-clockwise in (x, y) iff the entry
    is +1: the orientation of a plane section of a tet depends only on which
    vertices are above the plane. Computed here on one reference tet per case
    (and checked on random tets by the tests); 0 where there is no triangle.
    """
    xy = np.array([[0.1, 0.2], [1.3, -0.4], [-0.5, 1.1], [0.7, 0.9]])
    mag = np.array([1.0, 1.3, 0.7, 1.9])
    out = np.zeros((16, 2), np.int64)
    for code in range(16):
        z = np.where([code >> i & 1 for i in range(4)], mag, -mag)
        v = np.column_stack([xy, z])
        sign = np.sign(np.linalg.det(v[1:] - v[0]))
        for i in range(CASE_COUNT[code]):
            x = []
            for j in CASE_TRIANGLES[code, i]:
                a, b = LOCAL_EDGES[j]
                w = -z[a] / (z[b] - z[a])
                x.append(v[a, :2] + w * (v[b, :2] - v[a, :2]))
            d1, d2 = x[1] - x[0], x[2] - x[0]
            out[code, i] = int(np.sign(d1[0] * d2[1] - d1[1] * d2[0]) * sign)
    return out


#: (16, 2) int64: +1 where ``CASE_TRIANGLES[code, i]`` is counter-clockwise for a
#: positively oriented tet in (x, y, depth), -1 where clockwise, 0 where none.
CASE_ORIENTATION = _orientation_table()

#: (16,) uint8: :data:`CASE_COUNT` as the kernels index it.
CASE_COUNT8 = CASE_COUNT.astype(np.uint8)


def oriented_case_table(tet_sign):
    """(32, 3) int32: local edges of triangle ``2 * code + i``, counter-clockwise
    for tets of orientation ``tet_sign`` (+1 or -1) in (x, y, depth)."""
    t = CASE_TRIANGLES.reshape(32, 3).astype(np.int32)
    flip = (CASE_ORIENTATION.reshape(32) * tet_sign) < 0
    t[flip] = t[flip][:, [0, 2, 1]]
    t[t < 0] = 0
    return t


_ORIENTED64 = {s: oriented_case_table(s).astype(np.int64) for s in (1, -1)}


def oriented_case_table64(tet_sign):
    """:func:`oriented_case_table` as int64 (the NumPy kernel's gather index), cached."""
    return _ORIENTED64[1 if tet_sign is None or tet_sign > 0 else -1]


def snap_depths(z, planes, tol):
    """Depths within ``tol`` of a plane, set exactly to that plane's depth.

    A vertex a rounding error away from a plane would otherwise give slivers
    and near-duplicate slice vertices; snapped, it is welded like a vertex
    lying on the plane. Every slicing method applies this first.

    Parameters
    ----------
    z : (n,) float64
    planes : (k,) float64, increasing
    tol : float

    Returns
    -------
    (n,) float64
    """
    if len(planes) == 0 or tol <= 0:
        return z
    i = np.clip(np.searchsorted(planes, z), 1, len(planes) - 1) if len(planes) > 1 else \
        np.zeros(len(z), np.int64)
    lo = planes[i - 1] if len(planes) > 1 else planes[i]
    hi = planes[i]
    near = np.where(np.abs(z - lo) <= np.abs(hi - z), lo, hi)
    return np.where(np.abs(z - near) <= tol, near, z)


def plane_range(regions, clip):
    """(k0, k1): the planes ``k0 .. k1 - 1`` of ``regions`` whose depth is in
    ``clip = (near, far)`` (all of them when ``clip`` is None)."""
    if clip is None:
        return 0, regions.num_regions
    near, far = (float(c) for c in clip)
    if not near <= far:
        raise SlicingError(f"clip range must have near <= far, got [{near}, {far}]")
    idx = regions.planes_between(near, far)
    if idx.size == 0:
        return 0, 0
    return int(idx[0]), int(idx[-1]) + 1

