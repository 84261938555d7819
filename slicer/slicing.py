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

Layout of a stack (every method): plane-major; within a plane the crossing
vertices in increasing edge id, then the welded mesh vertices in increasing
vertex id; triangles in increasing tet id, a quad's two triangles in
:data:`CASE_TRIANGLES` order.

The z-region kernel (see ``docs/performance.md``) works from one number per
mesh vertex, its *plane rank* ``r(v) = #{k : p_k <= z_v}``: vertex ``v`` is
above plane ``k`` iff ``k < r(v)``, a tet is cut by exactly the planes
``min r .. max r - 1`` of its four vertices (the planes of its z-regions
that pass the candidate test), and an edge crosses planes
``min r .. max r - 1`` of its two ends. Everything after the per-vertex
ranks is integer table look-ups; triangles are oriented from the case table
and the tets' orientation (exact) instead of a floating-point area sign.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from .constants import PLANE_SNAP_RTOL
from .errors import SlicingError
from .mesh import LOCAL_EDGES
from .spacing import make_regions
from .stack import SliceStack, SliceStats
from .zregion import ZRegionIndex, ZRegions

METHODS = ("zregion", "brute")
BACKENDS = ("numpy", "jax")

#: Tet-plane pairs processed at once; bounds the working memory (about 300
#: bytes a pair for brute force, about 100 for the z-region kernel) of large
#: stacks such as Nyquist slicing. Small enough that a chunk's temporaries are
#: recycled by the allocator instead of being fresh pages each time (first
#: touch costs about 1 s per GB here): Blunt fin at 4,000 planes took 11.6 s
#: with 2M pairs a chunk and 3.0 s with 500k; 32 regions are unchanged (21 ms).
DEFAULT_MAX_PAIRS = 500_000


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


CASE_ORIENTATION = _orientation_table()


_CASE_COUNT8 = CASE_COUNT.astype(np.uint8)


def _oriented_table64(tet_sign, _cache={}):
    if tet_sign not in _cache:
        _cache[tet_sign] = oriented_case_table(tet_sign).astype(np.int64)
    return _cache[tet_sign]


def oriented_case_table(tet_sign):
    """(32, 3) int32: local edges of triangle ``2 * code + i``, counter-clockwise
    for tets of orientation ``tet_sign`` (+1 or -1) in (x, y, depth)."""
    t = CASE_TRIANGLES.reshape(32, 3).astype(np.int32)
    flip = (CASE_ORIENTATION.reshape(32) * tet_sign) < 0
    t[flip] = t[flip][:, [0, 2, 1]]
    t[t < 0] = 0
    return t


# ------------------------------------------------------------------ per mesh
_MESH_ARRAYS = weakref.WeakKeyDictionary()


def mesh_arrays(mesh) -> dict:
    """A mesh's connectivity laid out for the kernels, cached per mesh.

    Returns
    -------
    dict
        ``tets`` (m, 4) int64, ``tet_edges`` (m * 6,) int64 (flat views of
        the mesh's own arrays), ``ea``, ``eb`` (e,) int64 (edge ends, the
        only copies: ``nbytes``), ``positive`` (bool: every tet is positively
        oriented, so triangles can be oriented from the case table).
    """
    d = _MESH_ARRAYS.get(mesh)
    if d is None:
        from .mesh import signed_volumes
        # int64 (intp) throughout: numpy gathers with intp indices are the fastest
        d = dict(tets=mesh.tets, tet_edges=mesh.tet_edges.reshape(-1),
                 ea=np.ascontiguousarray(mesh.edges[:, 0], np.int64),
                 eb=np.ascontiguousarray(mesh.edges[:, 1], np.int64),
                 positive=bool(np.all(signed_volumes(mesh.points, mesh.tets) > 0)))
        d["nbytes"] = int(d["ea"].nbytes + d["eb"].nbytes)
        _MESH_ARRAYS[mesh] = d
    return d


def slice_mesh(mesh, view, regions=None, *, field=None, method="zregion", clip=None,
               max_pairs=DEFAULT_MAX_PAIRS, backend="numpy") -> SliceStack:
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
    backend : {"numpy", "jax"}
        The z-region kernel's implementation; both give identical stacks.
        NumPy is the default: it is the faster on CPUs (``docs/performance.md``
        has the measurements, ``experiments/bench.py`` repeats them).

    Returns
    -------
    SliceStack
    """
    if method not in METHODS:
        if method == "yagel":
            from .yagel import slice_mesh_yagel  # issue 5; optional module
            return slice_mesh_yagel(mesh, view, regions, field=field, clip=clip)
        raise SlicingError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")
    if backend not in BACKENDS:
        raise SlicingError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if not isinstance(regions, ZRegions):
        regions = make_regions(mesh, view, regions=regions)
    name, scalar = resolve_scalar(mesh, field)
    vs = project_points(mesh.points, view)
    k0, k1 = _plane_range(regions, clip)
    if method == "brute":
        return slice_projected(vs, scalar, mesh.tets, mesh.tet_edges, mesh.edges, regions,
                               method=method, plane_range=(k0, k1), max_pairs=max_pairs,
                               field=name)
    arrays = mesh_arrays(mesh)
    # view space (x, y, depth) has det(basis) = -1: positive tets turn negative
    tet_sign = int(np.sign(np.linalg.det(view.basis))) if arrays["positive"] else None
    return slice_projected(vs, scalar, arrays["tets"], arrays["tet_edges"],
                           (arrays["ea"], arrays["eb"]), regions, method=method,
                           plane_range=(k0, k1), max_pairs=max_pairs, field=name,
                           tet_sign=tet_sign, backend=backend)


#: Rows per matrix product in :func:`project_points`.
def resolve_scalar(mesh, field=None):
    """(name, values) of the field the slices carry: ``field``, else the mesh's first
    field; a mesh without fields carries zeros (name None). Every method uses this.

    Raises
    ------
    FieldError
        ``field`` is not a point field of the mesh.
    """
    if mesh.fields:
        name = mesh.field_name(field)
        return name, mesh.fields[name]
    if field is not None:
        mesh.field(field)  # raises FieldError
    return None, np.zeros(mesh.n_points)


def project_points(points, view) -> np.ndarray:
    """:meth:`View.project` (kept for callers of the kernel; it projects in
    blocks of rows, see ``constants.PROJECT_BLOCK``).

    Returns
    -------
    (n, 3) float64
        View-space x, y, depth.
    """
    return view.project(points)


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
                    plane_range=None, max_pairs=DEFAULT_MAX_PAIRS, field=None,
                    tet_sign=None, backend="numpy") -> SliceStack:
    """Array-level slicing kernel (what :func:`slice_mesh` calls).

    Parameters
    ----------
    vs : (n, 3) float64
        View-space x, y, depth of every mesh point.
    scalar : (n,) float64
    tets : (m, 4) int
    tet_edges : (m, 6) int or (m * 6,) int
    edges : (e, 2) int, or a pair of (e,) int arrays (its two columns)
    regions : ZRegions
    method : {"zregion", "brute"}
    plane_range : (k0, k1), optional
        Produce planes ``k0 .. k1 - 1`` only.
    tet_sign : {+1, -1}, optional
        Orientation of every tet in (x, y, depth) coordinates, when known:
        triangles are then oriented from the case table. None: from the sign
        of their area.
    backend : {"numpy", "jax"}
    """
    planes = regions.planes
    nk = regions.num_regions
    k0, k1 = plane_range if plane_range is not None else (0, nk)
    vs = np.asarray(vs, np.float64)
    scalar = np.asarray(scalar, np.float64)
    z = snap_depths(vs[:, 2], planes, PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
    if isinstance(edges, tuple):
        ea, eb = edges
    else:
        edges = np.asarray(edges)
        ea, eb = edges[:, 0], edges[:, 1]
    if method == "brute":
        edges2 = np.column_stack([ea, eb]).astype(np.int64)
        return _slice_brute(np.column_stack([vs[:, :2], z]), scalar,
                            np.asarray(tets, np.int64),
                            np.asarray(tet_edges, np.int64).reshape(-1, 6), edges2, regions,
                            k0, k1, max_pairs, field)
    if method != "zregion":
        raise SlicingError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")
    if backend == "jax":
        from .slicing_jax import slice_zregion_jax
        parts, stats = slice_zregion_jax(vs[:, 0], vs[:, 1], z, scalar, tets, tet_edges, ea,
                                         eb, regions, k0, k1, max_pairs, tet_sign)
    elif backend == "numpy":
        parts, stats = _slice_zregion(vs[:, 0], vs[:, 1], z, scalar, tets, tet_edges, ea, eb,
                                      regions, k0, k1, max_pairs, tet_sign)
    else:
        raise SlicingError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    return _assemble_fast(parts, regions, k0, k1, stats, field)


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


# ------------------------------------------------------ GPU slicing plan
@dataclass(frozen=True)
class DrawPlan:
    """What a GPU needs to slice one view itself (see :mod:`slicer.render`).

    The cut tets are listed once, grouped by the first plane that cuts them
    and, within a group, by decreasing number of planes; so the tets a plane
    ``k`` cuts at "level" ``j`` (its ``j``-th plane, ``k = first + j``) are a
    prefix of group ``k - j``. Each command draws one such prefix for one
    plane; commands run from the farthest plane to the nearest (back to
    front), and the shader classifies vertices with the exact integer plane
    ranks of the CPU kernel, so it makes the same triangles.

    Attributes
    ----------
    vertex_ranks : (n,) uint32
        ``2 * rank + on_plane`` of every mesh vertex: ``rank`` the number of
        planes at or in front of its depth (vertex above plane ``k`` iff
        ``k < rank``), ``on_plane`` 1 when it lies exactly on plane ``rank - 1``.
    tet_order : (p,) uint32
        The cut tets, grouped as described.
    commands : (c, 3) int64
        ``count, first, plane``: draw ``tet_order[first:first + count]``
        against ``plane`` (an index into the regions' planes).
    n_pairs : int
        Tet-plane pairs drawn (the sum of ``count``).
    """

    vertex_ranks: np.ndarray
    tet_order: np.ndarray
    commands: np.ndarray
    n_pairs: int


def draw_plan(mesh, view, regions, *, clip=None) -> DrawPlan:
    """The :class:`DrawPlan` of a view: O(n) vertex ranks and one counting
    sort of the tets; nothing per triangle.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    regions : ZRegions
    clip : (near, far), optional
    """
    planes = regions.planes
    nk = len(planes)
    k0, k1 = _plane_range(regions, clip)
    z = snap_depths(project_points(mesh.points, view)[:, 2], planes,
                    PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
    rank = np.searchsorted(planes, z, side="right")
    on_plane = rank > 0
    on_plane[on_plane] = z[on_plane] == planes[rank[on_plane] - 1]
    vertex_ranks = (2 * rank + on_plane).astype(np.uint32)
    first, end, *_ = _tet_planes(rank, regions.region_of(z), mesh.tets, nk)
    first = np.maximum(first.astype(np.int64), k0)
    n = np.maximum(np.minimum(end.astype(np.int64), k1) - first, 0)
    sel = np.flatnonzero(n)
    f, nn = first[sel], n[sel]
    levels = int(nn.max()) + 1 if len(nn) else 1
    order = sel[np.argsort(f * levels + (levels - 1 - nn), kind="stable")]
    # groups[b, j] = number of tets of group b cut by more than j planes
    hist = np.bincount(f * levels + nn, minlength=nk * levels).reshape(nk, levels)
    more = np.zeros_like(hist)
    more[:, :-1] = np.cumsum(hist[:, :0:-1], axis=1)[:, ::-1]
    start = np.zeros(nk, np.int64)
    np.cumsum(hist.sum(axis=1)[:-1], out=start[1:])
    k = np.arange(k1 - 1, k0 - 1, -1)[:, None]             # far to near
    j = np.arange(levels)[None, :]
    b = k - j
    ok = b >= k0
    b = np.where(ok, b, 0)
    count = np.where(ok, more[b, j], 0)
    ok &= count > 0
    commands = np.stack([count[ok], start[b[ok]], np.broadcast_to(k, ok.shape)[ok]], axis=1)
    return DrawPlan(vertex_ranks, order.astype(np.uint32), commands.astype(np.int64),
                    int(count[ok].sum()))


# ------------------------------------------------------- z-region kernel
def _small_uint(n):
    """The smallest unsigned dtype holding ``0 .. n``."""
    return np.uint8 if n < 2**8 else np.uint16 if n < 2**16 else np.int64


def _plane_sort(key, n):
    """Stable order of ``key`` (values ``0 .. n - 1``): a radix sort for small n."""
    return np.argsort(key.astype(_small_uint(n), copy=False), kind="stable")


def _tet_planes(rank, region, tets, nk):
    """Per tet: the planes that cut it, its z-regions, and a pair-code function.

    Returns
    -------
    first, end : (m,) int
        Tet ``t`` is cut by planes ``first[t] .. end[t] - 1``.
    span : (m,) int
        ``r1 - r0 + 1``: the regions it is assigned to (the paper's count).
    r0, r1 : (m,) int
    above : callable
        ``above(pt, pk)`` -> (p,) uint8, the 4-bit code of vertices above
        plane ``pk`` of each (tet, plane) pair.
    """
    m = len(tets)
    d = region - rank
    packed = nk < 127 and len(d) and d.min() >= -1 and d.max() <= 0
    if packed:
        # one byte per vertex: q = rank + region + 1 is monotone in depth and
        # decodes to rank = q >> 1, region = rank + (q & 1) - 1, so the min
        # and max of q over a tet's vertices give both its planes and regions
        q = np.take((rank + region + 1).astype(np.uint8), tets)
        c = [q[:, j] for j in range(4)]
        qmin = np.minimum(np.minimum(c[0], c[1]), np.minimum(c[2], c[3]))
        qmax = np.maximum(np.maximum(c[0], c[1]), np.maximum(c[2], c[3]))
        first, end = qmin >> 1, qmax >> 1
        r0 = first + (qmin & 1) - 1
        r1 = end + (qmax & 1) - 1
        r = q >> 1
    else:
        r = np.take(rank.astype(_small_uint(nk + 1)), tets)
        g = np.take(region, tets)
        c = [r[:, j] for j in range(4)]
        first = np.minimum(np.minimum(c[0], c[1]), np.minimum(c[2], c[3]))
        end = np.maximum(np.maximum(c[0], c[1]), np.maximum(c[2], c[3]))
        c = [g[:, j] for j in range(4)]
        r0 = np.minimum(np.minimum(c[0], c[1]), np.minimum(c[2], c[3]))
        r1 = np.maximum(np.maximum(c[0], c[1]), np.maximum(c[2], c[3]))
    span = r1 - r0 + 1

    if nk < 127:  # four 7-bit lanes in a uint32: SWAR compare
        rows = np.ascontiguousarray(r, np.uint8).view(np.uint32).reshape(m)

        def above(pt, pk):
            x = np.take(rows, pt) | np.uint32(0x80808080)
            x -= (pk + 1).astype(np.uint32) * np.uint32(0x01010101)
            x >>= np.uint32(7)
            x &= np.uint32(0x01010101)
            x *= np.uint32(0x01020408)  # lane bits 0, 8, 16, 24 -> bits 24..27
            return (x >> np.uint32(24)).astype(np.uint8)
    elif nk < 32767:  # four 15-bit lanes in a uint64
        rows = np.ascontiguousarray(r, np.uint16).view(np.uint64).reshape(m)

        def above(pt, pk):
            x = np.take(rows, pt) | np.uint64(0x8000800080008000)
            x -= (pk + 1).astype(np.uint64) * np.uint64(0x0001000100010001)
            x >>= np.uint64(15)
            x &= np.uint64(0x0001000100010001)
            x *= np.uint64(0x0001000200040008)  # lane bits 0, 16, 32, 48 -> 48..51
            return ((x >> np.uint64(48)) & np.uint64(15)).astype(np.uint8)
    else:
        def above(pt, pk):
            rr = np.take(r, pt, axis=0)
            return ((rr > pk[:, None]) * np.array([1, 2, 4, 8])).sum(axis=1).astype(np.uint8)
    return first, end, span, r0, r1, above


def _slice_zregion(x, y, z, scalar, tets, tet_edges, ea, eb, regions, k0, k1, max_pairs,
                   tet_sign, chunk=None):
    """The NumPy z-region kernel: per-chunk parts and the stack's stats.

    ``chunk`` replaces :func:`_chunk` (planes without welded vertices) by
    another implementation with the same signature (the JAX backend's).
    """
    chunk = _chunk if chunk is None else chunk
    planes = regions.planes
    nk = len(planes)
    idx = np.int64  # intp: numpy's gathers are several times faster with intp indices
    tets = np.asarray(tets).astype(idx, copy=False)
    te = np.asarray(tet_edges).astype(idx, copy=False).reshape(-1)
    ea = np.asarray(ea).astype(idx, copy=False)
    eb = np.asarray(eb).astype(idx, copy=False)
    m = len(tets)

    # --- per vertex: plane rank (#planes <= z) and region
    rank = np.searchsorted(planes, z, side="right")
    region = regions.region_of(z)
    first, end, span, r0, r1, above = _tet_planes(rank, region, tets, nk)
    full = (k0, k1) == (0, nk)
    if full:
        examined = int(span.sum(dtype=np.int64))
        n_all = end - first
    else:
        r0, r1 = r0.astype(idx), r1.astype(idx)
        examined = int(np.maximum(np.minimum(r1, k1 - 1) - np.maximum(r0, k0) + 1, 0).sum())
        n_all = np.maximum(np.minimum(end.astype(idx), k1) - np.maximum(first, k0), 0)

    # --- per edge: planes it crosses
    rank_s = rank.astype(_small_uint(nk + 1))
    ra, rb = np.take(rank_s, ea), np.take(rank_s, eb)
    e_first = np.minimum(ra, rb)
    e_end = np.maximum(ra, rb)

    # --- mesh vertices lying exactly on a plane (welded crossings)
    on_plane = rank > 0
    on_plane[on_plane] = z[on_plane] == planes[rank[on_plane] - 1]
    weld = None
    if on_plane.any():
        za, zb = np.take(z, ea), np.take(z, eb)
        top = np.where(za >= zb, ea, eb)
        ov = np.where(np.take(on_plane, top), np.take(rank, top) - 1, -1)
        weld = dict(top=top, ov=ov, plane=np.where(on_plane, rank - 1, -1), on_plane=on_plane,
                    rank=rank)

    total = int(n_all.sum(dtype=np.int64))
    from .memory import check_stack_memory
    check_stack_memory(total)  # a stack that cannot fit fails now, not chunks later
    if total <= max_pairs:
        chunks = [(k0, k1)] if k1 > k0 else []
    else:
        f = np.clip(first.astype(idx), k0, k1)
        diff = np.bincount(f, minlength=nk + 2)[:nk + 1].astype(np.int64)
        diff -= np.bincount(np.clip(end.astype(idx), k0, k1), minlength=nk + 2)[:nk + 1]
        per_plane = np.cumsum(diff)[:nk]
        chunks = _chunks(per_plane, k0, k1, max_pairs)

    pts = (x, y, z, scalar)
    if len(chunks) > 1:  # outputs preallocated: the stack's pages are touched once
        e_lo = np.maximum(e_first.astype(idx), k0)
        v_bound = int(np.maximum(np.minimum(e_end.astype(idx), k1) - e_lo, 0).sum())
        parts = _StackSink(v_bound, 2 * total, k1 - k0)
    else:
        parts = []
    cut_per_tet = None
    nt_sum = None  # candidate pairs per tet of the chunks before the first weld
    for c0, c1 in chunks:
        if (c0, c1) == (k0, k1):
            lo, n_t = (first if c0 == 0 else np.maximum(first, c0)), n_all
        else:
            lo = np.maximum(first.astype(idx), c0)
            n_t = np.maximum(np.minimum(end.astype(idx), c1) - lo, 0)
        chunk_weld = weld is not None and bool(
            np.any(weld["on_plane"] & (weld["rank"] > c0) & (weld["rank"] <= c1)))
        if chunk_weld:
            part = _chunk_welded(pts, te, ea, eb, planes, lo, n_t, e_first, e_end, above,
                                 c0, c1, tet_sign, weld)
            cpt = part.pop("cut_per_tet")
            if cut_per_tet is None:
                cut_per_tet = np.zeros(m, np.int64)
                if nt_sum is not None:
                    cut_per_tet += nt_sum
            cut_per_tet += cpt
        else:
            part = chunk(pts, te, ea, eb, planes, lo, n_t, e_first, e_end, above, c0, c1,
                         tet_sign)
            if cut_per_tet is None:  # (only needed if a later chunk has welds)
                nt_sum = n_t.astype(np.int64) if nt_sum is None else nt_sum + n_t
            else:
                cut_per_tet += n_t
        parts.append(part)
    if cut_per_tet is None:  # no welds: every candidate pair gives a triangle
        cut_per_tet = n_all
    stats = SliceStats(
        n_tets=m, n_planes=k1 - k0, examined_pairs=examined,
        cut_pairs=int(cut_per_tet.sum(dtype=np.int64)),
        avg_slices_per_tet=float(span.mean()) if m else 0.0,
        cut_planes_per_tet=float(cut_per_tet.mean()) if m else 0.0,
        missed_tets=int(np.count_nonzero(cut_per_tet == 0)))
    return parts, stats


def _ranges(first, n):
    """Flattened ``first[i] + arange(n[i])`` (int64) and the owner ``i`` of each."""
    sel = np.flatnonzero(n)
    cnt = np.take(n, sel)
    lo = np.take(first, sel).astype(np.int64)
    if len(cnt) == 0 or cnt.max() == 1:
        return sel, lo
    cnt = cnt.astype(np.int64)
    owner = np.repeat(sel, cnt)
    step = np.ones(len(owner), np.int64)
    ends = np.cumsum(cnt)[:-1]
    step[0] = lo[0]
    step[ends] = lo[1:] - lo[:-1] - cnt[:-1] + 1
    return owner, np.cumsum(step)


def _pairs(lo, n_t, above, c0, nkc):
    """Cut tet-plane pairs, plane-major (tets ascending within a plane), their
    codes and the first pair of each plane."""
    pt, pk = _ranges(lo, n_t)
    order = _plane_sort(pk - c0, nkc)
    pt, pk = np.take(pt, order), np.take(pk, order)
    code = above(pt, pk)
    poff = np.searchsorted(pk, np.arange(c0, c0 + nkc + 1))
    return pt, pk, code, poff


def _triangle_codes(code):
    """Pair of every triangle and its row ``2 * code + i`` in the case tables."""
    ntri = np.take(_CASE_COUNT8, code)
    tri_pair = np.repeat(np.arange(len(code)), ntri)
    nt = len(tri_pair)
    second = np.zeros(nt, np.uint8)
    if nt:
        np.equal(tri_pair[1:], tri_pair[:-1], out=second[1:].view(bool))
    tcode = np.take(code, tri_pair) * np.uint8(2) + second
    return tri_pair, tcode


def _triangle_edges(pt, code, te, tet_sign):
    """Mesh edges of the corners of every pair's triangles, and pair of each."""
    tri_pair, tcode = _triangle_codes(code)
    loc = np.take(_oriented_table64(tet_sign if tet_sign is not None else 1), tcode, axis=0)
    loc += np.take(pt * 6, tri_pair)[:, None]
    return np.take(te, loc), tri_pair       # (t, 3) mesh edges, (t,) pair


def _crossings(e_first, e_end, c0, c1, skip_last=None):
    """Edge-plane crossings of planes ``c0 .. c1 - 1``: edge and plane of each,
    edge-major, and the per-edge first plane and count."""
    if c0 == 0 and c1 >= int(e_end.max(initial=0)):
        e_lo, n_e = e_first, e_end - e_first
    else:
        e_lo = np.maximum(e_first.astype(np.int64), c0)
        n_e = np.maximum(np.minimum(e_end.astype(np.int64), c1) - e_lo, 0)
    if skip_last is not None:
        n_e = n_e - skip_last.astype(n_e.dtype)
    pe, pkv = _ranges(e_lo, n_e)
    return pe, pkv, e_lo, n_e


def _vertex_values(x, y, z, scalar, ea, eb, planes, ve, vk):
    """Position, scalar and weight of every crossing (edge ``ve``, plane ``vk``)."""
    a, b = np.take(ea, ve), np.take(eb, ve)
    za = np.take(z, a)
    pz = np.take(planes, vk)
    w = (pz - za) / (np.take(z, b) - za)
    xa, ya, sa = np.take(x, a), np.take(y, a), np.take(scalar, a)
    vx = xa + w * (np.take(x, b) - xa)
    vy = ya + w * (np.take(y, b) - ya)
    s = sa + w * (np.take(scalar, b) - sa)
    return vx, vy, pz, s, w


def _orient_by_area(tri, vx, vy):
    d1x = np.take(vx, tri[:, 1]) - np.take(vx, tri[:, 0])
    d1y = np.take(vy, tri[:, 1]) - np.take(vy, tri[:, 0])
    d2x = np.take(vx, tri[:, 2]) - np.take(vx, tri[:, 0])
    d2y = np.take(vy, tri[:, 2]) - np.take(vy, tri[:, 0])
    cw = d1x * d2y - d1y * d2x < 0
    tri[cw, 1], tri[cw, 2] = tri[cw, 2].copy(), tri[cw, 1].copy()


def _chunk(pts, te, ea, eb, planes, lo, n_t, e_first, e_end, above, c0, c1, tet_sign):
    """Planes ``c0 .. c1 - 1`` when no mesh vertex lies on one of them: every
    candidate pair is cut properly and every crossing is a distinct vertex."""
    nkc = c1 - c0
    pt, pk, code, poff = _pairs(lo, n_t, above, c0, nkc)
    e, tri_pair = _triangle_edges(pt, code, te, tet_sign)
    toff = np.searchsorted(tri_pair, poff)

    pe, pkv, _, _ = _crossings(e_first, e_end, c0, c1)
    vorder = _plane_sort(pkv - c0, nkc)
    ve, vk = np.take(pe, vorder), np.take(pkv, vorder)
    voff = np.searchsorted(vk, np.arange(c0, c1 + 1))
    # corners -> vertices, one plane at a time through an edge -> vertex map
    vmap = np.empty(len(ea), np.int64)
    tri = np.empty(e.shape, np.int64)
    ids = np.arange(len(ve))
    for i in range(nkc):
        v0, v1, t0, t1 = voff[i], voff[i + 1], toff[i], toff[i + 1]
        vmap[ve[v0:v1]] = ids[v0:v1]
        np.take(vmap, e[t0:t1], out=tri[t0:t1])
    vx, vy, pz, s, w = _vertex_values(*pts, ea, eb, planes, ve, vk)
    if tet_sign is None:
        _orient_by_area(tri, vx, vy)
    return dict(vx=vx, vy=vy, depth=pz, s=s, edge=ve, w=w, tri=tri, voff=voff, toff=toff)


def _chunk_welded(pts, te, ea, eb, planes, lo, n_t, e_first, e_end, above, c0, c1,
                  tet_sign, weld):
    """Planes ``c0 .. c1 - 1`` when mesh vertices lie on some of them: crossings
    landing on a vertex are welded, zero-area triangles dropped."""
    nkc = c1 - c0
    n = len(pts[0])
    pt, pk, code, poff = _pairs(lo, n_t, above, c0, nkc)
    e, tri_pair = _triangle_edges(pt, code, te, tet_sign)
    tk = np.take(pk, tri_pair)

    # edge slots: crossings that do not land on the edge's upper vertex
    ov = weld["ov"]
    last_on_vertex = (ov >= np.maximum(e_first.astype(np.int64), c0)) & (ov < c1)
    pe, pkv, e_lo, n_e = _crossings(e_first, e_end, c0, c1, last_on_vertex)
    ns = len(pe)
    sel = np.flatnonzero(n_e)
    cnt = np.take(n_e, sel).astype(np.int64)
    base = np.zeros(len(ea), np.int64)
    base[sel] = np.cumsum(cnt) - cnt - np.take(e_lo, sel)
    slot = np.take(base, e) + tk[:, None]
    on_v = np.take(ov, e) == tk[:, None]
    tops = np.take(weld["top"], e)
    slot = np.where(on_v, ns + tops, slot)
    ok = (slot[:, 0] != slot[:, 1]) & (slot[:, 1] != slot[:, 2]) & (slot[:, 0] != slot[:, 2])
    if not ok.all():
        slot, e, tk, on_v, tops, tri_pair = (slot[ok], e[ok], tk[ok], on_v[ok], tops[ok],
                                             tri_pair[ok])
    has_tri = np.zeros(len(pt), bool)
    has_tri[tri_pair] = True
    cut_per_tet = np.bincount(pt[has_tri], minlength=len(lo))
    # the welded vertices used, each with one of the edges that reach it
    v_edge = np.full(n, -1, np.int64)
    v_edge[tops[on_v]] = e[on_v]
    used_v = np.flatnonzero(v_edge >= 0)
    vmap = np.zeros(n, np.int64)
    vmap[used_v] = np.arange(len(used_v))
    slot = np.where(on_v, ns + np.take(vmap, tops), slot)
    pe = np.concatenate([pe, np.take(v_edge, used_v)])
    pkv = np.concatenate([pkv, np.take(weld["plane"], used_v)])

    vorder = _plane_sort(pkv - c0, nkc)
    nv = len(vorder)
    inv = np.empty(nv, np.int64)
    inv[vorder] = np.arange(nv)
    tri = np.take(inv, slot)
    ve, vk = np.take(pe, vorder), np.take(pkv, vorder)
    vx, vy, pz, s, w = _vertex_values(*pts, ea, eb, planes, ve, vk)
    welded = vorder >= ns
    if welded.any():
        v = np.take(used_v, vorder[welded] - ns)
        w[welded] = (np.take(eb, ve[welded]) == v).astype(np.float64)
        vx[welded], vy[welded] = pts[0][v], pts[1][v]
        s[welded] = pts[3][v]
    if tet_sign is None:
        _orient_by_area(tri, vx, vy)
    bounds = np.arange(c0, c1 + 1)
    return dict(vx=vx, vy=vy, depth=pz, s=s, edge=ve, w=w, tri=tri,
                voff=np.searchsorted(vk, bounds), toff=np.searchsorted(tk, bounds),
                cut_per_tet=cut_per_tet)


class _StackSink:
    """Per-chunk parts copied straight into preallocated outputs, then dropped.

    Holding every part and concatenating at the end touches the stack's memory
    twice, and each part's arrays are fresh pages; first touch costs about 1 s
    per GB here. The bounds (``v_bound`` edge crossings, ``t_bound`` = two
    triangles per candidate pair) are upper bounds: the untouched tails of the
    buffers are never paged in, and the stack holds views of the used heads.
    """

    def __init__(self, v_bound, t_bound, nk):
        self.vertices = np.empty((v_bound, 3))
        self.scalars = np.empty(v_bound)
        self.edge_ids = np.empty(v_bound, np.int64)
        self.weights = np.empty(v_bound)
        self.triangles = np.empty((t_bound, 3), np.int64)
        self.vo = np.zeros(nk + 1, np.int64)
        self.to = np.zeros(nk + 1, np.int64)
        self.v0 = self.t0 = self.i = 0

    def append(self, p):
        n, t, kk = len(p["vx"]), len(p["tri"]), len(p["voff"]) - 1
        v0, t0, i = self.v0, self.t0, self.i
        if v0 + n > len(self.scalars) or t0 + t > len(self.triangles):
            raise RuntimeError("slicing: a chunk exceeded the stack's upper bounds")
        self.vertices[v0:v0 + n, 0] = p["vx"]
        self.vertices[v0:v0 + n, 1] = p["vy"]
        self.vertices[v0:v0 + n, 2] = p["depth"]
        self.scalars[v0:v0 + n] = p["s"]
        self.edge_ids[v0:v0 + n] = p["edge"]
        self.weights[v0:v0 + n] = p["w"]
        np.add(p["tri"], v0, out=self.triangles[t0:t0 + t])
        self.vo[i + 1:i + kk + 1] = v0 + p["voff"][1:]
        self.to[i + 1:i + kk + 1] = t0 + p["toff"][1:]
        self.v0, self.t0, self.i = v0 + n, t0 + t, i + kk

    def stack(self, regions, k0, k1, stats, field):
        nv, nt = self.v0, self.t0
        return SliceStack(
            vertices=self.vertices[:nv], scalars=self.scalars[:nv],
            edge_ids=self.edge_ids[:nv], weights=self.weights[:nv],
            triangles=self.triangles[:nt], vertex_offsets=self.vo, triangle_offsets=self.to,
            plane_depths=regions.planes[k0:k1].copy(),
            plane_spacing=regions.spacing[k0:k1].copy(),
            plane_ids=np.arange(k0, k1, dtype=np.int64), stats=stats, field=field)


def _assemble_fast(parts, regions, k0, k1, stats, field):
    """One :class:`SliceStack` from the kernel's per-chunk parts."""
    if isinstance(parts, _StackSink):
        return parts.stack(regions, k0, k1, stats, field)
    nk = k1 - k0
    nv = sum(len(p["vx"]) for p in parts)
    vertices = np.empty((nv, 3))
    vo = np.zeros(nk + 1, np.int64)
    to = np.zeros(nk + 1, np.int64)
    if len(parts) == 1:
        p = parts[0]
        scalars, edge_ids, weights, triangles = p["s"], p["edge"], p["w"], p["tri"]
    else:
        cat = lambda key, empty: np.concatenate([p[key] for p in parts]) if parts else empty
        scalars, edge_ids, weights = (cat("s", np.zeros(0)), cat("edge", np.zeros(0, np.int64)),
                                      cat("w", np.zeros(0)))
        triangles = np.empty((sum(len(p["tri"]) for p in parts), 3), np.int64)
    v0 = t0 = i = 0
    for p in parts:  # chunks are consecutive plane ranges
        n, t, kk = len(p["vx"]), len(p["tri"]), len(p["voff"]) - 1
        vertices[v0:v0 + n, 0] = p["vx"]
        vertices[v0:v0 + n, 1] = p["vy"]
        vertices[v0:v0 + n, 2] = p["depth"]
        if len(parts) > 1:
            np.add(p["tri"], v0, out=triangles[t0:t0 + t])
        vo[i + 1:i + kk + 1] = v0 + p["voff"][1:]
        to[i + 1:i + kk + 1] = t0 + p["toff"][1:]
        v0, t0, i = v0 + n, t0 + t, i + kk
    return SliceStack(
        vertices=vertices, scalars=scalars, edge_ids=edge_ids, weights=weights,
        triangles=triangles, vertex_offsets=vo, triangle_offsets=to,
        plane_depths=regions.planes[k0:k1].copy(), plane_spacing=regions.spacing[k0:k1].copy(),
        plane_ids=np.arange(k0, k1, dtype=np.int64), stats=stats, field=field)


# ------------------------------------------------------ brute force (oracle)
def _slice_brute(vs, scalar, tets, tet_edges, edges, regions, k0, k1, max_pairs, field):
    """Every tet against every plane (``vs`` depths already snapped): the
    straightforward pair-by-pair kernel the z-region kernel is tested against."""
    planes = regions.planes
    nk = regions.num_regions
    z = vs[:, 2]
    tz = z[tets]
    index = ZRegionIndex.build(tz, regions)
    m = len(tets)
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
        pk = np.repeat(np.arange(c0, c1, dtype=np.int64), m)
        pt = np.tile(np.arange(m, dtype=np.int64), c1 - c0)
        examined += pt.size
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
