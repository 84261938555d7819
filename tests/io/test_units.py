"""Field units: read from a file's arrays (VTK's ``UNITS_LABEL``), given by the scene
(``[mesh] units``) or the call (``units=``, ``--units``), and shown in the legend."""

import json

import numpy as np
import pytest

import slicer
from slicer.cli import main
from slicer.model.mesh import TetMesh
from slicer.pipeline.frame import render_frame, resolve
from slicer.pipeline.scene import Scene
from slicer.renderers.legend import legend_panel
from slicer.viewer.overlay import legend_state

pv = pytest.importorskip("pyvista")


def _labelled(path, labels):
    """A small .vtu whose point arrays carry ``labels`` as VTK's UNITS_LABEL."""
    from vtkmodules.vtkCommonCore import vtkDataArray
    g = pv.ImageData(dimensions=(4, 4, 4)).cast_to_unstructured_grid()
    g.point_data["rho"] = np.linspace(0.0, 1.0, g.n_points)
    g.point_data["vel"] = np.random.default_rng(0).random((g.n_points, 3))
    g.point_data["plain"] = np.ones(g.n_points)
    for name, label in labels.items():
        g.GetPointData().GetArray(name).GetInformation().Set(vtkDataArray.UNITS_LABEL(), label)
    g.save(path)
    return path


def test_units_are_read_from_the_file_and_written_back(tmp_path):
    p = _labelled(tmp_path / "u.vtu", {"rho": "kg/m^3", "vel": "m/s"})
    mesh = slicer.load_mesh(p)
    assert dict(mesh.units) == {"rho": "kg/m^3", "vel_magnitude": "m/s"}
    assert mesh.field_units() == "kg/m^3"          # the first field
    assert mesh.field_units("vel") == "m/s"         # a vector's name names its magnitude
    assert mesh.field_units("plain") is None
    # to_pyvista writes them back, from_pyvista reads them again
    from vtkmodules.vtkCommonCore import vtkDataArray
    grid = mesh.to_pyvista()
    assert grid.GetPointData().GetArray("rho").GetInformation().Get(
        vtkDataArray.UNITS_LABEL()) == "kg/m^3"
    assert dict(TetMesh.from_pyvista(grid).units) == {"rho": "kg/m^3", "vel_magnitude": "m/s"}
    # a new field keeps the others' units
    assert dict(mesh.with_field("extra", np.zeros(mesh.n_points)).units) == dict(mesh.units)


def test_from_arrays_keeps_units_of_fields_only():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    m = TetMesh.from_arrays(pts, [[0, 1, 2, 3]], {"t": np.arange(4.0)},
                            units={"t": " K ", "missing": "m", "u": None})
    assert dict(m.units) == {"t": "K"}
    with pytest.raises(TypeError):
        m.units["t"] = "C"                          # read-only


def test_the_option_beats_the_scene_which_beats_the_file(tmp_path):
    p = _labelled(tmp_path / "u.vtu", {"rho": "kg/m^3"})
    kw = dict(regions=4, size=(24, 24), renderer="software")
    assert render_frame(resolve(str(p), **kw)).meta["units"] == "kg/m^3"
    scene = Scene.from_dict({"mesh": {"source": str(p), "units": "g/cm^3"}})
    assert scene.units == "g/cm^3" and scene.to_dict()["mesh"]["units"] == "g/cm^3"
    assert Scene.from_dict(scene.to_dict()) == scene
    assert render_frame(resolve(scene, **kw)).meta["units"] == "g/cm^3"
    assert render_frame(resolve(scene, units="lb/ft^3", **kw)).meta["units"] == "lb/ft^3"
    # a field without units has none (and the legend shows the name alone)
    assert resolve(str(p), field="plain", **kw).units is None


def test_the_legend_shows_the_units(tmp_path):
    p = _labelled(tmp_path / "u.vtu", {"rho": "kg/m^3"})
    res = render_frame(resolve(str(p), regions=4, size=(40, 60), renderer="software"))
    tf = res.meta["tf"]
    with_units = res.with_legend()
    bare = np.concatenate([res.image, legend_panel(tf, 60, field="rho")], axis=1)
    assert with_units.shape == bare.shape
    assert not np.array_equal(with_units, bare)     # the label differs: "rho [kg/m^3]"
    fig = res.figure()
    assert fig.axes[1].get_ylabel() == "rho [kg/m^3]"
    state = legend_state(tf, "rho", units="kg/m^3")
    assert state["field"] == "rho [kg/m^3]"
    assert legend_state(tf, "rho")["field"] == "rho"


def test_cli_units_go_into_the_scene(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    code = main(["render", "default", "--regions", "4", "--size", "24x24", "--renderer",
                 "software", "--units", "Pa", "--save-scene", str(scene), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    json.loads(out)
    assert Scene.load(scene).units == "Pa"
    assert render_frame(resolve(str(scene))).meta["units"] == "Pa"


def test_the_viewer_legend_takes_the_scene_units_for_its_field_else_the_files(tmp_path):
    from slicer.viewer.overlay import PageState
    p = _labelled(tmp_path / "u.vtu", {"rho": "kg/m^3", "vel": "m/s"})
    page = PageState()
    page.mesh = slicer.load_mesh(p)
    page.base_scene = Scene(source=str(p), field="rho", units="g/cm^3")
    assert page._units_of("rho") == "g/cm^3"            # the scene's, for its field
    assert page._units_of("vel_magnitude") == "m/s"     # another field: the file's
    assert page._units_of("plain") is None
    page.base_scene = Scene(source=str(p))
    assert page._units_of("rho") == "kg/m^3"
