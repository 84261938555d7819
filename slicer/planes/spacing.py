"""Plane spacing (the paper's 3.3): Nyquist and relaxed.

The paper's hypothesis: no attribute change is left unsampled along the sweep
when the spacing is strictly below the shortest edge ``e_min``. With the depth
extent ``L`` of the mesh under a view, the Nyquist region count is the smallest
``K`` with ``L / K < e_min``: ``K = floor(L / e_min) + 1``.
"""

from __future__ import annotations

import threading
import weakref
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..constants import DEFAULT_REGIONS
from ..errors import SlicingError
from ..types import ArrayLike
from .regions import ZRegions

if TYPE_CHECKING:
    from ..model.mesh import TetMesh
    from ..model.view import View


def depth_range(mesh: TetMesh, view: View) -> tuple[float, float]:
    """(z_min, z_max): view-depth range of the points used by the mesh's cells
    (a store's mesh: from the bricks that can hold its ends)."""
    lazy = getattr(type(mesh), "view_depth_range", None)
    if lazy is not None:
        return lazy(mesh, view)
    key = (np.asarray(view.direction, np.float64).tobytes(),
           np.asarray(view.focal_point, np.float64).tobytes())
    try:
        last = _LAST_RANGE.get(mesh)
    except TypeError:           # not weak-referenceable: no cache
        last = None
    if last is not None and last[0] == key:
        return last[1]
    z = view.depth(mesh.points if getattr(mesh, "all_points_used", False)
                   else mesh.points[mesh.used_points])
    out = (float(z.min()), float(z.max()))
    try:
        with _RANGE_LOCK:
            _LAST_RANGE[mesh] = (key, out)
    except TypeError:
        pass
    return out


#: The last depth range of each mesh and its view's depth axis (a new view asks
#: for it several times: its planes, its Nyquist count, its ladder).
_LAST_RANGE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_RANGE_LOCK = threading.Lock()


def nyquist_regions(z0: float, z1: float, e_min: float) -> int:
    """``floor((z1 - z0) / e_min) + 1``: the fewest uniform regions of
    ``[z0, z1]`` whose spacing is strictly below ``e_min``.

    >>> nyquist_regions(0.0, 1.0, 0.3)
    4
    """
    if not e_min > 0:
        raise SlicingError("e_min is 0: the mesh has a zero-length edge in a kept cell")
    return int(np.floor((z1 - z0) / e_min)) + 1


def parse_regions(regions):
    """A region count given as a string read: ``"nyquist"`` (any case) as it is,
    else an int; anything else is returned as it is.

    >>> parse_regions(" 12"), parse_regions("Nyquist"), parse_regions(None)
    (12, 'nyquist', None)
    """
    if not isinstance(regions, str):
        return regions
    if regions.strip().lower() == "nyquist":
        return "nyquist"
    try:
        return int(regions)
    except ValueError:
        raise SlicingError(f"regions must be an integer or 'nyquist', got {regions!r}")


def nyquist_count(mesh: TetMesh, view: View) -> int:
    """Number of uniform regions whose spacing is strictly below ``e_min``."""
    z0, z1 = depth_range(mesh, view)
    return nyquist_regions(z0, z1, mesh.e_min)


def nyquist_spacing(mesh: TetMesh, view: View) -> float:
    """The Nyquist spacing ``ds_o = extent / nyquist_count < e_min``."""
    z0, z1 = depth_range(mesh, view)
    return (z1 - z0) / nyquist_count(mesh, view)


def make_regions(mesh: TetMesh, view: View, *,
                 regions: int | Literal["nyquist"] | str | None = None, nyquist: bool = False,
                 spacing: float | None = None, bounds: ArrayLike | None = None) -> ZRegions:
    """Resolve the user's spacing choice into :class:`ZRegions`.

    Exactly one of ``regions`` (an int, or the string ``"nyquist"``), ``nyquist``,
    ``spacing`` or ``bounds`` may be given; none means 32 regions.
    """
    regions = parse_regions(regions)
    if isinstance(regions, str):  # "nyquist"
        regions, nyquist = None, True
    given = sum(x is not None and x is not False for x in (regions, nyquist or None, spacing,
                                                              bounds))
    if given > 1:
        raise SlicingError("give only one of regions, nyquist, spacing or bounds")
    if bounds is not None:
        return ZRegions.from_bounds(bounds)
    z0, z1 = depth_range(mesh, view)
    if nyquist:
        return ZRegions.uniform_regions(z0, z1, nyquist_count(mesh, view))
    if spacing is not None:
        return ZRegions.from_spacing(z0, z1, spacing)
    return ZRegions.uniform_regions(z0, z1, DEFAULT_REGIONS if regions is None else regions)
