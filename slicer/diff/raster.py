"""The fixed geometry of a differentiable render, in NumPy: which slice triangle
covers each pixel centre of each plane, with which barycentric weights.

The coverage is the software compositor's own (:func:`slicer.renderers.software.rasterize`:
fixed-point edge functions, llvmpipe's tie rule, weights from the exact corners),
so a differentiable image has the software image's pixels. Fragments are
grouped into *layers*, each a set of fragments with distinct pixels: a plane is
one layer (its triangles do not overlap), unless rounding makes two triangles
of a plane cover one pixel centre, when the plane is split into as many layers
as needed, in the GL submission order. Layers are listed front to back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..renderers.optics import front_triangles, vertex_depth
from ..renderers.software import rasterize

if TYPE_CHECKING:
    from ..model.stack import SliceStack
    from ..model.view import View


@dataclass(frozen=True, eq=False)
class Fragments:
    """Padded fragment lists, one row a layer, front to back.

    Attributes
    ----------
    pixel : (L, F) int32
        Flat pixel index ``row * width + column``; padding is ``n_pixels``
        (a dump pixel that is dropped).
    corners : (L, F, 3) int32
        Slice vertices of the fragment's triangle (padding: 0).
    bary : (L, F, 3) float64
        Barycentric weights of the corners (padding: 0).
    ds : (L, F) float64
        Path length through the fragment's slab: the plane's spacing, times
        ``1 / cos(theta)`` of the pixel's ray in a perspective view (padding: 0,
        a fragment of zero opacity).
    n_pixels : int
        ``width * height``.
    n_fragments : int
        Fragments before padding.
    layer_planes : (L,) int64
        Stack plane of each layer.
    """

    pixel: np.ndarray
    corners: np.ndarray
    bary: np.ndarray
    ds: np.ndarray
    n_pixels: int
    n_fragments: int
    layer_planes: np.ndarray

    @property
    def n_layers(self) -> int:
        return int(self.pixel.shape[0])

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in (self.pixel, self.corners, self.bary, self.ds)))

    def blocks(self, block: int) -> Fragments:
        """The same fragments with empty layers appended so that the layer count
        is a multiple of ``block``."""
        pad = (-self.n_layers) % int(block)
        if pad == 0:
            return self

        def grow(a, value):
            extra = np.full((pad,) + a.shape[1:], value, a.dtype)
            return np.concatenate([a, extra])
        return Fragments(grow(self.pixel, self.n_pixels), grow(self.corners, 0),
                         grow(self.bary, 0.0), grow(self.ds, 0.0), self.n_pixels,
                         self.n_fragments, grow(self.layer_planes, -1))


def fragments(stack: SliceStack, view: View, width: int, height: int) -> Fragments:
    """Rasterise ``stack`` once, as the software compositor does.

    Parameters
    ----------
    stack : SliceStack
    view : View
        The view the stack was sliced with.
    width, height : int

    Returns
    -------
    Fragments
    """
    xy = np.asarray(stack.vertices)[:, :2]
    tris = np.asarray(stack.triangles, np.int64).reshape(-1, 3)
    tri_ids = np.arange(len(tris))
    secant = None
    if view.perspective:
        depth = vertex_depth(stack)
        drawn = front_triangles(stack, view.eye_depth(depth), view)
        if drawn is not None:
            tri_ids = drawn
            tris = tris[drawn]
        xy = view.image_xy(xy, depth)
        secant = view.ray_secant(view.pixel_centers(width, height)).reshape(-1)
    plane_of = stack.triangle_planes()[tri_ids]
    parts = [(tri, pix, bary) for tri, pix, bary in rasterize(xy, tris, view, width, height)]
    if parts:
        tri = np.concatenate([p[0] for p in parts])
        pix = np.concatenate([p[1] for p in parts])
        bary = np.concatenate([p[2] for p in parts])
    else:
        tri, pix, bary = np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
    plane = plane_of[tri]
    ds = np.asarray(stack.plane_spacing, np.float64)[plane]
    if secant is not None:
        ds = ds * secant[pix]
    layer, layer_planes = _layers(plane, pix, tri)
    return _pad(layer, len(layer_planes), pix, tris[tri], bary, ds, width * height,
                layer_planes)


def _layers(plane, pix, tri):
    """Layer of every fragment and the plane of every layer: a fragment's layer
    is its plane's first layer plus its rank among the plane's fragments at the
    same pixel, in the GL submission order reversed (nearest first: ascending
    triangle index)."""
    if len(plane) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order = np.lexsort((tri, pix, plane))
    p, q = plane[order], pix[order]
    new = np.r_[True, (p[1:] != p[:-1]) | (q[1:] != q[:-1])]
    start = np.flatnonzero(new)
    rank_sorted = np.arange(len(p)) - np.repeat(start, np.diff(np.r_[start, len(p)]))
    rank = np.empty_like(rank_sorted)
    rank[order] = rank_sorted
    planes = np.unique(plane)
    depth = np.zeros(int(planes.max()) + 1, np.int64)
    np.maximum.at(depth, plane, rank + 1)
    first = np.cumsum(depth) - depth
    layer_planes = np.repeat(np.arange(len(depth)), depth)
    return first[plane] + rank, layer_planes


def _pad(layer, n_layers, pix, corners, bary, ds, n_pixels, layer_planes) -> Fragments:
    """Sort fragments by layer and pad every layer to the longest."""
    counts = np.bincount(layer, minlength=n_layers)
    width = int(counts.max()) if n_layers else 0
    order = np.argsort(layer, kind="stable")
    slot = np.arange(len(layer)) - np.repeat(np.cumsum(counts) - counts, counts)
    rows = layer[order]
    P = np.full((n_layers, width), n_pixels, np.int32)
    C = np.zeros((n_layers, width, 3), np.int32)
    B = np.zeros((n_layers, width, 3), np.float64)
    D = np.zeros((n_layers, width), np.float64)
    P[rows, slot] = pix[order]
    C[rows, slot] = corners[order]
    B[rows, slot] = bary[order]
    D[rows, slot] = ds[order]
    return Fragments(P, C, B, D, int(n_pixels), int(len(layer)), layer_planes)
