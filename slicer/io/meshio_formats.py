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
    return from_pyvista(_to_pyvista(m, path), source=str(path), cell_to_point=cell_to_point)


def _to_pyvista(m, path):
    """meshio Mesh -> pyvista grid, without gmsh's bookkeeping arrays."""
    import pyvista as pv
    for key in [k for k in m.point_data if k.startswith("gmsh:")]:
        del m.point_data[key]
    for key in [k for k in m.cell_data if k.startswith("gmsh:")]:
        del m.cell_data[key]
    if not len(m.points) or not m.cells:
        raise MeshError("mesh is empty: no points or no cells", path=path)
    try:
        return pv.from_meshio(m)
    except Exception as exc:  # unknown cell types, inconsistent arrays
        raise MeshError(f"cannot convert the mesh meshio read: {type(exc).__name__}: "
                        f"{str(exc)[:200]}", path=path) from None
