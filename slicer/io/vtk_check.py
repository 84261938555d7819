"""Structural validation of VTK files (legacy ``.vtk``; the counts of XML files)
before VTK reads them.

VTK's legacy reader trusts the counts it reads: a cell whose point count
disagrees with the ``CELLS n size`` header, an absurd count or an unusual
version number make it write past its buffers (heap corruption, segfault:
found by ``experiments/fuzz_readers.py``), and a truncated attribute block is
silently dropped. :func:`check_legacy_vtk` walks the file's sections the way
the reader will (header, ``DATASET``, ``POINTS``, ``CELLS`` in the 3.0 layout
or the 5.x ``OFFSETS``/``CONNECTIVITY`` layout, ``CELL_TYPES``, polydata cell
sections, ``DIMENSIONS`` and coordinates of structured datasets,
``POINT_DATA``/``CELL_DATA`` attributes and ``FIELD`` arrays) and checks every
count against the bytes that are left in the file *before* parsing the block
(so a huge count never allocates anything), every cell's size against its
type and every index against the number of points. Anything wrong is a
:class:`~slicer.errors.MeshError` naming the file, the line and what is wrong.
VTK still does the reading: this module only decides whether it is safe to.
The XML formats are checked by :mod:`.vtk_xml`; ``docs/robustness.md`` has the
findings. Pure NumPy; no VTK import.
"""

from __future__ import annotations

import re

import numpy as np

from ._scan import ByteScanner

#: Legacy data type names -> (NumPy dtype of BINARY data (big-endian), is integer).
DATA_TYPES = {
    "bit": None, "unsigned_char": ("u1", True), "char": ("i1", True),
    "unsigned_short": (">u2", True), "short": (">i2", True),
    "unsigned_int": (">u4", True), "int": (">i4", True),
    "unsigned_long": (">u8", True), "long": (">i8", True),
    "vtktypeint8": ("i1", True), "vtktypeuint8": ("u1", True),
    "vtktypeint16": (">i2", True), "vtktypeuint16": (">u2", True),
    "vtktypeint32": (">i4", True), "vtktypeuint32": (">u4", True),
    "vtktypeint64": (">i8", True), "vtktypeuint64": (">u8", True),
    "vtkidtype": (">i4", True), "float": (">f4", False), "double": (">f8", False),
}

#: Points per cell of the fixed-size VTK cell types; ``-k``: at least ``k``.
CELL_SIZES = {
    0: 0, 1: 1, 2: -1, 3: 2, 4: -2, 5: 3, 6: -3, 7: -3, 8: 4, 9: 4, 10: 4, 11: 8, 12: 8,
    13: 6, 14: 5, 15: 10, 16: 12, 21: 3, 22: 6, 23: 8, 24: 10, 25: 20, 26: 15, 27: 13,
    28: 9, 29: 27, 30: 6, 31: 12, 32: 18, 33: 24, 34: 7, 35: 4, 36: -6, 37: 19,
    41: -4, 42: -4, 71: -4, 72: -8, 73: -6, 78: -4, 79: -8, 80: -6,
}

#: Newest legacy file version VTK's reader knows (``# vtk DataFile Version 5.1``).
MAX_VERSION = (5, 1)

#: Integers validated per chunk of an ASCII block (bounds the validator's memory).
_CHUNK_TOKENS = 1 << 20

_HEADER = re.compile(rb"# vtk DataFile Version (\d{1,3})\.(\d{1,3})\s*$")
_DATASETS = ("UNSTRUCTURED_GRID", "POLYDATA", "STRUCTURED_GRID", "STRUCTURED_POINTS",
             "RECTILINEAR_GRID")
_POLY_SECTIONS = ("VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS")


def check_legacy_vtk(path) -> dict:
    """Validate a legacy VTK file's structure (raises :class:`MeshError`).

    Returns
    -------
    dict
        What was found: ``version``, ``binary``, ``dataset``, ``n_points``,
        ``n_cells``, ``dims`` (structured datasets, else None) and ``complete`` (False when validation stopped at a
        section it does not know, which VTK will then report).
    """
    return _Walker(path).run()


class _Walker(ByteScanner):
    def __init__(self, path):
        super().__init__(path)
        self.pos = self.line_start = 0
        self.line_no = 0
        self.n_points = None
        self.n_cells = None
        self.cell_sizes = None  # per-cell point counts, to check CELL_TYPES against
        self.dims = None

    # ----------------------------------------------------------- errors
    def fail(self, msg):
        where = f"line {self.line_no}"
        if getattr(self, "binary", False):  # line numbers mean little in binary files
            where = f"byte {self.line_start}"
        self.error(f"{where}: ", msg)

    # ------------------------------------------------------------ lines
    def raw_line(self):
        """The next line (bytes, without its newline), or None at the end."""
        if self.pos >= len(self.data):
            return None
        end = self.data.find(b"\n", self.pos)
        end = len(self.data) if end < 0 else end
        line = self.data[self.pos:end]
        self.line_start = self.pos
        self.pos = end + 1
        self.line_no += 1
        return line.rstrip(b"\r")

    def line(self, what):
        """The next non-blank line, split into words (str); None at the end."""
        while True:
            raw = self.raw_line()
            if raw is None:
                return None
            if raw.strip():
                try:
                    return raw.decode("ascii").split()
                except UnicodeDecodeError:
                    self.fail(f"expected {what}, found binary data")

    def need_line(self, what):
        words = self.line(what)
        if words is None:
            self.fail(f"truncated: the file ends where {what} should be")
        return words

    def count(self, word, what, lo=0):
        try:
            n = int(word)
        except ValueError:
            self.fail(f"{what} must be an integer, got {word!r}")
        if n < lo:
            self.fail(f"{what} must be at least {lo}, got {n}")
        return n

    def dtype(self, word):
        t = word.lower()
        if t not in DATA_TYPES:
            self.fail(f"unknown data type {word!r}")
        if DATA_TYPES[t] is None:
            self.fail(f"data type {word!r} is not supported")
        return DATA_TYPES[t]

    # ------------------------------------------------------------ blocks
    def block(self, k, dtype, what, integer=None):
        """Consume ``k`` values of a data block; returns them for integer blocks
        (``integer=True``) and None otherwise (floats are only counted)."""
        code, is_int = dtype
        left = len(self.data) - self.pos
        if self.binary:
            nbytes = k * np.dtype(code).itemsize
            if nbytes > left:
                self.fail(f"truncated: {what} needs {k:,} values ({nbytes:,} bytes) but "
                          f"only {left:,} bytes are left")
            out = None
            if integer:
                out = np.frombuffer(self.data, code, k, self.pos).astype(np.int64)
            self.pos += nbytes
            # VTK skips the newline after binary data when it reads the next keyword
            return out
        if k > (left + 1) // 2:  # every ASCII value takes at least 2 bytes
            self.fail(f"truncated: {what} needs {k:,} values but only {left:,} bytes are "
                      "left")
        parts, got = [], 0
        while got < k:
            take = min(k - got, _CHUNK_TOKENS)
            toks = self.tokens(take, what)
            if integer or is_int:
                try:
                    vals = np.array(toks, dtype=np.int64)
                except (ValueError, OverflowError):
                    bad = next((t for t in toks if not _is_int(t)), toks[0])
                    self.fail(f"{what}: expected integers, found {bad[:40]!r}")
                if integer:
                    parts.append(vals)
            else:
                try:
                    np.array(toks, dtype=np.float64)
                except ValueError:
                    bad = next((t for t in toks if not _is_float(t)), toks[0])
                    self.fail(f"{what}: expected numbers, found {bad[:40]!r}")
            got += take
        if integer:
            return np.concatenate(parts) if parts else np.zeros(0, np.int64)
        return None

    def tokens(self, k, what):
        """The next ``k`` whitespace-separated tokens (bytes); advances the cursor."""
        # a window that holds k tokens of up to 32 bytes; grown if it does not
        win = 32 * k + 64
        while True:
            chunk = self.data[self.pos:self.pos + win]
            parts = chunk.split(None, k)
            complete = len(parts) > k or self.pos + win >= len(self.data)
            if complete:
                break
            win *= 4
        if len(parts) < k:
            self.fail(f"truncated: {what} needs {k:,} more values, the file has "
                      f"{len(parts):,}")
        toks = parts[:k]
        if len(parts) > k:
            consumed = len(chunk) - len(parts[k])
        else:
            consumed = len(chunk.rstrip())
            # the last token must not have been cut by the window (it was not: the
            # window reaches the end of the file here)
        if b"_" in chunk[:consumed]:  # Python reads 1_000 as 1000; VTK does not
            self.fail(f"{what}: expected numbers, found an underscore")
        self.line_no += chunk[:consumed].count(b"\n")
        self.pos += consumed
        return toks

    # ------------------------------------------------------------- walk
    def run(self):
        first = self.raw_line()
        m = _HEADER.match(first or b"")
        if not m:
            shown = (first or b"")[:40]
            self.error("", "not a legacy VTK file: the first line must be '# vtk DataFile "
                       f"Version x.y', found {shown!r}")
        self.version = (int(m.group(1)), int(m.group(2)))
        if self.version > MAX_VERSION or self.version < (1, 0):
            self.fail(f"unknown legacy VTK file version {self.version[0]}.{self.version[1]} "
                      f"(VTK reads up to {MAX_VERSION[0]}.{MAX_VERSION[1]})")
        if self.raw_line() is None:
            self.fail("truncated: no title line")
        fmt = self.need_line("ASCII or BINARY")
        if len(fmt) != 1 or fmt[0].upper() not in ("ASCII", "BINARY"):
            self.fail(f"the third line must be ASCII or BINARY, found {' '.join(fmt)!r}")
        self.binary = fmt[0].upper() == "BINARY"
        words = self.need_line("DATASET")
        if words[0].upper() == "FIELD":  # a file of field data only: no mesh
            self.fail("this file holds field data only (no DATASET)")
        if words[0].upper() != "DATASET" or len(words) != 2:
            self.fail(f"expected 'DATASET <type>', found {' '.join(words)[:60]!r}")
        self.dataset = words[1].upper()
        if self.dataset not in _DATASETS:
            self.fail(f"unknown dataset type {words[1]!r}")
        complete = self.sections()
        return {"version": self.version, "binary": self.binary, "dataset": self.dataset,
                "n_points": self.n_points, "n_cells": self.n_cells, "complete": complete,
                "dims": self.dims}

    def sections(self):
        attr_n = None  # count of the current POINT_DATA / CELL_DATA block
        while True:
            words = self.line("a section keyword")
            if words is None:
                break
            key = words[0].upper()
            if key == "POINTS":
                self.expect(words, 3, "POINTS n type")
                n = self.count(words[1], "the number of points")
                if self.n_points is not None and n != self.n_points:
                    self.fail(f"POINTS {n} but the grid's dimensions make {self.n_points}")
                self.n_points = n
                self.block(3 * n, self.dtype(words[2]), "POINTS")
            elif key == "CELLS" and self.dataset == "UNSTRUCTURED_GRID":
                self.cells(words, "CELLS")
            elif key in _POLY_SECTIONS and self.dataset == "POLYDATA":
                self.cells(words, key)
            elif key == "CELL_TYPES":
                self.cell_types(words)
            elif key == "DIMENSIONS":
                self.expect(words, 4, "DIMENSIONS nx ny nz")
                dims = [self.count(w, "a dimension", lo=1) for w in words[1:]]
                self.dims = dims
                n = dims[0] * dims[1] * dims[2]
                if self.n_points is not None and n != self.n_points:
                    self.fail(f"DIMENSIONS make {n} points but POINTS has {self.n_points}")
                self.n_points = n
            elif key in ("SPACING", "ORIGIN", "ASPECT_RATIO"):
                self.expect(words, 4, f"{key} x y z")
                for w in words[1:]:
                    if not _is_float(w.encode()):
                        self.fail(f"{key}: expected numbers, found {w[:40]!r}")
            elif key in ("X_COORDINATES", "Y_COORDINATES", "Z_COORDINATES"):
                self.expect(words, 3, f"{key} n type")
                n = self.count(words[1], f"the number of {key}")
                axis = "XYZ".index(key[0])
                if self.dims is not None and n != self.dims[axis]:
                    self.fail(f"{key} {n} but DIMENSIONS say {self.dims[axis]}")
                self.block(n, self.dtype(words[2]), key)
            elif key == "FIELD":
                self.field(words, None)
            elif key == "METADATA":
                self.metadata()
            elif key in ("POINT_DATA", "CELL_DATA"):
                self.expect(words, 2, f"{key} n")
                attr_n = self.count(words[1], f"the {key} count")
                want = self.n_points if key == "POINT_DATA" else self.n_cells
                if want is not None and attr_n != want:
                    what = "points" if key == "POINT_DATA" else "cells"
                    self.fail(f"{key} {attr_n} but the mesh has {want} {what}")
            elif key in ("SCALARS", "COLOR_SCALARS", "LOOKUP_TABLE", "VECTORS", "NORMALS",
                         "TEXTURE_COORDINATES", "TENSORS", "TENSORS6", "GLOBAL_IDS",
                         "PEDIGREE_IDS"):
                if attr_n is None:
                    self.fail(f"{key} outside a POINT_DATA or CELL_DATA block")
                if not self.attribute(key, words, attr_n):
                    return False
            else:
                self.fail(f"unknown section {' '.join(words)[:40]!r} in a "
                          f"{self.dataset} file (or a count above is wrong)")
        if self.n_points is None:
            self.fail("truncated: the file has no POINTS")
        return True

    def expect(self, words, n, form):
        if len(words) != n:
            self.fail(f"expected '{form}', found {' '.join(words)[:60]!r}")

    def cells(self, words, key):
        self.expect(words, 3, f"{key} n size")
        a = self.count(words[1], f"the {key} count")
        b = self.count(words[2], f"the {key} size")
        npts = self.n_points
        if npts is None:
            self.fail(f"{key} before POINTS")
        if self.version >= (5, 0):
            # 5.x: CELLS n_offsets n_connectivity, then OFFSETS and CONNECTIVITY arrays
            w = self.need_line("OFFSETS")
            if w[0].upper() != "OFFSETS" or len(w) != 2:
                self.fail(f"expected 'OFFSETS type' after {key}, found {' '.join(w)[:60]!r}")
            off = self.block(a, self.dtype(w[1]), "OFFSETS", integer=True)
            w = self.need_line("CONNECTIVITY")
            if w[0].upper() != "CONNECTIVITY" or len(w) != 2:
                self.fail(f"expected 'CONNECTIVITY type', found {' '.join(w)[:60]!r}")
            conn = self.block(b, self.dtype(w[1]), "CONNECTIVITY", integer=True)
            if a == 0:
                if b:
                    self.fail(f"{key} has {b} connectivity entries but no offsets")
                sizes = np.zeros(0, np.int64)
            else:
                if off[0] != 0 or off[-1] != b or np.any(np.diff(off) < 0):
                    self.fail(f"{key} offsets must rise from 0 to the connectivity size {b} "
                              f"(found {off[0]} ... {off[-1]}, "
                              f"{int(np.sum(np.diff(off) < 0))} decreasing)")
                sizes = np.diff(off)
        else:
            # 3.0: CELLS n size, then n records "k i1 ... ik" (size integers in all)
            vals = self.block(b, (">i4", True), key, integer=True)
            sizes, conn = _walk_records(vals, a, self, key)
        if conn.size and (conn.min() < 0 or conn.max() >= npts):
            bad = int(np.count_nonzero((conn < 0) | (conn >= npts)))
            self.fail(f"{key}: {bad} point indices outside [0, {npts - 1}] (e.g. "
                      f"{int(conn[(conn < 0) | (conn >= npts)][0])})")
        if key == "CELLS":
            self.n_cells = len(sizes)
            self.cell_sizes = sizes
        else:
            self.n_cells = (self.n_cells or 0) + len(sizes)
            if np.any(sizes < 1):
                self.fail(f"{key}: a cell with no points")

    def cell_types(self, words):
        self.expect(words, 2, "CELL_TYPES n")
        n = self.count(words[1], "the CELL_TYPES count")
        if self.cell_sizes is None:
            self.fail("CELL_TYPES before CELLS")
        if n != len(self.cell_sizes):
            self.fail(f"CELL_TYPES {n} but CELLS has {len(self.cell_sizes)} cells")
        types = self.block(n, (">i4", True), "CELL_TYPES", integer=True)
        unknown = np.setdiff1d(np.unique(types), list(CELL_SIZES))
        if unknown.size:
            self.fail(f"unsupported VTK cell type {int(unknown[0])} (linear and quadratic "
                      "cells, polyhedra and 3D Lagrange and Bezier cells are read)")
        table = np.full(max(CELL_SIZES) + 1, 10 ** 9, np.int64)
        for t, k in CELL_SIZES.items():
            table[t] = k
        need = table[types]
        sizes = self.cell_sizes
        wrong = np.flatnonzero(np.where(need >= 0, sizes != need, sizes < -need))
        if wrong.size:
            i = int(wrong[0])
            k = int(need[i])
            rule = f"{k}" if k >= 0 else f"at least {-k}"
            self.fail(f"{wrong.size} cells have the wrong number of points for their type "
                      f"(cell {i}: type {int(types[i])} needs {rule}, has {int(sizes[i])})")

    def attribute(self, key, words, n):
        """One attribute of a POINT_DATA/CELL_DATA block; False: stop validating."""
        if key == "SCALARS":
            if len(words) not in (3, 4):
                self.expect(words, 4, "SCALARS name type [ncomp]")
            dt = self.dtype(words[2])
            ncomp = self.count(words[3], "the number of components", lo=1) \
                if len(words) == 4 else 1
            if ncomp > 4:
                self.fail(f"SCALARS may have 1 to 4 components, got {ncomp}")
            w = self.need_line("LOOKUP_TABLE")
            if w[0].upper() != "LOOKUP_TABLE" or len(w) != 2:
                self.fail(f"expected 'LOOKUP_TABLE name' after SCALARS, found "
                          f"{' '.join(w)[:60]!r}")
            self.block(n * ncomp, dt, f"SCALARS {words[1]}")
        elif key == "COLOR_SCALARS":
            self.expect(words, 3, "COLOR_SCALARS name nvalues")
            k = self.count(words[2], "the number of colour components", lo=1)
            self.block(n * k, ("u1", True) if self.binary else ("f8", False), key)
        elif key == "LOOKUP_TABLE":
            self.expect(words, 3, "LOOKUP_TABLE name size")
            k = self.count(words[2], "the lookup table size")
            self.block(4 * k, ("u1", True) if self.binary else ("f8", False), key)
        elif key in ("VECTORS", "NORMALS", "TENSORS", "TENSORS6"):
            self.expect(words, 3, f"{key} name type")
            per = {"VECTORS": 3, "NORMALS": 3, "TENSORS": 9, "TENSORS6": 6}[key]
            self.block(per * n, self.dtype(words[2]), f"{key} {words[1]}")
        elif key == "TEXTURE_COORDINATES":
            self.expect(words, 4, "TEXTURE_COORDINATES name dim type")
            dim = self.count(words[2], "the texture dimension", lo=1)
            if dim > 3:
                self.fail(f"texture coordinates have 1 to 3 components, got {dim}")
            self.block(dim * n, self.dtype(words[3]), key)
        elif key in ("GLOBAL_IDS", "PEDIGREE_IDS"):
            self.expect(words, 3, f"{key} name type")
            if words[2].lower() in ("string", "utf8_string", "variant"):
                return False
            self.block(n, self.dtype(words[2]), key)
        return True

    def field(self, words, n):
        self.expect(words, 3, "FIELD name n_arrays")
        k = self.count(words[2], "the number of FIELD arrays")
        for _ in range(k):
            w = self.need_line("a FIELD array")
            if len(w) == 1 and w[0].upper() == "NULL_ARRAY":
                continue
            if w[0].upper() == "METADATA":
                self.metadata()
                w = self.need_line("a FIELD array")
            if len(w) != 4:
                self.fail(f"expected a FIELD array 'name ncomp ntuples type', found "
                          f"{' '.join(w)[:60]!r}")
            ncomp = self.count(w[1], "the number of components")
            ntup = self.count(w[2], "the number of tuples")
            if w[3].lower() in ("string", "utf8_string", "variant"):
                return  # VTK reads these itself; nothing of the mesh follows in practice
            self.block(ncomp * ntup, self.dtype(w[3]), f"FIELD array {w[0]}")

    def metadata(self):
        """Skip a METADATA block (it ends at a blank line)."""
        while True:
            raw = self.raw_line()
            if raw is None or not raw.strip():
                return


def _walk_records(vals, n, walker, key):
    """Split a 3.0 cell list (``k i1 .. ik`` records) into sizes and connectivity."""
    size = len(vals)
    if n == 0:
        if size:
            walker.fail(f"{key} 0 {size}: no cells but {size} integers")
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if n > size:
        walker.fail(f"{key} {n} {size}: {n} cells cannot fit in {size} integers")
    # fast path: every record has the same length
    k = size // n
    if size == k * n and k >= 1 and np.all(vals[::k] == k - 1):
        rec = vals.reshape(n, k)
        return np.full(n, k - 1, np.int64), rec[:, 1:].ravel()
    starts = np.empty(n, np.int64)
    p = 0
    lst = vals.tolist()
    for i in range(n):
        if p >= size:
            walker.fail(f"{key}: the header says {n} cells in {size} integers, but the "
                        f"records end after {i} cells")
        c = lst[p]
        if c < 0:
            walker.fail(f"{key}: cell {i} has a negative point count ({c})")
        starts[i] = p
        p += c + 1
    if p != size:
        walker.fail(f"{key}: the header says {size} integers but the {n} cell records "
                    f"take {p}")
    sizes = vals[starts]
    keep = np.ones(size, bool)
    keep[starts] = False
    return sizes, vals[keep]


def _is_int(tok):
    try:
        return -2 ** 63 <= int(tok) < 2 ** 63
    except (ValueError, OverflowError):
        return False


def _is_float(tok):
    try:
        float(tok)
        return True
    except ValueError:
        return False


def cell_problem(offsets, connectivity, types, n_points):
    """What is wrong with a VTK cell array, in words, or None.

    Parameters
    ----------
    offsets : (n + 1,) int
        Start of each cell in ``connectivity`` (VTK's ``vtkCellArray`` layout).
    connectivity : (m,) int
    types : (n,) int
        VTK cell types.
    n_points : int
    """
    off = np.asarray(offsets, np.int64)
    conn = np.asarray(connectivity, np.int64)
    types = np.asarray(types, np.int64)
    if len(off) != len(types) + 1 or off[0] != 0 or off[-1] != len(conn) \
            or np.any(np.diff(off) < 0):
        return "inconsistent cell offsets"
    if conn.size and (conn.min() < 0 or conn.max() >= n_points):
        bad = conn[(conn < 0) | (conn >= n_points)]
        return f"{bad.size} cell point indices outside [0, {n_points - 1}] (e.g. {int(bad[0])})"
    table = np.full(max(CELL_SIZES) + 1, 10 ** 9, np.int64)
    for t, k in CELL_SIZES.items():
        table[t] = k
    known = (types >= 0) & (types < len(table))
    if not known.all() or np.any(table[types[known]] == 10 ** 9):
        t = types[~known][0] if not known.all() else types[table[types] == 10 ** 9][0]
        return f"unsupported VTK cell type {int(t)}"
    need, sizes = table[types], np.diff(off)
    wrong = np.flatnonzero(np.where(need >= 0, sizes != need, sizes < -need))
    if wrong.size:
        i = int(wrong[0])
        return (f"{wrong.size} cells have the wrong number of points for their type (cell "
                f"{i}: type {int(types[i])}, {int(sizes[i])} points)")
    return None
