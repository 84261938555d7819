"""Volume meshes in the formats VTK has no reader for, through meshio: gmsh
``.msh`` (2.2 and 4.x, ASCII and binary), Medit ``.mesh``, Nastran, TetGen,
SU2, FLAC3D, UGRID, AVS-UCD, Netgen, Kratos, Abaqus ``.inp`` (told from AVS
UCD's ``.inp`` by its ``*`` keywords) (see ``docs/timeseries.md``).

meshio reads the file; :func:`slicer.io.pyvista.from_pyvista` converts it
(splitting hexahedra, wedges and pyramids into tetrahedra, dropping the 2-D
and 1-D cells gmsh files carry for their boundaries, checking every cell).
gmsh's bookkeeping arrays (``gmsh:dim_tags``, ``gmsh:physical``, ...) are not
fields.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from pathlib import Path

from ..errors import MeshError, SlicerWarning
from ..model.mesh import TetMesh

#: File suffixes read through meshio (those pyvista/VTK do not read).
MESHIO_SUFFIXES = (".msh", ".mesh", ".meshb", ".bdf", ".fem", ".nas", ".ele", ".node", ".su2",
                   ".f3grid", ".ugrid", ".avs", ".vol", ".vol.gz", ".med", ".h5m", ".mdpa",
                   ".post", ".post.gz", ".dato", ".dato.gz")


def is_meshio_file(path) -> bool:
    """Whether ``path`` has one of :data:`MESHIO_SUFFIXES`, or is an Abaqus
    ``.inp`` file (its first line a ``*`` keyword; AVS UCD's ``.inp`` files,
    which VTK reads, start with counts or ``#`` comments)."""
    name = Path(path).name.lower()
    return name.endswith(MESHIO_SUFFIXES) or (name.endswith(".inp") and is_abaqus(path))


def is_abaqus(path) -> bool:
    """Whether an ``.inp`` file's first non-blank line is an Abaqus keyword (``*``)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    for line in head.splitlines():
        if line.strip():
            return line.lstrip().startswith(b"*")
    return False


def read_meshio(path, *, cell_to_point=False) -> TetMesh:
    """Read a volume mesh with meshio (a ``.msh`` file is gmsh's or ANSYS's, by its start).

    Raises
    ------
    MeshError
        The file is missing, meshio cannot read it (its message, naming the
        file), or it has no 3-D cells.
    """
    from ..extras import require
    meshio = require("meshio", "formats", f"reading {Path(path).suffix or 'this'} files")

    from ._files import stat_file
    from .pyvista import from_pyvista

    path = Path(path)
    stat_file(path)
    fmt = None
    if path.suffix.lower() == ".msh":  # gmsh's start with $MeshFormat; ANSYS's do not
        with open(path, "rb") as f:
            fmt = "gmsh" if f.read(64).lstrip().startswith(b"$MeshFormat") else "ansys"
    if fmt == "gmsh":
        from .gmsh_check import check_gmsh
        check_gmsh(path)  # meshio trusts the counts: hangs and huge allocations otherwise
    _known_volume_types(meshio)
    printed = io.StringIO()  # meshio prints errors and warnings: they become ours
    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
            m = meshio.read(str(path), file_format=fmt)
    except ImportError as exc:  # e.g. MED and H5M files need h5py
        raise MeshError(f"reading this format needs {exc.name or exc} (the 'formats' "
                        "extra: pip install 'slicer[formats]')",
                        path=path) from None
    except (Exception, SystemExit) as exc:  # ReadError, ValueError, ...; ANSYS's exits
        said = " ".join(printed.getvalue().split())[:100]
        raise MeshError(f"meshio cannot read the file: {type(exc).__name__}: "
                        f"{str(exc)[:200]}" + (f" ({said})" if said else ""),
                        path=path) from None
    for line in printed.getvalue().splitlines():
        if line.strip():
            warnings.warn(f"{path}: meshio: {line.strip()}", SlicerWarning, stacklevel=2)
    from .pyvista import constant_density
    mesh = from_pyvista(_to_pyvista(m, path, gmsh=fmt == "gmsh"), source=str(path),
                        cell_to_point=cell_to_point)
    return constant_density(mesh, path)


def _known_volume_types(meshio):
    """meshio reads gmsh's 15-node wedges and 13-node pyramids but its table of
    dimensions lacks them (``KeyError: 'wedge15'``): they are 3D."""
    from meshio import _mesh
    for name in ("wedge12", "wedge15", "pyramid13", "hexahedron24"):
        _mesh.topological_dimension.setdefault(name, 3)


def _gmsh_cells(m):
    """gmsh's second-order cells meshio leaves in gmsh's node order, in VTK's:
    18-node wedges reordered; 14-node pyramids (no VTK type) as 13-node ones
    with the base centre's point id aside. Returns that id per cell (-1 for the
    others), or None."""
    import numpy as np
    from meshio import CellBlock

    from .higher_order import GMSH_PYRAMID14, GMSH_WEDGE18
    centre, any_centre = [], False
    for i, c in enumerate(m.cells):
        data = np.asarray(c.data)
        if c.type == "wedge18" and data.shape[1] == 18:
            m.cells[i] = CellBlock("wedge18", data[:, GMSH_WEDGE18])
        if c.type == "pyramid14" and data.shape[1] == 14:
            data = data[:, GMSH_PYRAMID14]
            m.cells[i] = CellBlock("pyramid13", data[:, :13])
            centre.append(data[:, 13])
            any_centre = True
        else:
            centre.append(np.full(len(data), -1, np.int64))
    return np.concatenate(centre) if any_centre else None


def _to_pyvista(m, path, gmsh=False):
    """meshio Mesh -> pyvista grid (gmsh's tags stay: :mod:`.cells` knows them as
    bookkeeping, never fields); its cell
    sets (gmsh's physical groups, ...) become the blocks :mod:`.cells` reports
    (meshio's own ``cell_sets_to_data`` fails on gmsh 4.1 files: their
    ``gmsh:bounding_entities`` set lists entity tags, not cells)."""
    import numpy as np
    import pyvista as pv

    from .cells import BLOCK_ARRAY, BLOCK_NAMES
    if not len(m.points) or not m.cells:
        raise MeshError("mesh is empty: no points or no cells", path=path)
    sizes = [len(c.data) for c in m.cells]
    block, names = _cell_set_blocks(m, sizes)
    m.cell_sets = {}
    centre = _gmsh_cells(m) if gmsh else None
    by_corners = _by_corners(m)
    try:
        grid = pv.from_meshio(m)
    except Exception as exc:  # unknown cell types, inconsistent arrays
        raise MeshError(f"cannot convert the mesh meshio read: {type(exc).__name__}: "
                        f"{str(exc)[:200]}", path=path) from None
    if centre is not None and grid.n_cells == len(centre):
        from .higher_order import BASE_CENTRE
        grid.cell_data[BASE_CENTRE] = centre
    if names and grid.n_cells == len(block):
        grid.cell_data[BLOCK_ARRAY] = block
        grid.field_data[BLOCK_NAMES] = np.array(names)
    if by_corners:
        from .higher_order import CORNERS_ONLY
        grid.field_data[CORNERS_ONLY] = np.array(by_corners)
    return grid


#: meshio's linear cell of each family, and its corner count (gmsh's and
#: meshio's node orders put the corners first).
_LINEAR = {"line": ("line", 2), "triangle": ("triangle", 3), "quad": ("quad", 4),
           "tetra": ("tetra", 4), "hexahedron": ("hexahedron", 8), "wedge": ("wedge", 6),
           "pyramid": ("pyramid", 5)}


def _by_corners(m):
    """Cells of orders VTK has no type for here (gmsh's third order and up:
    ``tetra20``, ``triangle10``, ...) as the linear cells of their corners;
    returns the names of the 3D ones so changed."""
    import re

    from meshio import CellBlock
    from meshio._vtk_common import meshio_to_vtk_type
    changed = []
    for i, c in enumerate(m.cells):
        if c.type in meshio_to_vtk_type:
            continue
        family = re.sub(r"\d+$", "", c.type)
        if family not in _LINEAR:
            continue
        lin, n = _LINEAR[family]
        m.cells[i] = CellBlock(lin, c.data[:, :n])
        if family in ("tetra", "hexahedron", "wedge", "pyramid"):
            changed.append(c.type)
    return list(dict.fromkeys(changed))


def _physical_blocks(m, block, starts):
    """gmsh 2.2's physical groups (no cell sets there: ``gmsh:physical`` tags and
    ``$PhysicalNames``) as blocks, filling ``block``; returns their names."""
    import numpy as np
    from meshio import _mesh
    phys = m.cell_data.get("gmsh:physical")
    named = {(int(v[0]), int(v[1])): str(k) for k, v in (m.field_data or {}).items()
             if np.size(v) == 2}
    if phys is None or not named or len(phys) != len(m.cells):
        return []
    names = []
    for b, (c, tags) in enumerate(zip(m.cells, phys)):
        dim = _mesh.topological_dimension.get(c.type, 3)
        tags = np.asarray(tags, np.int64).ravel()
        for tag in np.unique(tags).tolist():
            name = named.get((tag, dim))
            if name is None:
                continue
            if name not in names:
                names.append(name)
            sel = starts[b] + np.flatnonzero(tags == tag)
            block[sel] = names.index(name)
    return names


def _cell_set_blocks(m, sizes):
    """``(block, names)``: per cell the first named cell set holding it (gmsh's
    physical groups, Abaqus' element sets...), or its named gmsh 2.2 physical
    group, ``unassigned`` for the others; by cell type when the file names
    none."""
    import numpy as np
    n = sum(sizes)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    block = np.full(n, -1, np.int32)
    names = []
    for name, per_block in m.cell_sets.items():
        if name.startswith("gmsh:") or len(per_block) != len(sizes):
            continue
        ids = [np.asarray(ix, np.int64) for ix in per_block]
        if any(ix.size and (ix.min() < 0 or ix.max() >= sz) for ix, sz in zip(ids, sizes)):
            continue  # not cell indices
        k = len(names)
        names.append(str(name))
        for b, ix in enumerate(ids):
            sel = ix + starts[b]
            sel = sel[block[sel] < 0]
            block[sel] = k
    if not names:
        names = _physical_blocks(m, block, starts)
    if not names:  # one block per cell type
        types = list(dict.fromkeys(c.type for c in m.cells))
        names = types
        for b, c in enumerate(m.cells):
            block[starts[b]:starts[b + 1]] = types.index(c.type)
    if (block < 0).any():
        block[block < 0] = len(names)
        names.append("unassigned")
    return block, names
