"""The scene keys of pyvista's and ParaView's names ([transfer] cmap, n_colors,
opacity = "sigmoid", paraview and name; [view] camera_position): each is read,
rendered, and round-trips through --save-scene (the key kept, the image the same)."""

import json

import numpy as np
import pytest

from slicer.errors import SceneError, TransferFunctionError
from slicer.images import load_png
from slicer.pipeline.scene import Scene


def _run(capsys, *argv):
    from slicer.cli import main
    rc = main(list(argv))
    return rc, capsys.readouterr()


def _render(capsys, src, out, *extra):
    rc, o = _run(capsys, "render", str(src), "--renderer", "software", "--repeat", "1",
                 "--out", str(out), *extra)
    assert rc == 0, o.err
    return load_png(out)


SCENES = {
    "cmap": ('[transfer]\ncmap = "magma"\nopacity = "sigmoid"\n', ['cmap = "magma"',
                                                                   'opacity = "sigmoid"']),
    "n_colors": ('[transfer]\ncmap = "viridis"\nn_colors = 16\nopacity = [0.0, 0.3, 1.0]\n'
                 'range = [-0.2, 0.4]\n', ['cmap = "viridis"', "n_colors = 16",
                                           "opacity = [0.0, 0.3, 1.0]"]),
    "opacity number": ('[transfer]\ncolors = [[0.0, "#000000"], [1.0, "#ffffff"]]\n'
                       'opacity = 0.4\n', ["opacity = 0.4"]),
    "paraview": ('[transfer]\nparaview = "maps.json"\nname = "Two"\nunit_distance = 0.5\n',
                 ['paraview = "', 'name = "Two"']),
    "paraview preset": ('[transfer]\nparaview = "Cool to Warm"\nopacity = "geom"\n',
                        ['paraview = "Cool to Warm"', 'opacity = "geom"']),
    "camera string": ('[view]\ncamera_position = "xz"\n', ['camera_position = "xz"']),
    "camera vector": ('[view]\ncamera_position = [1.0, -2.0, 0.5]\nprojection = "perspective"\n',
                      ["camera_position = [1.0, -2.0, 0.5]"]),
    "camera triple": ('[view]\ncamera_position = [[0.0, -3.0, 0.5], [0.1, 0.0, 0.0], '
                      '[0.0, 0.0, 1.0]]\n', ["camera_position = [", "[0.0, -3.0, 0.5]"]),
}


@pytest.mark.parametrize("key", SCENES)
def test_new_scene_keys_round_trip_through_save_scene(tmp_path, capsys, key):
    table, kept = SCENES[key]
    (tmp_path / "maps.json").write_text(json.dumps([
        {"Name": "One", "ColorSpace": "RGB", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]},
        {"Name": "Two", "ColorSpace": "HSV", "HSVWrap": 1, "RGBPoints": [0, 1, 0, 0, 1, 0, 0, 1],
         "Points": [0, 0.0, 0.5, 0.0, 1, 2.0, 0.3, 0.4]}]))
    scene = tmp_path / "in.toml"
    scene.write_text('[mesh]\nsource = "default"\n[image]\nsize = [40, 30]\n' + table)
    saved = tmp_path / "out.toml"
    a = _render(capsys, scene, tmp_path / "a.png", "--save-scene", str(saved))
    text = saved.read_text()
    for k in kept:
        assert k in text, text
    if not key.startswith("camera") and key != "opacity number":
        assert "colors = [" not in text
    b = _render(capsys, saved, tmp_path / "b.png")
    assert np.array_equal(a, b)
    first, second = Scene.load(scene), Scene.load(saved)
    assert first.camera_position == second.camera_position
    if first.transfer is not None:
        assert first.transfer == second.transfer


def test_the_cli_flags_become_scene_keys(tmp_path, capsys):
    saved = tmp_path / "s.toml"
    a = _render(capsys, "default", tmp_path / "a.png", "--size", "32x24", "--cmap", "magma",
                "--opacity", "sigmoid_3_r", "--clim", "0.25", "--save-scene", str(saved))
    text = saved.read_text()
    assert 'cmap = "magma"' in text and 'opacity = "sigmoid_3_r"' in text
    assert "range = [-0.25, 0.25]" in text
    assert np.array_equal(a, _render(capsys, saved, tmp_path / "b.png"))


def test_a_camera_position_replaces_the_datasets_camera(tmp_path, capsys):
    """The default dataset registers azimuth and elevation; a scene's camera_position
    is pyvista's view alone (the dataset's angles are not applied on top)."""
    import slicer
    scene = Scene.from_dict({"mesh": {"source": "default"},
                             "view": {"camera_position": "xy"}})
    scene = scene.with_defaults(slicer.datasets.load_scene("default"))
    view = scene.make_view(slicer.load_mesh("default"))
    np.testing.assert_allclose(view.direction, [0, 0, -1], atol=1e-15)


@pytest.mark.parametrize("d,error,match", [
    ({"view": {"camera_position": "xy", "direction": [0, 0, 1]}}, SceneError,
     "camera_position replaces direction"),
    ({"view": {"camera_position": "xw"}}, SceneError, "unknown camera_position 'xw'"),
    ({"transfer": {"cmap": "magma", "colors": [[0, "#000000"]], "opacity": "linear"}},
     TransferFunctionError, "cmap and colors both give the colours"),
    ({"transfer": {"cmap": "magma", "paraview": "Jet"}}, TransferFunctionError,
     "one of cmap or paraview"),
    ({"transfer": {"cmap": "magma", "opacity": "sigmod"}}, TransferFunctionError,
     "did you mean 'sigmoid'"),
    ({"transfer": {"paraview": "missing.json"}}, TransferFunctionError,
     "no such ParaView colormap file"),
    ({"transfer": {"cmap": "magma", "n_colors": 0}}, TransferFunctionError, "n_colors"),
])
def test_bad_new_keys_are_one_clear_error(d, error, match):
    with pytest.raises(error, match=match):
        Scene.from_dict(dict({"mesh": {"source": "default"}}, **d))
