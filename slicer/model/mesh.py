"""The tetrahedral mesh model: validated arrays plus derived data computed once.

Pure NumPy; loading from files lives in :mod:`slicer.io`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field as dc_field
from functools import cached_property
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from ..constants import DEGENERATE_VOLUME_RTOL
from .edge_table import LOCAL_EDGES, blocks, edge_table, index_dtype
from ..errors import FieldError, MeshError, SlicerWarning
from ..types import ArrayLike

if TYPE_CHECKING:
    from .bricks import Bricks

#: (Re-exported) the six edges of a tetrahedron as pairs of local vertex indices:
#: column ``j`` of :attr:`TetMesh.tet_edges` is edge ``LOCAL_EDGES[j]``.
LOCAL_EDGES = LOCAL_EDGES


#: Tets per block of the geometric passes (each holds about 200 bytes a tet).
GEOMETRY_BLOCK = 1 << 16


def signed_volumes(points, tets):
    """Signed volume of each tetrahedron (in blocks of tets: no (m, 4, 3) temporary).

    Parameters
    ----------
    points : (n, 3) float
    tets : (m, 4) int

    Returns
    -------
    volumes : (m,) float
        ``det[b - a, c - a, d - a] / 6``; positive for positively oriented tets.
    """
    tets = np.asarray(tets)
    out = np.empty(len(tets))
    for s, e in blocks(len(tets), GEOMETRY_BLOCK):
        p = points[tets[s:e]]
        a = p[:, 1] - p[:, 0]
        b = p[:, 2] - p[:, 0]
        c = p[:, 3] - p[:, 0]
        out[s:e] = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    return out


def _longest_edges(points, tets):
    """(m,) float64: length of each tet's longest edge (in blocks)."""
    out = np.zeros(len(tets))
    for s, e in blocks(len(tets), GEOMETRY_BLOCK):
        p = points[tets[s:e]]
        longest = out[s:e]
        for i, j in LOCAL_EDGES:
            np.maximum(longest, np.linalg.norm(p[:, j] - p[:, i], axis=1), out=longest)
    return out


def _out_of_range(t, n):
    """Ids of the cells of ``t`` that index outside ``[0, n)`` (in blocks)."""
    bad = [np.flatnonzero((t[s:e].min(axis=1) < 0) | (t[s:e].max(axis=1) >= n)) + s
           for s, e in blocks(len(t))]
    return np.concatenate(bad).astype(np.int64)


def _check_cells(points, t, drop_invalid):
    """Per block of cells: ids of the cells that repeat a vertex and of the
    zero-volume ones (among the others), and the negatively oriented mask."""
    from ..progress import bar
    repeated, degenerate = [], []
    neg = np.zeros(len(t), bool)
    with bar(len(t), "checking cells", "tet") as pb:
        for s, e in blocks(len(t), GEOMETRY_BLOCK):
            _check_block(points, t, s, e, repeated, degenerate, neg)
            pb.update(e - s)
    return (np.concatenate(repeated).astype(np.int64),
            np.concatenate(degenerate).astype(np.int64), neg)


def _check_block(points, t, s, e, repeated, degenerate, neg):
    """Cells ``s .. e - 1`` of :func:`_check_cells` (appends and fills in place)."""
    tb = t[s:e]
    st = np.sort(tb, axis=1)
    rep = (st[:, 1:] == st[:, :-1]).any(axis=1)
    vol = signed_volumes(points, tb)
    longest = _longest_edges(points, tb)
    deg = ~rep & (np.abs(vol) <= DEGENERATE_VOLUME_RTOL * longest ** 3)
    repeated.append(np.flatnonzero(rep) + s)
    degenerate.append(np.flatnonzero(deg) + s)
    neg[s:e] = vol < 0


def _units(units, fields):
    """Read-only ``{field: units}`` of the ``units`` that name a field (non-empty text)."""
    out = {str(k): str(v).strip() for k, v in (units or {}).items()
           if str(k) in fields and v is not None and str(v).strip()}
    return MappingProxyType(out)


@dataclass(frozen=True, eq=False)
class TetMesh:
    """A validated tetrahedral mesh with named scalar point fields.

    Build one with :meth:`from_arrays` (or :func:`slicer.io.load_mesh`), which
    validates; the constructor itself trusts its arguments.

    Attributes
    ----------
    points : (n, 3) float64
        Vertex positions, world units.
    tets : (m, 4) int32 or int64
        Vertex indices of each tetrahedron, positively oriented: int32 when the
        point ids fit (:func:`~slicer.model.edge_table.index_dtype`), else int64.
    fields : mapping of str to (n,) float64
        Named scalar point fields (read-only arrays).
    n_degenerate : int
        Number of zero-volume cells dropped on construction.
    dropped_cells : (k,) int64
        Input ids of the dropped cells.
    source : str
        Where the mesh came from (a path, a dataset name or ``"arrays"``).
    positive : bool or None
        Every tet is known to be positively oriented (meshes built by
        :meth:`from_arrays` with ``orient``); None: not known.
    grid : ((3,) int, int) or None
        ``(dims, tets_per_hex)`` when the tets are exactly a structured grid's
        hexes split by :func:`slicer.io.structured.hex_split` (any vertex
        order): the edge table then follows from the grid.
    units : mapping of str to str
        The units of the fields that have them (``{"rho": "kg/m^3"}``): read from
        a file's arrays (VTK's ``UNITS_LABEL``), or given; the colour legend shows
        them.
    """

    points: np.ndarray
    tets: np.ndarray
    fields: Mapping[str, np.ndarray] = dc_field(default_factory=dict)
    n_degenerate: int = 0
    dropped_cells: np.ndarray = dc_field(default_factory=lambda: np.zeros(0, np.int64))
    source: str = "arrays"
    positive: bool | None = None
    grid: tuple | None = None
    units: Mapping[str, str] = dc_field(default_factory=dict)

    # ------------------------------------------------------------------ build
    @classmethod
    def from_arrays(cls, points: ArrayLike, tets: ArrayLike,
                    fields: Mapping[str, ArrayLike] | None = None, *, source: str = "arrays",
                    drop_degenerate: bool = True, drop_invalid: bool = False,
                    orient: bool = True, units: Mapping[str, str] | None = None) -> TetMesh:
        """Validate raw arrays and build a mesh.

        Parameters
        ----------
        points : (n, 3) float
        tets : (m, 4) int
        fields : mapping of str to (n,) float, optional
        source : str
            Name shown in error messages.
        drop_degenerate : bool
            Drop zero-volume cells (reported in :attr:`n_degenerate`); if False
            they raise a :class:`MeshError`.
        drop_invalid : bool
            Drop cells with a repeated vertex instead of raising.
        orient : bool
            Reorder the vertices of negatively oriented cells (swap 2 and 3).
        units : mapping of str to str, optional
            Units of some fields (:attr:`units`); names that are not fields are ignored.

        Raises
        ------
        MeshError
            Empty mesh, wrong shapes, NaN/inf coordinates or scalars,
            out-of-range indices, repeated vertices, degenerate cells.
        """
        path = None if source == "arrays" else source
        pts = np.asarray(points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise MeshError(f"points must have shape (n, 3), got {pts.shape}", path=path)
        if not np.issubdtype(pts.dtype, np.number):
            raise MeshError(f"points must be numeric, got dtype {pts.dtype}", path=path)
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        if len(pts) == 0:
            raise MeshError("mesh is empty: no points", path=path)
        bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
        if bad.size:
            raise MeshError(f"{bad.size} points have NaN or infinite coordinates "
                            f"(points {', '.join(map(str, bad[:10]))})", path=path)

        t = np.asarray(tets)
        if t.ndim != 2 or t.shape[1] != 4:
            raise MeshError(f"tets must have shape (m, 4), got {t.shape}", path=path)
        if len(t) == 0:
            raise MeshError("mesh is empty: no tetrahedra", path=path)
        if not np.issubdtype(t.dtype, np.integer):
            if np.issubdtype(t.dtype, np.floating) and np.all(np.isfinite(t)) \
                    and np.all(t == np.round(t)):
                t = t.astype(np.int64)
            else:
                raise MeshError(f"tet indices must be integers, got dtype {t.dtype}", path=path)
        out = _out_of_range(t, len(pts))
        if out.size:
            raise MeshError(f"{out.size} cells index points outside [0, {len(pts) - 1}]",
                            cells=out, path=path)
        given = t
        t = np.ascontiguousarray(t, dtype=index_dtype(len(pts)))  # int32 when it fits

        repeated, degenerate, neg = _check_cells(pts, t, drop_invalid)
        keep = np.ones(len(t), bool)
        if repeated.size:
            if not drop_invalid:
                raise MeshError(f"{repeated.size} cells repeat a vertex (pass drop_invalid=True "
                                "to drop them)", cells=repeated, path=path)
            keep[repeated] = False
        if degenerate.size:
            if not drop_degenerate:
                raise MeshError(f"{degenerate.size} cells have zero volume", cells=degenerate,
                                path=path)
            keep[degenerate] = False
        dropped = np.flatnonzero(~keep)
        if dropped.size == len(t):
            raise MeshError(f"mesh is empty: all {len(t)} cells are degenerate or invalid",
                            path=path)
        if dropped.size:
            warnings.warn(f"{source}: dropped {degenerate.size} zero-volume and "
                          f"{repeated.size if drop_invalid else 0} invalid cells "
                          f"of {len(t)}", SlicerWarning, stacklevel=2)
            t = t[keep]
            neg = neg[keep]
        if orient and neg.any():
            if t is given:
                t = t.copy()
            t[neg, 2], t[neg, 3] = t[neg, 3].copy(), t[neg, 2].copy()
        del neg, keep

        flds = {}
        for name, values in (fields or {}).items():
            v = np.asarray(values)
            if v.shape != (len(pts),):
                raise MeshError(f"field {name!r} must have shape ({len(pts)},), got {v.shape}",
                                path=path)
            if not np.issubdtype(v.dtype, np.number):
                raise MeshError(f"field {name!r} is not numeric (dtype {v.dtype})", path=path)
            v = np.array(v, dtype=np.float64)
            badv = np.flatnonzero(~np.isfinite(v))
            if badv.size:
                raise MeshError(f"field {name!r} has {badv.size} NaN or infinite values "
                                f"(points {', '.join(map(str, badv[:10]))})", path=path)
            v.flags.writeable = False
            flds[str(name)] = v
        pts.flags.writeable = False
        t.flags.writeable = False
        from ..memory import release_free_memory
        release_free_memory()
        return cls(points=pts, tets=t, fields=MappingProxyType(flds),
                   n_degenerate=int(dropped.size), dropped_cells=dropped.astype(np.int64),
                   source=str(source), positive=True if orient else None,
                   units=_units(units, flds))

    @classmethod
    def from_pyvista(cls, data: Any, *, cell_to_point: bool = False,
                     source: str | None = None) -> TetMesh:
        """A mesh from a pyvista/VTK dataset (an ``UnstructuredGrid``, any other
        dataset VTK can split into tetrahedra, a ``MultiBlock``): point arrays
        become fields (vectors as ``<name>_magnitude``); cell arrays only with
        ``cell_to_point`` (VTK's ``cell_data_to_point_data``)."""
        from ..io.interop import dataset_parts
        points, tets, fields, source, report = dataset_parts(data, source=source,
                                                             cell_to_point=cell_to_point)
        return cls.from_arrays(points, tets, fields, source=source, units=report["units"])

    def to_pyvista(self, field: str | None = None) -> Any:
        """A ``pyvista.UnstructuredGrid`` of the tetrahedra with every point field
        (or only ``field``), the first active: ``pl.add_volume(mesh.to_pyvista())``."""
        from ..io.interop import grid
        return grid(self, field)

    # --------------------------------------------------------------- queries
    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_tets(self) -> int:
        return len(self.tets)

    def field(self, name: str | None = None) -> np.ndarray:
        """The named point field, or the first one when ``name`` is None. A
        vector array ``u`` of a file is the field ``u_magnitude``: ``"u"``
        names it too.

        Raises
        ------
        FieldError
            The name does not exist (the message lists the ones that do), or
            the mesh has no fields.
        """
        if name is None:
            if not self.fields:
                raise FieldError("mesh has no point fields", path=self._path)
            return next(iter(self.fields.values()))
        return self.fields[self.field_name(name)]

    def field_name(self, name: str | None = None) -> str:
        """Resolve ``name`` (None means the first field) to an existing field name:
        a vector's name is its ``_magnitude``, and so is ``velocity:magnitude``."""
        if name is None:
            if not self.fields:
                raise FieldError("mesh has no point fields", path=self._path)
            return next(iter(self.fields))
        if name in self.fields:
            return name
        if f"{name}_magnitude" in self.fields:
            return f"{name}_magnitude"
        base, _, comp = str(name).rpartition(":")
        if base and f"{base}_magnitude" in self.fields:
            if comp == "magnitude":
                return f"{base}_magnitude"
            raise FieldError(f"no component {comp!r} of {base!r} here: this mesh holds the "
                             f"vector by its magnitude only ({base}_magnitude); a store "
                             "keeps the components", path=self._path)
        have = ", ".join(repr(n) for n in self.fields) or "none"
        raise FieldError(f"no point field {name!r}; fields are: {have}", path=self._path)

    def with_field(self, name: str, values: ArrayLike) -> TetMesh:
        """A copy of this mesh with one more (validated) point field."""
        new = TetMesh.from_arrays(self.points, self.tets, {name: values}, source=self.source)
        merged = dict(self.fields)
        merged[name] = new.fields[name]
        return TetMesh(self.points, self.tets, MappingProxyType(merged), self.n_degenerate,
                       self.dropped_cells, self.source, self.positive, self.grid, self.units)

    def field_units(self, name: str | None = None) -> str | None:
        """The units of field ``name`` (None: the first field), or None when unknown."""
        if not self.fields:
            return None
        return self.units.get(self.field_name(name))

    @property
    def _path(self):
        return None if self.source == "arrays" else self.source

    # ---------------------------------------------------------- derived data
    @cached_property
    def edge_table(self):
        """The mesh's :class:`~slicer.model.edge_table.EdgeTable` (built once: without a
        sort for structured grids, ``docs/performance.md``)."""
        from ..memory import release_free_memory
        from ..progress import bar
        with bar(self.n_tets, "edge table", "tet") as pb:
            table = edge_table(self.tets, self.n_points, progress=pb.update, grid=self.grid)
        release_free_memory()
        return table

    @property
    def edges(self) -> np.ndarray:
        """(e, 2) int: unique edges, ``edges[:, 0] < edges[:, 1]``, sorted (int32
        when the point ids fit, else int64)."""
        return self.edge_table.edges

    @property
    def tet_edges(self) -> np.ndarray:
        """(m, 6) int: the edge id of each tet's local edge ``LOCAL_EDGES[j]`` (int32
        when the edge ids fit, else int64)."""
        return self.edge_table.tet_edges()

    def bricks(self, tets_per_brick: int | None = None) -> "Bricks":
        """The mesh's :class:`~slicer.model.bricks.Bricks` of ``tets_per_brick`` tets
        (default :data:`~slicer.constants.BRICK_TETS`), built once per size and kept
        (the first level of the hierarchical z-regions, ``docs/design.md``)."""
        from .bricks import build_bricks
        from ..constants import BRICK_TETS
        b = BRICK_TETS if tets_per_brick is None else int(tets_per_brick)
        cache = self.__dict__.setdefault("_bricks", {})
        if b not in cache:
            cache[b] = build_bricks(self.points, self.tets, b)
        return cache[b]

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        """(e,) float64: Euclidean length of every edge."""
        e = self.edges
        out = np.empty(len(e))
        for s, t in blocks(len(e)):
            out[s:t] = np.linalg.norm(self.points[e[s:t, 1]] - self.points[e[s:t, 0]], axis=1)
        return out

    @cached_property
    def e_min(self) -> float:
        """Length of the shortest edge of the (kept) cells: the paper's e_min
        (computed once: every Nyquist count of a new view asks for it)."""
        if "edge_lengths" in self.__dict__:
            return float(self.edge_lengths.min())
        return self.edge_table.min_length(self.points)

    @cached_property
    def used_points(self) -> np.ndarray:
        """(n,) bool: points referenced by at least one tet."""
        used = np.zeros(self.n_points, bool)
        used[self.tets.ravel()] = True
        return used

    @cached_property
    def all_points_used(self) -> bool:
        """Whether every point is referenced by a tet (then :attr:`used_points`
        selects them all and need not be gathered)."""
        return bool(self.used_points.all())

    @cached_property
    def bounds(self) -> np.ndarray:
        """(3, 2) float64: ``[[xmin, xmax], [ymin, ymax], [zmin, zmax]]`` of used points."""
        p = self.points[self.used_points]
        return np.stack([p.min(axis=0), p.max(axis=0)], axis=1)

    @property
    def center(self) -> np.ndarray:
        """(3,) float64: the centre of :attr:`bounds`."""
        return self.bounds.mean(axis=1)

    @property
    def diagonal(self) -> float:
        """Length of the bounds' diagonal."""
        return float(np.linalg.norm(self.bounds[:, 1] - self.bounds[:, 0]))

    @cached_property
    def volumes(self) -> np.ndarray:
        """(m,) float64: volume of every tet (positive: cells are oriented)."""
        return np.abs(signed_volumes(self.points, self.tets))

    @property
    def volume(self) -> float:
        """Total volume of the mesh."""
        return float(self.volumes.sum())

    @property
    def nbytes(self) -> int:
        """Bytes of the mesh's own arrays (points, tets, fields)."""
        return int(self.points.nbytes + self.tets.nbytes
                   + sum(v.nbytes for v in self.fields.values()))

    def field_range(self, name: str | None = None) -> tuple[float, float]:
        """(min, max) of a field over the points used by cells."""
        v = self.field(name)[self.used_points]
        return float(v.min()), float(v.max())

    def scalar(self, field: str | None = None) -> tuple[str | None, np.ndarray]:
        """``(name, values)`` of the field slices carry: ``field``, else the first;
        a mesh without fields carries zeros (name None).

        Raises
        ------
        FieldError
            ``field`` is not a point field of the mesh.
        """
        if self.fields:
            name = self.field_name(field)
            return name, self.fields[name]
        if field is not None:
            self.field(field)  # raises FieldError
        return None, np.zeros(self.n_points)

    def scalar_range(self, field: str | None = None) -> tuple[float, float]:
        """(min, max) of the field slices carry (``field``, else the first);
        (0, 1) for a mesh without fields, whose slices carry zeros."""
        if not self.fields:
            return 0.0, 1.0
        return self.field_range(self.field_name(field))

    def __repr__(self):
        return (f"TetMesh(source={self.source!r}, n_points={self.n_points}, "
                f"n_tets={self.n_tets}, fields={list(self.fields)})")
