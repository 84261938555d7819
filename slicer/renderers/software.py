"""Software compositing of slice stacks in NumPy: the GL renderer's test oracle.

It implements the optical model of ``docs/optics.md`` independently of
OpenGL, with the same conventions as :mod:`slicer.renderers.gl`:

* **Rasterisation**: point sampling at pixel centres (:meth:`View.pixel_centers`),
  vertices snapped to a fixed-point grid of 1/256 pixel (as GPU rasterisers
  do), exact integer edge functions and llvmpipe's tie rule, so the
  triangles of one plane cover each pixel exactly once (watertight);
  interpolation weights come from the exact (unsnapped) corners.
* **Interpolation and compositing**: as :mod:`.optics` (post-classification,
  premultiplied ``over``, back to front in the GL renderer's submission order).
* **Perspective**: each plane's vertices are scaled onto the focal plane
  (:meth:`View.image_xy`, float64) before rasterising, planes behind the near
  plane are left out, and each fragment's slab is ``ds / cos(theta)`` at its
  pixel centre (:meth:`View.ray_secant`), as the GL shaders do.

Arithmetic is float64; the GL path is float32, so they agree to about 1e-5
except where a pixel centre lies within rounding of a cross-section's outline
(the tests hold them to 1e-5).
"""

from __future__ import annotations

import time

import numpy as np

from ..constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, DEFAULT_OPACITY_MODEL, LUT_SIZE
from ..errors import RenderError
from .blending import accumulate, check_blending, empty_state, fragment_state, resolve
from ..images import check_size
from .optics import check_opacity_model, fragment_alpha, front_triangles, lut_lookup, \
    resolve_tf, vertex_depth, vertex_spacing, vertex_t
from .result import RenderResult

#: Sub-pixel resolution of the rasteriser's fixed-point grid (GL's usual 8 bits).
SUBPIXEL = 256

#: Triangle-pixel candidate pairs processed at once (memory bound).
MAX_PAIRS = 4_000_000


def raster_coordinates(xy, view, width, height, snap=True) -> np.ndarray:
    """(v, 2) int64: view-space points on the fixed-point pixel grid (float64,
    unrounded, with ``snap=False``).

    These are GL window coordinates: the raster y axis points *up*, from the
    image's bottom edge. Window row ``r`` (column ``i``) has its centre at
    fixed-point ``(i * SUBPIXEL + SUBPIXEL / 2, r * SUBPIXEL + SUBPIXEL / 2)``
    and is image row ``height - 1 - r`` (row 0 at the top).
    """
    hw, hh = view.half_extent(width, height)
    xy = np.asarray(xy, np.float64)
    X = (xy[:, 0] + hw) / (2 * hw) * width * SUBPIXEL
    Y = (xy[:, 1] + hh) / (2 * hh) * height * SUBPIXEL
    out = np.stack([X, Y], axis=1)
    return np.round(out).astype(np.int64) if snap else out


def rasterize(xy, triangles, view, width, height, max_pairs=MAX_PAIRS):
    """Pixel coverage of triangles, point-sampled at pixel centres.

    Exact fixed-point edge functions with a tie rule, so that a pixel centre on
    an edge shared by two triangles belongs to exactly one of them: the
    "top-left" rule applied in GL window coordinates as if y pointed down, which
    is llvmpipe's (in the image, row 0 at the top: centres on *left* and
    *bottom* edges are inside). GL leaves the tie rule to the implementation,
    so other GPUs may differ on centres lying exactly on an outline edge.
    Both orientations are drawn; zero-area (after snapping) triangles are not.

    Parameters
    ----------
    xy : (v, 2) float
        View-space vertex positions.
    triangles : (t, 3) int
    view : View
    width, height : int

    Yields
    ------
    tri : (f,) int64
        Triangle of each fragment.
    pixel : (f,) int64
        Flat pixel index ``row * width + column``.
    bary : (f, 3) float64
        Barycentric weights of the triangle's three corners.
    """
    P = raster_coordinates(xy, view, width, height)
    F = raster_coordinates(xy, view, width, height, snap=False)
    tris = np.asarray(triangles, np.int64).reshape(-1, 3)
    if len(tris) == 0:
        return
    a, b, c = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
    area2 = _edge(a, b, c)
    flip = area2 < 0
    b2 = np.where(flip[:, None], c, b)
    c2 = np.where(flip[:, None], b, c)
    area2 = np.abs(area2)
    half = SUBPIXEL // 2
    lo = np.minimum(np.minimum(a, b2), c2)
    hi = np.maximum(np.maximum(a, b2), c2)
    i0 = np.maximum(-((half - lo[:, 0]) // SUBPIXEL), 0)          # ceil((lo - half) / S)
    j0 = np.maximum(-((half - lo[:, 1]) // SUBPIXEL), 0)
    i1 = np.minimum((hi[:, 0] - half) // SUBPIXEL, width - 1)
    j1 = np.minimum((hi[:, 1] - half) // SUBPIXEL, height - 1)
    nw = np.maximum(i1 - i0 + 1, 0)
    nh = np.maximum(j1 - j0 + 1, 0)
    n = np.where(area2 > 0, nw * nh, 0)
    live = np.flatnonzero(n)
    # chunks of triangles with at most max_pairs candidate pixels each
    csum = np.cumsum(n[live])
    starts = np.searchsorted(csum, np.arange(0, csum[-1] if len(csum) else 0, max_pairs),
                             side="right")
    bounds = list(starts) + [len(live)]
    for s, e in zip(bounds[:-1], bounds[1:]):
        if e <= s:
            continue
        t = live[s:e]
        cnt = n[t]
        tri = np.repeat(t, cnt)
        first = np.cumsum(cnt) - cnt
        k = np.arange(len(tri)) - np.repeat(first, cnt)
        w = nw[tri]
        px = i0[tri] + k % w
        py = j0[tri] + k // w
        p = np.stack([px * SUBPIXEL + half, py * SUBPIXEL + half], axis=1)
        A, B, C = a[tri], b2[tri], c2[tri]
        e_bc = _edge(B, C, p)
        e_ca = _edge(C, A, p)
        e_ab = _edge(A, B, p)
        inside = (_covers(e_bc, B, C) & _covers(e_ca, C, A) & _covers(e_ab, A, B))
        if not np.any(inside):
            continue
        tri, px, py = tri[inside], px[inside], py[inside]
        # interpolation weights from the exact (unsnapped) corners, in the
        # triangle's own corner order
        q = np.stack([(px + 0.5) * SUBPIXEL, (py + 0.5) * SUBPIXEL], axis=1)
        fa, fb, fc = F[tris[tri, 0]], F[tris[tri, 1]], F[tris[tri, 2]]
        ar = _edge(fa, fb, fc)
        with np.errstate(invalid="ignore", divide="ignore"):
            bary = np.stack([_edge(fb, fc, q), _edge(fc, fa, q), _edge(fa, fb, q)], 1) / ar[:, None]
        bad = ~np.isfinite(bary).all(axis=1)  # exact area 0 yet covered after snapping
        if np.any(bad):
            bary[bad] = 1.0 / 3.0
        yield tri, (height - 1 - py) * width + px, bary


def _edge(a, b, p):
    """Edge function of directed edge a -> b at p (exact on integer coordinates)."""
    return (b[:, 0] - a[:, 0]) * (p[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[:, 0] - a[:, 0])


def _covers(e, a, b):
    """Inside test for one edge: strictly inside, or on a "top" (y = min, going
    +x) or "left" (going -y) edge of the positively oriented triangle."""
    dx = b[:, 0] - a[:, 0]
    dy = b[:, 1] - a[:, 1]
    top_left = (dy < 0) | ((dy == 0) & (dx > 0))
    return (e > 0) | ((e == 0) & top_left)


# ---------------------------------------------------------- compositing
def composite_stack(stack, view, tf, size=None, *, background=DEFAULT_BACKGROUND,
                    opacity_model=DEFAULT_OPACITY_MODEL, lut_size=LUT_SIZE,
                    into=None, blending="composite", shading=None) -> RenderResult:
    """Render a slice stack in software (float64), back to front.

    Parameters
    ----------
    stack : SliceStack or any object with ``vertices`` (v, >=2), ``scalars``
        (v,), ``triangles`` (t, 3), ``vertex_offsets`` (k+1,), ``plane_spacing`` (k,)
    view : View
        The view the stack was sliced with (its parallel scale frames the image).
    tf : TransferFunction
        An unset range is resolved from the stack's scalars.
    size : (int, int), optional
        (width, height); default 512 x 512. Keep it small: this is an oracle.
    background : (3,) float
    opacity_model : {"exponential", "vtk-image"}
    into : (h * w, 4) float64, optional
        A premultiplied image to composite onto, in place (a streamed frame's
        nearer windows go over the farther ones); default transparent black.
        With another ``blending``: the (h * w, 2) state to update.
    blending : {"composite", "maximum", "minimum", "average", "additive"}
        Other modes accumulate the per-pixel state of :mod:`.blending`
        (order-independent) and resolve it; ``meta["state"]`` holds it.
    shading : (t, 3) float, optional
        Per stack triangle ``(f, g, k)`` of :func:`.blending.triangle_shading`:
        lit colour ``c f + g``, opacity ``a k`` (composite only).

    Returns
    -------
    RenderResult
        ``rgba`` (h, w, 4) float64, premultiplied; ``seconds['draw']`` the time.
    """
    check_opacity_model(opacity_model)
    check_blending(blending)
    width, height = check_size(size or DEFAULT_IMAGE_SIZE)
    t_start = time.perf_counter()
    tf = resolve_tf(tf, stack)
    lut = tf.lut(lut_size)
    vt = vertex_t(stack, tf)
    vds = vertex_spacing(stack)
    xy = np.asarray(stack.vertices)[:, :2]
    finite = np.isfinite(xy).all(axis=1) & np.isfinite(vt) & np.isfinite(vds)
    if not finite.all():
        raise RenderError(f"{int(np.count_nonzero(~finite))} stack vertices have NaN or "
                          "infinite positions, scalars or spacing")
    tris = np.asarray(stack.triangles, np.int64).reshape(-1, 3)
    n_stack = len(tris)
    secant = None
    if view.perspective:
        depth = vertex_depth(stack)
        drawn = front_triangles(stack, view.eye_depth(depth), view)
        if drawn is not None:
            tris = tris[drawn]
            shading = None if shading is None else np.asarray(shading)[drawn]
        xy = view.image_xy(xy, depth)
        secant = view.ray_secant(view.pixel_centers(width, height)).reshape(-1)
    n_tri = len(tris)
    if blending != "composite":
        state = _blend(blending, xy, tris, vt, vds, secant, lut, view, width, height, into)
        return _result(resolve(blending, state, lut, tf.unit_distance), stack, n_stack,
                       background, t_start, (width, height), blending=blending, state=state)
    frags_pix, frags_order, frags_rgba = [], [], []
    for tri, pix, bary in rasterize(xy, tris, view, width, height):
        corners = tris[tri]
        t = np.einsum("fk,fk->f", bary, vt[corners])
        c = lut_lookup(lut, t)
        ds = vds[corners[:, 0]]
        if secant is not None:
            ds = ds * secant[pix]
        if shading is not None:
            light = np.asarray(shading, np.float64)[tri]
            c[:, :3] = c[:, :3] * light[:, :1] + light[:, 1:2]
            c[:, 3] = c[:, 3] * light[:, 2]
        alpha = fragment_alpha(c[:, 3], ds, tf.unit_distance, opacity_model)
        frags_pix.append(pix)
        frags_order.append(n_tri - 1 - tri)              # GL submission order
        frags_rgba.append(np.concatenate([c[:, :3] * alpha[:, None], alpha[:, None]], 1))
    out = np.zeros((height * width, 4), np.float64) if into is None else into
    if out.shape != (height * width, 4) or out.dtype != np.float64:
        raise RenderError(f"into must be a ({height * width}, 4) float64 image")
    if frags_pix:
        _over_in_order(out, np.concatenate(frags_pix), np.concatenate(frags_order),
                       np.concatenate(frags_rgba))
    return _result(out, stack, n_stack, background, t_start, (width, height))


def _over_in_order(out, pix, order, rgba) -> None:
    """Fragments ``rgba`` over ``out[pix]`` in place, each pixel's in ``order``."""
    srt = np.lexsort((order, pix))
    pix, rgba = pix[srt], rgba[srt]
    start = np.flatnonzero(np.r_[True, pix[1:] != pix[:-1]])
    counts = np.diff(np.r_[start, len(pix)])
    rank = np.arange(len(pix)) - np.repeat(start, counts)
    for r in range(int(rank.max()) + 1):
        sel = rank == r
        p = pix[sel]
        src = rgba[sel]
        out[p] = src + (1.0 - src[:, 3:4]) * out[p]


def _result(out, stack, n_stack, background, t_start, size, **meta) -> RenderResult:
    width, height = size
    elapsed = time.perf_counter() - t_start
    seconds = {"slice": 0.0, "upload": 0.0, "draw": elapsed, "readback": 0.0, "total": elapsed}
    return RenderResult(out.reshape(height, width, 4),
                        tuple(float(x) for x in np.asarray(background).reshape(3)), seconds,
                        int(len(stack.plane_spacing)), n_stack,
                        dict({"renderer": "software"}, **meta))


def _blend(mode, xy, tris, vt, vds, secant, lut, view, width, height, into):
    """(h * w, 2) float64: the state of a non-composite mode after the stack's
    fragments (onto ``into`` when given, in place)."""
    state = empty_state(width * height) if into is None else into
    if state.shape != (width * height, 2) or state.dtype != np.float64:
        raise RenderError(f"into must be a ({height * width}, 2) float64 state for "
                          f"blending {mode!r}")
    for tri, pix, bary in rasterize(xy, tris, view, width, height):
        corners = tris[tri]
        t = np.einsum("fk,fk->f", bary, vt[corners])
        ds = vds[corners[:, 0]]
        if secant is not None:
            ds = ds * secant[pix]
        accumulate(mode, state, pix, fragment_state(mode, t, lut, ds))
    return state
