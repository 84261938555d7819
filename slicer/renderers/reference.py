"""The exact reference renderer: ray casting through the tetrahedra, integrated
in closed form. The judge of every slicing renderer; it shares no code with them.

One ray per pixel centre, parallel or (perspective) from the eye, through the
mesh mapped so that the rays are parallel (:mod:`.eye_rays`); each ray-tet
segment comes from exact (watertight) face tests (:mod:`.ray_segments`) and is
split at the LUT nodes its scalar crosses, so that on each piece the extinction
and colour are linear in depth and the emission-absorption integral has a closed form
(:mod:`.integrals`: erfcx / Dawson for thick pieces, Gauss-Legendre with proven
error bounds for thin ones). Exact to float64 rounding, about 1e-12, for the
piecewise-linear TF. Tiled by image rows to bound memory, with a tqdm bar.
The derivation and its tests: ``docs/quality.md`` (The exact reference);
the optical model: ``docs/optics.md``.
"""

from __future__ import annotations

import time

import numpy as np

from ..constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, LUT_SIZE, REFERENCE_MAX_PAIRS, \
    REFERENCE_MAX_PIECES
from ..errors import RenderError
from .blending import check_blending, empty_state, resolve, segment_shading
from ..images import check_size
from .integrals import gauss_error_bound, piece_emission, transmittance_integral
from .eye_rays import to_parallel_rays
from .ray_segments import RaySegments, ReferenceStats, iter_tile_segments
from .result import RenderResult

__all__ = ["transmittance_integral", "gauss_error_bound", "piece_emission", "RaySegments",
           "ray_segments", "segment_emission", "integrate_segments", "render_reference",
           "ReferenceStats", "blend_state"]


def ray_segments(mesh, view, size=DEFAULT_IMAGE_SIZE, *, field=None, clip=None,
                 max_pairs=REFERENCE_MAX_PAIRS) -> RaySegments:
    """All ray-tet segments of an image (for tests and diagnostics; memory grows
    with the image, :func:`render_reference` streams tiles instead).

    Returns
    -------
    RaySegments
        Sorted by pixel, then depth.
    """
    width, height = check_size(size)
    vs, scalar, tets, source, rays, clip = _rays(mesh, view, field, clip, (width, height))
    parts = [seg for _, _, seg, _, _ in iter_tile_segments(
        vs, scalar, tets, view, width, height, clip=clip, max_pairs=max_pairs, rays=rays)]
    seg = RaySegments.concatenate(parts).sorted()
    if source is not None:
        seg = RaySegments(seg.pixel, source[seg.tet], seg.z0, seg.z1, seg.s0, seg.s1)
    return seg


def _rays(mesh, view, field, clip, size=None):
    """``(points, scalar, tets, source, rays, clip)`` the ray tests run on: the
    view-space mesh, or (perspective) the mapped one of
    :func:`.eye_rays.to_parallel_rays` with ``clip`` cut at the near plane.

    A parallel view with bricks (:func:`slicer.slicing.bricked.mesh_bricks`) keeps
    only the tets of the bricks whose box meets the rays of an image of ``size``
    and the clip range (``source``: their ids): the others give no segment."""
    vs = view.project(mesh.points)
    scalar = np.asarray(mesh.scalar(field)[1], np.float64)
    if clip is not None:
        near, far = (float(c) for c in clip)
        if not near <= far:
            raise RenderError(f"clip range must have near <= far, got [{near}, {far}]")
        clip = (near, far)
    if not view.perspective:
        kept = None if size is None else _bricks_on_rays(mesh, view, clip, size)
        if kept is not None:
            return vs, scalar, np.take(mesh.tets, kept, axis=0), kept, None, clip
        return vs, scalar, mesh.tets, None, None, clip
    mapped, sw, tets, source, rays = to_parallel_rays(vs, scalar, mesh.tets, view)
    return mapped, sw, tets, source, rays, view.clip_range(clip)


def _bricks_on_rays(mesh, view, clip, size):
    """Increasing ids of the tets of the bricks whose view-space box meets the
    pixel centres' rectangle of a parallel view and the clip range (widened for
    rounding), or None: every tet (no bricks, or none left out)."""
    from ..slicing.bricked import mesh_bricks
    br, _ = mesh_bricks(mesh)
    if br is None or br.count == 0:
        return None
    c = view.project(br.corners().reshape(-1, 3)).reshape(br.count, 8, 3)
    lo, hi = c.min(axis=1), c.max(axis=1)
    from .ray_segments import _pixel_axes
    xs, ys = _pixel_axes(view, *size)
    win_lo = [xs.min(), ys.min(), -np.inf if clip is None else clip[0]]
    win_hi = [xs.max(), ys.max(), np.inf if clip is None else clip[1]]
    eps = 1e-9 * (np.abs(c).max() + (hi - lo).max() + 1.0)
    keep = np.all((hi >= np.array(win_lo) - eps) & (lo <= np.array(win_hi) + eps), axis=1)
    if keep.all():
        return None
    return br.tets(keep)


# --------------------------------------------------------------- integration
def _lut_pair(table, us, ue):
    """LUT values at both ends of pieces that lie within one LUT interval.

    Parameters
    ----------
    table : (n, 4) float64
    us, ue : (p,) float
        Node coordinates in [0, n - 1] of the two ends.
    """
    n = len(table)
    i = np.clip(np.floor(np.minimum(us, ue)).astype(np.int64), 0, n - 2)
    t0, t1 = table[i], table[i + 1]
    fs = (us - i)[:, None]
    fe = (ue - i)[:, None]
    return t0 * (1.0 - fs) + t1 * fs, t0 * (1.0 - fe) + t1 * fe


def _pieces(s0, s1, scale, offset, n):
    """Split segments at the LUT nodes their scalar crosses.

    Returns (segment index, u at both ends, fraction of the segment) per piece,
    in segment order and front to back within a segment.
    """
    u0 = (s0 * scale + offset) * (n - 1)
    u1 = (s1 * scale + offset) * (n - 1)
    lo, hi, ncross = _crossings(u0, u1, n)
    rep = ncross + 1
    idx = np.repeat(np.arange(len(s0)), rep)
    j = np.arange(len(idx)) - np.repeat(np.cumsum(rep) - rep, rep)
    asc = (u1 >= u0)[idx]
    nc = ncross[idx]
    lo_i, hi_i = lo[idx], hi[idx]
    a_u0, a_u1 = u0[idx], u1[idx]

    def node(b):  # node crossed at boundary b (1 .. ncross)
        return np.where(asc, lo_i + b - 1, hi_i - (b - 1)).astype(np.float64)

    du = a_u1 - a_u0
    first = j == 0
    last = j == nc
    k_start = node(j)
    k_end = node(j + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_start = np.where(first, 0.0, (k_start - a_u0) / du)
        x_end = np.where(last, 1.0, (k_end - a_u0) / du)
    us = np.where(first, a_u0, k_start)
    ue = np.where(last, a_u1, k_end)
    return idx, us, ue, np.clip(x_end - x_start, 0.0, 1.0)


def _crossings(u0, u1, n):
    """LUT nodes strictly between ``u0`` and ``u1`` (node coordinates): ``lo..hi``."""
    umin, umax = np.minimum(u0, u1), np.maximum(u0, u1)
    lo = np.maximum(np.floor(umin) + 1, 0).astype(np.int64)
    hi = np.minimum(np.ceil(umax) - 1, n - 1).astype(np.int64)
    return lo, hi, np.maximum(hi - lo + 1, 0)


def _exclusive_prefix(values, groups):
    """Exclusive prefix sums of ``values`` within runs of equal ``groups``
    (extended precision, so long runs do not lose digits)."""
    cs = np.cumsum(values.astype(np.longdouble)) - values
    start = np.flatnonzero(np.r_[True, groups[1:] != groups[:-1]])
    counts = np.diff(np.r_[start, len(groups)])
    return (cs - np.repeat(cs[start], counts)).astype(np.float64)


def segment_emission(seg, tf, *, lut_size=LUT_SIZE, max_pieces=REFERENCE_MAX_PIECES,
                     light=None):
    """Emission and optical depth of whole ray segments (exact, see the module doc).

    Parameters
    ----------
    seg : RaySegments
    tf : TransferFunction
        With its range set.
    light : (k, 3) float, optional
        Per segment ``(f, g, k)`` (:func:`.blending.segment_shading` of its tet):
        colour ``c f + g`` and extinction ``tau k``, constant along a segment
        (one tet, one gradient), so the integral stays in closed form.

    Returns
    -------
    emission : (k, 3) float64
        Premultiplied colour of each segment alone (over transparent black).
    depth : (k,) float64
        Optical depth of each segment.
    n_pieces : int
        Pieces after splitting at LUT nodes.
    """
    scale, offset = tf.scale_offset()
    table = np.asarray(tf.lut(lut_size), np.float64)
    n = len(table)
    k = len(seg)
    emission = np.zeros((k, 3))
    depth = np.zeros(k)
    if k == 0:
        return emission, depth, 0
    u0 = (seg.s0 * scale + offset) * (n - 1)
    u1 = (seg.s1 * scale + offset) * (n - 1)
    rep = _crossings(u0, u1, n)[2] + 1
    cum = np.cumsum(rep)
    inv_unit = 1.0 / tf.unit_distance
    n_pieces = int(cum[-1])
    lo = 0
    while lo < k:
        base = cum[lo - 1] if lo else 0
        hi = int(np.searchsorted(cum, base + max_pieces, side="right"))
        hi = min(max(hi, lo + 1), k)
        sl = slice(lo, hi)
        idx, us, ue, frac = _pieces(seg.s0[sl], seg.s1[sl], scale, offset, n)
        length = frac * (seg.z1[sl] - seg.z0[sl])[idx]
        v0, v1 = _lut_pair(table, np.clip(us, 0, n - 1), np.clip(ue, 0, n - 1))
        if light is not None:
            lt = np.asarray(light, np.float64)[sl][idx]
            for v in (v0, v1):
                v[:, :3] = v[:, :3] * lt[:, :1] + lt[:, 1:2]
                v[:, 3] = v[:, 3] * lt[:, 2]
        e, d = piece_emission(v0[:, :3], v1[:, :3], v0[:, 3] * inv_unit, v1[:, 3] * inv_unit,
                              length)
        trans = np.exp(-_exclusive_prefix(d, idx))
        for ch in range(3):
            emission[sl, ch] = np.bincount(idx, weights=trans * e[:, ch], minlength=hi - lo)
        depth[sl] = np.bincount(idx, weights=d, minlength=hi - lo)
        lo = hi
    return emission, depth, n_pieces


def integrate_segments(seg, tf, n_pixels, *, lut_size=LUT_SIZE,
                       max_pieces=REFERENCE_MAX_PIECES, light=None):
    """Integrate sorted ray segments under the emission-absorption model.

    Parameters
    ----------
    seg : RaySegments
        Sorted by pixel, then depth (:meth:`RaySegments.sorted`).
    tf : TransferFunction
        With its range set.
    n_pixels : int

    Returns
    -------
    rgba : (n_pixels, 4) float64
        Premultiplied colour and opacity, front-to-back composite of the segments.
    n_pieces : int
    """
    out = np.zeros((n_pixels, 4))
    if len(seg) == 0:
        return out, 0
    emission, depth, n_pieces = segment_emission(seg, tf, lut_size=lut_size,
                                                 max_pieces=max_pieces, light=light)
    trans = np.exp(-_exclusive_prefix(depth, seg.pixel))
    for ch in range(3):
        out[:, ch] = np.bincount(seg.pixel, weights=trans * emission[:, ch],
                                 minlength=n_pixels)
    out[:, 3] = -np.expm1(-np.bincount(seg.pixel, weights=depth, minlength=n_pixels))
    return out, n_pieces


def render_reference(mesh, view, tf, size=DEFAULT_IMAGE_SIZE, *, field=None,
                     background=DEFAULT_BACKGROUND, lut_size=LUT_SIZE, clip=None,
                     progress=False, max_pairs=REFERENCE_MAX_PAIRS, blending="composite",
                     lighting=None):
    """Render ``mesh`` exactly (see the module docstring).

    Parameters
    ----------
    mesh : TetMesh
    view : View
    tf : TransferFunction
        An unset range becomes the field's range.
    size : (int, int)
        (width, height).
    field : str, optional
        Default: the mesh's first field.
    background : (3,) float
        sRGB-encoded; used by :attr:`RenderResult.image` (``rgba`` is over
        transparent black).
    lut_size : int
        LUT nodes (the renderers' texture width).
    clip : (near, far), optional
        Integrate only depths in ``[near, far]`` (exact truncation of the ray;
        a perspective view also stops at its near plane, :meth:`View.clip_range`).
        With bricks (:func:`slicer.slicing.bricks_setting`; a parallel view), the
        bricks whose box misses the image's rays or the clip range are left
        closed: the same image, fewer pairs tested.
    progress : bool
        Show a tqdm progress bar over pixel-tet pairs.
    max_pairs : int
        Pixel-tet pairs per chunk (memory bound).
    blending : {"composite", "maximum", "minimum", "average", "additive"}
        Other modes: the exact state of :mod:`.blending` (:func:`blend_state`:
        the extremes of the linear field at the segments' ends, the integral of
        ``a(t) t`` along the ray), resolved as the renderers resolve theirs.
    lighting : Lighting, optional
        Shade (composite only) with the exact gradient of each segment's tet.

    Returns
    -------
    RenderResult
        ``rgba`` (h, w, 4) float64 premultiplied, the renderers' format;
        ``meta["stats"]`` a :class:`ReferenceStats` dict; ``seconds["total"]``.
    """
    t_start = time.perf_counter()
    width, height = check_size(size)
    tf = tf.for_mesh(mesh, field)
    check_blending(blending)
    vs, scalar, tets, source, rays, clip = _rays(mesh, view, field, clip, (width, height))
    tet_light = None
    if lighting is not None:
        tet_light = segment_shading(mesh, view, tf, lighting, field)
        if source is not None:
            tet_light = tet_light[source]
    rgba = np.zeros((height * width, 4))
    state = empty_state(height * width) if blending != "composite" else None
    n_pairs = n_seg = n_pieces = n_anom = 0
    for ra, rb, seg, pairs, anom in iter_tile_segments(
            vs, scalar, tets, view, width, height, clip=clip, max_pairs=max_pairs,
            progress=progress, rays=rays):
        seg = seg.sorted()
        base = ra * width
        local = RaySegments(seg.pixel - base, seg.tet, seg.z0, seg.z1, seg.s0, seg.s1)
        if state is not None:
            state[base:rb * width], npc = blend_state(local, tf, blending, (rb - ra) * width,
                                                      lut_size=lut_size)
        else:
            out, npc = integrate_segments(local, tf, (rb - ra) * width, lut_size=lut_size,
                                          light=None if tet_light is None
                                          else tet_light[local.tet])
            rgba[base:rb * width] = out
        n_pairs += pairs
        n_seg += len(seg)
        n_pieces += npc
        n_anom += anom
    if state is not None:
        rgba = resolve(blending, state, tf.lut(lut_size), tf.unit_distance)
    elapsed = time.perf_counter() - t_start
    stats = ReferenceStats(n_pairs, n_seg, n_pieces, n_anom)
    bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
    return RenderResult(rgba.reshape(height, width, 4), bg,
                        {"slice": 0.0, "upload": 0.0, "draw": elapsed, "readback": 0.0,
                         "total": elapsed}, 0, 0,
                        {"renderer": "reference", "stats": stats.to_dict(),
                         "blending": blending, "shade": lighting is not None,
                         "lut_size": int(lut_size), "range": list(tf.range)})


def blend_state(seg, tf, mode, n_pixels, *, lut_size=LUT_SIZE):
    """The exact per-pixel state of a non-composite mode (:mod:`.blending`).

    The scalar is linear along each segment (one linear tet), so its extremes on
    the ray are at segment ends; ``a(t) t`` is quadratic on every piece between
    LUT nodes (``a`` linear, ``t`` linear or clamped constant), so Simpson's rule
    integrates it exactly.

    Returns
    -------
    state : (n_pixels, 2) float64
    n_pieces : int
    """
    state = empty_state(n_pixels)
    if len(seg) == 0:
        return state, 0
    scale, offset = tf.scale_offset()
    if mode in ("maximum", "minimum"):
        t = np.clip(np.concatenate([seg.s0, seg.s1]) * scale + offset, 0.0, 1.0)
        pix = np.concatenate([seg.pixel, seg.pixel])
        vals = np.column_stack([t if mode == "maximum" else 1.0 - t, np.ones_like(t)])
        np.maximum.at(state, pix, vals)
        return state, len(seg)
    table = np.asarray(tf.lut(lut_size), np.float64)
    n = len(table)
    idx, us, ue, frac = _pieces(seg.s0, seg.s1, scale, offset, n)
    length = frac * (seg.z1 - seg.z0)[idx]
    us, ue = np.clip(us, 0, n - 1), np.clip(ue, 0, n - 1)
    v0, v1 = _lut_pair(table, us, ue)
    a0, a1 = v0[:, 3], v1[:, 3]
    t0, t1 = us / (n - 1), ue / (n - 1)
    mid = 0.25 * (a0 + a1) * (t0 + t1)
    integral = length * (a0 * t0 + 4.0 * mid + a1 * t1) / 6.0
    pixel = seg.pixel[idx]
    state[:, 0] = np.bincount(pixel, weights=integral, minlength=n_pixels)
    state[:, 1] = np.bincount(pixel, weights=length, minlength=n_pixels)
    return state, len(idx)
