"""Slicing a tetrahedral mesh into a stack of welded 2D triangle meshes.

For every plane, each tetrahedron it cuts gives a triangle (one vertex on one
side) or a quad split into two triangles (two and two). Conventions, used
consistently by every method:

* A vertex with depth ``z >= p`` counts as above plane ``p``; a tet is a
  candidate for plane ``p`` when ``zmin < p <= zmax``.
* A crossing on edge ``(a, b)`` with ``z_a < p <= z_b`` lies at
  ``w = (p - z_a) / (z_b - z_a)``; when ``z_b == p`` exactly it *is* the mesh
  vertex ``b``, and every crossing landing there is welded into one slice
  vertex. Triangles whose corners are not three distinct slice vertices have
  zero area (plane through a vertex or along an edge) and are discarded.
* Triangles are counter-clockwise seen from the camera.

Methods differ only in which tet-plane pairs they examine:

* ``zregion``: the planes of the regions between the tet's min- and
  max-depth regions (the paper's z-region paradigm);
* ``brute``: every tet against every plane (the test oracle).

Slice vertices are addressed without hashing: the crossing of edge ``e``
with plane ``k`` is slot ``offset[e] + k - first_plane[e]``.
"""

from __future__ import annotations

import numpy as np

from .constants import PLANE_SNAP_RTOL
from .errors import SlicingError
from .mesh import LOCAL_EDGES
from .spacing import make_regions
from .stack import SliceStack, SliceStats
from .zregion import ZRegionIndex, ZRegions

METHODS = ("zregion", "brute")

#: Candidate tet-plane pairs processed at once; bounds the working memory
#: (about 300 bytes a pair) of large stacks such as Nyquist slicing.
DEFAULT_MAX_PAIRS = 2_000_000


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


CASE_TRIANGLES, CASE_COUNT = _case_tables()


def slice_mesh(mesh, view, regions=None, *, field=None, method="zregion", clip=None,
               max_pairs=DEFAULT_MAX_PAIRS) -> SliceStack:
    """Slice ``mesh`` with the planes of ``regions`` as seen from ``view``.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    regions : ZRegions or int or "nyquist", optional
        The z-regions (one plane each); an int is a uniform count over the
        mesh's depth range; None means 32.
    field : str, optional
        Scalar field carried by the slices (default: the mesh's first field;
        a mesh without fields carries zeros).
    method : {"zregion", "brute"}
    clip : (near, far), optional
        Keep only the planes whose depth is in ``[near, far]``.
    max_pairs : int
        Candidate pairs per chunk of planes (memory bound).

    Returns
    -------
    SliceStack
    """
    if method not in METHODS:
        if method == "yagel":
            from .yagel import slice_mesh_yagel  # issue 5; optional module
            return slice_mesh_yagel(mesh, view, regions, field=field, clip=clip)
        raise SlicingError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")
    if not isinstance(regions, ZRegions):
        regions = make_regions(mesh, view, regions=regions)
    if mesh.fields:
        name = mesh.field_name(field)
        scalar = mesh.fields[name]
    elif field is not None:
        scalar = mesh.field(field)  # raises FieldError
    else:
        name, scalar = None, np.zeros(mesh.n_points)
    vs = view.project(mesh.points)
    k0, k1 = _plane_range(regions, clip)
    return slice_projected(vs, scalar, mesh.tets, mesh.tet_edges, mesh.edges, regions,
                           method=method, plane_range=(k0, k1), max_pairs=max_pairs,
                           field=name)


def _plane_range(regions, clip):
    if clip is None:
        return 0, regions.num_regions
    near, far = (float(c) for c in clip)
    if not near <= far:
        raise SlicingError(f"clip range must have near <= far, got [{near}, {far}]")
    idx = regions.planes_between(near, far)
    if idx.size == 0:
        return 0, 0
    return int(idx[0]), int(idx[-1]) + 1


def slice_projected(vs, scalar, tets, tet_edges, edges, regions, *, method="zregion",
                    plane_range=None, max_pairs=DEFAULT_MAX_PAIRS, field=None) -> SliceStack:
    """Array-level slicing kernel (what :func:`slice_mesh` calls).

    Parameters
    ----------
    vs : (n, 3) float64
        View-space x, y, depth of every mesh point.
    scalar : (n,) float64
    tets : (m, 4) int64
    tet_edges : (m, 6) int64
    edges : (e, 2) int64
    regions : ZRegions
    method : {"zregion", "brute"}
    plane_range : (k0, k1), optional
        Produce planes ``k0 .. k1 - 1`` only.
    """
    planes = regions.planes
    nk = regions.num_regions
    k0, k1 = plane_range if plane_range is not None else (0, nk)
    z = snap_depths(vs[:, 2], planes, PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
    vs = np.column_stack([vs[:, :2], z])
    tz = z[tets]
    index = ZRegionIndex.build(tz, regions)
    m = len(tets)

    # candidate pairs per plane, to cut the plane range into bounded chunks
    if method == "zregion":
        diff = np.zeros(nk + 1, np.int64)
        np.add.at(diff, index.r0, 1)
        np.add.at(diff, index.r1 + 1, -1)
        per_plane = np.cumsum(diff[:-1])
    else:
        per_plane = np.full(nk, m, np.int64)
    chunks = _chunks(per_plane, k0, k1, max_pairs)

    ez = z[edges]
    elo = ez.min(axis=1)
    ehi = ez.max(axis=1)
    e_first_all = np.searchsorted(planes, elo, side="right")
    e_end_all = np.searchsorted(planes, ehi, side="right")

    parts = []
    examined = 0
    cut_per_tet = np.zeros(m, np.int64)
    for c0, c1 in chunks:
        pt, pk, n_exam = _candidate_pairs(index, method, c0, c1, m)
        examined += n_exam
        part = _slice_pairs(vs, scalar, tets, tet_edges, edges, tz, planes, pt, pk,
                            e_first_all, e_end_all, c0, c1)
        cut_per_tet += np.bincount(part.pop("pair_tets"), minlength=m)
        parts.append(part)

    stats = SliceStats(
        n_tets=m, n_planes=k1 - k0, examined_pairs=int(examined),
        cut_pairs=int(cut_per_tet.sum()),
        avg_slices_per_tet=index.avg_slices_per_tet,
        cut_planes_per_tet=float(cut_per_tet.mean()) if m else 0.0,
        missed_tets=int(np.count_nonzero(cut_per_tet == 0)))
    return _assemble(parts, regions, k0, k1, stats, field)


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


def _chunks(per_plane, k0, k1, max_pairs):
    if k1 <= k0:
        return []
    c = np.cumsum(per_plane[k0:k1])
    out = []
    start = k0
    base = 0
    while start < k1:
        # largest end such that pairs in [start, end) <= max_pairs (at least one plane)
        end = int(np.searchsorted(c, base + max_pairs, side="right")) + k0
        end = min(max(end, start + 1), k1)
        out.append((start, end))
        base = int(c[end - k0 - 1])
        start = end
    return out


def _candidate_pairs(index, method, c0, c1, m):
    """Tet-plane pairs to examine for planes ``c0 .. c1 - 1``, plane-major."""
    if method == "brute":
        pk = np.repeat(np.arange(c0, c1, dtype=np.int64), m)
        pt = np.tile(np.arange(m, dtype=np.int64), c1 - c0)
        return pt, pk, pt.size
    lo = np.maximum(index.r0, c0)
    hi = np.minimum(index.r1, c1 - 1)
    n = hi - lo + 1
    has = np.flatnonzero(n > 0)
    n = n[has]
    total = int(n.sum())
    pt = np.repeat(has, n)
    start = np.repeat(np.cumsum(n) - n, n)
    pk = lo[pt] + (np.arange(total, dtype=np.int64) - start)
    key = (pk - c0).astype(np.uint16) if c1 - c0 <= 65536 else pk
    order = np.argsort(key, kind="stable")  # radix sort: O(pairs)
    return pt[order], pk[order], total


def _slice_pairs(vs, scalar, tets, tet_edges, edges, tz, planes, pt, pk,
                 e_first_all, e_end_all, c0, c1):
    """Triangles and welded vertices of the given (plane-major) tet-plane pairs."""
    p = planes[pk]
    tzp = tz[pt]
    cut = (tzp.min(axis=1) < p) & (tzp.max(axis=1) >= p)
    pt, pk, p, tzp = pt[cut], pk[cut], p[cut], tzp[cut]
    code = ((tzp >= p[:, None]) * np.array([1, 2, 4, 8])).sum(axis=1)
    ntri = CASE_COUNT[code]

    # one row per triangle: pair index and its 3 local edges
    tri_pair = np.repeat(np.arange(len(pt)), ntri)
    second = np.zeros(len(tri_pair), np.int64)
    firsts = np.cumsum(ntri) - ntri
    second[np.arange(len(tri_pair)) - firsts[tri_pair] == 1] = 1
    local = CASE_TRIANGLES[code[tri_pair], second]           # (t, 3)
    tk = pk[tri_pair]
    e = tet_edges[pt[tri_pair][:, None], local]               # (t, 3) global edges

    # slots: edge crossings of this chunk, then mesh vertices lying on a plane
    first = np.maximum(e_first_all, c0)
    cnt = np.maximum(np.minimum(e_end_all, c1) - first, 0)
    off = np.cumsum(cnt) - cnt
    n_edge_slots = int(cnt.sum())
    ea, eb = edges[e, 0], edges[e, 1]
    za, zb = vs[ea, 2], vs[eb, 2]
    top = np.where(za >= zb, ea, eb)                          # upper endpoint
    pc = planes[tk][:, None]
    on_vertex = vs[top, 2] == pc
    slot = np.where(on_vertex, n_edge_slots + top, off[e] + tk[:, None] - first[e])

    ok = (slot[:, 0] != slot[:, 1]) & (slot[:, 1] != slot[:, 2]) & (slot[:, 0] != slot[:, 2])
    slot, e, tk, on_vertex, top = slot[ok], e[ok], tk[ok], on_vertex[ok], top[ok]
    has_tri = np.zeros(len(pt), bool)                          # pairs with a triangle
    has_tri[tri_pair[ok]] = True
    pair_tets = pt[has_tri]

    # compact the used slots (edge-major order, then on-plane vertices)
    used = np.zeros(n_edge_slots + len(vs), bool)
    used[slot.ravel()] = True
    newid = np.cumsum(used) - 1
    tri = newid[slot]
    nv = int(used.sum())
    v_edge = np.empty(nv, np.int64)
    v_plane = np.empty(nv, np.int64)
    v_onv = np.empty(nv, bool)
    v_top = np.empty(nv, np.int64)
    flat = tri.ravel()
    v_edge[flat] = e.ravel()
    v_plane[flat] = np.repeat(tk, 3)
    v_onv[flat] = on_vertex.ravel()
    v_top[flat] = top.ravel()

    a, b = edges[v_edge, 0], edges[v_edge, 1]
    pz = planes[v_plane]
    w = (pz - vs[a, 2]) / (vs[b, 2] - vs[a, 2])
    w = np.where(v_onv, (v_top == b).astype(np.float64), w)
    xy = vs[a, :2] + w[:, None] * (vs[b, :2] - vs[a, :2])
    xy = np.where(v_onv[:, None], vs[v_top, :2], xy)
    s = scalar[a] + w * (scalar[b] - scalar[a])
    s = np.where(v_onv, scalar[v_top], s)

    # plane-major vertex order
    key = (v_plane - c0).astype(np.uint16) if c1 - c0 <= 65536 else v_plane
    order = np.argsort(key, kind="stable")
    rank = np.empty(nv, np.int64)
    rank[order] = np.arange(nv)
    tri = rank[tri]
    xy, s, pz, v_edge, w, v_plane = xy[order], s[order], pz[order], v_edge[order], w[order], \
        v_plane[order]

    # counter-clockwise as seen from the camera
    d1 = xy[tri[:, 1]] - xy[tri[:, 0]]
    d2 = xy[tri[:, 2]] - xy[tri[:, 0]]
    cw = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
    tri[cw, 1], tri[cw, 2] = tri[cw, 2].copy(), tri[cw, 1].copy()

    return dict(xy=xy, s=s, depth=pz, edge=v_edge, w=w, vplane=v_plane - c0,
                tri=tri, tplane=tk - c0, nplanes=c1 - c0, pair_tets=pair_tets)


def _assemble(parts, regions, k0, k1, stats, field):
    nk = k1 - k0
    vcounts, tcounts = [], []
    tris = []
    base = 0
    for part in parts:
        vcounts.append(np.bincount(part["vplane"], minlength=part["nplanes"]))
        tcounts.append(np.bincount(part["tplane"], minlength=part["nplanes"]))
        tris.append(part["tri"] + base)
        base += len(part["xy"])

    def cat(key, shape, dtype):
        arrs = [p[key] for p in parts]
        return np.concatenate(arrs) if arrs else np.zeros(shape, dtype)

    xy = cat("xy", (0, 2), np.float64)
    vertices = np.column_stack([xy, cat("depth", (0,), np.float64)]) if len(xy) else \
        np.zeros((0, 3))
    vo = np.zeros(nk + 1, np.int64)
    to = np.zeros(nk + 1, np.int64)
    if parts:
        np.cumsum(np.concatenate(vcounts), out=vo[1:])
        np.cumsum(np.concatenate(tcounts), out=to[1:])
    return SliceStack(
        vertices=vertices, scalars=cat("s", (0,), np.float64),
        edge_ids=cat("edge", (0,), np.int64), weights=cat("w", (0,), np.float64),
        triangles=np.concatenate(tris) if tris else np.zeros((0, 3), np.int64),
        vertex_offsets=vo, triangle_offsets=to,
        plane_depths=regions.planes[k0:k1].copy(), plane_spacing=regions.spacing[k0:k1].copy(),
        plane_ids=np.arange(k0, k1, dtype=np.int64), stats=stats, field=field)
