"""Structural validation of VTK's XML formats (``.vtu``, ``.vtp``, ``.vts``,
``.vtr``, ``.vti``) before VTK reads them: the counts VTK allocates from (a
``Piece``'s ``NumberOfPoints``/``NumberOfCells``/..., ``Extent``, a
``DataArray``'s ``NumberOfComponents``/``NumberOfTuples``) are checked against
the file's size, allowing for the best case of zlib compression (absurd or
negative counts made VTK's XML reader abort or segfault under fuzzing). The
binary payloads (inline base64 and appended, raw or base64, uncompressed or in
zlib/LZ4/LZMA blocks) are checked from their headers: every array's byte count
or block table must fit in the bytes that follow it, must not claim more than
the best compression ratio allows, and must match what the piece's counts
need. The cells of an unstructured grid (``offsets``, ``connectivity``,
``types``) are decoded (inflated where compressed; LZ4 only when the ``lz4``
module is installed) and checked like any mesh's cells
(:func:`.vtk_check.cell_problem`): VTK's XML reader aborts on offsets beyond
the connectivity. Other arrays are not decoded; ``docs/robustness.md`` says
what that leaves.
"""

from __future__ import annotations

import base64
import binascii
import lzma
import re
import zlib
from pathlib import Path

import numpy as np

from ..errors import MeshError

#: VTK's XML formats (file suffixes).
XML_SUFFIXES = (".vtu", ".vtp", ".vts", ".vtr", ".vti", ".pvtu", ".pvtp", ".pvts", ".pvtr",
                ".pvti")

#: Largest expansion of zlib/LZ4/LZMA data (zlib's theoretical maximum is 1032:1).
MAX_COMPRESSION = 1100

_XML_COUNTS = ("NumberOfPoints", "NumberOfCells", "NumberOfVerts", "NumberOfLines",
               "NumberOfStrips", "NumberOfPolys", "NumberOfComponents", "NumberOfTuples")
_TAG = re.compile(rb"<(Piece|DataArray|VTKFile|UnstructuredGrid|PolyData|StructuredGrid|"
                  rb"RectilinearGrid|ImageData)\b([^>]*)>", re.S)
_ATTR = re.compile(rb'([A-Za-z_]+)\s*=\s*"([^"]*)"')

#: NumPy types of VTK's XML data types (``String`` and ``Bit`` are not checked).
DTYPES = {"Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4",
          "UInt32": "u4", "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8"}

#: Bytes per value of VTK's XML data types.
WORD_SIZES = {k: int(v[1]) for k, v in DTYPES.items()}

#: VTK's compressors (the ``compressor`` attribute of ``<VTKFile>``) and the largest
#: expansion of one of their blocks: zlib's theoretical 1032:1, LZ4's 255:1, and for
#: LZMA (xz) about 7000:1 measured on zeros, with a margin.
COMPRESSORS = {"vtkZLibDataCompressor": 1032, "vtkLZ4DataCompressor": 256,
               "vtkLZMADataCompressor": 10_000}

#: Sections whose arrays have one tuple per point.
_POINT_SECTIONS = ("Points", "PointData")
_ANY_TAG = re.compile(rb"<(/?)([A-Za-z]+)\b([^>]*?)(/?)>", re.S)


def check_vtk_xml(path) -> dict:
    """Check the counts of a VTK XML file against its size (raises :class:`MeshError`).

    Returns
    -------
    dict
        ``pieces`` (their counts) and ``arrays`` (the number of ``DataArray`` tags).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MeshError(f"cannot read: {exc.strerror}", path=path) from None
    cut = data.find(b"<AppendedData")
    head = data if cut < 0 else data[:cut]
    limit = MAX_COMPRESSION * max(len(data), 1)  # values that the bytes can hold, at most
    if b"<VTKFile" not in head[:4096]:
        raise MeshError("not a VTK XML file (no <VTKFile> element at the start)", path=path)
    if not data.rstrip().endswith(b"</VTKFile>"):  # VTK reads what is there, silently
        raise MeshError("truncated: the file does not end with </VTKFile>", path=path)
    pieces, arrays = [], 0
    for m in _TAG.finditer(head):
        tag = m.group(1).decode()
        attrs = {k.decode(): v.decode("utf-8", "replace") for k, v in _ATTR.findall(m.group(2))}
        line = head.count(b"\n", 0, m.start()) + 1

        def fail(msg):
            raise MeshError(f"line {line}: <{tag}> {msg}", path=path)

        counts = {}
        for key in _XML_COUNTS:
            if key in attrs:
                try:
                    n = int(attrs[key])
                except ValueError:
                    fail(f"{key}={attrs[key][:30]!r} is not an integer")
                if n < 0 or (key == "NumberOfComponents" and n < 1):
                    fail(f"{key}={n} must be {'at least 1' if key == 'NumberOfComponents' else 'non-negative'}")
                if n > limit:
                    fail(f"{key}={n:,} cannot fit in a file of {len(data):,} bytes")
                counts[key] = n
        if "NumberOfComponents" in counts and "NumberOfTuples" in counts and \
                counts["NumberOfComponents"] * counts["NumberOfTuples"] > limit:
            fail("NumberOfComponents x NumberOfTuples cannot fit in the file")
        for key in ("Extent", "WholeExtent"):
            if key in attrs:
                try:
                    e = [int(v) for v in attrs[key].split()]
                except ValueError:
                    fail(f"{key}={attrs[key][:40]!r} is not 6 integers")
                if len(e) != 6 or any(e[2 * i + 1] < e[2 * i] for i in range(3)):
                    fail(f"{key}={attrs[key][:40]!r} must be 6 integers lo hi per axis")
                n = 1
                for i in range(3):
                    n *= e[2 * i + 1] - e[2 * i] + 1
                if n > limit:
                    fail(f"{key} makes {n:,} points, which cannot fit in the file")
        if tag == "VTKFile":
            ht = attrs.get("header_type", "UInt32")
            if ht not in ("UInt32", "UInt64"):
                fail(f"header_type={ht!r} must be UInt32 or UInt64")
        if tag == "Piece":
            pieces.append(counts)
        if tag == "DataArray":
            arrays += 1
    if not pieces:
        raise MeshError("the VTK XML file has no <Piece>", path=path)
    payloads = _Payloads(path, data, head).check()
    return {"pieces": pieces, "arrays": arrays, "payloads": payloads}


class _Payloads:
    """The binary payloads of a VTK XML file, checked from their headers.

    Layouts (VTK's ``vtkXMLWriter``): uncompressed, one header word (the byte
    count) then the bytes; compressed, the words ``[n_blocks, block_size,
    last_block_size, c_1 .. c_n]`` then the ``n`` compressed blocks. Inline
    (``format="binary"``) and base64-encoded appended data encode the header
    and the data as one base64 stream when uncompressed and as two streams
    (header, data) when compressed; raw appended data are the bytes themselves.
    """

    def __init__(self, path, data, head):
        self.path, self.data, self.head = path, data, head
        m = re.search(rb"<VTKFile\b([^>]*)>", head)
        attrs = dict(_attrs(m.group(1))) if m else {}
        self.word = 8 if attrs.get("header_type") == "UInt64" else 4
        order = attrs.get("byte_order", "LittleEndian")
        if order not in ("LittleEndian", "BigEndian"):
            self.fail(0, "VTKFile", f"byte_order={order[:20]!r} must be LittleEndian or "
                                    "BigEndian")
        self.order = "<" if order == "LittleEndian" else ">"
        comp = attrs.get("compressor")
        if comp is not None and comp not in COMPRESSORS:
            self.fail(0, "VTKFile", f"unknown compressor {comp[:40]!r} (VTK has "
                                    f"{', '.join(COMPRESSORS)})")
        self.compressed = comp is not None
        self.compressor = comp
        self.ratio = COMPRESSORS.get(comp, 0)
        self.grid = attrs.get("type")
        self.appended = None  # (start of the data after '_', encoding), found lazily

    def fail(self, line, tag, msg):
        where = f"line {line}: <{tag}> " if line else ""
        raise MeshError(f"{where}{msg}", path=self.path)

    def check(self) -> int:
        """Check every binary DataArray (and the cells of unstructured grids);
        returns how many binary arrays were checked."""
        arrays = list(self.arrays())
        offsets = sorted({_int(a["offset"]) for _, _, a, _, _, _, _ in arrays
                          if a.get("format") == "appended" and _int(a.get("offset")) is not None})
        cells, n = {}, 0
        for line, name, attrs, expected, end, section, piece in arrays:
            fmt = attrs.get("format", "ascii")
            text = None
            if fmt in ("binary", "ascii"):
                stop = self.data.find(b"</DataArray>", end)
                text = self.data[end:len(self.data) if stop < 0 else stop]
            if fmt == "ascii" or attrs.get("type") not in WORD_SIZES:
                decode = (lambda t=text: t) if fmt == "ascii" else None
            elif fmt == "binary":
                decode = self.check_base64(line, name, re.sub(rb"\s+", b"", text), expected)
                n += 1
            elif fmt == "appended":
                off = _int(attrs.get("offset"))
                nxt = next((o for o in offsets if off is not None and o > off), None)
                decode = self.check_appended(line, name, attrs, expected, nxt)
                n += 1
            else:
                self.fail(line, "DataArray", f"{name!r}: format={fmt[:20]!r} must be ascii, "
                                             "binary or appended")
            if section == "Cells" and self.grid == "UnstructuredGrid" and \
                    name in ("connectivity", "offsets", "types"):
                cells.setdefault(piece[0], {"counts": piece[1]})[name] = (line, attrs, decode)
        for c in cells.values():
            self.check_cells(c)
        return n

    def check_cells(self, c):
        """The cells of one unstructured piece, decoded, as any mesh's cells."""
        from .vtk_check import cell_problem
        if not all(k in c for k in ("connectivity", "offsets", "types")):
            return  # VTK reports missing arrays itself
        got = {}
        for key in ("connectivity", "offsets", "types"):
            line, attrs, decode = c[key]
            raw = None if decode is None else decode()
            if raw is None:
                return  # not decodable here (LZ4 without the lz4 module)
            if attrs.get("format", "ascii") == "ascii":
                try:
                    got[key] = np.fromstring(raw.decode("latin-1"), sep=" ").astype(np.int64)
                except ValueError:
                    self.fail(line, "DataArray", f"{key!r}: expected integers")
            else:
                dt = np.dtype(self.order + DTYPES[attrs["type"]])
                got[key] = np.frombuffer(raw, dt, len(raw) // dt.itemsize).astype(np.int64)
        off, n_points = got["offsets"], c["counts"].get("points")
        if len(off) == len(got["types"]):  # before VTK XML 2.0: end offsets, no leading 0
            off = np.concatenate([[0], off])
        problem = cell_problem(off, got["connectivity"], got["types"],
                               n_points if n_points is not None else np.iinfo(np.int64).max)
        if problem:
            self.fail(c["offsets"][0], "Cells", problem)

    def arrays(self):
        """``(line, name, attrs, expected bytes, end of the tag, section, (piece id,
        piece counts))`` of every DataArray."""
        sections, piece, pid = [], {}, -1
        for m in _ANY_TAG.finditer(self.head):
            closing, tag, rest, empty = m.group(1), m.group(2).decode(), m.group(3), m.group(4)
            if closing:
                if sections and sections[-1] == tag:
                    sections.pop()
                continue
            if tag == "Piece":
                piece, pid = _piece_counts(dict(_attrs(rest))), pid + 1
            if tag != "DataArray":
                if not empty and tag not in ("VTKFile",):
                    sections.append(tag)
                continue
            attrs = dict(_attrs(rest))
            line = self.head.count(b"\n", 0, m.start()) + 1
            expected = self.expected_bytes(attrs, sections, piece) \
                if attrs.get("type") in WORD_SIZES else None
            yield (line, attrs.get("Name", "?")[:40], attrs, expected, m.end(),
                   sections[-1] if sections else None, (pid, piece))

    def expected_bytes(self, attrs, sections, piece):
        """Bytes the array must hold (None where the counts do not say)."""
        ws = WORD_SIZES[attrs["type"]]
        try:
            ncomp = int(attrs.get("NumberOfComponents", 1))
        except ValueError:
            return None
        if "NumberOfTuples" in attrs:
            try:
                return int(attrs["NumberOfTuples"]) * ncomp * ws
            except ValueError:
                return None
        section = sections[-1] if sections else None
        if section in _POINT_SECTIONS and piece.get("points") is not None:
            return piece["points"] * ncomp * ws
        if section == "CellData" and piece.get("cells") is not None:
            return piece["cells"] * ncomp * ws
        if section == "Cells" and attrs.get("Name") == "types" and piece.get("cells") is not None:
            return piece["cells"] * ncomp * ws
        return None

    # ------------------------------------------------------------ layouts
    def words(self, raw, k):
        return np.frombuffer(raw, f"{self.order}u{self.word}", k).tolist()

    def check_sizes(self, line, name, total, csizes, left, expected):
        """Shared checks of one array: ``total`` uncompressed bytes; ``csizes`` the
        compressed block sizes (None: uncompressed); ``left`` bytes after the header."""
        need = total if csizes is None else sum(csizes)
        if need > left:
            self.fail(line, "DataArray", f"{name!r}: truncated: its data need {need:,} bytes "
                                         f"but only {left:,} are left in the file")
        if expected is not None and total != expected:
            self.fail(line, "DataArray", f"{name!r} holds {total:,} bytes but the piece's "
                                         f"counts need {expected:,}")

    def block_table(self, line, name, read, left):
        """``(total, csizes, header bytes)`` of a compressed array; ``read(n)``
        returns the first ``n`` header bytes (or fewer at the end of the data)."""
        w = self.word
        first = read(w)
        if len(first) < w:
            self.fail(line, "DataArray", f"{name!r}: truncated: no block header")
        nb = self.words(first, 1)[0]
        if (3 + nb) * w > left:
            self.fail(line, "DataArray", f"{name!r}: a header of {nb:,} compressed blocks "
                                         f"cannot fit in the {left:,} bytes left")
        raw = read((3 + nb) * w)
        if len(raw) < (3 + nb) * w:
            self.fail(line, "DataArray", f"{name!r}: truncated block header")
        h = self.words(raw, 3 + nb)
        bs, last, csizes = h[1], h[2], h[3:]
        if nb == 0:
            self.sizes = []
            return 0, [], (3 + nb) * w
        if last > bs or bs == 0:
            self.fail(line, "DataArray", f"{name!r}: block sizes {bs:,} / last {last:,} are "
                                         "inconsistent")
        sizes = [bs] * (nb - 1) + [last or bs]
        for u, c in zip(sizes, csizes):
            if u > self.ratio * c + 64:
                self.fail(line, "DataArray", f"{name!r}: a block of {c:,} compressed bytes "
                                             f"cannot hold {u:,} bytes")
        self.sizes = sizes
        return sum(sizes), csizes, (3 + nb) * w

    def check_base64(self, line, name, text, expected):
        """An inline (or base64 appended) payload starting at ``text[0]``."""
        def decode(nbytes, start=0):
            chars = text[start:start + 4 * -(-nbytes // 3)]
            try:
                return base64.b64decode(chars + b"=" * (-len(chars) % 4), validate=True)
            except (binascii.Error, ValueError):
                self.fail(line, "DataArray", f"{name!r}: its data are not valid base64")
        left = len(text) * 3 // 4
        if not self.compressed:
            head = decode(self.word)
            if len(head) < self.word:
                self.fail(line, "DataArray", f"{name!r}: truncated: no byte count")
            total = self.words(head[:self.word], 1)[0]
            self.check_sizes(line, name, total, None, left - self.word, expected)
            return lambda: decode(self.word + total)[self.word:]
        total, csizes, hb = self.block_table(line, name, decode, left)
        hchars = 4 * -(-hb // 3)
        self.check_sizes(line, name, total, csizes, (len(text) - hchars) * 3 // 4, expected)
        sizes = self.sizes
        return lambda: self.inflate(line, name, decode(sum(csizes), hchars), csizes, sizes)

    def check_appended(self, line, name, attrs, expected, next_offset):
        """An appended array: its data run from its offset to the next array's
        (or the end of the appended data)."""
        offset = _int(attrs.get("offset"))
        if offset is None:
            self.fail(line, "DataArray", f"{name!r}: offset={attrs.get('offset', '')[:20]!r} "
                                         "is not an integer")
        start, encoding = self.appended_start(line, name)
        if offset < 0 or start + offset > len(self.data):
            self.fail(line, "DataArray", f"{name!r}: offset={offset:,} is outside the "
                                         f"{len(self.data) - start:,} bytes of appended data")
        at = start + offset
        if encoding == "base64":
            end = self.data.find(b"<", at)
            end = len(self.data) if end < 0 else end
            if next_offset is not None:
                end = min(end, start + next_offset)
            self.check_base64(line, name, re.sub(rb"\s+", b"", self.data[at:end]), expected)
            return
        stop = len(self.data) if next_offset is None else min(len(self.data),
                                                              start + next_offset)
        left = stop - at
        if not self.compressed:
            if left < self.word:
                self.fail(line, "DataArray", f"{name!r}: truncated: no byte count")
            total = self.words(self.data[at:at + self.word], 1)[0]
            self.check_sizes(line, name, total, None, left - self.word, expected)
            return lambda: self.data[at + self.word:at + self.word + total]
        total, csizes, hb = self.block_table(line, name,
                                             lambda n: self.data[at:min(at + n, stop)], left)
        self.check_sizes(line, name, total, csizes, left - hb, expected)
        sizes = self.sizes
        return lambda: self.inflate(line, name, self.data[at + hb:at + hb + sum(csizes)],
                                    csizes, sizes)

    def inflate(self, line, name, raw, csizes, sizes):
        """The uncompressed bytes of a compressed array, each block inflated to at
        most its stated size (None: LZ4 without the ``lz4`` module)."""
        if self.compressor == "vtkLZ4DataCompressor":
            try:
                import lz4.block as lz4block
            except ImportError:
                return None
        out, at = [], 0
        for i, (c, u) in enumerate(zip(csizes, sizes)):
            block = raw[at:at + c]
            at += c
            try:
                if self.compressor == "vtkZLibDataCompressor":
                    got = zlib.decompressobj().decompress(block, u + 1)
                elif self.compressor == "vtkLZMADataCompressor":
                    got = lzma.LZMADecompressor().decompress(block, max_length=u + 1)
                else:
                    got = lz4block.decompress(block, uncompressed_size=u)
            except (zlib.error, lzma.LZMAError, ValueError, RuntimeError, EOFError) as exc:
                self.fail(line, "DataArray", f"{name!r}: block {i} does not decompress "
                                             f"({str(exc)[:60]})")
            if len(got) != u:
                self.fail(line, "DataArray", f"{name!r}: block {i} decompresses to "
                                             f"{len(got):,} bytes, its header says {u:,}")
            out.append(got)
        return b"".join(out)

    def appended_start(self, line, name):
        if self.appended is None:
            m = re.search(rb"<AppendedData\b([^>]*)>\s*_", self.data)
            if m is None:
                self.fail(line, "DataArray", f"{name!r} is appended but the file has no "
                                             "<AppendedData> section (truncated?)")
            enc = dict(_attrs(m.group(1))).get("encoding", "raw")
            if enc not in ("raw", "base64"):
                self.fail(line, "AppendedData", f"encoding={enc[:20]!r} must be raw or base64")
            self.appended = (m.end(), enc)
        return self.appended


def _int(text):
    try:
        return int(text)
    except (TypeError, ValueError):
        return None


def _attrs(raw):
    return [(k.decode(), v.decode("utf-8", "replace")) for k, v in _ATTR.findall(raw)]


def _piece_counts(attrs):
    """Points and cells of a piece, from its counts or its extent (None: unknown)."""
    def num(key):
        try:
            return int(attrs[key])
        except (KeyError, ValueError):
            return None
    points = num("NumberOfPoints")
    cells = num("NumberOfCells")
    if "Extent" in attrs and points is None:
        try:
            e = [int(v) for v in attrs["Extent"].split()]
            d = [e[2 * i + 1] - e[2 * i] + 1 for i in range(3)]
            points = d[0] * d[1] * d[2]
            cells = int(np.prod([max(k - 1, 1) for k in d]))
        except (ValueError, IndexError):
            pass
    if any(k in attrs for k in ("NumberOfVerts", "NumberOfLines", "NumberOfStrips",
                                "NumberOfPolys")):
        cells = sum(num(k) or 0 for k in ("NumberOfVerts", "NumberOfLines", "NumberOfStrips",
                                          "NumberOfPolys"))
    return {"points": points, "cells": cells}
