"""The z-region kernel as one jitted JAX pipeline (``slice_mesh(..., backend="jax")``),
bit for bit the NumPy kernel's stacks.

The run formulation of :mod:`slicer.slicing.runs` on the device: plane ranks,
the tets' and edges' runs, a cheap count (output sizes, the most candidates a
block of planes has), then one loop over blocks of planes that selects each
block's candidates (``nonzero`` with a static size), numbers its slice
vertices and triangles by prefix sums over a dense ``(planes, candidates)``
table and scatters the values into static-size outputs; padding is masked
(dropped scatters). Only the count comes back to the host before the
results. Array sizes are rounded up to a few steps per power of two, so a new
view seldom recompiles; float64 under ``jax.enable_x64`` around the calls only;
products are rounded before the add (an opaque bit-level identity), as NumPy
rounds, instead of XLA's fused multiply-add. Planes through mesh vertices
(welded crossings) run the NumPy general path, the others this kernel.
Measurements: ``docs/performance.md``.
"""

from __future__ import annotations

import weakref
from types import SimpleNamespace

import numpy as np

from ..errors import SlicingError
from ..memory import check_stack_memory
from ..model.stack import SliceStack, SliceStats
from . import zregion as _np
from .runs import MAX_BLOCK, corner_table, sort4

#: Smallest padded size (mesh arrays, outputs): avoids a compile per tiny mesh.
MIN_CAPACITY = 1024

_DEVICE = {}      # ids of the mesh's arrays -> (weakrefs, padded device arrays)
_KERNELS = {}


#: Fewest planes per block of the device loop (a GPU favours few, large steps).
MIN_BLOCK = 8


def capacity(n) -> int:
    """The padded size for ``n`` rows: the next power of two, at least MIN_CAPACITY
    (each size compiles once)."""
    n = max(int(n), MIN_CAPACITY)
    return 1 << (n - 1).bit_length()


def _pow2(n, least=64):
    """The next power of two, at least ``least`` (candidates of a block)."""
    return 1 << (max(int(n), least) - 1).bit_length()


def _jax():
    import jax
    return jax


def _jnp():
    """``jax.numpy`` and ``jax.lax`` (imported on first use: importing JAX is slow)."""
    import jax.numpy as jnp
    from jax import lax
    return jnp, lax


def _kernels():
    """The jitted kernels (built on first use: importing JAX is slow)."""
    if _KERNELS:
        return _KERNELS
    jax = _jax()
    _KERNELS.update(
        count=jax.jit(_count, static_argnames=("uniform",)),
        caps=jax.jit(_caps, static_argnames=("block", "n_blocks")),
        fill=jax.jit(_fill, static_argnames=("block", "cap_e", "cap_t", "cap_v", "cap_tri",
                                             "by_area")))
    return _KERNELS


def _rounded(p, zero):
    """An opaque identity: keeps XLA from fusing ``p`` into the next add (FMA)."""
    jnp, lax = _jnp()
    return lax.bitcast_convert_type(lax.bitcast_convert_type(p, jnp.uint64) ^ zero,
                                    jnp.float64)


def _runs(z, planes, tets_t, ea, eb, k0, k1):
    """Vertex ranks; the tets' sorted ranks and run codes; the edges' runs;
    run bounds clipped to ``k0 .. k1``."""
    jnp, _ = _jnp()
    rank = jnp.searchsorted(planes, z, side="right").astype(jnp.int32)
    r = rank[tets_t]                                       # (4, m)
    s = sort4(r[0], r[1], r[2], r[3], jnp.minimum, jnp.maximum)
    key = jnp.zeros(r.shape[1], jnp.int32)
    for j, shift in ((0, 0), (1, 4), (2, 8)):
        code = sum((r[i] > s[j]).astype(jnp.int32) << i for i in range(4))
        key = key | (code << shift)
    ra, rb = rank[ea], rank[eb]
    ef, ee = jnp.minimum(ra, rb), jnp.maximum(ra, rb)
    clip = lambda a: jnp.clip(a, k0, k1)  # noqa: E731
    return rank, tuple(clip(a) for a in s), key, clip(ef), clip(ee)


def _count(z, planes, tets_t, ea, eb, bounds, nk, m, k0, k1, uniform):
    """The cheap count: output sizes, statistics, vertices on planes (jitted)."""
    jnp, _ = _jnp()
    rank, s, key, ef, ee = _runs(z, planes, tets_t, ea, eb, k0, k1)
    real = jnp.arange(tets_t.shape[1]) < m
    if uniform:  # as ZRegions.region_of; bounds[:2] = (z_min, ds); ds as a full
        # array: XLA rewrites x / broadcast(d) as x * (1 / d), another rounding
        ds = bounds[jnp.arange(z.shape[0]) % 1 + 1]
        region = jnp.floor((z - bounds[0]) / ds)
        region = jnp.clip(region, 0, nk - 1).astype(jnp.int32)
    else:
        region = jnp.searchsorted(bounds, z, side="right").astype(jnp.int32) - 1
        region = jnp.clip(region, 0, nk - 1)
    n_t = jnp.where(real, s[3] - s[0], 0).astype(jnp.int64)
    rr = region[tets_t]
    r0, r1 = rr.min(axis=0), rr.max(axis=0)
    span = jnp.where(real, r1 - r0 + 1, 0).astype(jnp.int64)
    examined = jnp.where(real, jnp.maximum(jnp.minimum(r1, k1 - 1) - jnp.maximum(r0, k0)
                                           + 1, 0), 0).astype(jnp.int64)
    on_plane = (rank > 0) & (z == planes[jnp.maximum(rank - 1, 0)])
    welds = on_plane & (rank - 1 >= k0) & (rank - 1 < k1)
    return dict(
        n_v=(ee - ef).astype(jnp.int64).sum(),
        n_t=n_t.sum() + jnp.where(real, s[2] - s[1], 0).astype(jnp.int64).sum(),
        pairs=n_t.sum(), cut_tets=(n_t > 0).sum(), missed=(real & (n_t == 0)).sum(),
        span=span.sum(), examined=examined.sum(), welds=welds.sum())


def _caps(z, planes, tets_t, ea, eb, k0, k1, block, n_blocks):
    """The most candidate edges and tets a block of ``block`` planes has (jitted)."""
    jnp, _ = _jnp()
    _, s, _, ef, ee = _runs(z, planes, tets_t, ea, eb, k0, k1)

    def most(a, c):
        ok = c > a
        first = jnp.where(ok, (a - k0) // block, n_blocks)
        last = jnp.where(ok, (c - 1 - k0) // block + 1, n_blocks)
        d = jnp.zeros(n_blocks + 1, jnp.int32).at[first].add(1).at[last].add(-1)
        return jnp.cumsum(d).max()
    return most(ef, ee), most(s[0], s[3])


def _fill(x, y, z, sc, planes, tets_t, te, ea, eb, loc, k0, k1, n_blocks, zero,
          block, cap_e, cap_t, cap_v, cap_tri, by_area):
    """Every plane ``k0 .. k1 - 1``: padded outputs and plane offsets (jitted).

    One loop step a block of ``block`` planes: its crossings
    (:func:`_block_vertices`), then its triangles (:func:`_block_triangles`)."""
    jnp, lax = _jnp()
    _, s, key, ef, ee = _runs(z, planes, tets_t, ea, eb, k0, k1)
    cols_e = jnp.arange(cap_e)
    g = SimpleNamespace(  # what every block step reads
        x=x, y=y, z=z, sc=sc, planes=planes, te=te, ea=ea, eb=eb, loc=loc, k0=k0, zero=zero,
        block=block, cap_e=cap_e, cap_t=cap_t, cap_v=cap_v, cap_tri=cap_tri, s=s, key=key,
        ef=ef, ee=ee, n_e=ea.shape[0], m=tets_t.shape[1], cols_e=cols_e,
        tile=jnp.tile(cols_e, block).reshape(block, cap_e))
    n_off = planes.shape[0] + block + 1
    init = (jnp.zeros((cap_v, 3)), jnp.zeros(cap_v), jnp.zeros(cap_v, jnp.int64),
            jnp.zeros(cap_v), jnp.zeros((cap_tri, 3), jnp.int64),
            jnp.zeros(n_off, jnp.int64), jnp.zeros(n_off, jnp.int64),
            jnp.int64(0), jnp.int64(0))

    def body(b, carry):
        verts, scal, eids, wts, tris, voff, toff, v0, t0 = carry
        b0 = k0 + b * block
        kk = b0 + jnp.arange(block, dtype=jnp.int32)
        live_k = (kk < k1)[:, None]
        (verts, scal, eids, wts), voff, vo, vt, col = _block_vertices(
            g, b0, kk, live_k, (verts, scal, eids, wts), voff, v0)
        tris, toff, to = _block_triangles(g, b0, kk, live_k, tris, toff, t0, vt, col)
        return verts, scal, eids, wts, tris, voff, toff, vo[-1], to[-1]

    verts, scal, eids, wts, tris, voff, toff, nv, nt = lax.fori_loop(0, n_blocks, body, init)
    if by_area:
        tris = _orient_by_area(verts, tris, zero)
    return verts, scal, eids, wts, tris, voff, toff, nv, nt


def _block_vertices(g, b0, kk, live_k, outs, voff, v0):
    """One block's candidate edges (ascending) and their crossings with planes
    ``kk``, scattered into the vertex outputs ``outs`` from ``v0``; the plane
    offsets, the vertex id of every (plane, candidate) and the candidate column
    of every edge."""
    jnp, lax = _jnp()
    verts, scal, eids, wts = outs
    ef, ee, n_e, z, planes = g.ef, g.ee, g.n_e, g.z, g.planes
    ce = jnp.nonzero((ef < b0 + g.block) & (ee > b0) & (ee > ef), size=g.cap_e,
                     fill_value=n_e)[0]
    cc = jnp.minimum(ce, n_e - 1)
    me = (ef[cc] <= kk[:, None]) & (kk[:, None] < ee[cc]) & (ce < n_e) & live_k
    flat = me.reshape(-1)
    vid = v0 + jnp.cumsum(flat, dtype=jnp.int64) - 1
    at = jnp.where(flat, vid, g.cap_v)                # padding: dropped
    a, bb = g.ea[cc], g.eb[cc]
    za = z[a]
    pz = planes[jnp.minimum(kk, planes.shape[0] - 1)][:, None]
    # the divisor gathered to full shape (not broadcast: see _count)
    w = (pz - za) / (z[bb] - za)[g.tile]
    vals = [u[a] + _rounded(w * (u[bb] - u[a]), g.zero) for u in (g.x, g.y, g.sc)]
    xyz = jnp.stack([vals[0], vals[1], jnp.broadcast_to(pz, w.shape)], axis=-1)
    verts = verts.at[at].set(xyz.reshape(-1, 3), mode="drop")
    scal = scal.at[at].set(vals[2].reshape(-1), mode="drop")
    wts = wts.at[at].set(w.reshape(-1), mode="drop")
    eids = eids.at[at].set(jnp.broadcast_to(ce, w.shape).reshape(-1), mode="drop")
    vo = v0 + jnp.cumsum(me.sum(axis=1, dtype=jnp.int64))
    voff = lax.dynamic_update_slice(voff, vo, (b0 - g.k0 + 1,))
    vt = vid.reshape(g.block, g.cap_e)
    col = jnp.zeros(n_e, jnp.int32).at[ce].set(g.cols_e.astype(jnp.int32), mode="drop")
    return (verts, scal, eids, wts), voff, vo, vt, col


def _block_triangles(g, b0, kk, live_k, tris, toff, t0, vt, col):
    """One block's candidate tets (ascending) and their triangles (corners: the
    vertex ids ``vt`` of :func:`_block_vertices`), scattered from ``t0``."""
    jnp, lax = _jnp()
    s0, s1, s2, s3 = g.s
    m, block, cap_t = g.m, g.block, g.cap_t
    ct = jnp.nonzero((s0 < b0 + block) & (s3 > b0) & (s3 > s0), size=cap_t, fill_value=m)[0]
    tc = jnp.minimum(ct, m - 1)
    ok = (ct < m)[None, :] & live_k
    g1 = s1[tc] <= kk[:, None]
    g2 = s2[tc] <= kk[:, None]
    live = jnp.stack([(s0[tc] <= kk[:, None]) & (kk[:, None] < s3[tc]) & ok,
                      g1 & ~g2 & ok], axis=-1)           # (block, cap_t, 2)
    q = jnp.stack([g1.astype(jnp.int32) + 2 * g2.astype(jnp.int32),
                   jnp.full(g1.shape, 2, jnp.int32)], axis=-1)
    tflat = live.reshape(-1)
    tid = jnp.where(tflat, t0 + jnp.cumsum(tflat, dtype=jnp.int64) - 1, g.cap_tri)
    corners = col[g.te[(6 * tc)[:, None, None] + g.loc[g.key[tc]]]]   # (cap_t, 4, 3)
    rows = corners[jnp.arange(cap_t)[None, :, None], q]          # (block, cap_t, 2, 3)
    ids = vt[jnp.arange(block)[:, None, None, None], rows]
    tris = tris.at[tid].set(ids.reshape(-1, 3), mode="drop")
    to = t0 + jnp.cumsum(live.reshape(block, -1).sum(axis=1, dtype=jnp.int64))
    toff = lax.dynamic_update_slice(toff, to, (b0 - g.k0 + 1,))
    return tris, toff, to


def _orient_by_area(verts, tris, zero):
    """Triangles counter-clockwise by the sign of their area (as
    :func:`slicer.slicing.zregion.orient_by_area`), products rounded."""
    jnp, _ = _jnp()
    vx, vy = verts[:, 0], verts[:, 1]
    d1x, d1y = vx[tris[:, 1]] - vx[tris[:, 0]], vy[tris[:, 1]] - vy[tris[:, 0]]
    d2x, d2y = vx[tris[:, 2]] - vx[tris[:, 0]], vy[tris[:, 2]] - vy[tris[:, 0]]
    cw = _rounded(d1x * d2y, zero) - _rounded(d1y * d2x, zero) < 0
    return jnp.where(cw[:, None], tris[:, jnp.array([0, 2, 1])], tris)


def _padded(a, size, fill=0):
    a = np.asarray(a)
    out = np.full(size, fill, a.dtype)
    out[:len(a)] = a
    return out


def _mesh_on_device(pm):
    """Padded device copies of the mesh's connectivity (int32), once per mesh.

    Keyed by the arrays that own the memory (the mesh's cached ones), held by
    weak reference. Padded tets and edges sit on vertex 0: never cut."""
    arrays = (pm.tets, pm.tet_edges, pm.ea, pm.eb)
    owners = tuple(a.base if isinstance(a.base, np.ndarray) else a for a in arrays)
    key = tuple(id(o) for o in owners)
    hit = _DEVICE.get(key)
    if hit is not None and all(r() is o for r, o in zip(hit[0], owners)):
        return hit[1]
    jax = _jax()
    m, n_e = len(pm.tets), len(pm.ea)
    mp, ep = capacity(m), capacity(n_e)
    index = np.int32 if max(6 * mp, ep, len(pm.x)) < 2**31 else np.int64
    tets_t = np.zeros((4, mp), index)
    tets_t[:, :m] = pm.tets_t if pm.tets_t is not None else np.asarray(pm.tets).T
    dev = dict(tets_t=jax.device_put(tets_t),
               te=jax.device_put(_padded(np.asarray(pm.tet_edges, index).reshape(-1), 6 * mp)),
               ea=jax.device_put(_padded(np.asarray(pm.ea, index), ep)),
               eb=jax.device_put(_padded(np.asarray(pm.eb, index), ep)), m=m, n_e=n_e)
    for k in [k for k, (refs, _) in _DEVICE.items() if any(r() is None for r in refs)]:
        del _DEVICE[k]
    try:
        _DEVICE[key] = (tuple(weakref.ref(o) for o in owners), dev)
    except TypeError:  # not weak-referenceable: do not cache
        pass
    return dev


def _run(pm, regions, k0, k1, block=None):
    """The device pipeline over planes ``k0 .. k1 - 1``: host arrays of the stack
    (vertices, scalars, edge ids, weights, triangles, vertex and triangle
    offsets) and the count (a dict of ints). ``None`` arrays when the planes
    hold welded vertices (then only the count)."""
    jax = _jax()
    k = _kernels()
    dev = _mesh_on_device(pm)
    n = len(pm.x)
    np_ = capacity(n)
    kp = capacity(regions.num_regions)
    planes = _padded(regions.planes, kp, np.inf)
    nk = regions.num_regions
    if regions.uniform:  # what ZRegions.region_of needs, for the statistics
        bounds = _padded([regions.z_min, (regions.z_max - regions.z_min) / nk], kp + 1, np.inf)
    else:
        bounds = _padded(regions.bounds, kp + 1, np.inf)
    with jax.enable_x64(True):
        z = jax.device_put(_padded(pm.z, np_, pm.z[0] if n else 0.0))
        args = (z, planes, dev["tets_t"], dev["ea"], dev["eb"])
        c = {key: int(v) for key, v in jax.device_get(
            k["count"](*args, bounds, nk, dev["m"], k0, k1, uniform=regions.uniform)).items()}
        if c["welds"] or k1 <= k0:
            return None, c
        check_stack_memory(c["pairs"])
        if block is None:
            # a power of two near sqrt(2 L), L the mean run (few, large loop steps)
            block = np.sqrt(2.0 * c["pairs"] / max(c["cut_tets"], 1))
        block = 1 << (int(np.clip(block, MIN_BLOCK, MAX_BLOCK)).bit_length() - 1)
        n_blocks = -(-(k1 - k0) // block)
        cap_e, cap_t = (int(v) for v in jax.device_get(
            k["caps"](*args, k0, k1, block=block, n_blocks=kp // block + 1)))
        loc = corner_table(pm.tet_sign).reshape(4096, 4, 3)
        cap_e = min(_pow2(cap_e), dev["ea"].shape[0])        # candidates, padded
        cap_t = min(_pow2(cap_t), dev["tets_t"].shape[1])
        out = k["fill"](
            jax.device_put(_padded(pm.x, np_)), jax.device_put(_padded(pm.y, np_)), z,
            jax.device_put(_padded(pm.scalar, np_)), planes, dev["tets_t"], dev["te"],
            dev["ea"], dev["eb"], loc, k0, k1, n_blocks, np.uint64(0), block=block,
            cap_e=cap_e, cap_t=cap_t,
            cap_v=capacity(c["n_v"]), cap_tri=capacity(c["n_t"]),
            by_area=pm.tet_sign is None)
        verts, scal, eids, wts, tris, voff, toff, nv, nt = (np.asarray(a) for a in out)
    nv, nt, nk = int(nv), int(nt), k1 - k0
    return (verts[:nv], scal[:nv], eids[:nv], wts[:nv], tris[:nt], voff[:nk + 1],
            toff[:nk + 1]), c


def _fill_chunk(pm, planes, runs, e_first, e_end, c0, c1, out, v0, t0, voff, toff,
                block=None, cut=None, regions=None):
    """:func:`slicer.slicing.runs.fill_planes` on the device (planes without welds
    of a view that has some elsewhere)."""
    arrays, _ = _run(pm, regions, c0, c1, block)
    verts, scal, eids, wts, tris, vo, to = arrays
    n, t = len(scal), len(tris)
    vertices, scalars, edge_ids, weights, triangles = out
    vertices[v0:v0 + n] = verts
    scalars[v0:v0 + n] = scal
    edge_ids[v0:v0 + n] = eids
    weights[v0:v0 + n] = wts
    np.add(tris, v0, out=triangles[t0:t0 + t])
    kk = c1 - c0
    voff[1:kk + 1] = v0 + vo[1:]
    toff[1:kk + 1] = t0 + to[1:]
    return v0 + n, t0 + t


def slice_zregion_jax(pm, regions, plane_range, max_pairs=_np.DEFAULT_MAX_PAIRS, field=None,
                      block=None):
    """The z-region kernel with ``backend="jax"`` (see the module docstring).

    ``max_pairs`` bounds the NumPy path's chunks (views with welded planes);
    the device path bounds its temporaries by blocks of planes."""
    try:
        _kernels()
    except ImportError as exc:  # pragma: no cover - jax is a dependency
        raise SlicingError(f"backend='jax' needs JAX ({exc}); pip install jax") from None
    k0, k1 = plane_range
    arrays, c = _run(pm, regions, k0, k1, block)
    if arrays is None:  # welded planes (or none at all): the NumPy driver, device chunks
        def fill(*args, **kw):
            return _fill_chunk(*args, regions=regions, **kw)
        return _np.slice_zregion(pm, regions, plane_range, max_pairs, field, block=block,
                                 fill=fill if k1 > k0 else None)
    verts, scal, eids, wts, tris, voff, toff = arrays
    m = pm.n_tets
    stats = SliceStats(
        n_tets=m, n_planes=k1 - k0,
        examined_pairs=c["span"] if (k0, k1) == (0, regions.num_regions) else c["examined"],
        cut_pairs=c["pairs"], avg_slices_per_tet=c["span"] / m if m else 0.0,
        cut_planes_per_tet=c["pairs"] / m if m else 0.0, missed_tets=c["missed"])
    planes = regions.planes
    return SliceStack(vertices=verts, scalars=scal, edge_ids=eids, weights=wts, triangles=tris,
                      vertex_offsets=voff, triangle_offsets=toff,
                      plane_depths=planes[k0:k1].copy(),
                      plane_spacing=regions.spacing[k0:k1].copy(),
                      plane_ids=np.arange(k0, k1, dtype=np.int64), stats=stats, field=field)
