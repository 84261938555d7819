"""The mesh as the slicing kernels take it: connectivity once per mesh
(:class:`KernelMesh`), coordinates once per view (:class:`ProjectedMesh`)."""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from ..constants import PLANE_SNAP_RTOL
from ..model.mesh import signed_volumes
from ._cases import snap_depths

_CACHE = weakref.WeakKeyDictionary()


@dataclass(frozen=True, eq=False)
class KernelMesh:
    """A mesh's connectivity laid out for the kernels.

    Attributes
    ----------
    tets : (m, 4) int
    tet_edges : (m * 6,) int
        Flat :attr:`TetMesh.tet_edges`.
    ea, eb : (e,) int
        The two ends of every mesh edge.
    positive : bool
        Every tet is positively oriented, so triangles can be oriented from
        the case table instead of their area's sign.
    tets_t : (4, m) int
        :attr:`tets` transposed (one contiguous row per corner): the z-region
        kernel gathers its vertices' plane ranks corner by corner.
    """

    tets: np.ndarray
    tet_edges: np.ndarray
    ea: np.ndarray
    eb: np.ndarray
    positive: bool
    tets_t: np.ndarray | None = None

    @property
    def nbytes(self) -> int:
        """Bytes of the copies made for the kernels (the edge ends and the transposed
        tets; the rest are views of the mesh's own arrays when the index type matches)."""
        extra = 0 if self.tets_t is None else self.tets_t.nbytes
        return int(self.ea.nbytes + self.eb.nbytes + extra)


def compact_index(mesh):
    """int32 when every index of ``mesh`` (points, edges, tet-edge slots) fits, else int64."""
    return np.int32 if max(mesh.n_points, len(mesh.edges), 6 * mesh.n_tets) < 2**31 \
        else np.int64


def kernel_mesh(mesh, index=np.int64) -> KernelMesh:
    """The :class:`KernelMesh` of ``mesh`` with indices of type ``index``, cached
    per mesh (NumPy's gathers are fastest with intp indices: the default)."""
    per_mesh = _CACHE.setdefault(mesh, {})
    key = np.dtype(index).str
    km = per_mesh.get(key)
    if km is None:
        positive = next((k.positive for k in per_mesh.values()), None)
        if positive is None:
            positive = bool(np.all(signed_volumes(mesh.points, mesh.tets) > 0))
        tets = np.asarray(mesh.tets).astype(index, copy=False)
        km = per_mesh[key] = KernelMesh(
            tets=tets,
            tet_edges=np.ascontiguousarray(mesh.tet_edges, index).reshape(-1),
            ea=np.ascontiguousarray(mesh.edges[:, 0], index),
            eb=np.ascontiguousarray(mesh.edges[:, 1], index),
            positive=positive, tets_t=np.ascontiguousarray(tets.T))
    return km


@dataclass(frozen=True, eq=False)
class ProjectedMesh:
    """A mesh in view space, as every slicing kernel takes it.

    Attributes
    ----------
    x, y : (n,) float64
        View-space position of every mesh point.
    z : (n,) float64
        View depth, snapped onto the planes (:func:`snap_depths`).
    scalar : (n,) float64
        The field the slices carry.
    tets : (m, 4) int
    tet_edges : (m * 6,) int
    ea, eb : (e,) int
        Edge ends.
    tet_sign : {+1, -1} or None
        Orientation of every tet in (x, y, depth), when known (triangles are
        then oriented from the case table, exactly); None: by their area's sign.
    tets_t : (4, m) int or None
        ``tets`` transposed, when the caller has it (:attr:`KernelMesh.tets_t`).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    scalar: np.ndarray
    tets: np.ndarray
    tet_edges: np.ndarray
    ea: np.ndarray
    eb: np.ndarray
    tet_sign: int | None = None
    tets_t: np.ndarray | None = None

    @classmethod
    def from_arrays(cls, vs, scalar, tets, tet_edges, edges, regions, *, tet_sign=None,
                    index=np.int64, tets_t=None) -> "ProjectedMesh":
        """From view-space points ``vs`` (n, 3), ``scalar`` (n,), ``tets`` (m, 4),
        ``tet_edges`` (m, 6) or (m * 6,), ``edges`` (e, 2) or a pair of (e,)
        columns; depths are snapped onto the planes of ``regions``."""
        vs = np.asarray(vs, np.float64)
        if isinstance(edges, tuple):
            ea, eb = edges
        else:
            edges = np.asarray(edges)
            ea, eb = edges[:, 0], edges[:, 1]
        z = snap_depths(vs[:, 2], regions.planes,
                        PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
        return cls(x=np.ascontiguousarray(vs[:, 0]), y=np.ascontiguousarray(vs[:, 1]), z=z,
                   scalar=np.asarray(scalar, np.float64),
                   tets=np.asarray(tets).astype(index, copy=False),
                   tet_edges=np.asarray(tet_edges).astype(index, copy=False).reshape(-1),
                   ea=np.asarray(ea).astype(index, copy=False),
                   eb=np.asarray(eb).astype(index, copy=False), tet_sign=tet_sign,
                   tets_t=None if tets_t is None else np.asarray(tets_t).astype(index, copy=False))

    @property
    def n_tets(self) -> int:
        return len(self.tets)

    @property
    def edges(self) -> np.ndarray:
        """(e, 2) int64: the edge ends as one array (a copy)."""
        return np.column_stack([self.ea, self.eb]).astype(np.int64)


def project(mesh, view, regions, field=None, *, index=np.int64):
    """``(field name, ProjectedMesh)`` of ``mesh`` seen from ``view``, depths
    snapped onto the planes of ``regions``."""
    name, scalar = mesh.scalar(field)
    km = kernel_mesh(mesh, index)
    # view space (x, y, depth) has det(basis) = -1: positive tets turn negative
    tet_sign = int(np.sign(np.linalg.det(view.basis))) if km.positive else None
    pm = ProjectedMesh.from_arrays(view.project(mesh.points), scalar, km.tets, km.tet_edges,
                                   (km.ea, km.eb), regions, tet_sign=tet_sign, index=index,
                                   tets_t=km.tets_t)
    return name, pm


def share_kernel_mesh(src, dst) -> None:
    """Let the kernels reuse ``src``'s per-mesh arrays for ``dst``, a mesh with the
    same points and tets (another time step's fields): re-slicing a step then
    costs what slicing costs, not the set-up of a new mesh."""
    if src in _CACHE and dst not in _CACHE:
        _CACHE[dst] = dict(_CACHE[src])
