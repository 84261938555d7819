"""Structural checks of gmsh ``.msh`` files (2.2 and 4.x, ASCII and binary)
before meshio reads them.

meshio trusts the counts it reads: under fuzzing (``experiments/fuzz_readers.py``)
a ``$NodeData`` header announcing 10^9 real tags made it read empty lines for
minutes, and a node tag of 2^31 made it allocate a dense tag map of 16 GB.
:func:`check_gmsh` walks the sections the way meshio will and checks, before
anything is allocated: the ``$MeshFormat`` header; that every section ends
(``$EndNodes``, ...: a truncated file is named as such); the counts of the
``$Nodes`` blocks against the bytes left; that node tags are positive and
that the dense map meshio builds from the largest one is in proportion to
the file and fits in memory; the
element count; and the tag counts of ``$NodeData`` / ``$ElementData``
sections against the lines they have. Pure NumPy; meshio still does the
reading. ``docs/robustness.md`` has the findings.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import MeshError
from ._scan import ByteScanner

_SECTION = re.compile(rb"\$([A-Za-z]+)[ \t]*\r?\n")
_DATA_SECTIONS = ("NodeData", "ElementData", "ElementNodeData")

#: meshio maps node tags through a dense array of ``max tag + 1`` int64: one of
#: up to this many bytes is allowed whatever the file's size, ...
_TAG_MAP_FREE = 1 << 28
#: ... and above it, up to this many bytes per byte of the file (sparse tags).
_TAG_MAP_PER_BYTE = 64


def check_gmsh(path) -> dict:
    """Check a gmsh file's structure (raises :class:`MeshError` naming the file).

    Returns
    -------
    dict
        ``version``, ``binary``, ``n_nodes``, ``max_node_tag``, ``sections``.
    """
    return _Walker(path).run()


class _Walker(ByteScanner):
    def fail(self, msg, section=None):
        self.error(f"${section}: " if section else "", msg)

    def run(self):
        m = re.match(rb"\s*\$MeshFormat[ \t]*\r?\n\s*(\S+)[ \t]+(\S+)[ \t]+(\S+)", self.data)
        if not m:
            self.fail("not a gmsh file: it must start with $MeshFormat and 'version type size'")
        try:
            self.version = float(m.group(1))
            ftype, self.size = int(m.group(2)), int(m.group(3))
        except ValueError:
            line = m.group(0).strip().split(b"\n")[-1][:40]
            self.fail(f"bad 'version type size' line {line!r}", "MeshFormat")
        if not (2.0 <= self.version < 3.0 or 4.0 <= self.version < 5.0):
            self.fail(f"gmsh format version {self.version:g} is not read (2.x and 4.x are)",
                      "MeshFormat")
        if ftype not in (0, 1) or self.size not in (4, 8):
            self.fail(f"file type {ftype} / data size {self.size}: expected 0 or 1 / 8",
                      "MeshFormat")
        self.binary = ftype == 1
        self.order = "<"
        if self.binary:  # a binary int 1 follows the header line: its byte order
            nl = self.data.find(b"\n", m.end())
            one = self.data[nl + 1:nl + 5]
            if len(one) < 4:
                self.fail("truncated", "MeshFormat")
            self.order = "<" if one == b"\x01\x00\x00\x00" else ">"
        end = self.data.find(b"$EndMeshFormat", m.end())
        if end < 0:
            self.fail("truncated: no $EndMeshFormat", "MeshFormat")
        pos, self.n_nodes, self.max_tag, names = end + 14, 0, 0, []
        while True:
            s = _SECTION.search(self.data, pos)
            if s is None:
                break
            name = s.group(1).decode()
            end = self.data.find(b"$End" + s.group(1), s.end())
            if end < 0:
                self.fail(f"truncated: no $End{name} after it", name)
            names.append(name)
            body = self.data[s.end():end]
            if name == "Nodes":
                self.nodes(body)
            elif name == "Elements":
                self.elements(body)
            elif name in _DATA_SECTIONS:
                self.data_section(name, body)
            elif name == "PhysicalNames":
                self.counted_lines(name, body)
            pos = end + 4 + len(s.group(1))
        if "Nodes" not in names:
            self.fail("no $Nodes section (truncated?)")
        return {"version": self.version, "binary": self.binary, "n_nodes": self.n_nodes,
                "max_node_tag": self.max_tag, "sections": names}

    # ------------------------------------------------------------ helpers
    def ints(self, line, k, section, what):
        try:
            v = [int(x) for x in line.split()[:k]]
        except ValueError:
            self.fail(f"{what} must be integers, got {line[:60]!r}", section)
        if len(v) < k:
            self.fail(f"{what}: expected {k} integers, got {line[:60]!r}", section)
        if any(x < 0 for x in v):
            self.fail(f"{what} must not be negative, got {line[:60]!r}", section)
        return v

    def count(self, n, room, section, what):
        if n > room:
            self.fail(f"truncated: {what} is {n:,} but only {room:,} fit in the section",
                      section)

    def tags(self, tags, section="Nodes"):
        if tags.size == 0:
            return
        lo, hi = int(tags.min()), int(tags.max())
        if lo < 1:
            self.fail(f"node tag {lo} (tags start at 1)", section)
        from ..memory import check_fits, format_bytes
        need = 8 * (hi + 1)
        if need > max(_TAG_MAP_FREE, _TAG_MAP_PER_BYTE * len(self.data)):
            self.fail(f"node tag {hi:,} is far beyond what a file of {len(self.data):,} bytes "
                      f"holds: meshio would allocate {format_bytes(need)} for its map of "
                      "tags; renumber the nodes (gmsh -renumber)", section)
        try:
            check_fits(8 * (hi + 1), f"meshio's map of node tags up to {hi:,}",
                       error=MeshError, hint="renumber the nodes (gmsh -renumber)")
        except MeshError as exc:
            self.fail(str(exc), section)
        self.max_tag = max(self.max_tag, hi)

    # ------------------------------------------------------------ sections
    def nodes(self, body):
        if self.version < 3:
            return self.nodes_v2(body)
        if self.version >= 4.1:  # 4.0's node blocks are laid out otherwise: counts only
            return self.nodes_v4(body)

    def numbers(self, text, section):
        """Every number of an ASCII block, read as meshio reads them (token by token,
        ignoring lines: ``numpy.fromfile(sep=" ")``)."""
        try:
            return np.fromstring(text.decode("latin-1"), sep=" ")
        except ValueError:
            self.fail("expected numbers only", section)

    def tag_values(self, v, section="Nodes"):
        """Node tags given as floats (meshio reads them so): integers >= 1."""
        if v.size and not (np.isfinite(v).all() and np.array_equal(v, np.round(v))):
            self.fail("node tags must be integers", section)
        if v.size and v.max() >= 2 ** 62:
            self.fail(f"node tag {v.max():.3g} is too large", section)
        return v.astype(np.int64)

    def nodes_v2(self, body):
        nl = body.find(b"\n")
        head, rest = (body, b"") if nl < 0 else (body[:nl], body[nl + 1:])
        (n,) = self.ints(head, 1, "Nodes", "the number of nodes")
        if self.binary:
            rec = np.dtype([("tag", f"{self.order}i4"), ("xyz", f"{self.order}f8", 3)])
            self.count(n, len(rest) // rec.itemsize, "Nodes", "the number of nodes")
            tags = np.frombuffer(rest, rec, n)["tag"].astype(np.int64)
        else:  # n records "tag x y z"
            self.count(n, len(rest) // 8, "Nodes", "the number of nodes")
            v = self.numbers(rest, "Nodes")
            self.count(4 * n, v.size, "Nodes", "4 x the number of nodes")
            tags = self.tag_values(v[0:4 * n:4])
        self.n_nodes += n
        self.tags(tags)

    def nodes_v4(self, body):
        if self.binary:
            return self.nodes_v4_binary(body)
        v = self.numbers(body, "Nodes")
        if v.size < 4:
            self.fail("truncated node header", "Nodes")
        if not np.isfinite(v[:4]).all() or np.any(v[:4] < 0):
            self.fail("bad node header numEntityBlocks numNodes minTag maxTag", "Nodes")
        blocks, n_total = int(v[0]), int(v[1])
        self.count(blocks, v.size // 4, "Nodes", "the number of node blocks")
        i, tags = 4, []
        for _ in range(blocks):
            if i + 4 > v.size:
                self.fail("truncated: fewer node blocks than announced", "Nodes")
            n = v[i + 3]
            if not np.isfinite(n) or n < 0 or n != int(n):
                self.fail("a node block's size must be a count", "Nodes")
            n = int(n)
            i += 4
            self.count(4 * n, v.size - i, "Nodes", "4 x a node block's size")
            tags.append(self.tag_values(v[i:i + n]))
            i += 4 * n
        self.n_nodes += n_total
        self.tags(np.concatenate(tags) if tags else np.zeros(0, np.int64))

    def nodes_v4_binary(self, body):
        st = f"{self.order}u{self.size}"
        if len(body) < 4 * self.size:
            self.fail("truncated node header", "Nodes")
        blocks, n_total, _, _ = np.frombuffer(body, st, 4).tolist()
        at, tags = 4 * self.size, []
        block_head = 12 + self.size
        self.count(blocks, (len(body) - at) // block_head, "Nodes", "the number of node blocks")
        for _ in range(blocks):
            if at + block_head > len(body):
                self.fail("truncated: fewer node blocks than announced", "Nodes")
            n = int(np.frombuffer(body, st, 1, at + 12)[0])
            at += block_head
            self.count(n, (len(body) - at) // (self.size + 24), "Nodes",
                       "a node block's size")
            tags.append(np.frombuffer(body, st, n, at).astype(np.int64))
            at += n * (self.size + 24)
        self.n_nodes += n_total
        self.tags(np.concatenate(tags) if tags else np.zeros(0, np.int64))

    def elements(self, body):
        if self.binary and self.version >= 3:
            if len(body) < 4 * self.size:
                self.fail("truncated element header", "Elements")
            n = int(np.frombuffer(body, f"{self.order}u{self.size}", 2)[1])
        elif self.version < 3:  # M
            n = self.ints(body.split(b"\n", 1)[0], 1, "Elements", "the element count")[0]
        else:  # numEntityBlocks numElements minTag maxTag
            n = self.ints(body.split(b"\n", 1)[0], 4, "Elements", "the element counts")[1]
        self.count(n, len(body) // 4, "Elements", "the number of elements")

    def data_section(self, name, body):
        """``$NodeData``-like: string, real and integer tag counts, then the values."""
        lines = body.split(b"\n")
        i = 0
        ints = None
        for what in ("string", "real", "integer"):
            if i >= len(lines):
                self.fail(f"truncated: no {what} tag count", name)
            (k,) = self.ints(lines[i], 1, name, f"the number of {what} tags")
            self.count(k, len(lines) - i - 1, name, f"the number of {what} tags")
            if what == "integer":
                ints = [self.ints(x, 1, name, "an integer tag")[0]
                        for x in lines[i + 1:i + 1 + k]]
            i += 1 + k
        if len(ints) >= 3:
            ncomp, nitems = ints[1], ints[2]
            if ncomp < 1:
                self.fail(f"{ncomp} components per value", name)
            rest = sum(len(x) + 1 for x in lines[i:])
            per = 4 + 8 * ncomp if self.binary else 2 * (1 + ncomp)
            self.count(nitems, rest // per, name, "the number of values")

    def counted_lines(self, name, body):
        lines = body.split(b"\n")
        (n,) = self.ints(lines[0], 1, name, f"the number of {name}")
        self.count(n, len(lines) - 1, name, f"the number of {name}")
