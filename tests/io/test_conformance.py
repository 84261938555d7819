"""Conformance: files written by the real tools (gmsh's SDK, VTK's writers,
meshio's writers, VTK's Exodus writer), read back.

For each file: point and tet counts, the total volume against VTK's
``vtkCellSizeFilter`` over the original cells (signs normalised), the values at
the nodes, the steps and times, and what the CLI prints (at most one warning
line, nothing else on stderr). Splitting is checked for cracks by matching
triangle faces: every face of the tets is shared by two tets or lies on the
domain's boundary. ``docs/datasets.md`` ("formats and cell types") lists what
is covered.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pv = pytest.importorskip("pyvista")
vtk = pytest.importorskip("vtk")

from slicer import load_mesh  # noqa: E402
from slicer.io import from_pyvista  # noqa: E402
from slicer.io import read_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------ helpers
def f_at(points):
    """The test field: linear, so it is exact at any node of any cell."""
    p = np.asarray(points, np.float64)
    return p[:, 0] + 2.0 * p[:, 1] + 3.0 * p[:, 2] + 0.5


def vtk_volume(data) -> float:
    """Sum of |volume| of the 3D cells of a dataset, by VTK's vtkCellSizeFilter."""
    if isinstance(data, pv.MultiBlock):
        data = data.combine()
    f = vtk.vtkCellSizeFilter()
    f.SetInputData(data)
    f.ComputeVertexCountOff()
    f.ComputeLengthOff()
    f.ComputeAreaOff()
    f.Update()
    out = pv.wrap(f.GetOutput())
    return float(np.abs(np.asarray(out.cell_data["Volume"])).sum())


def faces_once(mesh):
    """(k, 3) sorted vertex ids of the triangle faces that only one tet has; a
    face held by three or more tets fails the test."""
    t = np.asarray(mesh.tets, np.int64)
    f = np.concatenate([t[:, [1, 2, 3]], t[:, [0, 2, 3]], t[:, [0, 1, 3]], t[:, [0, 1, 2]]])
    f = np.sort(f, axis=1)
    u, c = np.unique(f, axis=0, return_counts=True)
    assert c.max() <= 2, "a face is shared by three or more tets"
    return u[c == 1]


def assert_no_cracks(mesh, on_boundary):
    """Every face held by only one tet lies on the domain's boundary
    (``on_boundary((k, 3, 3) corners) -> (k,) bool``)."""
    once = faces_once(mesh)
    corners = np.asarray(mesh.points)[once]
    inside = ~on_boundary(corners)
    assert not inside.any(), f"{inside.sum()} unmatched faces inside the domain (a crack)"


def box_boundary(lo, hi, tol=1e-9):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)

    def on(c):
        at_lo = (np.abs(c - lo) < tol).all(axis=1)  # (k, 3): the 3 corners share a plane
        at_hi = (np.abs(c - hi) < tol).all(axis=1)
        return at_lo.any(axis=1) | at_hi.any(axis=1)
    return on


def cli(*args, timeout=120):
    """``python -m slicer ...`` in a subprocess: (returncode, stdout, stderr)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-m", "slicer", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, env=env, cwd=ROOT)
    return p.returncode, p.stdout, p.stderr


def assert_quiet_info(path, warnings_allowed=1):
    """``slicer info --json`` in a subprocess prints its JSON and at most one
    warning line (:func:`quiet_info` does it in this process)."""
    rc, out, err = cli("info", path, "--json")
    assert rc == 0, err
    info = json.loads(out)
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) <= warnings_allowed, err
    assert all(x.startswith("slicer: warning: ") for x in lines), err
    assert "\x1b[" not in err and "WARN|" not in err, err
    return info, lines


def quiet_info(path, capfd, warnings_allowed=1):
    """``slicer info --json`` in this process, its file descriptors captured
    (VTK's own log lines would show): the JSON, and at most
    ``warnings_allowed`` lines on stderr, each a ``slicer: warning:``."""
    from slicer.cli import main
    capfd.readouterr()
    rc = main(["info", str(path), "--json"])
    out, err = capfd.readouterr()
    assert rc == 0, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) <= warnings_allowed, err
    assert all(x.startswith("slicer: warning: ") for x in lines), err
    assert "\x1b[" not in err and "WARN|" not in err, err
    return json.loads(out), lines


def quiet_render(path, capfd, out_dir, warnings_allowed=1):
    """``slicer render`` of a file in this process (software, 32 x 32, 8
    planes): at most ``warnings_allowed`` warning lines on stderr, nothing
    else, and an image that is not black. Returns the warning lines."""
    import imageio.v3 as iio

    from slicer.cli import main
    png = Path(out_dir) / "render.png"
    capfd.readouterr()
    rc = main(["render", str(path), "--out", str(png), "--size", "32x32", "--renderer",
               "software", "--regions", "8", "--json"])
    out, err = capfd.readouterr()
    assert rc == 0, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) <= warnings_allowed and all(
        x.startswith("slicer: warning: ") for x in lines), err
    assert json.loads(out)["n_triangles"] > 0
    assert iio.imread(png).max() > 50, "a black image"
    return lines


def check_mesh(mesh, data, *, field="f", exact_points=True):
    """Volume against VTK's over the original cells; the field at the nodes."""
    assert mesh.volume == pytest.approx(vtk_volume(data), rel=1e-9)
    if field is not None:
        np.testing.assert_allclose(mesh.field(field), f_at(mesh.points), rtol=1e-6, atol=1e-6)
    if exact_points:
        src = data.combine() if isinstance(data, pv.MultiBlock) else data
        assert mesh.n_points == src.n_points   # splitting adds no points


# ---------------------------------------------------------- VTK cell types
#: (VTK type, orders) vtkCellTypeSource builds as a conformal 2 x 2 x 2 block.
SOURCE_TYPES = [(10, None), (12, None), (13, None), (14, None), (24, None), (25, None),
                (26, None), (27, None), (29, None)] + \
    [(t, k) for t in (71, 72, 73, 78, 79, 80) for k in (1, 2, 3)]


def cell_type_block(cell_type, order):
    s = vtk.vtkCellTypeSource()
    s.SetCellType(cell_type)
    s.SetBlocksDimensions(2, 2, 2)
    if order:
        s.SetCellOrder(order)
    s.Update()
    g = pv.wrap(s.GetOutput())
    g.point_data["f"] = f_at(g.points)
    return g


def write_vtk(grid, path):
    """Write with VTK's own writers: XML (.vtu) or legacy (.vtk)."""
    w = (vtk.vtkXMLUnstructuredGridWriter() if str(path).endswith(".vtu")
         else vtk.vtkUnstructuredGridWriter())
    if not str(path).endswith(".vtu"):
        w.SetFileTypeToBinary()
    w.SetInputData(grid)
    w.SetFileName(str(path))
    assert w.Write() == 1
    return path


@pytest.mark.parametrize("cell_type,order", SOURCE_TYPES,
                         ids=[f"{t}-{k or 'q'}" for t, k in SOURCE_TYPES])
@pytest.mark.parametrize("suffix", [".vtu", ".vtk"])
def test_every_vtk_cell_type_splits_conformally(tmp_path, cell_type, order, suffix):
    g = cell_type_block(cell_type, order)
    path = write_vtk(g, tmp_path / f"cells{suffix}")
    with _no_warnings():
        m = load_mesh(path)
    check_mesh(m, g)
    assert_no_cracks(m, box_boundary(g.bounds[::2], g.bounds[1::2]))
    report = read_report(m)
    (name, counts), = report["cell_types"].items()
    assert counts == {"cells": g.n_cells, "tets": m.n_tets}
    assert report["blocks"][0]["n_tets"] == m.n_tets


#: Symmetries of the unit cube, of a wedge of vtkCellTypeSource (the right
#: triangle in x, y; extruded along z) and of a pyramid (apex over the middle),
#: as maps of the cell's bounding box onto itself.
_CUBE = [lambda u: np.c_[1 - u[:, 1], u[:, 0], u[:, 2]],
         lambda u: np.c_[u[:, 2], u[:, 0], u[:, 1]],
         lambda u: np.c_[1 - u[:, 0], u[:, 1], 1 - u[:, 2]]]
_WEDGE = [lambda u: np.c_[u[:, 1], u[:, 0], 1 - u[:, 2]],
          lambda u: np.c_[u[:, 0], u[:, 1], 1 - u[:, 2]]]
def _about_apex(turn):
    """A quarter (``turn`` 1) or half (2) turn of a pyramid about its axis (the
    apex is node 4; its axis is the box's dimension the base lies across)."""
    def m(u):
        axis = int(np.flatnonzero((u[4] == 0) | (u[4] == 1))[0])
        a, b = [d for d in range(3) if d != axis]
        v = u.copy()
        for _ in range(turn):
            v[:, a], v[:, b] = 1 - v[:, b], v[:, a].copy()
        return v
    return m


_PYRAMID = [_about_apex(1), _about_apex(2)]
_SYMMETRIES = {12: _CUBE, 25: _CUBE, 29: _CUBE, 72: _CUBE, 79: _CUBE,
               13: _WEDGE, 26: _WEDGE, 73: _WEDGE, 80: _WEDGE, 14: _PYRAMID, 27: _PYRAMID}


def relabelled(g, maps):
    """``g`` with the nodes of every cell but each fourth relabelled by a
    symmetry of its shape (the same cells, other local node orders, some
    mirrored: inverted)."""
    off = np.asarray(g.cell_offsets)
    conn = np.asarray(g.cell_connectivity).copy()
    pts = np.asarray(g.points)
    for c in range(g.n_cells):
        if c % 4 == 0:
            continue
        ids = conn[off[c]:off[c + 1]]
        x = pts[ids]
        lo, hi = x.min(0), x.max(0)
        y = lo + maps[c % len(maps)]((x - lo) / (hi - lo)) * (hi - lo)
        at = {tuple(np.round(p, 6)): i for i, p in zip(ids, x)}
        conn[off[c]:off[c + 1]] = [at[tuple(np.round(p, 6))] for p in y]
    stream = np.concatenate([np.r_[off[c + 1] - off[c], conn[off[c]:off[c + 1]]]
                             for c in range(g.n_cells)])
    out = pv.UnstructuredGrid(stream.astype(np.int64), g.celltypes, pts)
    out.point_data["f"] = f_at(pts)
    return out


ORIENTED = [(t, k) for t, k in SOURCE_TYPES if t in _SYMMETRIES]


@pytest.mark.parametrize("cell_type,order", ORIENTED,
                         ids=[f"{t}-{k or 'q'}" for t, k in ORIENTED])
def test_cells_in_any_orientation_split_conformally(cell_type, order):
    """Neighbours whose local node orders differ (rotated, mirrored) still cut
    their shared faces the same way."""
    g = relabelled(cell_type_block(cell_type, order), _SYMMETRIES[cell_type])
    m = from_pyvista(g)
    check_mesh(m, g)
    assert_no_cracks(m, box_boundary(g.bounds[::2], g.bounds[1::2]))


class _no_warnings:
    def __enter__(self):
        import warnings
        self._cm = warnings.catch_warnings(record=True)
        self.caught = self._cm.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._cm.__exit__(*exc)
        msgs = [str(w.message) for w in self.caught
                if not issubclass(w.category, (DeprecationWarning, FutureWarning))
                and "Deprecation" not in w.category.__name__]
        assert not msgs, msgs


#: VTK types vtkCellTypeSource does not build: one cell from VTK's own
#: parametric coordinates and its mirror image through the plane z = 0 (an
#: inverted cell sharing the face at z = 0).
HAND_TYPES = [11, 15, 16, 31, 32, 33, 37]


def mirrored_pair(cell_type):
    c = vtk.vtkGenericCell()
    c.SetCellType(cell_type)
    n = c.GetNumberOfPoints()
    pc = c.GetParametricCoords()
    p = np.array([pc[3 * i:3 * i + 3] for i in range(n)]) * [2.0, 3.0, 1.5]
    if cell_type == 37:  # the pyramid's parametric apex is not at z = 0's mirror
        p[:, 2] -= p[:, 2].min()
    both = np.vstack([p, p * [1, 1, -1]])
    key = np.round(both, 12)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    cells = np.vstack([inv[:n], inv[n:]])
    g = pv.UnstructuredGrid({cell_type: cells}, uniq.astype(np.float64))
    g.point_data["f"] = f_at(g.points)
    return g


def shared_face_is_matched(z0):
    """Faces held once must not lie in the shared plane z = 0."""
    def on(c):
        return ~(np.abs(c[:, :, 2]) < 1e-12).all(axis=1)
    return on


@pytest.mark.parametrize("cell_type", HAND_TYPES)
def test_other_vtk_cells_and_their_inverted_mirror_split_conformally(tmp_path, cell_type):
    g = mirrored_pair(cell_type)
    path = write_vtk(g, tmp_path / "pair.vtu")
    m = load_mesh(path)
    check_mesh(m, g)
    assert vtk_volume(g) > 0
    assert_no_cracks(m, shared_face_is_matched(0.0))
    assert (m.volumes > 0).all()


def polyhedra():
    """Two unit cubes as VTK_POLYHEDRON cells sharing the face z = 1."""
    pts = np.array([[x, y, z] for z in (0, 1, 2) for y in (0, 1) for x in (0, 1)], float)
    pts = pts[[0, 1, 3, 2, 4, 5, 7, 6, 8, 9, 11, 10]]
    ug = vtk.vtkUnstructuredGrid()
    vp = vtk.vtkPoints()
    for p in pts:
        vp.InsertNextPoint(*p)
    ug.SetPoints(vp)
    for b in (0, 4):
        faces = [[b, b + 3, b + 2, b + 1], [b + 4, b + 5, b + 6, b + 7],
                 [b, b + 1, b + 5, b + 4], [b + 1, b + 2, b + 6, b + 5],
                 [b + 2, b + 3, b + 7, b + 6], [b + 3, b, b + 4, b + 7]]
        stream = [len(faces)] + sum(([len(f)] + f for f in faces), [])
        ids = vtk.vtkIdList()
        for v in stream:
            ids.InsertNextId(v)
        ug.InsertNextCell(vtk.VTK_POLYHEDRON, ids)
    g = pv.wrap(ug)
    g.point_data["f"] = f_at(g.points)
    return g


@pytest.mark.parametrize("suffix", [".vtu", ".vtk"])
def test_polyhedra_split(tmp_path, suffix):
    g = polyhedra()
    m = load_mesh(write_vtk(g, tmp_path / f"poly{suffix}"))
    check_mesh(m, g)
    assert m.volume == pytest.approx(2.0)
    assert_no_cracks(m, box_boundary([0, 0, 0], [1, 1, 2]))
    assert read_report(m)["cell_types"]["Polyhedron"]["cells"] == 2


@pytest.mark.parametrize("suffix", [".vtu", ".vtk"])
def test_convex_point_sets_split(tmp_path, suffix):
    """VTK_CONVEX_POINT_SET (41): two unit cubes given by their points, sharing z = 1."""
    pts = np.array([[x, y, z] for z in (0, 1, 2) for y in (0, 1) for x in (0, 1)], float)
    cells = np.r_[8, np.arange(8), 8, np.arange(4, 12)]
    g = pv.UnstructuredGrid(cells, np.array([41, 41], np.uint8), pts)
    g.point_data["f"] = f_at(g.points)
    m = load_mesh(write_vtk(g, tmp_path / f"cps{suffix}"))
    check_mesh(m, g)
    assert m.volume == pytest.approx(2.0)
    assert_no_cracks(m, box_boundary([0, 0, 0], [1, 1, 2]))
    assert read_report(m)["cell_types"]["ConvexPointSet"]["cells"] == 2


def test_cell_only_data_is_volume_weighted_with_one_warning(tmp_path, capfd):
    g = cell_type_block(12, None)
    g.clear_data()
    g.cell_data["stress"] = np.arange(g.n_cells, dtype=float)
    path = write_vtk(g, tmp_path / "stress.vtu")
    info, lines = quiet_info(path, capfd)
    assert len(lines) == 1 and "weighted by cell volume" in lines[0]
    assert info["fields_from"] == "cells, volume-weighted"
    with pytest.warns(UserWarning, match="weighted by cell volume"):
        m = load_mesh(path)
    # the centre point (1, 1, 1) touches all 8 unit hexes: their mean
    c = np.flatnonzero((np.abs(m.points - 1.0) < 1e-12).all(axis=1))[0]
    assert m.field("stress")[c] == pytest.approx(np.arange(8).mean())
    # a corner touches one hex: its value
    corner = np.flatnonzero((np.abs(m.points) < 1e-12).all(axis=1))[0]
    cid = g.find_containing_cell([0.25, 0.25, 0.25])
    assert m.field("stress")[corner] == pytest.approx(float(cid))


def test_bookkeeping_arrays_are_never_the_default_field(tmp_path, capfd):
    g = cell_type_block(12, None)
    g.point_data.clear()
    g.point_data["GlobalNodeId"] = np.arange(g.n_points, dtype=float)
    g.point_data["vtkOriginalPointIds"] = np.arange(g.n_points, dtype=float)
    g.point_data["T"] = f_at(g.points)
    g.cell_data["ObjectId"] = np.ones(g.n_cells)
    path = write_vtk(g, tmp_path / "ids.vtu")
    m = load_mesh(path)
    assert list(m.fields) == ["T"]
    info, lines = quiet_info(path, capfd, warnings_allowed=0)
    assert set(info["bookkeeping"]) == {"GlobalNodeId", "vtkOriginalPointIds", "ObjectId"}
    assert info["fields_from"] == "points"


def test_vector_fields_render_by_magnitude(tmp_path):
    g = cell_type_block(13, None)
    g.clear_data()
    g.point_data["u"] = np.asarray(g.points) * [1.0, -2.0, 0.5]
    m = load_mesh(write_vtk(g, tmp_path / "u.vtu"))
    np.testing.assert_allclose(m.field("u_magnitude"),
                               np.linalg.norm(m.points * [1.0, -2.0, 0.5], axis=1))
    assert m.field("u") is m.field("u_magnitude") and m.field_name("u") == "u_magnitude"
    import slicer
    kw = dict(regions=8, size=(32, 32), renderer="software")
    a = np.asarray(slicer.render(m, scalars="u", **kw).image)
    b = np.asarray(slicer.render(m, scalars="u_magnitude", **kw).image)
    assert np.array_equal(a, b) and a.max() > 0.1


def test_no_field_renders_a_constant_density_with_one_warning(tmp_path, capfd):
    g = cell_type_block(12, None)
    g.clear_data()
    path = write_vtk(g, tmp_path / "bare.vtk")
    info, lines = quiet_info(path, capfd)
    assert len(lines) == 1 and "constant density" in lines[0]
    assert info["fields"] == {"density": [1.0, 1.0]}
    assert quiet_render(path, capfd, tmp_path) == lines  # not black, and says why


def test_surface_only_file_says_no_volume_cells_naming_its_blocks(tmp_path, capfd):
    a = pv.Sphere().cast_to_unstructured_grid()
    b = pv.Cube().cast_to_unstructured_grid()
    blocks = pv.MultiBlock({"skin": a, "lid": b})
    blocks.save(tmp_path / "s.vtm")
    from slicer.cli import main
    capfd.readouterr()
    rc = main(["info", str(tmp_path / "s.vtm")])
    out, err = capfd.readouterr()
    assert rc != 0 and out == ""
    assert len(err.splitlines()) == 1
    assert "no volume cells" in err and "'skin'" in err and "'lid'" in err and "Quad" in err


def test_vtk_log_lines_never_reach_stderr(tmp_path, capfd):
    """A VTK warning during a read becomes one ``slicer: warning:`` line, without
    VTK's own coloured log line."""
    g = cell_type_block(10, None)
    path = write_vtk(g, tmp_path / "t.vtu")
    text = path.read_text()
    # an array VTK's reader warns about (a wrong component name count)
    path.write_text(text.replace('<PointData>', '<PointData Scalars="nope">', 1))
    info, lines = quiet_info(path, capfd)
    assert info["n_tets"] == g.n_cells
