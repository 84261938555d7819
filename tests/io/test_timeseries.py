"""Time series in: PVD, .series and XDMF written in the test and read back,
gmsh files written by meshio, default-series, and every way a series can be
wrong (one clear error naming the file and the step)."""

import json
import warnings

import numpy as np
import pytest

import slicer
from _series import MESH, TIMES, field_at, pvd_series, write_pvd, write_vtu_steps
from slicer.errors import FieldError, MeshError
from slicer.io import TimeSeries, is_series, load_series
from slicer.io.default_series import DEFAULT_SERIES_STEPS, default_series, travelling_field


# ============================================================ reading
def test_pvd_written_by_pyvista_reads_back(tmp_path):
    s = load_series(pvd_series(tmp_path))
    assert isinstance(s, TimeSeries) and is_series(tmp_path / "run.pvd")
    assert s.n_steps == 4 and np.array_equal(s.times, TIMES)
    assert (s.mesh.n_points, s.mesh.n_tets) == (MESH.n_points, MESH.n_tets)
    assert np.array_equal(s.mesh.points, MESH.points)
    assert set(s.field_names) == {"s", "p", "u_magnitude"}
    for k in range(4):
        assert np.array_equal(s.values(k, "p"), field_at(MESH.points, k))
        assert not s.moves(k)
    u = np.linalg.norm(np.c_[MESH.points[:, :2] * 2, np.ones(MESH.n_points)], axis=1)
    np.testing.assert_allclose(s.values(2, "u_magnitude"), u, rtol=1e-15)
    lo = min(field_at(MESH.points, k).min() for k in range(4))
    hi = max(field_at(MESH.points, k).max() for k in range(4))
    assert s.field_range("p") == (lo, hi)


def test_xdmf_written_by_meshio_reads_back(tmp_path):
    import meshio
    path = tmp_path / "run.xdmf"
    with meshio.xdmf.TimeSeriesWriter(str(path), data_format="XML") as w:
        w.write_points_cells(MESH.points, [("tetra", MESH.tets)])
        for k, t in enumerate(TIMES):
            w.write_data(t, point_data={"p": field_at(MESH.points, k)})
    s = load_series(path)
    # VTK's XDMF reader lists the temporal grid and the grid it includes: one mesh
    assert (s.n_steps, s.mesh.n_points, s.mesh.n_tets) == (4, MESH.n_points, MESH.n_tets)
    assert np.array_equal(s.times, TIMES)
    for k in range(4):
        np.testing.assert_array_equal(s.values(k, "p"), field_at(MESH.points, k))
        assert not s.moves(k)


def test_series_json_file_reads_back(tmp_path):
    entries = write_vtu_steps(tmp_path)
    path = tmp_path / "run.vtu.series"
    path.write_text(json.dumps({"file-series-version": "1.0",
                                "files": [{"name": n, "time": t} for t, n in entries]}))
    s = load_series(path)
    assert np.array_equal(s.times, TIMES)
    assert np.array_equal(s.values(3, "p"), field_at(MESH.points, 3))


def test_load_mesh_of_a_series_is_one_step(tmp_path):
    path = pvd_series(tmp_path)
    assert np.array_equal(slicer.load_mesh(path).field("p"), field_at(MESH.points, 0))
    m = slicer.load_mesh(path, time_index=2)
    assert np.array_equal(m.field("p"), field_at(MESH.points, 2))
    assert np.array_equal(slicer.load_mesh(path, time=1.3).field("p"), m.field("p"))


@pytest.mark.parametrize("fmt,binary", [("gmsh", True), ("gmsh", False), ("gmsh22", True),
                                        ("gmsh22", False)])
def test_gmsh_tetra_mesh_written_by_meshio(tmp_path, fmt, binary):
    import meshio
    T = 300.0 + 10 * MESH.points[:, 2]
    # meshio's ASCII writer quotes NumPy scalars with repr (np.float64(...)) under
    # NumPy 2; Python floats are written as numbers
    data = T if binary else np.array(T.tolist(), dtype=object)
    cells = [("tetra", MESH.tets)]
    if fmt == "gmsh22":  # with the boundary triangles gmsh files carry
        cells.append(("triangle", MESH.tets[:4, :3]))
    path = tmp_path / "m.msh"
    meshio.write(str(path), meshio.Mesh(MESH.points, cells, point_data={"T": data}),
                 file_format=fmt, binary=binary)
    m = slicer.load_mesh(path)
    assert (m.n_points, m.n_tets) == (MESH.n_points, MESH.n_tets)
    assert list(m.fields) == ["T"]  # no gmsh:dim_tags, no vtkOriginalPointIds
    assert np.array_equal(m.points, MESH.points)
    np.testing.assert_array_equal(m.field("T"), T)
    assert np.array_equal(np.sort(m.tets, axis=1), np.sort(MESH.tets, axis=1))


def test_other_meshio_formats(tmp_path):
    import meshio
    mm = meshio.Mesh(MESH.points, [("tetra", MESH.tets)],
                     point_data={"s": MESH.field("s")})
    for name in ("m.mesh", "m.avs"):
        meshio.write(str(tmp_path / name), mm)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            m = slicer.load_mesh(tmp_path / name)
        # Medit files hold no point data: a constant density, said once
        assert [str(w.message).split(": ", 1)[1] for w in caught] == (
            ["no point or cell field (bookkeeping arrays are not data: medit:ref): "
             "rendering a constant density ('density' = 1)"] if name == "m.mesh" else [])
        assert (m.n_points, m.n_tets) == (MESH.n_points, MESH.n_tets)
    np.testing.assert_allclose(slicer.load_mesh(tmp_path / "m.avs").field("s"), MESH.field("s"))


def test_bad_meshio_files_are_mesh_errors(tmp_path):
    p = tmp_path / "bad.msh"
    p.write_text("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 2 3\n")
    with pytest.raises(MeshError, match=r"bad.msh: \$Nodes: truncated: no \$EndNodes"):
        slicer.load_mesh(p)
    # structurally sound, but meshio refuses it (parametric nodes)
    p.write_text("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 1 1 1\n3 1 1 1\n1\n"
                 "0 0 0 0 0 0\n$EndNodes\n")
    with pytest.raises(MeshError, match="bad.msh: meshio cannot read the file"):
        slicer.load_mesh(p)
    p.write_text("this is not a mesh\n")  # not gmsh's: ANSYS's reader, which exits
    with pytest.raises(MeshError, match="bad.msh"):
        slicer.load_mesh(p)


def test_default_series():
    s = load_series("default-series")
    assert s.n_steps == DEFAULT_SERIES_STEPS and s.times[1] == pytest.approx(0.1)
    assert s.mesh.n_tets == slicer.load_mesh("default").n_tets
    v = s.values(17)
    assert np.array_equal(v, travelling_field(s.mesh.points, s.times[17], s.times[-1]))
    assert 0.0 <= s.field_range()[0] and s.field_range()[1] <= 1.0
    assert not np.array_equal(v, s.values(18))  # it travels
    assert not any(s.moves(k) for k in (0, 17, 49))
    assert default_series(n_steps=100).n_steps == 100
    assert slicer.datasets.is_present("default-series")
    assert np.array_equal(slicer.load_mesh("default-series", time_index=17).field("scalar"), v)
    # the step-0 geometry is shared: no edge table per step
    assert s.mesh_at(17).edges is s.mesh.edges and s.mesh_at(3).tet_edges is s.mesh.tet_edges


def test_one_step_in_memory():
    calls = []

    def fields(k):
        calls.append(k)
        return {"s": MESH.points[:, 0] + k}
    s = TimeSeries.from_function(MESH, [0.0, 1.0, 2.0], fields)
    calls.clear()
    s.values(1), s.values(1), s.values(2), s.values(1)
    assert calls == [1, 2, 1]  # the current step is cached, nothing else is


def test_a_single_mesh_is_a_series_of_one_step():
    s = load_series("default")
    assert s.n_steps == 1 and s.times.tolist() == [0.0]
    assert not is_series("default") and is_series("default-series")


# =========================================================== deforming
def test_moving_points_are_detected(tmp_path):
    s = load_series(pvd_series(tmp_path, move=(2,)))
    assert [s.moves(k) for k in range(4)] == [False, False, True, False]
    m2 = s.mesh_at(2)
    assert np.allclose(m2.points, MESH.points * 1.5 + 0.25)
    assert np.array_equal(m2.tets, s.mesh.tets)
    assert s.mesh_at(3).points is s.mesh.points


# ============================================================ errors
def test_time_index_out_of_range_names_the_file_and_step(tmp_path):
    path = pvd_series(tmp_path)
    s = load_series(path)
    for bad in (4, -1, 99):
        with pytest.raises(MeshError, match=rf"run.pvd: step {bad} is out of range: the "
                                            r"series has 4 steps \(0 to 3\)"):
            s.index(bad)
    with pytest.raises(MeshError, match=r"time 7 is outside the series' times \[0, 2\]"):
        s.index(time=7.0)
    assert s.index(time=1.0) == 1 and s.index(time=1.25) == 2 and s.index(time=2.0) == 3


def test_a_step_with_another_point_count_names_the_file_and_step(tmp_path):
    s = load_series(pvd_series(tmp_path, other_mesh=(2,)))
    s.values(1, "p")
    with pytest.raises(MeshError) as e:
        s.values(2, "p")
    msg = str(e.value)
    assert "run.pvd: step 2 (time 1.25" in msg and "step_2.vtu" in msg
    assert f"but step 0 has {MESH.n_points}" in msg and "\n" not in msg


def test_a_step_missing_the_field_names_the_file_and_step(tmp_path):
    s = load_series(pvd_series(tmp_path, drop_field=(3,)))
    with pytest.raises(FieldError) as e:
        s.values(3, "p")
    msg = str(e.value)
    assert "run.pvd: step 3 (time 2" in msg and "step_3.vtu" in msg
    assert "no point field 'p'" in msg and "'u_magnitude'" in msg
    with pytest.raises(FieldError, match="step 3"):
        s.field_range("p")


def test_nan_in_a_step_names_the_step(tmp_path):
    s = load_series(pvd_series(tmp_path, nan=(1,)))
    with pytest.raises(MeshError, match=r"step 1 \(time 0.5.*field 'p' has 1 NaN"):
        s.values(1, "p")


def test_missing_step_files_and_broken_series_files(tmp_path):
    entries = write_vtu_steps(tmp_path)
    write_pvd(tmp_path / "gap.pvd", entries[:2] + [(3.0, "nowhere.vtu")])
    s = load_series(tmp_path / "gap.pvd")
    with pytest.raises(MeshError, match=r"gap.pvd: step 2 \(time 3\): no such file"):
        s.values(2)
    (tmp_path / "bad.pvd").write_text("<VTKFile><Collection><DataSet timestep=")
    with pytest.raises(MeshError, match="bad.pvd: cannot read the series"):
        load_series(tmp_path / "bad.pvd")
    write_pvd(tmp_path / "empty.pvd", [])
    with pytest.raises(MeshError, match="empty.pvd"):
        load_series(tmp_path / "empty.pvd")
    with pytest.raises(MeshError, match="no such file"):
        load_series(tmp_path / "absent.pvd")
    (tmp_path / "bad.vtu.series").write_text("{not json")
    with pytest.raises(MeshError, match="bad.vtu.series: cannot read the series"):
        load_series(tmp_path / "bad.vtu.series")


def test_truncated_step_file_is_a_clear_error(tmp_path):
    path = pvd_series(tmp_path)
    f = tmp_path / "step_1.vtu"
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    s = load_series(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(MeshError, match=r"step_1.vtu: truncated"):
            s.values(1)


# ======================================================= hostile gmsh
def _gmsh(tmp_path, fmt="gmsh22", binary=False):
    import meshio
    p = tmp_path / f"g_{fmt}_{binary}.msh"
    s = MESH.field("s") if binary else np.array(MESH.field("s").tolist(), dtype=object)
    meshio.write(str(p), meshio.Mesh(MESH.points, [("tetra", MESH.tets)], point_data={"s": s}),
                 file_format=fmt, binary=binary)
    return p


@pytest.mark.parametrize("fmt,old,new,match", [
    ("gmsh22", b"$NodeData\n1\n", b"$NodeData\n1000000000\n", "string tags is 1,000,000,000"),
    ("gmsh22", b"\n1\n0.0\n3\n", b"\n1000000000\n0.0\n3\n", "real tags is 1,000,000,000"),
    ("gmsh22", b"$Nodes\n36\n1 ", b"$Nodes\n36\n2147483647 ", "node tag 2,147,483,647 is far"),
    ("gmsh22", b"$Nodes\n36\n", b"$Nodes\n99999999\n", "number of nodes is 99,999,999"),
    ("gmsh22", b"$Nodes\n36\n1 ", b"$Nodes\n36\n0 ", "node tag 0"),
    ("gmsh22", b"$EndNodes", b"$EndNode", "truncated: no \\$EndNodes"),
    ("gmsh22", b"2.2 0 8", b"3.0 0 8", "version 3 is not read"),
    ("gmsh", b"3 0 0 36\n1\n", b"3 0 0 36\n2147483647\n", "node tag 2,147,483,647 is far"),
    ("gmsh", b"3 0 0 36\n", b"3 0 0 3600000\n", "a node block's size"),
])
def test_hostile_gmsh_files_are_refused_before_meshio(tmp_path, fmt, old, new, match):
    from slicer.io.gmsh_check import check_gmsh
    good = _gmsh(tmp_path, fmt)
    assert check_gmsh(good)["n_nodes"] == MESH.n_points
    data = good.read_bytes()
    assert old in data, old
    bad = tmp_path / "bad.msh"
    bad.write_bytes(data.replace(old, new, 1))
    with pytest.raises(MeshError, match=match):
        slicer.load_mesh(bad)


def test_hostile_binary_gmsh(tmp_path):
    import struct
    from slicer.io.gmsh_check import check_gmsh
    good = _gmsh(tmp_path, "gmsh", binary=True)
    info = check_gmsh(good)
    assert info["binary"] and info["max_node_tag"] == MESH.n_points
    data = good.read_bytes()
    at = data.index(b"$Nodes\n") + 7
    bad = tmp_path / "bad.msh"
    forged = bytearray(data)
    forged[at:at + 8] = struct.pack("<Q", 10 ** 12)  # numEntityBlocks
    bad.write_bytes(bytes(forged))
    with pytest.raises(MeshError, match="number of node blocks"):
        slicer.load_mesh(bad)
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(MeshError, match="truncated"):
        slicer.load_mesh(bad)
