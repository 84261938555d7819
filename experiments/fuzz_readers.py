"""Fuzz the mesh readers: hypothesis-driven byte mutation of valid files.

``python -m experiments.fuzz_readers --seconds 600`` mutates small valid
``.off`` tet files, PLOT3D grid/Q pairs (big- and little-endian, Fortran
records, float64, IBLANK), legacy ``.vtk`` files (ASCII and binary, the 3.0
``CELLS n size`` layout with mixed cell types and the 5.1 OFFSETS/CONNECTIVITY
layout), ``.vtu`` files in every payload layout VTK writes (ASCII; inline
base64; appended raw and base64; uncompressed, zlib, LZ4 and LZMA blocks) and
gmsh ``.msh`` files written by meshio (2.2 and 4.1, ASCII and binary, read
through meshio) and loads each mutant with :func:`slicer.load_mesh` **in a forked
child** (``tests/_isolated.py``), so a segfault, an abort or a hang in VTK is a
recorded outcome. Mutations (1 to 3 per input, drawn by hypothesis): byte
flips, truncation, deletion, insertion, duplication of a span, replacement of a
number token by a hostile value (-1, 2**31, 1e309, nan, text, ...) and, for
binary files, overwrites of aligned 32-bit words with hostile integers.

Every input gets one of:

* ``mesh``: a valid mesh (``TetMesh`` validated it: finite points, indices in
  range, no degenerate cells kept);
* ``clean``: a :class:`slicer.errors.SlicerError` whose message names the file;
* ``unnamed``: a SlicerError that does not name the file (a defect);
* ``exception``: any other exception (a defect: IndexError, ValueError, ...);
* ``crash``: the child died of a signal (segfault, abort): a defect;
* ``hang``: the child ran past ``--timeout`` seconds (a defect).

The first input of each distinct defect (format, outcome, exception type,
message with numbers and paths stripped) is kept under ``--keep``
(default ``tests/data/fuzz/``) with an entry in its ``MANIFEST.json``;
``tests/io/test_robustness_fuzz.py`` replays every kept input. A summary (counts
per format and outcome, the defects) goes to ``--json`` (default
``experiments/results/fuzz_readers.json``) and stdout as a Markdown table.

``--replay`` loads the kept inputs again and reports what each gets now.
``--raw-vtk`` bypasses :mod:`slicer.io.vtk_check` (VTK alone reads the files):
it shows what the validator protects against, and the crashes it finds are
kept as regression tests of the validator.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
import tempfile
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from _isolated import run_isolated  # noqa: E402

KEEP = ROOT / "tests" / "data" / "fuzz"
JSON_OUT = ROOT / "experiments" / "results" / "fuzz_readers.json"

#: Number tokens substituted into text (and the text parts of binary files).
HOSTILE_TOKENS = [b"-1", b"0", b"1", b"2", b"3", b"4", b"5", b"7", b"12", b"-2147483648",
                  b"2147483647", b"4294967296", b"9223372036854775807",
                  b"99999999999999999999", b"1e309", b"-1e309", b"nan", b"inf", b"x", b"",
                  b"0.5", b"1e-320", b"0x10", b"\x00", b"1000000000", b"-7"]
#: 32-bit integers written over aligned words of binary files.
HOSTILE_INTS = [-1, 0, 1, 2, 3, 4, 12, 2 ** 31 - 1, -2 ** 31, 2 ** 30, 2 ** 16, 1000003,
                0x7FC00000]  # the last one is a float32 NaN's bit pattern
NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


# ------------------------------------------------------------------ seeds
def _grid(n=2):
    """Points and 6-tet Kuhn connectivity of an n x n x n cube grid."""
    from slicer.io.structured import structured_tets
    a = np.linspace(0.0, 1.0, n + 1)
    x, y, z = np.meshgrid(a, a, a, indexing="ij")
    pts = np.stack([x.ravel("F"), y.ravel("F"), z.ravel("F")], axis=1)
    return pts, structured_tets((n + 1,) * 3)


def _legacy_ascii_30(pts, tets):
    """A 3.0 legacy file with ``CELLS n size``, mixed cells: tets + one hexahedron,
    wedge, pyramid and a triangle (2-D cells are dropped by the loader)."""
    n = len(pts)
    extra = [(12, [0, 1, 4, 3, 9, 10, 13, 12]), (13, [0, 1, 3, 9, 10, 12]),
             (14, [0, 1, 4, 3, 9]), (5, [0, 1, 3])]
    cells = [(10, list(t)) for t in tets[:6]] + extra
    size = sum(len(c) + 1 for _, c in cells)
    out = ["# vtk DataFile Version 3.0", "fuzz seed", "ASCII", "DATASET UNSTRUCTURED_GRID",
           f"POINTS {n} float"]
    out += [" ".join(f"{v:.6g}" for v in p) for p in pts]
    out.append(f"CELLS {len(cells)} {size}")
    out += [" ".join(map(str, [len(c)] + c)) for _, c in cells]
    out.append(f"CELL_TYPES {len(cells)}")
    out += [str(t) for t, _ in cells]
    out += [f"POINT_DATA {n}", "SCALARS s float 1", "LOOKUP_TABLE default"]
    out += [f"{v:.6g}" for v in pts.sum(axis=1)]
    return ("\n".join(out) + "\n").encode()


def _legacy_binary_30(pts, tets):
    """A 3.0 legacy BINARY file (big-endian float32 points, int32 cells)."""
    n, m = len(pts), len(tets)
    parts = [b"# vtk DataFile Version 3.0\nfuzz seed\nBINARY\nDATASET UNSTRUCTURED_GRID\n",
             f"POINTS {n} float\n".encode(), pts.astype(">f4").tobytes(), b"\n",
             f"CELLS {m} {5 * m}\n".encode(),
             np.column_stack([np.full(m, 4), tets]).astype(">i4").tobytes(), b"\n",
             f"CELL_TYPES {m}\n".encode(), np.full(m, 10, ">i4").tobytes(), b"\n",
             f"POINT_DATA {n}\nSCALARS s float 1\nLOOKUP_TABLE default\n".encode(),
             pts.sum(axis=1).astype(">f4").tobytes(), b"\n"]
    return b"".join(parts)


def make_seeds(tmp: Path) -> dict:
    """{format: {seed name: {file suffix: bytes}}} of valid inputs."""
    from slicer.io import to_pyvista
    from slicer.io.off import write_off
    from slicer.io.plot3d import write_plot3d
    from slicer.model.mesh import TetMesh

    pts, tets = _grid(2)
    seeds = {"off": {}, "plot3d": {}, "vtk": {}}
    p = tmp / "s.off"
    write_off(p, pts, tets, pts[:, 0])
    seeds["off"]["grid"] = {".off": p.read_bytes()}
    p2, t2 = _grid(1)
    write_off(p, p2, t2, p2[:, 2] * 3.5)
    seeds["off"]["cube"] = {".off": p.read_bytes()}

    dims = (3, 3, 2)
    a = [np.linspace(0, 1, d) for d in dims]
    x, y, z = np.meshgrid(*a, indexing="ij")
    xyz = np.stack([x.ravel("F"), y.ravel("F"), z.ravel("F")], axis=1)
    q = np.column_stack([1 + xyz[:, 0], 0.1 + xyz[:, 1], 0.2 * xyz[:, 2], 0.3 + 0 * xyz[:, 0],
                         2.5 + xyz.sum(axis=1)])
    variants = {"be": {}, "le-bc-f8": dict(byte_order="<", byte_count=True, precision=8),
                "be-bc": dict(byte_count=True),
                "iblank": dict(iblank=np.r_[np.ones(len(xyz) - 1, int), 0])}
    for name, kw in variants.items():
        gx, gq = tmp / "sxyz.bin", tmp / "sq.bin"
        write_plot3d(gx, gq, dims, xyz, q, (0.5, 0.0, 100.0, 0.0), **kw)
        seeds["plot3d"][name] = {"xyz.bin": gx.read_bytes(), "q.bin": gq.read_bytes()}

    mesh = TetMesh.from_arrays(pts, tets, {"s": pts.sum(axis=1)})
    g = to_pyvista(mesh)
    for name, binary in (("ascii-5.1", False), ("binary-5.1", True)):
        v = tmp / "s.vtk"
        g.save(str(v), binary=binary)
        seeds["vtk"][name] = {".vtk": v.read_bytes()}
    seeds["vtu"] = {}
    for name, binary in (("ascii", False), ("binary", True)):
        v = tmp / "s.vtu"
        g.save(str(v), binary=binary)
        seeds["vtu"][name] = {".vtu": v.read_bytes()}
    from slicer.io.pyvista import write_vtk_xml
    for name, comp, mode, header in (("zlib-appended", "zlib", "appended", "UInt64"),
                                     ("lz4-binary", "lz4", "binary", "UInt32"),
                                     ("lzma-appended-base64", "lzma", "appended-base64",
                                      "UInt64"),
                                     ("raw-appended", None, "appended", "UInt32"),
                                     ("base64-binary", None, "binary", "UInt64")):
        v = tmp / "s.vtu"
        write_vtk_xml(mesh, v, compressor=comp, data_mode=mode, header_type=header,
                      block_size=512)  # several blocks per array
        seeds["vtu"][name] = {".vtu": v.read_bytes()}
    seeds["msh"] = {}
    import meshio
    for name, fmt, binary in (("gmsh22-ascii", "gmsh22", False),
                              ("gmsh41-ascii", "gmsh", False),
                              ("gmsh41-binary", "gmsh", True)):
        v = tmp / "s.msh"
        # Python floats: meshio's ASCII writer quotes NumPy 2 scalars with repr
        s_ = pts.sum(axis=1) if binary else np.array(pts.sum(axis=1).tolist(), dtype=object)
        meshio.write(str(v), meshio.Mesh(pts, [("tetra", tets)], point_data={"s": s_}),
                     file_format=fmt, binary=binary)
        seeds["msh"][name] = {".msh": v.read_bytes()}
    seeds["vtk"]["ascii-3.0-mixed"] = {".vtk": _legacy_ascii_30(pts, tets)}
    seeds["vtk"]["binary-3.0"] = {".vtk": _legacy_binary_30(pts, tets)}
    return seeds


# -------------------------------------------------------------- mutation
def mutation_strategy():
    from hypothesis import strategies as st
    op = st.sampled_from(["flip", "truncate", "delete", "insert", "duplicate", "token",
                          "token", "token", "word"])
    return st.lists(st.tuples(op, st.integers(0, 2 ** 31), st.integers(0, 2 ** 31),
                              st.integers(0, 255)), min_size=1, max_size=3)


def mutate(data: bytes, ops, binary: bool) -> bytes:
    """Apply drawn operations ``(op, a, b, c)`` (integers reduced mod the length)."""
    b = bytearray(data)
    for op, a, x, c in ops:
        n = len(b)
        if n == 0:
            b = bytearray(HOSTILE_TOKENS[c % len(HOSTILE_TOKENS)])
            continue
        i = a % n
        if op == "flip":
            b[i] = c
        elif op == "truncate":
            del b[i:]
        elif op == "delete":
            del b[i:i + 1 + x % 16]
        elif op == "insert":
            b[i:i] = bytes([c]) * (1 + x % 8) if x % 2 else HOSTILE_TOKENS[c % len(
                HOSTILE_TOKENS)] + b" "
        elif op == "duplicate":
            span = bytes(b[i:i + 1 + x % 64])
            b[i:i] = span
        elif op == "token":
            toks = list(NUMBER.finditer(bytes(b)))
            if not toks:
                continue
            t = toks[i % len(toks)] if not x % 3 else toks[(x // 3) % min(len(toks), 24)]
            b[t.start():t.end()] = HOSTILE_TOKENS[c % len(HOSTILE_TOKENS)]
        elif op == "word":
            j = (i // 4) * 4 if not x % 2 else ((x // 2) % max(1, min(n, 64) // 4)) * 4
            v = HOSTILE_INTS[c % len(HOSTILE_INTS)]
            order = ">" if c % 2 == 0 else "<"
            b[j:j + 4] = np.array([v], np.int64).astype(order + "i4").tobytes() \
                if v < 2 ** 31 else np.array([v], np.uint32).astype(order + "u4").tobytes()
    return bytes(b)


# ---------------------------------------------------------------- outcome
RAW_VTK = False


def _load(path):
    """What the child runs: load and describe the mesh (small, picklable)."""
    warnings.simplefilter("ignore")
    import slicer
    if RAW_VTK:
        from slicer.io import vtk_check, vtk_xml
        vtk_check.check_legacy_vtk = vtk_xml.check_vtk_xml = lambda p: None
    m = slicer.load_mesh(path)
    finite = bool(np.isfinite(m.points).all()) and all(
        bool(np.isfinite(v).all()) for v in m.fields.values())
    return {"n_points": m.n_points, "n_tets": m.n_tets, "finite": finite,
            "fields": list(m.fields)}


def classify(outcome, names) -> str:
    if outcome.kind == "ok":
        return "mesh" if outcome.value["finite"] else "exception"
    if outcome.kind == "timeout":
        return "hang"
    if outcome.kind == "signal":
        return "crash"
    if "SlicerError" in outcome.mro:
        return "clean" if any(n in outcome.message for n in names) else "unnamed"
    return "exception"


def signature(fmt, kind, outcome, seed="") -> str:
    if kind in ("crash", "hang"):  # no message to tell them apart: one per seed
        return f"{fmt}|{kind}|{seed}|{outcome.signal}"
    msg = outcome.message
    msg = re.sub(r"/\S+", "<path>", msg)
    msg = re.sub(r"0x[0-9a-fA-F]+|\d+(\.\d+)?(e[-+]?\d+)?", "N", msg)
    detail = outcome.exc_type or str(outcome.signal)
    return f"{fmt}|{kind}|{detail}|{msg[:90]}"


DEFECTS = ("unnamed", "exception", "crash", "hang")


class Fuzzer:
    def __init__(self, work: Path, keep: Path, timeout: float):
        self.work, self.keep, self.timeout = work, keep, timeout
        self.counts = Counter()
        self.defects = {}          # signature -> entry
        self.cases = 0
        self.keep.mkdir(parents=True, exist_ok=True)
        self.manifest_path = keep / "MANIFEST.json"
        self.manifest = json.loads(self.manifest_path.read_text()) \
            if self.manifest_path.exists() else {}

    def write_case(self, fmt, files, where: Path, stem="case"):
        paths = {}
        for suffix, data in files.items():
            p = where / f"{stem}{suffix}"
            p.write_bytes(data)
            paths[suffix] = p
        main = paths.get(".off") or paths.get(".vtk") or paths.get(".vtu") or \
            paths.get(".msh") or paths["xyz.bin"]
        return main, [str(p) for p in paths.values()]

    def run_case(self, fmt, seed, files):
        main, names = self.write_case(fmt, files, self.work)
        out = run_isolated(_load, str(main), timeout=self.timeout)
        kind = classify(out, names)
        self.cases += 1
        self.counts[(fmt, kind)] += 1
        if kind in DEFECTS:
            sig = signature(fmt, kind, out, seed)
            if sig not in self.defects:
                self.defects[sig] = self.save(fmt, seed, kind, out, files)
            self.defects[sig]["hits"] = self.defects[sig].get("hits", 0) + 1
        return kind

    def save(self, fmt, seed, kind, out, files) -> dict:
        h = hashlib.sha256(b"".join(files[k] for k in sorted(files))).hexdigest()[:10]
        stem = f"{fmt}-{kind}-{h}"
        _, names = self.write_case(fmt, files, self.keep, stem)
        entry = {"files": [Path(n).name for n in names], "format": fmt, "seed": seed,
                 "found": kind, "found_detail": str(out)[:300],
                 "found_with": "VTK alone (--raw-vtk)" if RAW_VTK else "slicer.load_mesh",
                 "found_on": time.strftime("%Y-%m-%d")}
        self.manifest[stem] = entry
        self.manifest_path.write_text(json.dumps(self.manifest, indent=1, sort_keys=True)
                                      + "\n")
        print(f"  DEFECT {kind}: {stem}: {str(out)[:160]}", flush=True)
        return dict(entry, stem=stem)


def fuzz(seconds, formats, keep=KEEP, timeout=20.0, batch=50, json_out=JSON_OUT):
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import strategies as st

    import pyvista  # noqa: F401 - imported once here, so forked children start fast

    with tempfile.TemporaryDirectory(prefix="fuzz-readers-") as tmp:
        tmp = Path(tmp)
        seeds = make_seeds(tmp)
        fz = Fuzzer(tmp, Path(keep), timeout)
        # every seed must load cleanly, or the fuzzer measures nothing
        for fmt in formats:
            for name, files in seeds[fmt].items():
                kind = fz.run_case(fmt, name, files)
                if kind != "mesh":
                    raise SystemExit(f"seed {fmt}/{name} does not load: {kind}")
        fz.counts.clear()
        fz.cases = 0
        ops = mutation_strategy()

        @settings(max_examples=batch, deadline=None, database=None,
                  phases=[Phase.generate], suppress_health_check=list(HealthCheck))
        @given(data=st.data())
        def one(data):
            fmt = data.draw(st.sampled_from(formats))
            seed = data.draw(st.sampled_from(sorted(seeds[fmt])))
            files = dict(seeds[fmt][seed])
            target = data.draw(st.sampled_from(sorted(files)))
            binary = fmt == "plot3d" or "binary" in seed or "appended" in seed
            files[target] = mutate(files[target], data.draw(ops), binary)
            fz.run_case(fmt, seed, files)

        t0 = time.monotonic()
        last = t0
        while time.monotonic() - t0 < seconds:
            one()
            if time.monotonic() - last > 30:
                last = time.monotonic()
                print(f"  {last - t0:6.0f} s: {fz.cases} inputs, {len(fz.defects)} distinct "
                      f"defects", flush=True)
        elapsed = time.monotonic() - t0
    summary = {
        "seconds": round(elapsed, 1), "inputs": fz.cases, "formats": formats,
        "raw_vtk": RAW_VTK,
        "timeout_s": timeout,
        "counts": {f"{f}/{k}": n for (f, k), n in sorted(fz.counts.items())},
        "defects": list(fz.defects.values()),
        "command": "python -m experiments.fuzz_readers " + " ".join(sys.argv[1:]),
    }
    Path(json_out).parent.mkdir(parents=True, exist_ok=True)
    Path(json_out).write_text(json.dumps(summary, indent=1) + "\n")
    print(markdown(summary))
    return summary


def markdown(summary) -> str:
    kinds = ("mesh", "clean") + DEFECTS
    how = " with slicer.io.vtk_check bypassed (VTK alone)" if summary.get("raw_vtk") else ""
    lines = [f"Fuzzed{how} for {summary['seconds']:.0f} s: {summary['inputs']:,} inputs "
             f"(timeout {summary['timeout_s']:.0f} s per input).", "",
             "| format | " + " | ".join(kinds) + " |", "|---" * (len(kinds) + 1) + "|"]
    for f in summary["formats"]:
        row = [str(summary["counts"].get(f"{f}/{k}", 0)) for k in kinds]
        lines.append(f"| {f} | " + " | ".join(row) + " |")
    lines.append("")
    lines.append(f"{len(summary['defects'])} distinct defects"
                 + (":" if summary["defects"] else "."))
    for d in summary["defects"]:
        lines.append(f"- `{d['stem']}` ({d['hits']} hits): {d['found_detail'][:140]}")
    return "\n".join(lines)


def replay(keep=KEEP, timeout=20.0):
    """Load every kept input again; returns {stem: outcome kind}."""
    import pyvista  # noqa: F401
    manifest = json.loads((Path(keep) / "MANIFEST.json").read_text())
    now = {}
    for stem, entry in sorted(manifest.items()):
        files = [Path(keep) / f for f in entry["files"]]
        main = next(f for f in files if f.name.endswith((".off", ".vtk", ".vtu", ".msh",
                                                          "xyz.bin")))
        out = run_isolated(_load, str(main), timeout=timeout)
        now[stem] = classify(out, [str(f) for f in files])
        print(f"{stem:40s} found {entry['found']:9s} now {now[stem]:9s} {str(out)[:110]}")
    return now


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="fuzzing time (default 60)")
    ap.add_argument("--formats", default="off,plot3d,vtk,vtu,msh",
                    help="comma-separated: off, plot3d, vtk, vtu, msh (default all)")
    ap.add_argument("--timeout", type=float, default=20.0,
                    help="seconds before an input counts as a hang (default 20)")
    ap.add_argument("--keep", default=str(KEEP), help="folder of kept defect inputs")
    ap.add_argument("--json", default=str(JSON_OUT), help="summary JSON")
    ap.add_argument("--replay", action="store_true", help="re-run the kept inputs only")
    ap.add_argument("--raw-vtk", action="store_true",
                    help="bypass slicer.io.vtk_check: fuzz VTK's readers alone")
    a = ap.parse_args(argv)
    global RAW_VTK
    RAW_VTK = a.raw_vtk
    if a.replay:
        replay(a.keep, a.timeout)
        return 0
    formats = [f.strip() for f in a.formats.split(",") if f.strip()]
    bad = [f for f in formats if f not in ("off", "plot3d", "vtk", "vtu", "msh")]
    if bad:
        ap.error(f"unknown format(s): {', '.join(bad)}")
    fuzz(a.seconds, formats, keep=a.keep, timeout=a.timeout, json_out=a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
