"""Structural validation of VTK's XML formats (``.vtu``, ``.vtp``, ``.vts``,
``.vtr``, ``.vti``) before VTK reads them: the counts VTK allocates from (a
``Piece``'s ``NumberOfPoints``/``NumberOfCells``/..., ``Extent``, a
``DataArray``'s ``NumberOfComponents``/``NumberOfTuples``) are checked against
the file's size, allowing for the best case of zlib compression (absurd or
negative counts made VTK's XML reader abort or segfault under fuzzing). The
data themselves are not decoded; ``docs/robustness.md`` says what that leaves.
"""

from __future__ import annotations

import re
from pathlib import Path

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
    return {"pieces": pieces, "arrays": arrays}
