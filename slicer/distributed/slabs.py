"""Slabs of a frame: contiguous runs of planes balanced by their tets.

A tet lies in the z-regions ``r0 .. r1`` of its depth range (the z-region
buckets, :mod:`slicer.planes.regions`), so before any slicing the planes ``r0 .. r1``
are the ones that may cut it; the count of such tets per plane is the cost a
slab is balanced by (about the slab's triangles). See ``docs/distributed.md``.
"""

from __future__ import annotations

import numpy as np

from ..model.edge_table import blocks
from ..errors import RenderError
from ..model.mesh import GEOMETRY_BLOCK

__all__ = ["plane_costs", "split_slabs", "check_slabs"]


def plane_costs(mesh, view, regions, k0, k1) -> np.ndarray:
    """(k1 - k0,) int64: per plane of ``k0 .. k1 - 1``, the tets whose z-regions
    include it (from one pass over the tets in blocks; no slicing)."""
    n = k1 - k0
    if n <= 0:
        return np.zeros(0, np.int64)
    region = regions.region_of(view.depth(mesh.points))
    diff = np.zeros(n + 1, np.int64)
    for s, e in blocks(mesh.n_tets, GEOMETRY_BLOCK):
        r = region[mesh.tets[s:e]]
        a = np.clip(r.min(axis=1), k0, k1) - k0
        b = np.clip(r.max(axis=1) + 1, k0, k1) - k0
        live = a < b
        diff += np.bincount(a[live], minlength=n + 1)
        diff -= np.bincount(b[live], minlength=n + 1)
    return np.cumsum(diff[:n])


def split_slabs(costs, n_slabs, k0=0) -> list:
    """``n_slabs`` contiguous plane ranges ``(a, b)`` (front first, plane
    ``k0`` first) of about equal summed ``costs`` (each at least one plane;
    fewer slabs when there are fewer planes). Each plane also costs one, so
    that empty planes are shared out too."""
    c = np.asarray(costs, np.int64) + 1
    n = len(c)
    m = max(1, min(int(n_slabs), n))
    if n == 0:
        return []
    C = np.cumsum(c)
    cuts = np.searchsorted(C, C[-1] * np.arange(1, m) / m, side="left") + 1
    bounds = [0]
    for j, x in enumerate(cuts, start=1):
        # at least one plane in this slab and in each of the m - j after it
        bounds.append(int(min(max(x, bounds[-1] + 1), n - (m - j))))
    bounds.append(n)
    return [(k0 + a, k0 + b) for a, b in zip(bounds[:-1], bounds[1:])]


def check_slabs(slabs, k0, k1) -> list:
    """``slabs`` given as plane ranges: contiguous, in order, covering
    ``k0 .. k1`` (else :class:`RenderError`)."""
    out = [(int(a), int(b)) for a, b in slabs]
    edges = [k0] + [b for _, b in out]
    if not out or any(a != e or b <= a for (a, b), e in zip(out, edges)) or out[-1][1] != k1:
        raise RenderError(f"slabs must be contiguous plane ranges covering {k0} .. {k1}, "
                          f"got {out}")
    return out
