"""Conformance, part two: files written inside the tests by gmsh's SDK, by
meshio's writers of its volume formats, by VTK's Exodus writer, and series
(PVD of VTK XML files, XDMF with HDF5), read back.

The meshes are small and conformal with every linear 3D cell gmsh makes: a
column of hexahedra beside a column of wedges, tets on top of both (pyramids
where the tets meet the hexahedra' quadrilaterals), in the box [0, 2] x
[0, 1] x [0, 2] (volume 4). Per file: point and tet counts, the volume, no
cracks (every face one tet holds lies on the box), the values at the nodes,
the blocks, the steps and times, what ``slicer info`` prints, and that
``slicer render`` draws an image that is not black with nothing on stderr but
the warning lines.
"""

from __future__ import annotations

import numpy as np
import pytest

pv = pytest.importorskip("pyvista")
vtk = pytest.importorskip("vtk")
meshio = pytest.importorskip("meshio")

from test_conformance import (assert_no_cracks, assert_quiet_info, box_boundary,  # noqa: E402
                              f_at, quiet_info, quiet_render, vtk_volume)

from slicer import load_mesh, load_series  # noqa: E402
from slicer.io import read_report  # noqa: E402

BOX = box_boundary([0, 0, 0], [2, 1, 2])


# ------------------------------------------------------------------ gmsh
def gmsh_mixed(path, *, version=4.1, binary=False, order=1, complete=True):
    """The mixed mesh by gmsh's SDK, physical groups 'layers' (hexahedra and
    wedges), 'cap' (tets, pyramids) and 'floor' (the bottom's quads and
    triangles), with the nodal field ``f`` (:func:`f_at`) as a view."""
    gmsh = pytest.importorskip("gmsh")
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("mix")
        g = gmsh.model.geo
        p = [g.addPoint(x, y, 0, 0.5) for x, y in [(0, 0), (1, 0), (1, 1), (0, 1), (2, 0),
                                                   (2, 1)]]
        ln = [g.addLine(p[0], p[1]), g.addLine(p[1], p[2]), g.addLine(p[2], p[3]),
              g.addLine(p[3], p[0]), g.addLine(p[1], p[4]), g.addLine(p[4], p[5]),
              g.addLine(p[5], p[2])]
        s1 = g.addPlaneSurface([g.addCurveLoop(ln[:4])])
        s2 = g.addPlaneSurface([g.addCurveLoop([ln[4], ln[5], ln[6], -ln[1]])])
        for c in ln[:4]:
            g.mesh.setTransfiniteCurve(c, 3)
        g.mesh.setTransfiniteSurface(s1)
        g.mesh.setRecombine(2, s1)
        hexes = g.extrude([(2, s1)], 0, 0, 1, numElements=[2], recombine=True)
        wedges = g.extrude([(2, s2)], 0, 0, 1, numElements=[2], recombine=True)
        caps = [g.extrude([e[0]], 0, 0, 1) for e in (hexes, wedges)]
        g.synchronize()
        gmsh.model.addPhysicalGroup(3, [hexes[1][1], wedges[1][1]], name="layers")
        gmsh.model.addPhysicalGroup(3, [c[1][1] for c in caps], name="cap")
        gmsh.model.addPhysicalGroup(2, [s1, s2], name="floor")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
        gmsh.model.mesh.generate(3)
        n_corners = len(gmsh.model.mesh.getNodes()[0])
        if order > 1:
            gmsh.option.setNumber("Mesh.SecondOrderIncomplete", int(not complete))
            gmsh.model.mesh.setOrder(order)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        counts = {}
        for t in gmsh.model.mesh.getElementTypes(3):
            name = gmsh.model.mesh.getElementProperties(t)[0]
            counts[name] = len(gmsh.model.mesh.getElementsByType(t)[0])
        v = gmsh.view.add("f")
        gmsh.view.addHomogeneousModelData(v, 0, "mix", "NodeData", tags,
                                          f_at(coords.reshape(-1, 3)))
        gmsh.option.setNumber("Mesh.MshFileVersion", version)
        gmsh.option.setNumber("Mesh.Binary", int(binary))
        gmsh.option.setNumber("PostProcessing.SaveMesh", 1)  # the mesh, then the view
        gmsh.view.write(v, str(path))
        return len(tags), n_corners, counts
    finally:
        gmsh.finalize()


GMSH_CASES = [(v, b, o, c) for v in (2.2, 4.1) for b in (False, True)
              for o, c in ((1, True), (2, True), (2, False))]


@pytest.mark.parametrize("version,binary,order,complete", GMSH_CASES,
                         ids=[f"{v}-{'bin' if b else 'ascii'}-o{o}{'' if c else 's'}"
                              for v, b, o, c in GMSH_CASES])
def test_gmsh_sdk_files(tmp_path, capfd, version, binary, order, complete):
    path = tmp_path / "mix.msh"
    n_nodes, n_corners, counts = gmsh_mixed(path, version=version, binary=binary, order=order,
                                 complete=complete)
    m = load_mesh(path)
    assert m.n_points == n_nodes
    assert m.volume == pytest.approx(4.0, rel=1e-12)
    assert_no_cracks(m, BOX)
    np.testing.assert_allclose(m.field("f"), f_at(m.points), rtol=1e-12, atol=1e-12)
    assert list(m.fields) == ["f"]
    report = read_report(m)
    cells = {k: v["cells"] for k, v in report["cell_types"].items()}
    assert sorted(cells.values()) == sorted(counts.values())  # every 3D element, once
    assert sum(v["tets"] for v in report["cell_types"].values()) == m.n_tets
    blocks = {b["name"]: b for b in report["blocks"]}
    assert set(blocks) == {"layers", "cap", "floor"}
    assert blocks["floor"]["n_tets"] == 0
    assert blocks["layers"]["n_tets"] + blocks["cap"]["n_tets"] == m.n_tets
    if order == 2 and complete:  # gmsh's 14-node pyramid, which VTK has no type for
        assert "QuadraticPyramid14" in report["cell_types"]
    assert report["higher_order"] == ("" if order == 1 else
                                      "subdivided" if complete else "corners")
    if order == 1 or not complete:
        assert len(np.unique(m.tets)) == n_corners  # on the corner nodes alone
    else:  # every node of the subdivided cells carries tets
        assert len(np.unique(m.tets)) == m.n_points
    info, lines = quiet_info(path, capfd, warnings_allowed=0)  # what a user sees: nothing
    assert quiet_render(path, capfd, tmp_path, warnings_allowed=0) == []
    assert info["n_tets"] == m.n_tets and "floor" in {b["name"] for b in info["blocks"]}
    if (version, binary, order, complete) == (4.1, True, 2, True):  # from a shell too
        assert assert_quiet_info(path, warnings_allowed=0)[0] == info


def test_gmsh_third_order_tets_split_by_their_corners(tmp_path, capfd):
    """gmsh's tetra20 (and its triangle10 faces) have no VTK type meshio maps:
    the linear cells of their corners."""
    gmsh = pytest.importorskip("gmsh")
    path = tmp_path / "t3.msh"
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addBox(0, 0, 0, 2, 1, 2)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.7)
        gmsh.model.mesh.generate(3)
        gmsh.model.mesh.setOrder(3)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        n_tets = len(gmsh.model.mesh.getElementsByType(29)[0])  # 29: gmsh's tetra20
        v = gmsh.view.add("f")
        gmsh.view.addHomogeneousModelData(v, 0, gmsh.model.getCurrent(), "NodeData", tags,
                                          f_at(coords.reshape(-1, 3)))
        gmsh.view.write(v, str(path))
    finally:
        gmsh.finalize()
    m = load_mesh(path)
    assert (m.n_points, m.n_tets) == (len(tags), n_tets)
    assert m.volume == pytest.approx(4.0, rel=1e-12)
    assert_no_cracks(m, BOX)
    np.testing.assert_allclose(m.field("f"), f_at(m.points), rtol=1e-12, atol=1e-12)
    info, lines = quiet_info(path, capfd, warnings_allowed=0)
    assert info["higher_order"] == "corners"


def test_gmsh_element_data_is_volume_weighted_to_the_points(tmp_path, capfd):
    """A gmsh file whose only data is per element (``$ElementData``, as an FEA
    stress export): at each node the average of its tets' values weighted by
    their volumes, with one warning."""
    gmsh = pytest.importorskip("gmsh")
    path = tmp_path / "stress.msh"
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addBox(0, 0, 0, 2, 1, 2)
        gmsh.model.occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [1], name="solid")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.7)
        gmsh.model.mesh.generate(3)
        _, (tags,), _ = gmsh.model.mesh.getElements(3)
        v = gmsh.view.add("stress")
        gmsh.view.addHomogeneousModelData(v, 0, gmsh.model.getCurrent(), "ElementData", tags,
                                          np.sqrt(np.arange(len(tags), dtype=float)))
        gmsh.view.write(v, str(path))
    finally:
        gmsh.finalize()
    info, lines = quiet_info(path, capfd)
    assert len(lines) == 1 and "weighted by cell volume" in lines[0]
    assert info["fields_from"] == "cells, volume-weighted"
    mm = meshio.read(path)  # brute force, from what meshio read
    t = mm.cells_dict["tetra"]
    s = np.concatenate([d for d in mm.cell_data["stress"]])
    p = mm.points
    vol = np.abs(np.linalg.det(p[t[:, 1:]] - p[t[:, :1]])) / 6
    num = np.zeros(len(p))
    den = np.zeros(len(p))
    for k in range(4):
        np.add.at(num, t[:, k], vol * s)
        np.add.at(den, t[:, k], vol)
    with pytest.warns(UserWarning, match="weighted by cell volume"):
        m = load_mesh(path)
    np.testing.assert_allclose(m.field("stress"), num / den, rtol=1e-12)
    assert m.volume == pytest.approx(4.0, rel=1e-12)


def test_gmsh_file_without_a_field_renders_a_constant_density(tmp_path, capfd):
    gmsh = pytest.importorskip("gmsh")
    path = tmp_path / "bare.msh"
    gmsh_mixed(tmp_path / "with.msh")  # the same mesh ...
    mm = meshio.read(tmp_path / "with.msh")
    gmsh.initialize(interruptible=False)
    try:  # ... as gmsh writes it without a view
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(tmp_path / "with.msh"))
        gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    info, lines = quiet_info(path, capfd)
    assert len(lines) == 1 and "constant density" in lines[0] and "gmsh:physical" in lines[0]
    assert info["fields"] == {"density": [1.0, 1.0]}
    assert info["n_points"] == len(mm.points)
    assert quiet_render(path, capfd, tmp_path) == lines  # not black, and says why
    with pytest.warns(UserWarning, match="constant density"):  # gmsh's tags are no data,
        assert list(load_mesh(path, cell_to_point=True).fields) == ["density"]  # even so


# ----------------------------------------------------------------- meshio
@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """The linear mixed mesh as meshio holds it (3D cells only)."""
    d = tmp_path_factory.mktemp("mixed")
    gmsh_mixed(d / "mix.msh", version=4.1, binary=True)
    m = meshio.read(d / "mix.msh")
    cells = [(c.type, c.data) for c in m.cells if c.dim == 3]
    return meshio.Mesh(m.points, cells, point_data={"f": f_at(m.points)})


#: (file, meshio's writer options, cell types the format has, carries point data)
MESHIO_CASES = [
    ("m.mesh", {}, ("tetra", "hexahedron", "wedge", "pyramid"), False),     # Medit
    ("m.node", {}, ("tetra",), False),                                      # TetGen
    ("m.inp", {}, ("tetra", "hexahedron", "wedge"), False),                 # Abaqus
    ("m.bdf", {}, ("tetra", "hexahedron", "wedge", "pyramid"), False),      # Nastran
    ("m.xdmf", {"data_format": "HDF"}, ("tetra", "hexahedron", "wedge", "pyramid"), True),
]


@pytest.mark.parametrize("name,opts,kinds,has_data", MESHIO_CASES,
                         ids=[c[0] for c in MESHIO_CASES])
def test_meshio_writers(tmp_path, capfd, mixed, name, opts, kinds, has_data):
    if name.endswith(".xdmf"):
        pytest.importorskip("h5py")
    cells = [(t, d) for t, d in mixed.cells_dict.items() if t in kinds]
    if kinds == ("tetra",):  # TetGen holds tets only: those of a tet mesh of the box
        cells = [("tetra", _tet_box(mixed))]
    mm = meshio.Mesh(mixed.points, cells, point_data=dict(mixed.point_data))
    path = tmp_path / name
    meshio.write(str(path), mm, **opts)
    used = np.unique(np.concatenate([d.ravel() for _, d in cells]))
    info, lines = quiet_info(path, capfd)
    assert len(lines) == (0 if has_data else 1)
    if not has_data:
        assert "constant density" in lines[0]
    assert quiet_render(path, capfd, tmp_path) == lines
    m = load_mesh(path) if has_data else _quiet_load(path)
    ref = pv.UnstructuredGrid({_VTK[t]: d for t, d in cells}, mixed.points)
    assert m.volume == pytest.approx(vtk_volume(ref), rel=1e-9)
    assert m.n_points in (len(mixed.points), len(used))
    if has_data:
        np.testing.assert_allclose(m.field("f"), f_at(m.points), rtol=1e-12, atol=1e-12)
    kinds_read = {k: v["cells"] for k, v in read_report(m)["cell_types"].items()}
    assert kinds_read == {_NAMES[t]: len(d) for t, d in cells}
    if kinds == ("tetra", "hexahedron", "wedge", "pyramid") or kinds == ("tetra",):
        assert_no_cracks(m, BOX)  # the whole box, conformal
        assert m.volume == pytest.approx(4.0, rel=1e-12)


_VTK = {"tetra": 10, "hexahedron": 12, "wedge": 13, "pyramid": 14}
_NAMES = {"tetra": "Tetra", "hexahedron": "Hexahedron", "wedge": "Wedge", "pyramid": "Pyramid"}


def _tet_box(mixed):
    """Tets of the mixed mesh's cells, by VTK's ordered triangulator (conformal)."""
    g = pv.UnstructuredGrid({_VTK[t]: d for t, d in mixed.cells_dict.items()}, mixed.points)
    return np.asarray(g.triangulate().cells_dict[10])


def _quiet_load(path):
    with pytest.warns(UserWarning, match="constant density"):
        return load_mesh(path)


# ------------------------------------------------------------------ Exodus
TIMES = [0.0, 0.5, 1.25]
_CONTROLLER: list = []


def _exodus_grid(mixed):
    """The mixed mesh, one element block per cell type (Exodus' rule), and a
    global variable."""
    g = pv.UnstructuredGrid({_VTK[t]: d for t, d in mixed.cells_dict.items()}, mixed.points)
    types = np.asarray(g.celltypes)
    g.cell_data["ElementBlockIds"] = np.searchsorted(np.unique(types), types).astype(np.int32) + 1
    g.field_data["energy"] = np.array([1.5])  # a global variable
    return g


def write_exodus(path, mixed):
    """The grid with steps TIMES by VTK's Exodus writer: nodal ``f`` + t and
    element ``stress`` = id * (1 + t)."""
    from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as SDDP

    class Steps(VTKPythonAlgorithmBase):
        def __init__(self, grid):
            super().__init__(nInputPorts=0, nOutputPorts=1, outputType="vtkUnstructuredGrid")
            self.grid = grid

        def RequestInformation(self, request, in_info, out_info):
            info = out_info.GetInformationObject(0)
            info.Set(SDDP.TIME_STEPS(), TIMES, len(TIMES))
            info.Set(SDDP.TIME_RANGE(), [TIMES[0], TIMES[-1]], 2)
            return 1

        def RequestData(self, request, in_info, out_info):
            info = out_info.GetInformationObject(0)
            t = info.Get(SDDP.UPDATE_TIME_STEP()) if info.Has(SDDP.UPDATE_TIME_STEP()) else 0.0
            g = self.grid.copy()
            g.point_data["f"] = f_at(g.points) + t
            g.cell_data["stress"] = np.arange(g.n_cells, dtype=float) * (1 + t)
            vtk.vtkUnstructuredGrid.GetData(out_info).ShallowCopy(g)
            return 1

    # VTK's (parallel) Exodus writer crashes without a process controller
    _CONTROLLER.append(vtk.vtkDummyController())  # held: VTK keeps no reference
    vtk.vtkMultiProcessController.SetGlobalController(_CONTROLLER[-1])
    grid = _exodus_grid(mixed)
    src = Steps(grid)
    w = vtk.vtkExodusIIWriter()
    w.SetInputConnection(src.GetOutputPort())
    w.SetFileName(str(path))
    w.WriteAllTimeStepsOn()
    w.Write()
    return grid


def test_exodus_writer_blocks_steps_nodal_and_element_variables(tmp_path, capfd, mixed):
    path = tmp_path / "run.e"
    grid = write_exodus(path, mixed)
    s = load_series(path)
    assert np.array_equal(s.times, TIMES)
    m = s.mesh
    assert m.n_points == grid.n_points
    assert m.volume == pytest.approx(vtk_volume(grid), rel=1e-12)
    assert m.volume == pytest.approx(4.0, rel=1e-12)
    assert_no_cracks(m, BOX)
    for k, t in enumerate(TIMES):  # the writer stores variables as float32
        np.testing.assert_allclose(s.values(k, "f"), f_at(m.points) + t, rtol=1e-7)
    blocks = read_report(m)["blocks"]
    assert [b["cell_types"] for b in blocks] == \
        [{_NAMES[t]: len(d)} for t, d in sorted(mixed.cells_dict.items(),
                                                  key=lambda kv: _VTK[kv[0]])]
    assert sum(b["n_tets"] for b in blocks) == m.n_tets
    # the element variable, at the points by VTK's average when asked for
    c = load_series(path, cell_to_point=True)
    ref = grid.copy()
    for k, t in enumerate(TIMES):
        ref.cell_data["stress"] = np.arange(grid.n_cells, dtype=float) * (1 + t)
        avg = ref.cell_data_to_point_data()["stress"]
        order = _match(c.mesh.points, grid.points)
        np.testing.assert_allclose(c.values(k, "stress"), avg[order], rtol=1e-7)
    info, lines = quiet_info(path, capfd, warnings_allowed=0)
    assert info["n_steps"] == 3 and info["times"] == TIMES
    assert quiet_render(path, capfd, tmp_path, warnings_allowed=0) == []


def test_vtu_that_vtk_wrote_from_exodus_is_quiet(tmp_path, capfd, mixed):
    """A .vtu written by VTK from what its Exodus reader gave carries the
    reader's information keys (GLOBAL_TEMPORAL_VARIABLE), which VTK's XML
    reader cannot place: its log lines about them are noise, never shown."""
    write_exodus(tmp_path / "run.e", mixed)
    r = vtk.vtkExodusIIReader()
    r.SetFileName(str(tmp_path / "run.e"))
    r.UpdateInformation()
    r.SetAllArrayStatus(vtk.vtkExodusIIReader.GLOBAL, 1)
    r.SetAllArrayStatus(vtk.vtkExodusIIReader.NODAL, 1)
    r.Update()
    leaf = pv.wrap(r.GetOutput())[0][0]
    w = vtk.vtkXMLUnstructuredGridWriter()
    w.SetInputData(leaf)
    path = tmp_path / "block.vtu"
    w.SetFileName(str(path))
    assert w.Write() == 1
    assert "GLOBAL_TEMPORAL_VARIABLE" in path.read_text(errors="replace")
    info, lines = quiet_info(path, capfd, warnings_allowed=0)
    m = load_mesh(path)
    assert m.n_tets == info["n_tets"] and m.volume == pytest.approx(vtk_volume(leaf), rel=1e-12)
    np.testing.assert_allclose(m.field("f"), f_at(m.points), rtol=1e-7)


def _match(points, ref):
    """Index into ``ref`` of each of ``points`` (the same points, any order)."""
    ka = np.lexsort(np.round(points, 5).T)
    kb = np.lexsort(np.round(np.asarray(ref), 5).T)
    out = np.empty(len(points), np.int64)
    out[ka] = kb
    assert np.allclose(np.asarray(ref)[out], points, atol=1e-6)
    return out


# ------------------------------------------------------------------ series
def test_pvd_series_of_vtk_xml_files(tmp_path, capfd, mixed):
    """A ParaView collection of .vtu files VTK's XML writer wrote, mixed cells."""
    g = pv.UnstructuredGrid({_VTK[t]: d for t, d in mixed.cells_dict.items()}, mixed.points)
    entries = []
    for k, t in enumerate(TIMES):
        step = g.copy()
        step.point_data["f"] = f_at(g.points) * (k + 1)
        w = vtk.vtkXMLUnstructuredGridWriter()
        w.SetInputData(step)
        w.SetFileName(str(tmp_path / f"step_{k}.vtu"))
        assert w.Write() == 1
        entries.append(f'<DataSet timestep="{t}" part="0" file="step_{k}.vtu"/>')
    (tmp_path / "run.pvd").write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n<Collection>\n'
        + "\n".join(entries) + "\n</Collection>\n</VTKFile>\n")
    s = load_series(tmp_path / "run.pvd")
    assert np.array_equal(s.times, TIMES)
    assert (s.mesh.n_points, s.mesh.volume) == (g.n_points, pytest.approx(4.0, rel=1e-12))
    assert_no_cracks(s.mesh, BOX)
    for k in range(3):
        np.testing.assert_allclose(s.values(k, "f"), f_at(s.mesh.points) * (k + 1), rtol=1e-12)
    info, lines = quiet_info(tmp_path / "run.pvd", capfd, warnings_allowed=0)
    assert info["times"] == TIMES
    assert quiet_render(tmp_path / "run.pvd", capfd, tmp_path, warnings_allowed=0) == []


def test_xdmf_series_with_hdf5(tmp_path, capfd, mixed, monkeypatch):
    pytest.importorskip("h5py")
    monkeypatch.chdir(tmp_path)  # meshio's series writer puts the .h5 in the working folder
    path = tmp_path / "run.xdmf"
    with meshio.xdmf.TimeSeriesWriter(str(path), data_format="HDF") as w:
        w.write_points_cells(mixed.points, [(t, d) for t, d in mixed.cells_dict.items()])
        for k, t in enumerate(TIMES):
            w.write_data(t, point_data={"f": f_at(mixed.points) - k})
    assert (tmp_path / "run.h5").exists()
    s = load_series(path)
    assert np.array_equal(s.times, TIMES)
    assert s.mesh.n_points == len(mixed.points)
    assert s.mesh.volume == pytest.approx(4.0, rel=1e-12)
    assert_no_cracks(s.mesh, BOX)
    for k in range(3):
        np.testing.assert_allclose(s.values(k, "f"), f_at(s.mesh.points) - k, rtol=1e-12)
    info, lines = quiet_info(path, capfd, warnings_allowed=0)
    assert info["n_steps"] == 3
    assert quiet_render(path, capfd, tmp_path, warnings_allowed=0) == []


def test_meshio_prints_become_warning_lines(tmp_path, capfd, mixed):
    """What meshio prints while reading (here: a Medit keyword it skips) is a
    ``slicer: warning:`` line, once, not meshio's own coloured text."""
    path = tmp_path / "m.mesh"
    meshio.write(str(path), meshio.Mesh(mixed.points, [("tetra", _tet_box(mixed))]))
    text = path.read_text()
    path.write_text(text.replace("\nEnd", "\nRidges\n0\n\nEnd"))
    info, lines = quiet_info(path, capfd, warnings_allowed=2)
    assert len(lines) == 2 and "constant density" in lines[1], lines
    assert lines[0].endswith("meshio: Warning: Meshio doesn't know keyword Ridges. Skipping.")
    assert info["volume"] == pytest.approx(4.0, rel=1e-12)


def test_exodus_file_of_surfaces_says_no_volume_cells(tmp_path, capfd):
    """An Exodus file whose blocks hold only faces: 'no volume cells', naming
    its blocks and what they hold (not 'only cell data (ObjectId)')."""
    skin = pv.Cube().triangulate().cast_to_unstructured_grid()
    skin.clear_data()
    skin.cell_data["ElementBlockIds"] = np.ones(skin.n_cells, np.int32)
    _CONTROLLER.append(vtk.vtkDummyController())
    vtk.vtkMultiProcessController.SetGlobalController(_CONTROLLER[-1])
    w = vtk.vtkExodusIIWriter()
    w.SetInputData(skin)
    path = tmp_path / "skin.e"
    w.SetFileName(str(path))
    w.Write()
    from slicer.cli import main
    capfd.readouterr()
    assert main(["info", str(path)]) == 1
    out, err = capfd.readouterr()
    assert out == "" and len(err.splitlines()) == 1, err
    assert "no volume cells" in err and "12 Triangle" in err and "block ID: 1" in err, err
