"""Z-regions (the paper's 3.1 and 3.4): depth bucketing of tetrahedra.

The depth range ``[z_min, z_max]`` is split into ``K`` regions with bounds
``b_0 < b_1 < ... < b_K``. Region ``k`` holds one slicing plane, **at its
centre** ``(b_k + b_{k+1}) / 2``, and that plane stands for the slab
``[b_k, b_{k+1})`` of thickness ``b_{k+1} - b_k`` (its ``spacing``) when the
renderer composites it.

A tetrahedron is assigned to the region of its minimum depth and the region
of its maximum depth, ``r0 <= r1``: no sort of edges or tets, no active edge
or cell list. The planes it is examined against are exactly ``r0 .. r1``.

Uniform regions follow the issue's convention exactly:
``region(z) = min(floor((z - z_min) / ds), K - 1)``, ``ds = (z_max - z_min) / K``.
Non-uniform (hierarchical, adaptive) regions use the same data structure with
an arbitrary bounds array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SlicingError
from ..types import ArrayLike

#: Upper limit on the number of regions; beyond this a stack would not fit
#: in memory for any real mesh.
MAX_REGIONS = 10_000_000


@dataclass(frozen=True)
class ZRegions:
    """Depth regions and their slicing planes.

    Attributes
    ----------
    bounds : (k + 1,) float64
        Strictly increasing region bounds in view depth.
    uniform : bool
        True when built with equal widths (region lookup is then arithmetic).
    """

    bounds: np.ndarray
    uniform: bool = False

    # ---------------------------------------------------------- builders
    @classmethod
    def uniform_regions(cls, z_min: float, z_max: float, num_regions: int) -> ZRegions:
        """``num_regions`` equal regions over ``[z_min, z_max]``."""
        n = _check_count(num_regions)
        z_min, z_max = float(z_min), float(z_max)
        if not (np.isfinite(z_min) and np.isfinite(z_max)) or z_max < z_min:
            raise SlicingError(f"bad depth range [{z_min}, {z_max}]")
        if z_max == z_min:  # a flat mesh seen edge-on: give it a unit-free sliver
            z_max = z_min + max(abs(z_min), 1.0) * 1e-9
        ds = (z_max - z_min) / n
        b = z_min + ds * np.arange(n + 1, dtype=np.float64)
        b[-1] = z_max
        return cls(b, uniform=True)

    @classmethod
    def from_spacing(cls, z_min: float, z_max: float, spacing: float) -> ZRegions:
        """Uniform regions no wider than ``spacing``: ``K = ceil(extent / spacing)``."""
        ds = float(spacing)
        if not np.isfinite(ds) or ds <= 0:
            raise SlicingError(f"spacing must be a positive number, got {spacing}")
        extent = float(z_max) - float(z_min)
        n = max(1, int(np.ceil(extent / ds * (1 - 1e-12))))
        return cls.uniform_regions(z_min, z_max, n)

    @classmethod
    def from_bounds(cls, bounds: ArrayLike) -> ZRegions:
        """Regions with arbitrary (hierarchical / adaptive) widths."""
        b = np.asarray(bounds, dtype=np.float64).reshape(-1)
        if b.size < 2 or not np.all(np.isfinite(b)):
            raise SlicingError("region bounds need at least two finite values")
        if np.any(np.diff(b) <= 0):
            raise SlicingError("region bounds must be strictly increasing")
        _check_count(b.size - 1)
        return cls(b, uniform=False)

    # ---------------------------------------------------------- properties
    @property
    def num_regions(self) -> int:
        return len(self.bounds) - 1

    def __len__(self):
        return self.num_regions

    @property
    def z_min(self) -> float:
        return float(self.bounds[0])

    @property
    def z_max(self) -> float:
        return float(self.bounds[-1])

    @property
    def planes(self) -> np.ndarray:
        """(k,) float64: depth of each region's plane (the region's centre)."""
        return 0.5 * (self.bounds[:-1] + self.bounds[1:])

    @property
    def spacing(self) -> np.ndarray:
        """(k,) float64: width of each region, the slab its plane stands for."""
        return np.diff(self.bounds)

    # ------------------------------------------------------------ lookup
    def region_of(self, z: ArrayLike) -> np.ndarray:
        """Region index of each depth, clamped to ``[0, K - 1]``.

        Parameters
        ----------
        z : (n,) float

        Returns
        -------
        (n,) int64
        """
        z = np.asarray(z, dtype=np.float64)
        k = self.num_regions
        if self.uniform:
            ds = (self.z_max - self.z_min) / k
            r = np.floor((z - self.z_min) / ds)
            return np.clip(r, 0, k - 1).astype(np.int64)
        r = np.searchsorted(self.bounds, z, side="right") - 1
        return np.clip(r, 0, k - 1).astype(np.int64)

    def assign(self, zmin: ArrayLike, zmax: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The two regions of each tet: those of its min and max depth.

        Returns
        -------
        r0, r1 : (m,) int64
            ``r0 <= r1``; the tet is examined against planes ``r0 .. r1``.
        """
        return self.region_of(zmin), self.region_of(zmax)

    def planes_between(self, near: float, far: float) -> np.ndarray:
        """(j,) int64: indices of the planes with ``near <= depth <= far`` (clipping)."""
        p = self.planes
        return np.flatnonzero((p >= near) & (p <= far)).astype(np.int64)


def _check_count(n):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        if isinstance(n, float) and n.is_integer():
            n = int(n)
        else:
            raise SlicingError(f"number of regions must be an integer, got {n!r}")
    n = int(n)
    if n < 1:
        raise SlicingError(f"number of regions must be at least 1, got {n}")
    if n > MAX_REGIONS:
        raise SlicingError(f"number of regions {n} exceeds the limit of {MAX_REGIONS}")
    return n


@dataclass(frozen=True)
class ZRegionIndex:
    """The z-region data structure of one mesh under one view.

    Each tet sits in the bucket of its first region ``r0``, and knows its last
    region ``r1``. Buckets are a CSR layout built by a counting sort over the
    region index (O(m): numpy's stable sort of 16-bit keys is a radix sort).

    Attributes
    ----------
    regions : ZRegions
    zmin, zmax : (m,) float64
        Depth range of each tet.
    r0, r1 : (m,) int64
        First and last region of each tet.
    order : (m,) int64
        Tet ids grouped by ``r0``.
    bucket_offsets : (k + 1,) int64
        Bucket ``i`` is ``order[bucket_offsets[i]:bucket_offsets[i + 1]]``.
    """

    regions: ZRegions
    zmin: np.ndarray
    zmax: np.ndarray
    r0: np.ndarray
    r1: np.ndarray
    order: np.ndarray
    bucket_offsets: np.ndarray

    @classmethod
    def build(cls, tet_depths, regions):
        """Bucket tets by their depth range.

        Parameters
        ----------
        tet_depths : (m, 4) float
            View depth of each tet's vertices.
        regions : ZRegions
        """
        zmin = tet_depths.min(axis=1)
        zmax = tet_depths.max(axis=1)
        r0, r1 = regions.assign(zmin, zmax)
        key = r0.astype(np.uint16) if regions.num_regions <= 65536 else r0
        order = np.argsort(key, kind="stable").astype(np.int64)
        counts = np.bincount(r0, minlength=regions.num_regions)
        offsets = np.zeros(regions.num_regions + 1, np.int64)
        np.cumsum(counts, out=offsets[1:])
        return cls(regions, zmin, zmax, r0, r1, order, offsets)

    @property
    def span(self) -> np.ndarray:
        """(m,) int64: number of planes each tet is examined against."""
        return self.r1 - self.r0 + 1

    @property
    def avg_slices_per_tet(self) -> float:
        """The paper's "avg slices/tet": mean number of regions a tet spans."""
        return float(self.span.mean())

    def nbytes(self) -> int:
        """Bytes held by the z-region structure (the paper's O(2n))."""
        return int(self.r0.nbytes + self.r1.nbytes + self.order.nbytes
                   + self.bucket_offsets.nbytes)
