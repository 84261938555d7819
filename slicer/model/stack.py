"""Data types of slicing output: one welded 2D triangle mesh per plane, packed.

A slice vertex is the crossing of one mesh edge with one plane, so the tets
around that edge share it; when a plane passes exactly through a mesh vertex,
every crossing that lands on it is the same slice vertex. The triangles of a
plane therefore form a conforming triangulation of the cross-section: a
2-manifold mesh (with boundary) that :mod:`lod` can decimate.
"""

from __future__ import annotations

from dataclasses import dataclass, field as dc_field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..files import atomic_write
from ..types import ArrayLike, PathLike

if TYPE_CHECKING:
    from .mesh import TetMesh
    from .view import View


@dataclass(frozen=True)
class SliceStats:
    """Counts the paper's tables report, exact (checked against brute force).

    Attributes
    ----------
    n_tets : int
        Tets in the mesh.
    n_planes : int
        Planes in the stack (after clipping).
    examined_pairs : int
        Tet-plane pairs the method tested (z-region: the regions each tet
        spans; brute force: every tet against every plane).
    cut_pairs : int
        Tet-plane pairs that produced at least one triangle.
    avg_slices_per_tet : float
        The paper's "avg slices/tet": mean over tets of ``r1 - r0 + 1``.
    cut_planes_per_tet : float
        Mean number of planes that actually cut a tet (with a non-zero area).
    missed_tets : int
        Tets no plane of the stack cuts (their depth range falls between planes).
    """

    n_tets: int
    n_planes: int
    examined_pairs: int
    cut_pairs: int
    avg_slices_per_tet: float
    cut_planes_per_tet: float
    missed_tets: int

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class SliceMesh:
    """One plane's cross-section: an indexed 2D triangle mesh.

    Attributes
    ----------
    vertices : (v, 2) float64
        View-space x, y.
    scalars : (v,) float64
        Interpolated scalar at each vertex.
    triangles : (t, 3) int64
        Counter-clockwise as seen from the camera (x right, y up).
    depth : float
        The plane's view depth.
    spacing : float
        Thickness of the slab the plane stands for.
    edge_ids : (v,) int64
        Mesh edge that produced each vertex.
    weights : (v,) float64
        Position along that edge, ``(1 - w) * p[a] + w * p[b]`` for
        ``(a, b) = mesh.edges[edge_id]``.
    """

    vertices: np.ndarray
    scalars: np.ndarray
    triangles: np.ndarray
    depth: float
    spacing: float
    edge_ids: np.ndarray
    weights: np.ndarray

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def triangle_areas(self) -> np.ndarray:
        """(t,) float64: signed area of each triangle (positive: CCW)."""
        return signed_areas(self.vertices, self.triangles)

    @property
    def area(self) -> float:
        return float(self.triangle_areas().sum())


@dataclass(frozen=True)
class SliceStack:
    """Every plane's slice mesh, packed for a single GPU upload.

    Vertices and triangles are stored plane after plane, back to front
    order being the reverse of plane order (plane 0 is nearest the camera).

    Attributes
    ----------
    vertices : (v, 3) float64
        View-space x, y and depth of every slice vertex.
    scalars : (v,) float64
        Interpolated scalar field.
    edge_ids : (v,) int64
        Producing mesh edge (index into ``mesh.edges``).
    weights : (v,) float64
        Interpolation weight along that edge (exactly 0 or 1 when the plane
        passes through a mesh vertex).
    triangles : (t, 3) int64
        Indices into ``vertices`` (global, not per plane).
    vertex_offsets : (k + 1,) int64
        Plane ``i`` owns vertices ``vertex_offsets[i]:vertex_offsets[i + 1]``.
    triangle_offsets : (k + 1,) int64
        Plane ``i`` owns triangles ``triangle_offsets[i]:triangle_offsets[i + 1]``.
    plane_depths : (k,) float64
        Depth of each plane.
    plane_spacing : (k,) float64
        Slab thickness each plane stands for (its region's width).
    plane_ids : (k,) int64
        Region index of each plane (differs from ``arange(k)`` when clipped).
    stats : SliceStats
    field : str or None
        Name of the field in ``scalars``.
    """

    vertices: np.ndarray
    scalars: np.ndarray
    edge_ids: np.ndarray
    weights: np.ndarray
    triangles: np.ndarray
    vertex_offsets: np.ndarray
    triangle_offsets: np.ndarray
    plane_depths: np.ndarray
    plane_spacing: np.ndarray
    plane_ids: np.ndarray
    stats: SliceStats
    field: str | None = None
    meta: dict = dc_field(default_factory=dict, compare=False)

    @property
    def n_planes(self) -> int:
        return len(self.plane_depths)

    def __len__(self):
        return self.n_planes

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def plane(self, i: int) -> SliceMesh:
        """The slice mesh of plane ``i`` with plane-local vertex indices."""
        v0, v1 = self.vertex_offsets[i], self.vertex_offsets[i + 1]
        t0, t1 = self.triangle_offsets[i], self.triangle_offsets[i + 1]
        return SliceMesh(self.vertices[v0:v1, :2], self.scalars[v0:v1],
                         self.triangles[t0:t1] - v0, float(self.plane_depths[i]),
                         float(self.plane_spacing[i]), self.edge_ids[v0:v1],
                         self.weights[v0:v1])

    def __iter__(self):
        return (self.plane(i) for i in range(self.n_planes))

    def planes(self, k0: int, k1: int) -> PlaneSlices:
        """Planes ``k0 .. k1 - 1`` as :class:`PlaneSlices` (views, run-local indices)."""
        v0, v1 = self.vertex_offsets[k0], self.vertex_offsets[k1]
        t0, t1 = self.triangle_offsets[k0], self.triangle_offsets[k1]
        return PlaneSlices(
            x=self.vertices[v0:v1, 0], y=self.vertices[v0:v1, 1],
            depth=self.vertices[v0:v1, 2], scalars=self.scalars[v0:v1],
            edge_ids=self.edge_ids[v0:v1], weights=self.weights[v0:v1],
            triangles=self.triangles[t0:t1] - v0,
            vertex_offsets=self.vertex_offsets[k0:k1 + 1] - v0,
            triangle_offsets=self.triangle_offsets[k0:k1 + 1] - t0)

    def triangle_planes(self) -> np.ndarray:
        """(t,) int64: plane index (position in this stack) of every triangle."""
        return np.repeat(np.arange(self.n_planes), np.diff(self.triangle_offsets))

    def plane_areas(self) -> np.ndarray:
        """(k,) float64: cross-section area of every plane."""
        a = signed_areas(self.vertices[:, :2], self.triangles)
        return np.bincount(self.triangle_planes(), weights=a,
                           minlength=self.n_planes).astype(np.float64)

    @property
    def volume_estimate(self) -> float:
        """Sum over planes of cross-section area times that plane's spacing."""
        return float(np.dot(self.plane_areas(), self.plane_spacing))

    def interpolate(self, mesh: TetMesh, values: ArrayLike) -> np.ndarray:
        """Re-interpolate any point field (or time step) at the slice vertices.

        Parameters
        ----------
        mesh : TetMesh
            The mesh this stack was sliced from.
        values : (n,) float or str
            Point values, or the name of one of the mesh's fields.

        Returns
        -------
        (v,) float64
        """
        if isinstance(values, str):
            values = mesh.field(values)
        v = np.asarray(values, dtype=np.float64)
        e = mesh.edges[self.edge_ids]
        return (1.0 - self.weights) * v[e[:, 0]] + self.weights * v[e[:, 1]]

    def with_scalars(self, scalars: ArrayLike, field: str | None = None) -> SliceStack:
        """The same stack carrying other scalars."""
        from dataclasses import replace
        return replace(self, scalars=np.asarray(scalars, np.float64), field=field)

    def to_pyvista(self, view: View | None = None) -> Any:
        """A ``pyvista.MultiBlock`` with one ``PolyData`` per plane, carrying the
        scalar (active), ``edge_ids`` and ``weights`` as point arrays and
        ``depth``, ``spacing``, ``plane_id`` as field data; world coordinates
        when ``view`` (the view the stack was sliced with) is given, else view
        space (x, y, depth). Plot or save slices with pyvista."""
        from ..io.interop import stack_blocks
        return stack_blocks(self, view)

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in (self.vertices, self.scalars, self.edge_ids,
                                           self.weights, self.triangles)))

    def save(self, path: PathLike) -> None:
        """Write the stack as a compressed ``.npz`` (atomically)."""
        with atomic_write(path, ".npz") as tmp:
            np.savez_compressed(
                tmp, vertices=self.vertices, scalars=self.scalars, edge_ids=self.edge_ids,
                weights=self.weights, triangles=self.triangles,
                vertex_offsets=self.vertex_offsets, triangle_offsets=self.triangle_offsets,
                plane_depths=self.plane_depths, plane_spacing=self.plane_spacing,
                plane_ids=self.plane_ids, field=np.array(self.field or ""),
                stats=np.array(list(self.stats.to_dict().values()), dtype=np.float64))

    @classmethod
    def load(cls, path: PathLike) -> SliceStack:
        with np.load(path) as z:
            s = z["stats"]
            stats = SliceStats(int(s[0]), int(s[1]), int(s[2]), int(s[3]), float(s[4]),
                               float(s[5]), int(s[6]))
            return cls(z["vertices"], z["scalars"], z["edge_ids"], z["weights"],
                       z["triangles"], z["vertex_offsets"], z["triangle_offsets"],
                       z["plane_depths"], z["plane_spacing"], z["plane_ids"], stats,
                       str(z["field"]) or None)


@dataclass(frozen=True, eq=False)
class PlaneSlices:
    """The slices of a run of consecutive planes, with run-local indices: what
    every slicing method produces and :class:`StackBuilder` packs.

    Attributes
    ----------
    x, y, depth : (v,) float64
        View-space position of every slice vertex.
    scalars, weights : (v,) float64
    edge_ids : (v,) int64
    triangles : (t, 3) int64
        Indices into this run's vertices.
    vertex_offsets, triangle_offsets : (k + 1,) int64
        Per plane of the run, starting at 0.
    """

    x: np.ndarray
    y: np.ndarray
    depth: np.ndarray
    scalars: np.ndarray
    edge_ids: np.ndarray
    weights: np.ndarray
    triangles: np.ndarray
    vertex_offsets: np.ndarray
    triangle_offsets: np.ndarray

    @property
    def n_planes(self) -> int:
        return len(self.vertex_offsets) - 1

    def put_vertices(self, v0, vertices, *per_vertex) -> int:
        """Write this run's vertices into ``vertices`` (and its ``scalars``,
        ``edge_ids``, ``weights`` into the ``per_vertex`` arrays given, in that
        order) from row ``v0``; returns the row after them."""
        n = len(self.x)
        vertices[v0:v0 + n, 0] = self.x
        vertices[v0:v0 + n, 1] = self.y
        vertices[v0:v0 + n, 2] = self.depth
        for dst, src in zip(per_vertex, (self.scalars, self.edge_ids, self.weights)):
            dst[v0:v0 + n] = src
        return v0 + n

    def put_triangles(self, t0, triangles, v0) -> int:
        """Write this run's triangles into ``triangles`` from row ``t0``, their
        vertices numbered from ``v0``; returns the row after them."""
        t = len(self.triangles)
        np.add(self.triangles, v0, out=triangles[t0:t0 + t])
        return t0 + t

    def put_offsets(self, voff, toff, v0, t0):
        """Write the ends of this run's planes into ``voff[1:]``, ``toff[1:]``,
        its first vertex and triangle being ``v0`` and ``t0``."""
        kk = self.n_planes
        voff[1:kk + 1] = v0 + self.vertex_offsets[1:]
        toff[1:kk + 1] = t0 + self.triangle_offsets[1:]


class StackBuilder:
    """Packs :class:`PlaneSlices` of consecutive plane runs into one :class:`SliceStack`.

    With ``max_vertices`` (and/or ``max_triangles``), an upper bound, every
    run's vertices (triangles) are copied straight into preallocated outputs,
    so the stack's pages are touched once (holding every run and
    concatenating at the end touches them twice; first touch is the dear
    part); the untouched tails are never paged in and the stack holds views
    of the used heads. Without a bound, runs are kept and concatenated at the
    end (a single run is used as it is, without a copy).
    """

    def __init__(self, n_planes, *, max_vertices=None, max_triangles=None):
        self.n_planes = int(n_planes)
        self.vo = np.zeros(self.n_planes + 1, np.int64)
        self.to = np.zeros(self.n_planes + 1, np.int64)
        self.v0 = self.t0 = self.k = 0
        self.parts = []
        self._v = None
        if max_vertices is not None:
            nv = int(max_vertices)
            self._v = (np.empty((nv, 3)), np.empty(nv), np.empty(nv, np.int64), np.empty(nv))
        self._t = None if max_triangles is None else np.empty((int(max_triangles), 3), np.int64)

    def add(self, p: PlaneSlices):
        """Append the next run of planes."""
        n, t, kk = len(p.x), len(p.triangles), p.n_planes
        v0, t0, k = self.v0, self.t0, self.k
        if k + kk > self.n_planes:
            raise ValueError("more planes than the stack was built for")
        if self._v is not None:
            if v0 + n > len(self._v[1]):
                raise ValueError("a run of planes exceeds the stack's vertex bound")
            p.put_vertices(v0, *self._v)
        if self._t is not None:
            if t0 + t > len(self._t):
                raise ValueError("a run of planes exceeds the stack's triangle bound")
            p.put_triangles(t0, self._t, v0)
        if self._v is None or self._t is None:
            self.parts.append(p)
        p.put_offsets(self.vo[k:], self.to[k:], v0, t0)
        self.v0, self.t0, self.k = v0 + n, t0 + t, k + kk

    def _vertex_arrays(self):
        nv = self.v0
        if self._v is not None:
            return tuple(a[:nv] for a in self._v)
        parts = self.parts
        vertices = np.empty((nv, 3))
        v0 = 0
        for p in parts:
            v0 = p.put_vertices(v0, vertices)
        if len(parts) == 1:
            p = parts[0]
            return (vertices, np.asarray(p.scalars, np.float64),
                    np.asarray(p.edge_ids, np.int64), np.asarray(p.weights, np.float64))
        cat = lambda key, dt: (np.concatenate([getattr(p, key) for p in parts]).astype(  # noqa
            dt, copy=False) if parts else np.zeros(0, dt))
        return vertices, cat("scalars", np.float64), cat("edge_ids", np.int64), \
            cat("weights", np.float64)

    def _triangles(self):
        if self._t is not None:
            return self._t[:self.t0]
        parts = self.parts
        if len(parts) == 1:
            return np.asarray(parts[0].triangles, np.int64).reshape(-1, 3)
        triangles = np.empty((self.t0, 3), np.int64)
        v0 = t0 = 0
        for p in parts:
            t0 = p.put_triangles(t0, triangles, v0)
            v0 += len(p.x)
        return triangles

    def build(self, plane_depths, plane_spacing, plane_ids, stats, field=None,
              meta=None) -> "SliceStack":
        """The stack (every plane added), with its per-plane arrays and stats."""
        if self.k != self.n_planes:
            raise ValueError(f"{self.k} planes added to a stack of {self.n_planes}")
        vertices, scalars, edge_ids, weights = self._vertex_arrays()
        triangles = self._triangles()
        self.parts = []
        return SliceStack(
            vertices=vertices, scalars=scalars, edge_ids=edge_ids, weights=weights,
            triangles=triangles, vertex_offsets=self.vo, triangle_offsets=self.to,
            plane_depths=np.asarray(plane_depths, np.float64),
            plane_spacing=np.asarray(plane_spacing, np.float64),
            plane_ids=np.asarray(plane_ids, np.int64), stats=stats, field=field,
            meta={} if meta is None else dict(meta))

def signed_areas(xy, triangles):
    """(t,) float64: signed area of each triangle (positive: counter-clockwise)."""
    a = xy[triangles[:, 0]]
    b = xy[triangles[:, 1]]
    c = xy[triangles[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                  - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))
