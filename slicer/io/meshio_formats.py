"""Volume meshes in the formats VTK has no reader for, through meshio: gmsh
``.msh`` (2.2 and 4.x, ASCII and binary), Medit ``.mesh``, Nastran, TetGen,
SU2, FLAC3D, UGRID, AVS-UCD, Netgen, Kratos (see ``docs/timeseries.md``).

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

from ..errors import MeshError
from ..mesh import TetMesh

#: File suffixes read through meshio (those pyvista/VTK do not read).
MESHIO_SUFFIXES = (".msh", ".mesh", ".meshb", ".bdf", ".fem", ".nas", ".ele", ".node", ".su2",
                   ".f3grid", ".ugrid", ".avs", ".vol", ".vol.gz", ".med", ".h5m", ".mdpa",
                   ".post", ".post.gz", ".dato", ".dato.gz")


def is_meshio_file(path) -> bool:
    """Whether ``path`` has one of :data:`MESHIO_SUFFIXES`."""
    return Path(path).name.lower().endswith(MESHIO_SUFFIXES)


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
            warnings.warn(f"{path}: meshio: {line.strip()}", stacklevel=2)
    from .pyvista import constant_density
    mesh = from_pyvista(_to_pyvista(m, path), source=str(path), cell_to_point=cell_to_point)
    return constant_density(mesh, path)


def _to_pyvista(m, path):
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
    try:
        grid = pv.from_meshio(m)
    except Exception as exc:  # unknown cell types, inconsistent arrays
        raise MeshError(f"cannot convert the mesh meshio read: {type(exc).__name__}: "
                        f"{str(exc)[:200]}", path=path) from None
    if names and grid.n_cells == len(block):
        grid.cell_data[BLOCK_ARRAY] = block
        grid.field_data[BLOCK_NAMES] = np.array(names)
    return grid


def _cell_set_blocks(m, sizes):
    """``(block, names)``: per cell the first named cell set holding it (gmsh's
    physical groups, Abaqus' element sets...), ``unassigned`` for the others;
    by cell type when the file names no sets."""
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
    if not names:  # one block per cell type
        types = list(dict.fromkeys(c.type for c in m.cells))
        names = types
        for b, c in enumerate(m.cells):
            block[starts[b]:starts[b + 1]] = types.index(c.type)
    if (block < 0).any():
        block[block < 0] = len(names)
        names.append("unassigned")
    return block, names
