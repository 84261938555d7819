"""Structural validation of ASCII AVS UCD files (``.inp``) before VTK's
``vtkAVSucdReader`` reads them: it trusts the header's counts, the cells' node
ids and the data labels (a label line without a unit, ``density,`` as in
KVS.data's ``spx.inp``, makes it segfault). Binary UCD files (first byte 7)
are left to VTK, which checks their length itself. See docs/robustness.md.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import MeshError

#: Nodes per cell type of the UCD format (the types VTK's reader knows).
UCD_CELL_NODES = {b"pt": 1, b"line": 2, b"tri": 3, b"quad": 4, b"tet": 4, b"pyr": 5,
                  b"prism": 6, b"hex": 8}


def check_avs_ucd(path) -> dict:
    """Check an ASCII UCD file's sections against its header (raises :class:`MeshError`
    naming the line). Returns the header counts (``nodes``, ``cells``, ``node_data``,
    ``cell_data``)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MeshError(f"cannot read: {exc.strerror}", path=path) from None
    if data[:1] == b"\x07":
        return {}  # binary UCD: VTK compares the length the header implies with the file's
    lines = data.split(b"\n")
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith(b"#")):
        i += 1

    def fail(msg, at):
        raise MeshError(f"line {at + 1}: {msg} (AVS UCD)", path=path)

    def ints(at, n=None, what="integers"):
        if at >= len(lines):
            fail(f"truncated: {what} expected", at)
        toks = lines[at].split()
        try:
            vals = [int(t) for t in toks]
        except ValueError:
            fail(f"{what} expected, got {lines[at][:60]!r}", at)
        if n is not None and len(vals) < n:
            fail(f"{n} {what} expected, got {len(vals)}", at)
        return vals

    head = ints(i, 5, "header counts (nodes cells node-data cell-data model-data)")
    n_nodes, n_cells, n_nd, n_cd = head[:4]
    if min(head[:5]) < 0:
        fail(f"negative count in the header {head[:5]}", i)
    if n_nodes + n_cells > len(lines) - i:
        fail(f"the header announces {n_nodes} nodes and {n_cells} cells but the file has "
             f"{len(lines) - i - 1} more lines", i)
    i += 1
    ids = set()
    for k in range(i, i + n_nodes):
        toks = lines[k].split()
        if len(toks) < 4:
            fail(f"node line: id x y z expected, got {lines[k][:60]!r}", k)
        try:
            ids.add(int(toks[0]))
            [float(t) for t in toks[1:4]]
        except ValueError:
            fail(f"node line: id x y z expected, got {lines[k][:60]!r}", k)
    if len(ids) != n_nodes:
        fail(f"{n_nodes - len(ids)} repeated node ids", i)
    i += n_nodes
    for k in range(i, i + n_cells):
        toks = lines[k].split()
        if len(toks) < 3 or toks[2].lower() not in UCD_CELL_NODES:
            fail(f"cell line: id material type nodes... expected (types "
                 f"{', '.join(t.decode() for t in UCD_CELL_NODES)}), got {lines[k][:60]!r}", k)
        want = UCD_CELL_NODES[toks[2].lower()]
        if len(toks) != 3 + want:
            fail(f"a {toks[2].decode()} cell has {want} nodes, got {len(toks) - 3}", k)
        try:
            refs = [int(t) for t in toks[3:]]
        except ValueError:
            fail(f"cell line: integer node ids expected, got {lines[k][:60]!r}", k)
        missing = [r for r in refs if r not in ids]
        if missing:
            fail(f"cell refers to node {missing[0]}, which the file does not define", k)
    i += n_cells
    for count, what, n_rows in ((n_nd, "node", n_nodes), (n_cd, "cell", n_cells)):
        if not count:
            continue
        sizes = ints(i, 1, f"{what}-data component counts")
        n_comp, sizes = sizes[0], sizes[1:]
        if n_comp < 1 or len(sizes) != n_comp or min(sizes) < 1:
            fail(f"{what} data: 'n size1 .. sizen' with n >= 1 expected", i)
        i += 1
        for k in range(i, i + n_comp):
            if k >= len(lines):
                fail(f"truncated: {what}-data label expected", k)
            label, comma, unit = lines[k].rstrip(b"\r").partition(b",")
            if not comma or not unit:
                fail(f"{what}-data label {lines[k][:40].decode('latin-1')!r} needs a unit "
                     "after a comma ('label, unit'; VTK's reader crashes without one)", k)
        i += n_comp
        width = 1 + sum(sizes)
        if i + n_rows > len(lines):
            fail(f"truncated: {n_rows} {what}-data lines expected", len(lines) - 1)
        for k in range(i, i + n_rows):
            if len(lines[k].split()) != width:
                fail(f"{what}-data line: {width} values expected, got "
                     f"{len(lines[k].split())}", k)
        i += n_rows
    return {"nodes": n_nodes, "cells": n_cells, "node_data": n_nd, "cell_data": n_cd}
