"""The z-region kernel with its per-triangle and per-vertex work jitted in JAX
(``slice_mesh(..., backend="jax")``), bit for bit the NumPy kernel's stacks.

NumPy keeps the enumeration of pairs and crossings and their plane-major
orderings (NumPy's stable sort of small keys is a radix sort, XLA's CPU sort
a comparison sort); JAX does the gather chains and the vertex arithmetic.
Shapes are padded to powers of two (a new view recompiles only when a count
crosses one); float64 under ``jax.enable_x64`` around the calls only; products
are rounded before the add (an opaque bit-level identity), as NumPy rounds,
instead of XLA's fused multiply-add. Chunks with welded crossings run the
NumPy code. Measurements: ``docs/performance.md``.
"""

from __future__ import annotations

import weakref

import numpy as np

from ..errors import SlicingError
from ..stack import PlaneSlices
from . import zregion as _np
from ._cases import oriented_case_table

#: Smallest padded size (triangles, vertices): avoids a compile per tiny stack.
MIN_CAPACITY = 1024

_DEVICE = {}      # id(te) -> (weakref to te, device arrays of the mesh)
_KERNELS = {}


def capacity(n) -> int:
    """The padded size for ``n`` rows: the next power of two, at least MIN_CAPACITY."""
    n = max(int(n), MIN_CAPACITY)
    return 1 << (n - 1).bit_length()


def _jax():
    import jax
    return jax


def _kernels():
    """The two jitted kernels (built on first use: importing JAX is slow)."""
    if _KERNELS:
        return _KERNELS
    jax = _jax()
    import jax.numpy as jnp
    from jax import lax

    def rounded(p, zero):
        # an opaque identity: keeps XLA from fusing p into the next add (FMA)
        return lax.bitcast_convert_type(lax.bitcast_convert_type(p, jnp.uint64) ^ zero,
                                        jnp.float64)

    @jax.jit
    def corners(te, base, inv, pt, pk, tri_pair, tcode, table, n_tri):
        """(T, 3) int64 slice-vertex ids of every triangle corner."""
        t = pt[tri_pair]
        k = pk[tri_pair]
        loc = table[tcode]                                   # (T, 3) local edges
        e = te[(t * 6)[:, None] + loc]                       # (T, 3) mesh edges
        vid = inv[base[e] + k[:, None]]
        valid = jnp.arange(tri_pair.shape[0]) < n_tri
        return jnp.where(valid[:, None], vid, 0)

    @jax.jit
    def values(x, y, z, s, ea, eb, planes, ve, vk, n_v, zero):
        """Position, depth, scalar and weight of every crossing (padded rows 0)."""
        a, b = ea[ve], eb[ve]
        za = z[a]
        pz = planes[vk]
        w = (pz - za) / (z[b] - za)
        xa, ya, sa = x[a], y[a], s[a]
        valid = jnp.arange(ve.shape[0]) < n_v
        out = [xa + rounded(w * (x[b] - xa), zero), ya + rounded(w * (y[b] - ya), zero), pz,
               sa + rounded(w * (s[b] - sa), zero), w]
        return [jnp.where(valid, v, 0.0) for v in out]

    _KERNELS.update(corners=corners, values=values)
    return _KERNELS


def _mesh_on_device(te, ea, eb):
    """Device copies of the mesh's connectivity (int32), once per mesh.

    Keyed by the arrays that own the memory (``te`` is usually a flat view of
    the mesh's cached ``tet_edges``), held by weak reference.
    """
    owners = tuple(a.base if isinstance(a.base, np.ndarray) else a for a in (te, ea, eb))
    key = tuple(id(o) for o in owners)
    hit = _DEVICE.get(key)
    if hit is not None and all(r() is o for r, o in zip(hit[0], owners)):
        return hit[1]
    jax = _jax()
    arrays = tuple(jax.device_put(np.asarray(a, np.int32)) for a in (te, ea, eb))
    for k in [k for k, (refs, _) in _DEVICE.items() if any(r() is None for r in refs)]:
        del _DEVICE[k]
    try:
        _DEVICE[key] = (tuple(weakref.ref(o) for o in owners), arrays)
    except TypeError:  # not weak-referenceable: do not cache
        pass
    return arrays


def _padded(a, cap, dtype):
    out = np.zeros(cap, dtype)
    out[:len(a)] = a
    return out


def _planes_jax(pm, planes, cuts, lo, n_t, c0, c1):
    """:func:`slicer.slicing.zregion.slice_planes` with the gathers and arithmetic in JAX."""
    jax = _jax()
    k = _kernels()
    nkc = c1 - c0
    pt, pk, code, poff = _np.pairs(lo, n_t, cuts.above, c0, nkc)
    tri_pair, tcode = _np.triangle_codes(code)
    toff = np.searchsorted(tri_pair, poff)
    pe, pkv, e_lo, n_e = _np.crossings(cuts.e_first, cuts.e_end, c0, c1)
    vorder = _np.plane_sort(pkv - c0, nkc)
    nv, nt = len(vorder), len(tri_pair)
    ve, vk = np.take(pe, vorder), np.take(pkv, vorder)
    voff = np.searchsorted(vk, np.arange(c0, c1 + 1))
    # edge-major slot of crossing (e, k) is base[e] + k; inv maps it to its vertex
    sel = np.flatnonzero(n_e)
    cnt = np.take(n_e, sel).astype(np.int64)
    base = np.zeros(len(pm.ea), np.int64)
    base[sel] = np.cumsum(cnt) - cnt - np.take(e_lo, sel)
    inv = np.empty(max(nv, 1), np.int64)
    inv[vorder] = np.arange(nv)
    te_d, ea_d, eb_d = _mesh_on_device(pm.tet_edges, pm.ea, pm.eb)
    table = oriented_case_table(pm.tet_sign if pm.tet_sign is not None else 1)
    ct, cv = capacity(nt), capacity(nv)
    with jax.enable_x64(True):
        tri = k["corners"](te_d, base, inv, _padded(pt, capacity(len(pt)), np.int64),
                           _padded(pk, capacity(len(pt)), np.int64),
                           _padded(tri_pair, ct, np.int64), _padded(tcode, ct, np.uint8),
                           table, np.int64(nt))
        vals = k["values"](pm.x, pm.y, pm.z, pm.scalar, ea_d, eb_d, planes,
                           _padded(ve, cv, np.int64), _padded(vk, cv, np.int64), np.int64(nv),
                           np.uint64(0))
        # to NumPy first (a view), then slice: slicing a JAX array would compile
        tri = np.asarray(tri)[:nt].copy()
        vx, vy, pz, s, w = (np.asarray(v)[:nv].copy() for v in vals)
    if pm.tet_sign is None:
        _np.orient_by_area(tri, vx, vy)
    return PlaneSlices(x=vx, y=vy, depth=pz, scalars=s, edge_ids=ve, weights=w, triangles=tri,
                       vertex_offsets=voff, triangle_offsets=toff)


def slice_zregion_jax(pm, regions, plane_range, max_pairs=_np.DEFAULT_MAX_PAIRS, field=None):
    """The z-region kernel with ``backend="jax"`` (see the module docstring)."""
    try:
        _kernels()
    except ImportError as exc:  # pragma: no cover - jax is a dependency
        raise SlicingError(f"backend='jax' needs JAX ({exc}); pip install jax") from None
    return _np.slice_zregion(pm, regions, plane_range, max_pairs, field, planes_fn=_planes_jax)
