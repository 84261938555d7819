"""Hostile files through every reader: a MeshError naming the file, never an
IndexError, a segfault or a hang, and never a huge allocation from a count.

Anything that could crash VTK runs in a forked child (``_isolated.run_isolated``),
so a segfault fails one test instead of ending the run. ``test_readers.py``
covers the ``.off`` and PLOT3D readers' own error messages in detail; this
file covers legacy and XML VTK files (read by VTK through pyvista, after
:mod:`slicer.io.vtk_check`), every format through :func:`slicer.load_mesh` and
the CLI, and the memory a hostile count may cost.
"""

import os
import subprocess
import sys
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest

from _isolated import run_isolated
from _meshes import box_mesh
from slicer.errors import MeshError
from slicer.io import to_pyvista
from slicer.io.off import read_off, write_off
from slicer.io.plot3d import write_plot3d
from slicer.io.vtk_check import check_legacy_vtk
from slicer.io.vtk_xml import check_vtk_xml

DATA = Path(os.environ["SLICER_DATA"]) if os.environ.get("SLICER_DATA") else None


def _load(path):
    """Runs in the child: load, return small facts (picklable)."""
    warnings.simplefilter("ignore")
    import slicer
    m = slicer.load_mesh(path)
    return {"n_points": m.n_points, "n_tets": m.n_tets, "fields": sorted(m.fields)}


def expect_mesh_error(path, match=None, timeout=60, names=None):
    """Loading ``path`` in a child raises a MeshError that names the file (or
    one of ``names``: the Q file of a PLOT3D grid)."""
    out = run_isolated(_load, str(path), timeout=timeout)
    assert not out.crashed, f"{path.name}: {out}"
    assert out.kind == "raised", f"{path.name} loaded: {out.value}"
    assert "MeshError" in out.mro, f"{path.name}: {out}\n{out.traceback}"
    assert any(str(n) in out.message for n in (names or [path])), out.message
    if match is not None:
        import re
        assert re.search(match, out.message, re.I), out.message
    return out.message


def expect_mesh(path, timeout=60):
    out = run_isolated(_load, str(path), timeout=timeout)
    assert out.kind == "ok", f"{path.name}: {out}\n{out.traceback}"
    return out.value


# ============================================================ legacy .vtk
MESH = box_mesh((1, 1, 1))  # 8 points, 6 tets


@pytest.fixture(scope="module")
def legacy(tmp_path_factory):
    """Valid legacy files: 5.1 ASCII (OFFSETS/CONNECTIVITY) and a hand-written 3.0."""
    d = tmp_path_factory.mktemp("legacy")
    g = to_pyvista(MESH)
    g.save(str(d / "a51.vtk"), binary=False)
    g.save(str(d / "b51.vtk"), binary=True)
    old = ("# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n"
           "POINTS 5 float\n0 0 0 1 0 0 0 1 0 0 0 1 1 1 1\n"
           "CELLS 2 10\n4 0 1 2 3\n4 1 2 3 4\nCELL_TYPES 2\n10\n10\n"
           "POINT_DATA 5\nSCALARS s float 1\nLOOKUP_TABLE default\n0 1 2 3 4\n")
    (d / "a30.vtk").write_text(old)
    return {"a51": (d / "a51.vtk").read_text(), "a30": old,
            "b51": (d / "b51.vtk").read_bytes()}


def _legacy_case(name):
    """(seed, edit, expected message) of each hostile legacy file."""
    a51 = [
        ("truncated in the points", lambda s: s[:120], "truncated"),
        ("truncated in the connectivity", lambda s: s[:s.index("CONNECTIVITY") + 30],
         "truncated"),
        ("truncated in the point data", lambda s: s[:-10], "truncated"),
        ("no header line", lambda s: s.split("\n", 1)[1], "not a legacy VTK file"),
        ("unknown version", lambda s: s.replace("Version 5.1", "Version 1000000000"),
         "version"),
        ("BINARY declared, ASCII data", lambda s: s.replace("ASCII", "BINARY"),
         "unknown section|truncated"),
        ("more points declared", lambda s: s.replace("POINTS 8", "POINTS 9"),
         "expected numbers"),
        ("fewer points declared", lambda s: s.replace("POINTS 8", "POINTS 7"),
         "unknown section"),
        ("huge point count", lambda s: s.replace("POINTS 8", "POINTS 1000000000000"),
         "truncated"),
        ("negative point count", lambda s: s.replace("POINTS 8", "POINTS -8"),
         "at least 0"),
        ("index out of range", lambda s: s.replace("5 7 0 5 1 7", "5 7 0 5 1 99"),
         "outside"),
        ("negative index", lambda s: s.replace("5 7 0 5 1 7", "5 7 0 5 1 -3"), "outside"),
        ("index beyond int64", lambda s: s.replace("5 7 0 5 1 7", "5 7 0 5 1 " + "9" * 25),
         "expected integers"),
        ("offset beyond the connectivity",
         lambda s: s.replace("0 4 8 12 16 20 24", "0 4 8 12 16 20 2400"), "offsets"),
        ("decreasing offsets", lambda s: s.replace("0 4 8 12 16 20 24", "0 4 8 2 16 20 24"),
         "offsets"),
        ("huge cell count", lambda s: s.replace("CELLS 7 24", "CELLS 7000000000 24"),
         "truncated"),
        ("cell type with more points", lambda s: s.replace("CELL_TYPES 6\n10\n",
                                                           "CELL_TYPES 6\n12\n"),
         "wrong number of points"),
        ("unknown cell type", lambda s: s.replace("CELL_TYPES 6\n10\n", "CELL_TYPES 6\n77\n"),
         "cell type 77"),
        ("cell type count", lambda s: s.replace("CELL_TYPES 6", "CELL_TYPES 60"),
         "CELL_TYPES 60"),
        ("NaN coordinate", lambda s: s.replace("0 0 0 1 0 0 0 1 0", "nan 0 0 1 0 0 0 1 0"),
         "NaN"),
        ("infinite coordinate", lambda s: s.replace("0 0 0 1 0 0 0 1 0", "1e309 0 0 1 0 0 0 1 0"),
         "NaN or infinite|VTK could not read"),  # VTK's parser refuses 1e309 itself
        ("text coordinate", lambda s: s.replace("0 0 0 1 0 0 0 1 0", "zero 0 0 1 0 0 0 1 0"),
         "expected numbers"),
        ("underscore in a number", lambda s: s.replace("0 0 0 1 0 0 0 1 0", "0 0 0 1_0 0 0 1 0"),
         "underscore"),
        ("text index", lambda s: s.replace("5 7 0 5 1 7", "5 7 0 5 1 x"), "expected integers"),
        ("point data count", lambda s: s.replace("POINT_DATA 8", "POINT_DATA 80"),
         "POINT_DATA 80"),
        ("NaN scalar", lambda s: s.replace("0 1 2 3 -1 0 1 2", "nan 1 2 3 -1 0 1 2"), "NaN"),
        ("empty file", lambda s: "", "not a legacy VTK file"),
        ("binary garbage", lambda s: "\x00\xff" * 100, "not a legacy VTK file"),
        ("unknown dataset", lambda s: s.replace("UNSTRUCTURED_GRID", "TETRAHEDRA"),
         "unknown dataset"),
    ]
    a30 = [
        # the two that corrupted VTK's heap (abort) before the validator
        ("cell record longer than the header", lambda s: s.replace("4 1 2 3 4", "9 1 2 3 4"),
         "records take"),
        ("absurd cell count", lambda s: s.replace("CELLS 2 10", "CELLS 2000000000 10"),
         "cannot fit"),
        ("cell list shorter than the header", lambda s: s.replace("CELLS 2 10", "CELLS 2 8"),
         "records take|outside"),
        ("negative point count in a record", lambda s: s.replace("4 1 2 3 4", "-4 1 2 3 4"),
         "negative"),
        ("index out of range", lambda s: s.replace("4 1 2 3 4", "4 1 2 3 40"), "outside"),
        ("hexahedron with 4 points", lambda s: s.replace("CELL_TYPES 2\n10\n10",
                                                         "CELL_TYPES 2\n10\n12"),
         "wrong number of points"),
        ("SCALARS without LOOKUP_TABLE", lambda s: s.replace("LOOKUP_TABLE default\n", ""),
         "LOOKUP_TABLE"),
        ("CELL_TYPES before CELLS", lambda s: s.replace("CELLS 2 10\n4 0 1 2 3\n4 1 2 3 4\n", ""),
         "before CELLS"),
    ]
    return {"a51": a51, "a30": a30}[name]


LEGACY_CASES = [("a51", c) for c in _legacy_case("a51")] + \
    [("a30", c) for c in _legacy_case("a30")]


@pytest.mark.parametrize("seed, case", LEGACY_CASES,
                         ids=[f"{s}-{c[0].replace(' ', '_')}" for s, c in LEGACY_CASES])
def test_hostile_legacy_vtk_is_a_mesh_error(legacy, tmp_path, seed, case):
    _, edit, match = case
    path = tmp_path / "bad.vtk"
    path.write_bytes(edit(legacy[seed]).encode("latin-1"))
    expect_mesh_error(path, match)


@pytest.mark.parametrize("damage, match", [
    (lambda b: b[:200], "truncated"),
    (lambda b: b.replace(b"POINTS 8 double", b"POINTS 8000 double"), "truncated"),
    (lambda b: b.replace(b"CELLS 7 24", b"CELLS 7 2400000"), "truncated"),
    (lambda b: b.replace(b"OFFSETS vtktypeint64", b"OFFSETS vtktypeint128"), "data type"),
    (lambda b: b.replace(b"CELL_TYPES 6", b"CELL_TYPES 5"), "CELL_TYPES 5"),
])
def test_hostile_binary_legacy_vtk(legacy, tmp_path, damage, match):
    path = tmp_path / "bad.vtk"
    path.write_bytes(damage(legacy["b51"]))
    msg = expect_mesh_error(path, match)
    assert "byte " in msg  # binary files are located by byte offset, not line


def test_binary_index_out_of_range(legacy, tmp_path):
    b = bytearray(legacy["b51"])
    at = b.index(b"CONNECTIVITY vtktypeint64\n") + len(b"CONNECTIVITY vtktypeint64\n")
    b[at:at + 8] = np.array([10 ** 6], ">i8").tobytes()
    path = tmp_path / "bad.vtk"
    path.write_bytes(bytes(b))
    expect_mesh_error(path, "outside")


@pytest.mark.parametrize("kind", ["ascii", "binary"])
def test_valid_legacy_files_of_every_layout_pass_the_validator(tmp_path, kind):
    """The validator must not refuse what VTK reads correctly: vectors, cell
    data, field data, metadata, every dataset type pyvista writes."""
    import pyvista as pv
    g = to_pyvista(MESH)
    g.point_data["v"] = np.asarray(MESH.points) * 2.0
    g.point_data["n"] = np.arange(MESH.n_points, dtype=np.int32)
    g.cell_data["c"] = np.arange(MESH.n_tets, dtype=float)
    g.field_data["meta"] = np.array([1.5, 2.5])
    binary = kind == "binary"
    files = {}
    files["ug"] = tmp_path / "ug.vtk"
    g.save(str(files["ug"]), binary=binary)
    sg = pv.StructuredGrid(*np.meshgrid(np.arange(3.0), np.arange(2.0), np.arange(2.0),
                                        indexing="ij"))
    sg.point_data["s"] = np.arange(sg.n_points, dtype=float)
    files["sg"] = tmp_path / "sg.vtk"
    sg.save(str(files["sg"]), binary=binary)
    im = pv.ImageData(dimensions=(3, 3, 2))
    im.point_data["s"] = np.arange(im.n_points, dtype=float)
    files["im"] = tmp_path / "im.vtk"
    im.save(str(files["im"]), binary=binary)
    rg = pv.RectilinearGrid(np.arange(3.0), np.array([0.0, 0.5]), np.array([0.0, 2.0]))
    rg.point_data["s"] = np.arange(rg.n_points, dtype=float)
    files["rg"] = tmp_path / "rg.vtk"
    rg.save(str(files["rg"]), binary=binary)
    pd = pv.Sphere(theta_resolution=6, phi_resolution=5)
    files["pd"] = tmp_path / "pd.vtk"
    pd.save(str(files["pd"]), binary=binary)
    for name, path in files.items():
        info = check_legacy_vtk(path)
        assert info["complete"], name
    facts = expect_mesh(files["ug"])
    assert facts["n_tets"] == 6 and {"v_magnitude", "n"} <= set(facts["fields"])
    for name, hexes in (("sg", 2), ("im", 4), ("rg", 2)):  # 5 or 6 tets per hexahedron
        assert expect_mesh(files[name])["n_tets"] in (5 * hexes, 6 * hexes), name
    expect_mesh_error(files["pd"], "no 3D cells")


def test_real_legacy_files_pass_the_validator():
    if DATA is None or not (DATA / "spx" / "spx.vtk").is_file():
        pytest.skip("data directory absent")
    for rel, n in (("spx/spx.vtk", 12936), ("post_vtk_subset/post.vtk", 8750)):
        info = check_legacy_vtk(DATA / rel)
        assert info["complete"] and info["n_cells"] == n


def test_huge_counts_allocate_nothing(tmp_path):
    """A count of 10^12 in a 300-byte file is refused from the file size: the
    check allocates a few kB, not 24 TB (tracemalloc sees NumPy's allocations)."""
    cases = {
        "a.off": "1000000000000 1000000000000\n0 0 0 0\n0 0 0 0\n",
        "b.vtk": ("# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                  "POINTS 1000000000000 float\n0 0 0\n"),
        "c.vtk": ("# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                  "POINTS 1 float\n0 0 0\nCELLS 1 4000000000000\n4 0 0 0 0\n"),
        "d.vtu": ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1">\n'
                  '<UnstructuredGrid><Piece NumberOfPoints="100000000000" NumberOfCells="1">'
                  "</Piece></UnstructuredGrid></VTKFile>\n"),
    }

    def peak_of_load(path):
        tracemalloc.start()
        try:
            _load(path)
        except MeshError as exc:
            msg = str(exc)
        else:  # pragma: no cover - the test fails below
            msg = "loaded"
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return peak, msg

    for name, text in cases.items():
        p = tmp_path / name
        p.write_text(text)
        out = run_isolated(peak_of_load, str(p), timeout=60)
        assert out.kind == "ok", out
        peak, msg = out.value
        assert str(p) in msg and ("truncated" in msg or "cannot fit" in msg), msg
        assert peak < 2_000_000, f"{name}: {peak:,} bytes allocated"


# ============================================================ VTK XML
def test_hostile_xml_counts(tmp_path):
    g = to_pyvista(MESH)
    good = tmp_path / "g.vtu"
    g.save(str(good))
    text = good.read_bytes()
    assert expect_mesh(good)["n_tets"] == 6
    assert check_vtk_xml(good)["pieces"] == [{"NumberOfPoints": 8, "NumberOfCells": 6}]
    for old, new, match in [
        (b'NumberOfPoints="8"', b'NumberOfPoints="4294967296"', "cannot fit"),
        (b'NumberOfCells="6"', b'NumberOfCells="-2147483648"', "non-negative"),
        (b'NumberOfPoints="8"', b'NumberOfPoints="eight"', "not an integer"),
        (b'NumberOfComponents="3"', b'NumberOfComponents="0"', "at least 1"),
        (b'header_type="UInt32"', b'header_type="UInt16"', "header_type"),
        (b"<VTKFile", b"<VTKFail", "not a VTK XML file"),
        (b"<Piece", b"<Peace", "no <Piece>"),
    ]:
        assert old in text, old
        bad = tmp_path / "bad.vtu"
        bad.write_bytes(text.replace(old, new, 1))
        expect_mesh_error(bad, match)
    bad.write_bytes(text[: len(text) // 2])  # truncated: VTK's own error, as a MeshError
    expect_mesh_error(bad, "truncated|VTK|cannot read")


# ====================================================== .off and PLOT3D
def test_off_and_plot3d_through_load_mesh_and_the_cli(tmp_path):
    """The readers' errors reach users of load_mesh and of the CLI as one line
    (exit 1) naming the file; a valid file next to them loads."""
    pts = np.asarray(MESH.points)
    good = tmp_path / "good.off"
    write_off(good, pts, MESH.tets, pts[:, 0])
    assert expect_mesh(good)["n_tets"] == 6
    cases = {
        "bom.off": b"\xef\xbb\xbf" + good.read_bytes(),  # a UTF-8 byte-order mark
        "nul.off": good.read_bytes().replace(b"\n", b"\x00", 3),
        "long.off": b"8 6\n" + b"1 " * 1_000_000 + b"\n",
        "crlf-truncated.off": good.read_bytes().replace(b"\n", b"\r\n")[:-30],
        "inf.off": good.read_bytes().replace(b"\n1 0 0", b"\n1e999 0 0", 1),
    }
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        expect_mesh_error(p)
    crlf = tmp_path / "crlf.off"
    crlf.write_bytes(good.read_bytes().replace(b"\n", b"\r\n"))
    assert expect_mesh(crlf)["n_tets"] == 6  # Windows line ends are fine
    xyz = np.asarray(MESH.points)
    q = np.column_stack([1 + xyz[:, 0], xyz[:, 1], xyz[:, 2], 0 * xyz[:, 0], 3 + xyz[:, 0]])
    order = np.lexsort((xyz[:, 0], xyz[:, 1], xyz[:, 2]))  # i fastest
    gx, gq = tmp_path / "gxyz.bin", tmp_path / "gq.bin"
    write_plot3d(gx, gq, (2, 2, 2), xyz[order], q[order])
    assert expect_mesh(gx)["n_tets"] == 5
    nan = xyz[order].copy()
    nan[3, 1] = np.nan
    nx, nq = tmp_path / "nanxyz.bin", tmp_path / "nanq.bin"
    write_plot3d(nx, nq, (2, 2, 2), nan, q[order])
    expect_mesh_error(nx, "NaN")
    gq.write_bytes(gq.read_bytes()[:-7])
    expect_mesh_error(gx, "Q file", names=[gq])
    for path in (tmp_path / "nul.off", nx):
        r = subprocess.run([sys.executable, "-m", "slicer", "info", str(path)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 1 and r.stdout == ""
        *warned, error = r.stderr.splitlines()  # warnings (one line each), then the error
        assert error.startswith("slicer: error: ") and str(path) in error
        assert all(w.startswith("slicer: warning: ") for w in warned), r.stderr
        assert "Traceback" not in r.stderr


def test_unreadable_and_odd_paths(tmp_path):
    import slicer
    for p, match in ((tmp_path / "missing.vtk", "no such file"),
                     (tmp_path, "directory"),
                     (tmp_path / "missing.off", "no such file")):
        with pytest.raises(MeshError, match=match):
            slicer.load_mesh(p)
    fifo = tmp_path / "pipe.off"
    os.mkfifo(fifo)  # reading a FIFO would block forever
    out = run_isolated(_load, str(fifo), timeout=20)
    assert out.kind == "raised" and "MeshError" in out.mro, out
    assert "not a regular file" in out.message


def test_an_off_file_too_large_for_memory_is_refused_before_reading(tmp_path, monkeypatch):
    from slicer import memory
    p = tmp_path / "m.off"
    pts = np.asarray(MESH.points)
    write_off(p, pts, MESH.tets, pts[:, 0])
    monkeypatch.setattr(memory, "available_bytes", lambda: 1000)
    with pytest.raises(MeshError, match=r"m\.off: reading a \d+-byte \.off file needs about"):
        read_off(p)
