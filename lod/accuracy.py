"""How far a decimated stack is from the full-resolution one.

Every original slice vertex is located in the decimated triangles of its
plane (:func:`lod.locate.locate`) and the decimated scalar is interpolated
there; the difference from the vertex's own scalar is the error. Since the
scalar is linear on each triangle of both meshes, the error of the
piecewise-linear difference on an original triangle is largest at a vertex of
the overlay of the two triangulations; original vertices are most of those
(the rest are crossings of decimated and original edges), so this is the
error a renderer interpolating per fragment sees, up to those crossings.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from slicer.errors import LodError
from slicer.types import ArrayLike, OpacityModel
from .locate import locate
from .topology import signed_areas

if TYPE_CHECKING:
    from slicer.model.stack import SliceStack
    from slicer.colour.transfer import TransferFunction


def _vertex_planes(stack):
    return np.repeat(np.arange(stack.n_planes), np.diff(stack.vertex_offsets))


def interpolate_at(stack, points, point_planes, hint=None):
    """Scalar of ``stack`` at ``points`` (view x, y) of the given planes.

    Parameters
    ----------
    stack : SliceStack
    points : (n, 2) float
    point_planes : (n,) int
    hint : (n,) int, optional
        A vertex of ``stack`` near each point (-1: none): the point is looked
        for among that vertex's triangles first (a decimated stack's
        ``meta["lod_cluster"]``: the vertex standing for each original one),
        and only where none holds it in the grid of :func:`lod.locate.locate`.

    Returns
    -------
    values : (n,) float64
        NaN where a point is outside every triangle of its plane.
    """
    n = len(points)
    tri = np.full(n, -1, np.int64)
    bary = np.full((n, 3), np.nan)
    todo = np.arange(n)
    if hint is not None and stack.n_triangles and n:
        tri_h, bary_h = _locate_in_fans(stack, points, np.asarray(hint, np.int64))
        found = tri_h >= 0
        tri[found], bary[found] = tri_h[found], bary_h[found]
        todo = np.flatnonzero(~found)
    if len(todo):
        t2, b2 = locate(points[todo], np.asarray(point_planes)[todo], stack.vertices[:, :2],
                        stack.triangles, stack.triangle_planes())
        tri[todo], bary[todo] = t2, b2
    s = stack.scalars[stack.triangles[np.maximum(tri, 0)]]
    val = np.einsum("ij,ij->i", np.nan_to_num(bary), s)
    val[tri < 0] = np.nan
    return val


def _locate_in_fans(stack, points, hint):
    """Like :func:`lod.locate.locate`, among the triangles of each point's hint vertex."""
    from slicer.constants import LOD_LOCATE_TOL

    from .collapse import incidence
    from .locate import barycentric
    n = len(points)
    tri = np.full(n, -1, np.int64)
    bary = np.full((n, 3), np.nan)
    idx = np.flatnonzero(hint >= 0)
    if len(idx) == 0:
        return tri, bary
    csr = incidence(stack.triangles, stack.n_vertices).tocsr()
    lo = csr.indptr[hint[idx]].astype(np.int64)
    cnt = csr.indptr[hint[idx] + 1].astype(np.int64) - lo
    pid = np.repeat(idx, cnt)
    cand = csr.indices[np.repeat(lo - (np.cumsum(cnt) - cnt), cnt) + np.arange(int(cnt.sum()))]
    V, T = stack.vertices[:, :2], stack.triangles
    t3 = T[cand]
    lam = barycentric(points[pid], V[t3[:, 0]], V[t3[:, 1]], V[t3[:, 2]])
    with np.errstate(invalid="ignore"):
        score = np.nanmin(lam, axis=1) if len(lam) else np.zeros(0)
    score = np.where(np.isnan(score), -np.inf, score)
    ok = score >= -LOD_LOCATE_TOL
    pid, cand, lam, score = pid[ok], cand[ok], lam[ok], score[ok]
    o = np.lexsort((-score, pid))
    first = o[np.r_[True, pid[o][1:] != pid[o][:-1]]] if len(o) else o
    tri[pid[first]] = cand[first]
    bary[pid[first]] = lam[first]
    return tri, bary


def scalar_error(full: SliceStack, coarse: SliceStack, *,
                 scalars: ArrayLike | None = None) -> dict[str, Any]:
    """Scalar and area error of ``coarse`` against ``full`` (same planes).

    Parameters
    ----------
    full, coarse : SliceStack
        ``coarse`` is a decimation of ``full`` (same plane depths).
    scalars : (v,) float, optional
        Reference scalars at ``full``'s vertices (default ``full.scalars``).

    Returns
    -------
    dict
        ``max_error``, ``rms_error`` (scalar units, over all original
        vertices), ``max_error_rel`` and ``rms_error_rel`` (divided by the
        scalar range), ``plane_max_error`` (k,), ``plane_rms_error`` (k,),
        ``area_change`` (relative change of the total cross-section area),
        ``plane_area_change`` (k,) relative, ``unlocated`` (original
        vertices outside the decimated slice: 0 unless the outline moved),
        ``values`` (v,) the decimated scalar at the original vertices (NaN
        where unlocated).
    """
    if full.n_planes != coarse.n_planes or not np.array_equal(full.plane_depths,
                                                              coarse.plane_depths):
        raise LodError("scalar_error needs two stacks with the same planes")
    k = full.n_planes
    vp = _vertex_planes(full)
    ref = full.scalars if scalars is None else np.asarray(scalars, np.float64)
    val = interpolate_at(coarse, full.vertices[:, :2], vp,
                         hint=coarse.meta.get("lod_cluster") if
                         len(coarse.meta.get("lod_cluster", ())) == full.n_vertices else None)
    err = np.abs(val - ref)
    located = ~np.isnan(err)
    e = np.where(located, err, 0.0)
    sq = np.bincount(vp, weights=e * e, minlength=k)
    cnt = np.bincount(vp, minlength=k)
    pmax = np.zeros(k)
    if len(e):
        np.maximum.at(pmax, vp, e)
    rng = float(np.ptp(ref)) if len(ref) else 0.0
    rng = rng if rng > 0 else 1.0
    a_full = full.plane_areas()
    a_coarse = coarse.plane_areas()
    with np.errstate(divide="ignore", invalid="ignore"):
        pac = np.where(a_full > 0, (a_coarse - a_full) / a_full, 0.0)
    total = float(a_full.sum())
    mx = float(e.max()) if len(e) else 0.0
    rms = float(np.sqrt((e * e).mean())) if len(e) else 0.0
    return {
        "max_error": mx, "rms_error": rms,
        "max_error_rel": mx / rng, "rms_error_rel": rms / rng,
        "plane_max_error": pmax,
        "plane_rms_error": np.sqrt(np.divide(sq, np.maximum(cnt, 1))),
        "area_change": float((a_coarse.sum() - total) / total) if total > 0 else 0.0,
        "plane_area_change": pac,
        "min_signed_area": float(signed_areas(coarse.vertices[:, :2], coarse.triangles).min())
        if coarse.n_triangles else 0.0,
        "unlocated": int(np.count_nonzero(~located)),
        "values": val,
    }


def colour_error(full: SliceStack, coarse: SliceStack, tf: TransferFunction, *,
                 values: ArrayLike | None = None, opacity_model: OpacityModel = "exponential",
                 depth: float | None = None) -> dict[str, Any]:
    """Colour error of every original vertex through ``tf``: a ΔE proxy without rendering.

    At each original vertex, the colour over black of a slab as deep as the
    whole stack (``depth``, default the stack's depth range plus one spacing:
    as if a ray saw this vertex's scalar all along) at the original scalar and
    at the decimated one, compared by CIEDE2000. It does not depend on the
    plane count; a rendered pixel mixes vertices along its ray, each
    attenuated by those in front. The LoD study measures how it relates to
    the image's ΔE (within a factor of about 2 of the image's mean).

    Parameters
    ----------
    full, coarse : SliceStack
    tf : TransferFunction
        With its range set.
    values : (v,) float, optional
        The decimated scalar at ``full``'s vertices (``scalar_error(...)["values"]``).
    depth : float, optional
        Slab depth (world units).

    Returns
    -------
    dict
        ``delta_e`` (v,), ``mean``, ``p95``, ``max``, ``plane_mean`` (k,),
        ``plane_p95`` (k,), ``plane_max`` (k,).
    """
    import warnings

    import colour

    from slicer.colour.colorspace import srgb_to_lab
    from slicer.colour.transfer import slab_alpha

    if values is None:
        values = scalar_error(full, coarse)["values"]
    vp = _vertex_planes(full)
    val = np.where(np.isnan(values), full.scalars, values)
    if depth is None:
        depth = float(np.ptp(full.plane_depths) + full.plane_spacing.mean()) \
            if full.n_planes else 1.0
    ds = float(depth)

    def slab(s):
        rgb, op = tf.sample(s)
        return np.clip(rgb * slab_alpha(op, ds, tf.unit_distance, opacity_model)[:, None],
                       0.0, 1.0)

    a, b = slab(full.scalars), slab(val)
    d = np.zeros(len(a))
    diff = np.any(a != b, axis=1)
    if diff.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d[diff] = np.asarray(colour.delta_E(srgb_to_lab(a[diff]), srgb_to_lab(b[diff]),
                                                method="CIE 2000"), np.float64)
    k = full.n_planes
    cnt = np.bincount(vp, minlength=k)
    pmax = np.zeros(k)
    if len(d):
        np.maximum.at(pmax, vp, d)
    p95 = np.zeros(k)
    order = np.lexsort((d, vp))
    starts = np.r_[0, np.cumsum(cnt)[:-1]]
    has = cnt > 0
    p95[has] = d[order][starts[has] + np.floor(0.95 * (cnt[has] - 1)).astype(np.int64)]
    return {"delta_e": d, "mean": float(d.mean()) if len(d) else 0.0,
            "p95": float(np.percentile(d, 95)) if len(d) else 0.0,
            "max": float(d.max()) if len(d) else 0.0,
            "plane_mean": np.bincount(vp, weights=d, minlength=k) / np.maximum(cnt, 1),
            "plane_p95": p95, "plane_max": pmax}
