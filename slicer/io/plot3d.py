"""PLOT3D whole-file binary grids (``*xyz.bin`` + ``*q.bin``) through VTK's
``vtkMultiBlockPLOT3DReader``, with the scalar fields VTK derives from the Q
file (Density, Pressure, VelocityMagnitude, ...) selectable by name, and every
hexahedron split into 5 tetrahedra (VTK's alternating, conforming
decomposition, done in NumPy by :func:`.structured.hex_split`) or 6 (Kuhn
split along the v0-v6 diagonal, ``tets_per_hex=6``); ``stride=K`` keeps every
K-th grid point along each axis.

Every malformed input raises :class:`~slicer.errors.MeshError` naming the file.
Files are validated (header dimensions against the file size, record
markers, Q dimensions against the grid) *before* VTK sees them, because VTK can
crash on inconsistent PLOT3D files. Parsed meshes are cached per process on
(path, mtime, size, options), so repeated loads are free.

The conventions for degenerate cells are those of :meth:`TetMesh.from_arrays`:
zero-volume tets are dropped and counted in ``n_degenerate``; ``n_tets`` counts
the tets that are kept.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..model.edge_table import blocks, index_dtype
from ..errors import FieldError, MeshError, SlicerWarning
from ..memory import check_fits
from ..model.mesh import TetMesh
from ._files import stat_file
from .structured import check_stride, grid_bytes, hex_split, stride_ids, strided_ids

#: VTK's PLOT3D function codes of the scalar fields it derives from a Q file
#: (``vtkMultiBlockPLOT3DReader::AddFunction``). Density and StagnationEnergy
#: are Q's own arrays and are always present. Vector functions (Velocity,
#: Vorticity, Momentum, PressureGradient, StrainRate) are not scalar fields;
#: their magnitudes are VelocityMagnitude and VorticityMagnitude.
PLOT3D_SCALARS = {
    "Density": 100,
    "Pressure": 110,
    "PressureCoefficient": 111,
    "MachNumber": 112,
    "SoundSpeed": 113,
    "Temperature": 120,
    "Enthalpy": 130,
    "KineticEnergy": 144,
    "VelocityMagnitude": 153,
    "StagnationEnergy": 163,
    "Entropy": 170,
    "Swirl": 184,
    "VorticityMagnitude": 211,
}

#: Largest grid accepted (points); beyond it int32 ids overflow in VTK.
_MAX_POINTS = 2 ** 31 - 1


@dataclass(frozen=True)
class Plot3DLayout:
    """The binary layout of a PLOT3D grid file, as validated from its size.

    Attributes
    ----------
    dims : (3,) tuple of int
        ``(ni, nj, nk)``; point ``(i, j, k)`` is ``i + ni * (j + nj * k)``.
    byte_order : str
        ``">"`` (big-endian, the classic layout) or ``"<"``.
    byte_count : bool
        Fortran record markers around each record.
    multi_grid : bool
        A leading grid count (which must be 1).
    precision : int
        4 (float32) or 8 (float64).
    iblank : bool
        An int32 IBLANK array follows the coordinates.
    """

    dims: tuple
    byte_order: str = ">"
    byte_count: bool = False
    multi_grid: bool = False
    precision: int = 4
    iblank: bool = False

    @property
    def n_points(self) -> int:
        return self.dims[0] * self.dims[1] * self.dims[2]

    @property
    def header_bytes(self) -> int:
        """Bytes before the coordinates of the grid file."""
        if self.byte_count:
            return (12 if self.multi_grid else 0) + 20 + 4
        return (4 if self.multi_grid else 0) + 12

    @property
    def xyz_bytes(self) -> int:
        """Exact size of the grid file."""
        data = self.n_points * (3 * self.precision + (4 if self.iblank else 0))
        return self.header_bytes + data + (4 if self.byte_count else 0)

    @property
    def q_header_bytes(self) -> int:
        """Bytes before the five Q arrays."""
        rec = 4 * self.precision
        if self.byte_count:
            return (12 if self.multi_grid else 0) + 20 + rec + 8 + 4
        return (4 if self.multi_grid else 0) + 12 + rec

    @property
    def q_bytes(self) -> int:
        """Smallest valid size of the Q file (trailing bytes are ignored, as VTK does)."""
        return self.q_header_bytes + 5 * self.n_points * self.precision \
            + (4 if self.byte_count else 0)


def plot3d_layout(xyz_path) -> Plot3DLayout:
    """Find the layout of a PLOT3D grid file from its header and size.

    Tries both byte orders, with and without Fortran record markers, single-
    and multi-grid (one grid), float32 and float64, with and without IBLANK,
    and accepts the layout whose exact size matches the file (3-D grids only).

    Raises
    ------
    MeshError
        No layout matches (truncated or not a PLOT3D grid), the grid has fewer
        than 2 points along an axis, or it has more than one grid.
    """
    path = Path(xyz_path)
    size = stat_file(path).st_size
    with open(path, "rb") as f:
        head = f.read(40)
    if size < 12 or len(head) < 12:
        raise MeshError(f"not a PLOT3D grid file: only {size} bytes", path=path)
    found, seen = [], []
    for bo in (">", "<"):
        for bc in (False, True):
            for mg in (False, True):
                dims = _header_dims(head, bo, bc, mg)
                if dims is None:
                    continue
                ngrid, dims = dims
                seen.append((bo, bc, mg, ngrid, dims))
                if ngrid != 1 or min(dims) < 1:
                    continue
                for prec in (4, 8):
                    for ib in (False, True):
                        lay = Plot3DLayout(tuple(dims), bo, bc, mg, prec, ib)
                        if lay.n_points > _MAX_POINTS or lay.xyz_bytes != size:
                            continue
                        if bc and not _markers_ok(path, lay):
                            continue
                        found.append(lay)
    if not found:
        multi = [s for s in seen if s[2] and s[3] > 1 and min(s[4]) >= 1
                 and s[3] < 10_000]
        if multi and multi[0][0] == ">":
            raise MeshError(f"multi-grid PLOT3D files are not supported "
                            f"({multi[0][3]} grids)", path=path)
        ni, nj, nk = (int.from_bytes(head[i:i + 4], "big", signed=True) for i in (0, 4, 8))
        n = ni * nj * nk
        raise MeshError(
            f"not a PLOT3D grid file that matches its size: as a big-endian whole-file "
            f"grid its header says {ni} x {nj} x {nk} points, which needs {12 + 12 * n:,} "
            f"bytes (float32; {12 + 16 * n:,} with IBLANK), but the file has {size:,} "
            "bytes (truncated, or another layout); little-endian, Fortran-record and "
            "double-precision layouts were tried too", path=path)
    lay = found[0]
    if min(lay.dims) < 2:
        raise MeshError(f"the grid is {lay.dims[0]} x {lay.dims[1]} x {lay.dims[2]} points: "
                        "it has no 3-D cells (each dimension must be at least 2)", path=path)
    return lay


def _header_dims(head, bo, bc, mg):
    """(ngrid, [ni, nj, nk]) read from a grid/Q header under one layout, or None."""
    i4 = np.dtype(bo + "i4")
    try:
        if bc:
            if mg:
                m0, ng, m1 = np.frombuffer(head, i4, 3, 0)
                if m0 != 4 or m1 != 4:
                    return None
                m2, a, b, c, m3 = np.frombuffer(head, i4, 5, 12)
            else:
                ng = 1
                m2, a, b, c, m3 = np.frombuffer(head, i4, 5, 0)
            if m2 != 12 or m3 != 12:
                return None
        else:
            if mg:
                ng, a, b, c = np.frombuffer(head, i4, 4, 0)
            else:
                ng = 1
                a, b, c = np.frombuffer(head, i4, 3, 0)
    except ValueError:  # header shorter than the layout needs
        return None
    return int(ng), [int(a), int(b), int(c)]


def _markers_ok(path, lay):
    """Check the record markers around the coordinates record."""
    data = lay.xyz_bytes - lay.header_bytes - 4
    i4 = np.dtype(lay.byte_order + "i4")
    with open(path, "rb") as f:
        f.seek(lay.header_bytes - 4)
        m0 = np.frombuffer(f.read(4), i4)[0]
        f.seek(lay.xyz_bytes - 4)
        m1 = np.frombuffer(f.read(4), i4)[0]
    return m0 == data and m1 == data


def _check_q(q_path, lay):
    """Validate a Q file against the grid's layout (before VTK reads it)."""
    q_path = Path(q_path)
    size = stat_file(q_path).st_size
    with open(q_path, "rb") as f:
        head = f.read(40)
    got = _header_dims(head, lay.byte_order, lay.byte_count, lay.multi_grid)
    if got is None:
        raise MeshError("not a PLOT3D solution (Q) file in the grid's layout (bad header or "
                        "record markers)", path=q_path)
    ngrid, dims = got
    if ngrid != 1 or tuple(dims) != tuple(lay.dims):
        grids = "" if ngrid == 1 else f" ({ngrid} grids)"
        raise MeshError(f"Q file is for a {' x '.join(map(str, dims))} grid{grids} but the "
                        f"grid file is {' x '.join(map(str, lay.dims))}", path=q_path)
    if size < lay.q_bytes:
        raise MeshError(f"truncated Q file: a {' x '.join(map(str, lay.dims))} grid needs "
                        f"{lay.q_bytes:,} bytes (header and 5 arrays), the file has {size:,}",
                        path=q_path)
    if lay.byte_count:
        i4 = np.dtype(lay.byte_order + "i4")
        want = 5 * lay.n_points * lay.precision
        with open(q_path, "rb") as f:
            f.seek(lay.q_header_bytes - 4)
            m0 = np.frombuffer(f.read(4), i4)[0]
        if m0 != want:
            raise MeshError(f"Q file record marker says {m0} bytes, expected {want}",
                            path=q_path)


def q_path_for(xyz_path) -> Path:
    """The Q file that goes with a grid file: ``*xyz.bin`` -> ``*q.bin``, ``*.xyz`` -> ``*.q``."""
    p = Path(xyz_path)
    name = p.name
    if name.lower().endswith("xyz.bin"):
        return p.with_name(name[:-7] + ("Q.BIN" if name.endswith("XYZ.BIN") else "q.bin"))
    if p.suffix.lower() == ".xyz":
        return p.with_suffix(".q")
    raise MeshError("not a PLOT3D grid file name (*xyz.bin or *.xyz)", path=p)


def read_plot3d_arrays(xyz_path, q_path=None) -> dict:
    """The raw arrays of a PLOT3D grid and Q file, parsed with NumPy (no VTK).

    This is the independent reference the tests compare VTK's reader with,
    and the input of :func:`slicer.datasets.refine_plot3d`.

    Returns
    -------
    dict
        ``layout`` (:class:`Plot3DLayout`), ``xyz`` (n, 3) float64, ``iblank``
        (n,) int32 or None, ``q`` (n, 5) float64 [rho, rho u, rho v, rho w, e0]
        and ``properties`` (4,) float64 [fsmach, alpha, re, time].
    """
    lay = plot3d_layout(xyz_path)
    q_path = q_path_for(xyz_path) if q_path is None else Path(q_path)
    _check_q(q_path, lay)
    n, f = lay.n_points, np.dtype(lay.byte_order + ("f4" if lay.precision == 4 else "f8"))
    xyz = np.fromfile(xyz_path, f, 3 * n, offset=lay.header_bytes).reshape(3, n).T
    iblank = None
    if lay.iblank:
        iblank = np.fromfile(xyz_path, lay.byte_order + "i4", n,
                             offset=lay.header_bytes + 3 * n * lay.precision)
    props_at = lay.q_header_bytes - 4 * lay.precision - (8 if lay.byte_count else 0)
    props = np.fromfile(q_path, f, 4, offset=props_at)
    q = np.fromfile(q_path, f, 5 * n, offset=lay.q_header_bytes).reshape(5, n).T
    return {"layout": lay, "xyz": xyz.astype(np.float64), "iblank": iblank,
            "q": q.astype(np.float64), "properties": props.astype(np.float64)}


def write_plot3d(xyz_path, q_path, dims, xyz, q, properties=(0.0, 0.0, 0.0, 0.0), *,
                 iblank=None, byte_order=">", byte_count=False, precision=4):
    """Write a whole-file, single-grid PLOT3D grid and Q file.

    Parameters
    ----------
    xyz_path, q_path : str or path
    dims : (3,) int
        ``(ni, nj, nk)``.
    xyz : (n, 3) float
        Points, ``i`` fastest.
    q : (n, 5) float
        rho, rho u, rho v, rho w, e0.
    properties : (4,) float
        fsmach, alpha, re, time.
    iblank : (n,) int, optional
    byte_order : {">", "<"}
    byte_count : bool
        Write Fortran record markers.
    precision : {4, 8}
    """
    ni, nj, nk = (int(d) for d in dims)
    n = ni * nj * nk
    f = np.dtype(byte_order + ("f4" if precision == 4 else "f8"))
    i4 = np.dtype(byte_order + "i4")

    def record(fh, payload):
        if byte_count:
            fh.write(np.array([len(payload)], i4).tobytes())
        fh.write(payload)
        if byte_count:
            fh.write(np.array([len(payload)], i4).tobytes())

    xyz = np.asarray(xyz, np.float64).reshape(n, 3)
    with open(xyz_path, "wb") as fh:
        record(fh, np.array([ni, nj, nk], i4).tobytes())
        body = xyz.T.astype(f).tobytes()
        if iblank is not None:
            body += np.asarray(iblank).astype(i4).tobytes()
        record(fh, body)
    q = np.asarray(q, np.float64).reshape(n, 5)
    with open(q_path, "wb") as fh:
        record(fh, np.array([ni, nj, nk], i4).tobytes())
        record(fh, np.asarray(properties, np.float64).astype(f).tobytes())
        record(fh, q.T.astype(f).tobytes())


def read_plot3d(xyz_path, q_path=None, *, field=None, fields=None, tets_per_hex=5,
                weld_seams=True, cache=True, stride=1, **extra) -> TetMesh:
    """Read a PLOT3D grid + solution as a tetrahedral mesh, through VTK.

    Parameters
    ----------
    xyz_path : str or path
        The grid file (``*xyz.bin``).
    q_path : str or path, optional
        The solution file; default: :func:`q_path_for` ``(xyz_path)``.
    field : str, optional
        A field that must be present; it becomes the mesh's first field. A
        field with NaN/inf values raises the mesh's NaN error (others with
        non-finite values are left out, with a warning that names them).
    fields : sequence of str, optional
        The derived scalar fields to compute (default: all of
        :data:`PLOT3D_SCALARS`).
    tets_per_hex : {5, 6}
        5: VTK's alternating conforming split (``vtkDataSetTriangleFilter``);
        6: the Kuhn split along each hex's v0-v6 diagonal.
    weld_seams : bool
        Merge the last grid plane onto the first along an axis where the two
        coincide exactly (an O-grid seam, as in the LOX post); field values of
        a welded point are the mean of its two copies (equal for Q's own
        arrays; VTK's one-sided derivatives, e.g. Swirl, differ).
    cache : bool
        Keep the mesh in the per-process cache (keyed on path, mtime, size and
        options).
    stride : int
        Keep every ``stride``-th grid point along each axis (1: all).
    **extra
        Any other option raises a :class:`MeshError` naming it.

    Returns
    -------
    TetMesh
        Points where IBLANK is 0 (holes) and every tet touching one are left
        out; negative IBLANK (overset interface points) are ordinary points.
    """
    xyz_path = Path(xyz_path)
    if extra:
        raise MeshError(f"unknown PLOT3D reader options {sorted(extra)} (known: field, "
                        "fields, tets_per_hex, weld_seams, stride)", path=xyz_path)
    stride = check_stride(stride, xyz_path)
    q_path = q_path_for(xyz_path) if q_path is None else Path(q_path)
    if tets_per_hex not in (5, 6):
        raise MeshError(f"tets_per_hex must be 5 or 6, got {tets_per_hex!r}", path=xyz_path)
    names = tuple(PLOT3D_SCALARS) if fields is None else tuple(fields)
    unknown = [n for n in names + ((field,) if field else ()) if n not in PLOT3D_SCALARS]
    if unknown:
        raise FieldError(f"no PLOT3D field {unknown[0]!r}; fields are: "
                         f"{', '.join(PLOT3D_SCALARS)}", path=xyz_path)
    if field is not None and field not in names:
        names = names + (field,)
    sx = stat_file(xyz_path)
    if not q_path.exists():
        raise MeshError(f"the PLOT3D solution (Q) file for {xyz_path.name} is missing",
                        path=q_path)
    sq = stat_file(q_path)
    read = _read_plot3d_cached if cache else _read_plot3d_cached.__wrapped__
    return read(str(xyz_path.resolve()), str(q_path.resolve()),
                (sx.st_mtime_ns, sx.st_size, sq.st_mtime_ns, sq.st_size),
                field, names, int(tets_per_hex), bool(weld_seams), stride)


@lru_cache(maxsize=8)
def _read_plot3d_cached(xyz_path, q_path, _stamp, field, names, tets_per_hex, weld_seams,
                        stride=1):
    lay = plot3d_layout(xyz_path)
    _check_q(q_path, lay)
    dims = lay.dims
    new_dims = stride_ids(dims, stride)[0]
    check_fits(grid_bytes(new_dims, tets_per_hex, len(names)) + lay.n_points * 8 * len(names),
               f"the PLOT3D grid {dims[0]} x {dims[1]} x {dims[2]}"
               + (f" (stride {stride}: {new_dims[0]} x {new_dims[1]} x {new_dims[2]})"
                  if stride > 1 else ""), error=MeshError,
               hint="load it with a --stride of 2 or more (mesh.stride in a scene)")
    points, values, iblank = _vtk_plot3d(xyz_path, q_path, lay, names)
    if stride > 1:
        dims, axes = stride_ids(dims, stride)
        keep = strided_ids(lay.dims, axes)
        points = points[keep]
        values = {k: v[keep] for k, v in values.items()}
        iblank = None if iblank is None else iblank[keep]
    tets = hex_tets(dims, tets_per_hex, points)
    whole = True
    if iblank is not None and (iblank == 0).any():
        whole = False
        hole = iblank == 0
        keep = ~hole[tets].any(axis=1)
        warnings.warn(f"{xyz_path}: {int((~keep).sum())} tets touch IBLANK=0 (hole) points "
                      "and are left out", SlicerWarning, stacklevel=3)
        tets = tets[keep]
    if weld_seams:
        n_before = len(points)
        points, tets, values = weld_grid_seams(dims, points, tets, values)
        whole = whole and len(points) == n_before
    ordered = {}
    if field is not None:
        ordered[field] = values[field]
    omitted = []
    for name in names:
        if name in ordered:
            continue
        if np.isfinite(values[name]).all():
            ordered[name] = values[name]
        else:
            omitted.append(name)
    if omitted:
        warnings.warn(f"{xyz_path}: fields with NaN or infinite values left out: "
                      f"{', '.join(omitted)} (request one with field=/--field to see where)",
                      SlicerWarning, stacklevel=3)
    mesh = TetMesh.from_arrays(points, tets, ordered, source=xyz_path)
    if whole and mesh.n_degenerate == 0:  # every hex's tets: the edge table follows the grid
        mesh = dataclasses.replace(mesh, grid=(tuple(dims), int(tets_per_hex)))
    return mesh


def _vtk_plot3d(xyz_path, q_path, lay, names):
    """Read a validated grid/Q pair with vtkMultiBlockPLOT3DReader.

    Returns (points (n, 3) float64, {name: (n,) float64}, iblank (n,) or None).
    """
    import pyvista as pv
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOParallel import vtkMultiBlockPLOT3DReader

    r = vtkMultiBlockPLOT3DReader()
    r.SetXYZFileName(str(xyz_path))
    r.SetQFileName(str(q_path))
    # the layout was validated above; tell VTK exactly what it is
    r.AutoDetectFormatOff()
    r.SetBinaryFile(1)
    r.SetByteOrder(0 if lay.byte_order == ">" else 1)
    r.SetHasByteCount(int(lay.byte_count))
    r.SetMultiGrid(int(lay.multi_grid))
    r.SetDoublePrecision(int(lay.precision == 8))
    r.SetIBlanking(int(lay.iblank))
    r.SetTwoDimensionalGeometry(0)
    for name in names:
        if name not in ("Density", "StagnationEnergy"):
            r.AddFunction(PLOT3D_SCALARS[name])
    from .vtk_log import errors_text, vtk_messages
    with vtk_messages(xyz_path) as caught:
        r.Update()
    out = r.GetOutput()
    grid = out.GetBlock(0) if out is not None and out.GetNumberOfBlocks() else None
    if grid is None or grid.GetNumberOfPoints() != lay.n_points:
        why = errors_text(caught)
        raise MeshError(f"VTK's PLOT3D reader failed{': ' + why if why else ''}",
                        path=xyz_path)
    points = vtk_to_numpy(grid.GetPoints().GetData()).astype(np.float64)
    pd = grid.GetPointData()
    values = {}
    for name in names:
        arr = pd.GetArray(name)
        if arr is None:
            raise MeshError(f"VTK did not compute the PLOT3D field {name!r}", path=xyz_path)
        values[name] = vtk_to_numpy(arr).astype(np.float64)
    ib = pd.GetArray("IBlank")
    iblank = None if ib is None else vtk_to_numpy(ib).astype(np.int32)
    return points, values, iblank


def hex_tets(dims, tets_per_hex=5, points=None) -> np.ndarray:
    """Tetrahedra of a structured grid's hexahedra (:func:`.structured.hex_split`).

    Parameters
    ----------
    dims : (3,) int
        ``(ni, nj, nk)``; point ``(i, j, k)`` is ``i + ni * (j + nj * k)``.
    tets_per_hex : {5, 6}
        5: VTK's alternating split (the split alternates with cell parity so
        neighbouring hexes share face diagonals: conforming), the tets and
        vertex order ``vtkDataSetTriangleFilter`` gives; 6: the Kuhn split
        along each hex's v0-v6 diagonal (conforming too).
    points : ignored
        (Kept for callers of the former VTK-based split.)

    Returns
    -------
    (m, 4) int32 (int64 beyond 2^31 points)
        ``tets_per_hex`` tets per hex, hex-major, in VTK's cell order
        (orientation is fixed later by :meth:`TetMesh.from_arrays`).
    """
    if tets_per_hex not in (5, 6):
        raise MeshError(f"tets_per_hex must be 5 or 6, got {tets_per_hex!r}")
    return hex_split(dims, tets_per_hex)


def weld_grid_seams(dims, points, tets, values):
    """Merge grid planes that coincide with the opposite plane (O-grid seams).

    For each axis whose last plane of points equals its first exactly, the
    last plane's points are replaced by the first's in ``tets`` and removed;
    field values of a welded point become the mean of its two copies.

    Parameters
    ----------
    dims : (3,) int
    points : (n, 3) float
    tets : (m, 4) int
    values : dict of str to (n,) float

    Returns
    -------
    points : (n', 3) float64
    tets : (m, 4) int32 (int64 beyond 2^31 points)
    values : dict of str to (n',) float64
    """
    ni, nj, nk = (int(d) for d in dims)
    grid = np.arange(ni * nj * nk).reshape(nk, nj, ni)  # [k, j, i]
    target = np.arange(ni * nj * nk)
    for axis in (2, 1, 0):  # i, j, k
        if grid.shape[axis] < 3:
            continue
        first = np.take(grid, 0, axis=axis).ravel()
        last = np.take(grid, -1, axis=axis).ravel()
        if np.array_equal(points[first], points[last]):
            target[last] = target[first]
    if np.array_equal(target, np.arange(target.size)):
        return points, tets, values
    while not np.array_equal(target[target], target):  # corners shared by two seams
        target = target[target]
    welded = target != np.arange(target.size)
    keep = ~welded
    new_id = np.cumsum(keep) - 1
    out = {}
    for name, v in values.items():
        acc = np.zeros(target.size)
        cnt = np.zeros(target.size)
        np.add.at(acc, target, v)
        np.add.at(cnt, target, 1.0)
        out[name] = (acc / np.maximum(cnt, 1))[keep]
    new_id = new_id[target].astype(index_dtype(int(keep.sum())))
    renumbered = np.empty(tets.shape, new_id.dtype)
    for s, e in blocks(len(tets)):
        renumbered[s:e] = new_id[tets[s:e]]
    return points[keep], renumbered, out


