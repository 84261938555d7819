"""The ``.off`` tetrahedral text format of HAVS/PTINT/Gator (not Geomview OFF).

``nverts ntets``, then ``x y z s`` lines, then 0-based ``i0 i1 i2 i3`` lines.
Every malformed input raises :class:`~slicer.errors.MeshError` naming the file
and the line. Parsed meshes are cached per process on (path, mtime, size).
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..constants import OFF_PEAK_BYTES_PER_FILE_BYTE
from ..errors import MeshError, SlicerWarning
from ..memory import check_fits
from ..model.mesh import TetMesh
from ._files import stat_file

#: Name of the per-vertex scalar of an ``.off`` file (the name the VTK copy of
#: Spx, ``spx.vtk``, converted from ``spx.off``, gives it).
OFF_FIELD = "scalars"


def read_off(path, **options) -> TetMesh:
    """Read an ``.off`` tetrahedral mesh (HAVS/PTINT/Gator format).

    Layout (ASCII, whitespace separated): ``nverts ntets``; ``nverts`` lines
    ``x y z s``; ``ntets`` lines of 0-based vertex indices ``i0 i1 i2 i3``.
    Blank lines and lines starting with ``#`` are ignored; anything else that
    does not fit (too few or too many lines, a line with other than 4 numbers,
    text where numbers belong, non-integer or out-of-range indices) is a
    :class:`MeshError` that names the file and the line.

    Parameters
    ----------
    path : str or path
    **options
        None are accepted; any given raises a :class:`MeshError` (so that a
        PLOT3D option passed to an ``.off`` file is not silently ignored).

    Returns
    -------
    TetMesh
        One field, ``"scalars"`` (the per-vertex ``s``).
    """
    path = Path(path)
    if options:
        raise MeshError(f"options {sorted(options)} do not apply to .off files", path=path)
    st = stat_file(path)
    return _read_off_cached(str(path.resolve()), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=16)
def _read_off_cached(path, mtime_ns, size):
    # the text, its tokens and the arrays peak at 16-24x the file (measured on spx.off
    # and the default mesh written as .off): refuse up front rather than be killed
    check_fits(OFF_PEAK_BYTES_PER_FILE_BYTE * size, f"reading a {size:,}-byte .off file",
               error=lambda msg: MeshError(msg, path=path))
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise MeshError(f"cannot read: {exc.strerror}", path=path) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MeshError(f"not a text .off file (byte {raw[exc.start]:#04x} at offset "
                        f"{exc.start} is not UTF-8)", path=path) from None
    # (line number, content) of the lines that carry data
    lines = [(n, t) for n, s in enumerate(text.splitlines(), start=1)
             if (t := s.strip()) and not t.startswith("#")]
    if not lines:
        raise MeshError("empty .off file: no 'nverts ntets' header", path=path)
    n0, head = lines[0]
    if head.upper().startswith(("OFF", "COFF", "NOFF", "STOFF", "4OFF")):
        raise MeshError(f"line {n0}: this is a Geomview OFF surface file ({head.split()[0]}), "
                        "not the tetrahedral .off format ('nverts ntets' header)", path=path)
    parts = head.split()
    if len(parts) != 2:
        raise MeshError(f"line {n0}: expected the header 'nverts ntets' (2 integers), "
                        f"found {_quote(head)}", path=path)
    try:
        nv, nt = (int(p) for p in parts)
    except ValueError:
        raise MeshError(f"line {n0}: expected the header 'nverts ntets' (2 integers), "
                        f"found {_quote(head)}", path=path) from None
    if nv < 1 or nt < 1:
        raise MeshError(f"line {n0}: the header announces {nv} vertices and {nt} tets; "
                        "both must be at least 1", path=path)
    want = 1 + nv + nt
    if len(lines) < want:
        raise MeshError(f"truncated: the header announces {nv} vertices and {nt} tets "
                        f"({want} data lines) but the file has {len(lines)}", path=path)
    if len(lines) > want:
        extra_line = lines[want][0]
        raise MeshError(f"{len(lines) - want} extra lines after the last tet (from line "
                        f"{extra_line}); the header announces {nv} vertices and {nt} tets",
                        path=path)
    verts = _parse_block(lines[1:1 + nv], np.float64, "vertex", "x y z s (4 numbers)", path)
    tets = _parse_block(lines[1 + nv:], np.int64, "tet",
                        "4 integer vertex indices", path)
    bad = np.flatnonzero(((tets < 0) | (tets >= nv)).any(axis=1))
    if bad.size:
        n, s = lines[1 + nv + bad[0]]
        raise MeshError(f"{bad.size} tets index vertices outside [0, {nv - 1}] (0-based); "
                        f"first at line {n}: {_quote(s)}", cells=bad, path=path)
    unused = nv - np.unique(tets).size
    if unused:
        warnings.warn(f"{path}: {unused} of {nv} vertices are not used by any tet "
                      "(are the header counts right?)", SlicerWarning, stacklevel=3)
    return TetMesh.from_arrays(verts[:, :3], tets, {OFF_FIELD: verts[:, 3]}, source=path)


def _parse_block(lines, dtype, what, expect, path):
    """Parse (line number, text) lines of 4 numbers each into an (n, 4) array."""
    tokens = " ".join(s for _, s in lines).split()
    if len(tokens) == 4 * len(lines):
        try:
            return np.array(tokens, dtype=dtype).reshape(-1, 4)
        except (ValueError, OverflowError):
            pass
    for n, s in lines:  # slow path: find the first offending line
        parts = s.split()
        try:
            if len(parts) != 4:
                raise ValueError
            np.array(parts, dtype=dtype)
        except (ValueError, OverflowError):
            raise MeshError(f"line {n}: expected a {what} line of {expect}, found {_quote(s)}",
                            path=path) from None
    raise MeshError(f"cannot parse the {what} lines", path=path)  # pragma: no cover


def _quote(s, n=60):
    return repr(s if len(s) <= n else s[:n] + "...")


def write_off(path, points, tets, scalars):
    """Write an ``.off`` tetrahedral file (the inverse of :func:`read_off`).

    Parameters
    ----------
    path : str or path
    points : (n, 3) float
    tets : (m, 4) int
        0-based vertex indices.
    scalars : (n,) float
    """
    pts = np.asarray(points, np.float64)
    t = np.asarray(tets, np.int64)
    with open(path, "w") as f:
        f.write(f"{len(pts)} {len(t)}\n")
        np.savetxt(f, np.column_stack([pts, np.asarray(scalars, np.float64)]), fmt="%.17g")
        np.savetxt(f, t, fmt="%d")
