"""The optical model shared by the GL and software renderers (``docs/optics.md``):
normalised scalars per slice vertex, slab thickness, the LUT look-up, the
slab opacity of each fragment, and what a perspective view draws."""

from __future__ import annotations

import numpy as np

from ..constants import OPACITY_MODELS
from ..errors import RenderError, TransferFunctionError
from ..colour.transfer import slab_alpha


def check_opacity_model(model):
    """``model`` if it is one of :data:`OPACITY_MODELS`, else a clear error."""
    if model not in OPACITY_MODELS:
        raise TransferFunctionError(f"unknown opacity model {model!r}; choose from "
                                    f"{', '.join(OPACITY_MODELS)}")
    return model


def resolve_tf(tf, stack):
    """A transfer function with its range set: an unset range becomes the range
    of the stack's scalars (the mesh's field range is the better choice; the
    callers that know the mesh resolve it first)."""
    if tf.range is not None:
        return tf
    s = np.asarray(stack.scalars)
    if s.size == 0:
        return tf.with_range(0.0, 1.0)
    return tf.with_range(float(s.min()), float(s.max()))


def vertex_t(stack, tf) -> np.ndarray:
    """(v,) float64: normalised scalar ``s * scale + offset`` of every slice
    vertex, *unclamped* (clamping happens per fragment, after interpolation)."""
    scale, offset = tf.scale_offset()
    return np.asarray(stack.scalars, np.float64) * scale + offset


def vertex_spacing(stack) -> np.ndarray:
    """(v,) float64: slab thickness of the plane each vertex belongs to."""
    counts = np.diff(np.asarray(stack.vertex_offsets))
    return np.repeat(np.asarray(stack.plane_spacing, np.float64), counts)


def lut_lookup(lut, t):
    """Linear interpolation of a LUT at normalised positions (the shader's lookup).

    Parameters
    ----------
    lut : (n, 4) float
    t : (f,) float
        Clamped to [0, 1] first.

    Returns
    -------
    (f, 4) float64
    """
    n = len(lut)
    table = np.asarray(lut, np.float64)
    u = np.clip(t, 0.0, 1.0) * (n - 1)
    i = np.minimum(np.floor(u).astype(np.int64), n - 2)
    f = (u - i)[:, None]
    return table[i] * (1.0 - f) + table[i + 1] * f


def fragment_alpha(opacity, ds, unit_distance, model):
    """(f,) float64: per-fragment slab opacity under ``model`` (see
    :func:`slicer.colour.transfer.slab_alpha`)."""
    return slab_alpha(opacity, ds, unit_distance, model)


def vertex_depth(stack) -> np.ndarray:
    """(v,) float64: view depth of the plane each vertex belongs to (from
    ``plane_depths``, else the vertices' third column)."""
    depths = getattr(stack, "plane_depths", None)
    if depths is not None:
        counts = np.diff(np.asarray(stack.vertex_offsets))
        return np.repeat(np.asarray(depths, np.float64), counts)
    verts = np.asarray(stack.vertices)
    if verts.ndim != 2 or verts.shape[1] < 3:
        raise RenderError("a perspective view needs the planes' depths (plane_depths, or "
                          "the depth as the vertices' third column)")
    return verts[:, 2].astype(np.float64)


def front_triangles(stack, eye, view):
    """The triangles a perspective renderer draws: those of planes in front of the
    near plane (eye depth above ``view.near_distance``); planes behind it are not drawn.

    Parameters
    ----------
    stack : SliceStack or stack-like
        Per-plane ``plane_depths`` and ``triangle_offsets`` are used when present.
    eye : (v,) float
        Eye depth of every vertex (used otherwise).
    view : View

    Returns
    -------
    None or (t',) int64
        None when every triangle is drawn, else the indices of those that are.
    """
    depths = getattr(stack, "plane_depths", None)
    offsets = getattr(stack, "triangle_offsets", None)
    if depths is not None and offsets is not None:
        front = view.eye_depth(depths) > view.near_distance
        if front.all():
            return None
        front = np.repeat(front, np.diff(np.asarray(offsets)))
    else:
        tris = np.asarray(stack.triangles, np.int64).reshape(-1, 3)
        front = np.asarray(eye)[tris[:, 0]] > view.near_distance
        if front.all():
            return None
    return np.flatnonzero(front)


def perspective_matrix(view, width, height) -> np.ndarray:
    """(4, 4) float64: the perspective matrix of ``view`` for a width x height
    image, on view-space ``(x, y, eye depth, 1)`` (row-major; GL takes its
    transpose). Clip ``w`` is the eye depth; the near plane of the matrix is half
    the view's, so GL never clips what the renderer chose to draw, and its far
    plane is at infinity (no depth test)."""
    hw, hh = view.half_extent(width, height)
    d, n = view.distance, 0.5 * view.near_distance
    return np.array([[d / hw, 0, 0, 0], [0, d / hh, 0, 0], [0, 0, 1, -2 * n], [0, 0, 1, 0]],
                    np.float64)


def ray_uniform(view, width, height) -> tuple:
    """``(sx, sy, ox, oy)``: window position (pixel centres at ``i + 0.5``) to the
    tangents of the ray's angles, ``(x, y) / distance`` on the focal plane."""
    hw, hh = view.half_extent(width, height)
    d = view.distance
    return (2 * hw / (d * width), 2 * hh / (d * height), -hw / d, -hh / d)
