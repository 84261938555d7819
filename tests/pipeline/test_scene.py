"""Scene files: the issue's layout, round trips, validation, CLI overrides."""

import json
import tomllib

import numpy as np
import pytest

from slicer.datasets import load_scene
from slicer.errors import SlicerError
from slicer.pipeline.scene import Scene, SceneError, parse_size
from slicer.colour.transfer import PRESETS, TransferFunction

LAYOUT = """
[mesh]
source = "default"            # dataset name or path
field = "scalar"              # optional: the mesh's first point field

[view]
direction = [0.0, 0.0, -1.0]  # direction of projection (camera -> focal point)
view_up = [0.0, 1.0, 0.0]
azimuth = 0.0                 # degrees, applied after direction/view_up, as VTK's Camera.Azimuth
elevation = 0.0               # degrees, as VTK's Camera.Elevation (applied after azimuth)
parallel_scale = "auto"       # half the view height in world units; auto = half the bounds' diagonal

[image]
size = [512, 512]             # width, height
background = [0.0, 0.0, 0.0]

[transfer]
range = "auto"                # or [lo, hi]
color_space = "srgb"          # srgb | oklab | cielab | cam16ucs
colors = [[0.0, "#0000ff"], [0.5, "#00ff00"], [1.0, "#ff0000"]]  # [position in range, 0..1; colour]
opacity = [[0.0, 0.0], [1.0, 0.8]]                              # [position; opacity per unit distance]
unit_distance = 1.0           # world units

[slicing]
method = "zregion"
regions = 32                  # an integer, or "nyquist"; or spacing = 0.01 instead
"""


def test_the_issue_layout_parses(default_mesh):
    s = Scene.from_dict(tomllib.loads(LAYOUT))
    assert (s.source, s.field, s.size, s.background) == ("default", "scalar", (512, 512),
                                                          (0.0, 0.0, 0.0))
    assert s.direction == (0.0, 0.0, -1.0) and s.parallel_scale is None  # "auto"
    assert s.method == "zregion" and s.regions == 32 and s.spacing is None
    tf = s.transfer
    assert tf.range is None and tf.colors[1] == (0.5, (0.0, 1.0, 0.0))
    assert tf.opacity == ((0.0, 0.0), (1.0, 0.8)) and tf.unit_distance == 1.0
    view = s.make_view(default_mesh)
    assert np.isclose(view.parallel_scale, 0.5 * np.linalg.norm(np.ptp(default_mesh.bounds, 1)))
    assert s.make_regions(default_mesh, view).num_regions == 32
    assert s.make_tf(default_mesh).range == default_mesh.field_range("scalar")


def test_round_trip(tmp_path):
    s = Scene.from_dict(tomllib.loads(LAYOUT)).override(
        azimuth=30.0, elevation=-12.5, clip=(-0.1, 0.2), size=(64, 48),
        opacity_model="vtk-image", focal_point=(0.1, 0.2, 0.3), parallel_scale=0.9)
    path = s.save(tmp_path / "scene.toml")
    back = Scene.load(path)
    assert back == s
    assert back.to_dict() == s.to_dict()
    assert tomllib.loads((tmp_path / "scene.toml").read_text())["slicing"]["clip"] == [-0.1, 0.2]


def test_round_trip_of_spacing_bounds_and_nyquist(tmp_path):
    for kw in ({"regions": "nyquist"}, {"spacing": 0.01}, {"bounds": (-0.3, 0.0, 0.1, 0.4)}):
        s = Scene().override(**kw)
        assert Scene.load(s.save(tmp_path / "s.toml")) == s


def test_saved_files_are_compact_and_valid_toml(tmp_path):
    s = Scene.from_dict(tomllib.loads(LAYOUT))
    text = (tmp_path / "s.toml").read_text() if s.save(tmp_path / "s.toml") else ""
    assert "direction = [0.0, 0.0, -1.0]" in text
    assert tomllib.loads(text) == s.to_dict()


def test_relative_mesh_path_is_relative_to_the_scene(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "m.vtu").write_text("")
    (tmp_path / "sub" / "s.toml").write_text('[mesh]\nsource = "m.vtu"\n')
    monkeypatch.chdir(tmp_path)
    assert Scene.load("sub/s.toml").source == str(tmp_path / "sub" / "m.vtu")


def test_overrides_replace_and_clear_the_spacing_choice():
    s = Scene(regions=10).override(spacing=0.02)
    assert s.spacing == 0.02 and s.regions is None
    s = Scene(spacing=0.02).override(regions="nyquist", azimuth=None)
    assert s.regions == "nyquist" and s.spacing is None and s.azimuth is None


def test_with_defaults_fills_only_what_is_unset():
    base = Scene(regions=5, azimuth=10.0)
    dflt = Scene(regions=50, azimuth=0.0, elevation=20.0, transfer=PRESETS["viridis"])
    s = base.with_defaults(dflt)
    assert s.regions == 5 and s.azimuth == 10.0 and s.elevation == 20.0
    assert s.transfer is PRESETS["viridis"]
    # a name the registry does not know: a scene with only its source set
    assert load_scene("no-such-dataset") == Scene(source="no-such-dataset")


@pytest.mark.parametrize("text, match", [
    ('[slicing]\nregions = 8\nspacing = 0.1\n', "one of"),
    ('[slicing]\nregions = "many"\n', "regions"),
    ('[slicing]\nregions = 2.5\n', "regions"),
    ('[image]\nsize = [10]\n', "size"),
    ('[image]\nbackground = [0, 0, 2]\n', "background"),
    ('[view]\ndirection = [0, "x", 1]\n', "direction"),
    ('[render]\nopacity_model = "linear"\n', "opacity_model"),
    ('[slicing]\nclip = [1.0, 0.0]\n', "clip"),
    ('[transfer]\ncolors = [[0.0, "#fff"]]\nopacity = [[0.0, -1.0]]\n', ">= 0"),
    ('mesh = 3\n', "table"),
    ('[mesh\n', "TOML"),
])
def test_bad_scenes_raise_clear_errors(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(SlicerError, match=match) as info:
        Scene.load(p)
    assert str(p) in str(info.value)


def test_unknown_tables_and_keys_warn():
    with pytest.warns(UserWarning, match="colour"):
        Scene.from_dict({"colour": {}})
    with pytest.warns(UserWarning, match="zoom"):
        Scene.from_dict({"view": {"zoom": 2}})


def test_parse_size():
    assert parse_size("640x480") == (640, 480) and parse_size("64") == (64, 64)
    assert parse_size(" 32 X 16 ") == (32, 16)
    for bad in ("64x", "0x5", "axb", "1x2x3"):
        with pytest.raises(SceneError):
            parse_size(bad)


# --------------------------------------------------------------- CLI
def _run(capsys, *argv):
    from slicer.cli import main
    rc = main(list(argv))
    return rc, capsys.readouterr()


def test_cli_options_override_the_scene_file(tmp_path, capsys, gl_context):
    scene = tmp_path / "in.toml"
    scene.write_text(LAYOUT.replace("regions = 32", "regions = 10")
                     .replace("size = [512, 512]", "size = [40, 30]")
                     .replace("azimuth = 0.0", "azimuth = 30.0"))
    rc, out = _run(capsys, "render", str(scene), "--json", "--repeat", "1")
    assert rc == 0 and json.loads(out.out)["n_planes"] == 10
    saved = tmp_path / "out.toml"
    img = tmp_path / "a.png"
    rc, out = _run(capsys, "render", str(scene), "--regions", "5", "--size", "24x16",
                   "--preset", "coolwarm", "--elevation", "10", "--clip", "-1", "0.1",
                   "--background", "#336699", "--json", "--repeat", "1",
                   "--save-scene", str(saved), "--out", str(img))
    assert rc == 0, out.err
    d = json.loads(out.out)
    assert d["n_planes"] < 5  # clipped
    s = Scene.load(saved)
    assert s.regions == 5 and s.size == (24, 16) and s.azimuth == 30.0 and s.elevation == 10.0
    assert s.clip == (-1.0, 0.1) and s.background == (0.2, 0.4, 0.6)
    assert s.transfer.colors == PRESETS["coolwarm"].colors       # --preset: the colours
    assert s.transfer.opacity == ((0.0, 0.0), (1.0, 0.8))         # the file's opacity kept
    assert s.transfer.range is None and s.source == "default"
    # the saved scene reproduces the image exactly
    img2 = tmp_path / "b.png"
    rc, out = _run(capsys, "render", str(saved), "--repeat", "1", "--out", str(img2))
    assert rc == 0
    from slicer.images import load_png
    a, b = load_png(img), load_png(img2)
    assert a.shape == (16, 24, 3) and np.array_equal(a, b)


def test_cli_mesh_name_uses_the_dataset_transfer(tmp_path, capsys, gl_context):
    saved = tmp_path / "s.toml"
    rc, out = _run(capsys, "render", "default", "--size", "16x16", "--repeat", "1",
                   "--save-scene", str(saved))
    assert rc == 0
    s = Scene.load(saved)
    assert isinstance(s.transfer, TransferFunction) and s.regions == 32
    want = load_scene("default").transfer
    assert isinstance(want, TransferFunction)  # the embedded dataset registers one
    assert s.transfer == want


# --------------------------------------------------------------- perspective
PERSPECTIVE = LAYOUT.replace('parallel_scale = "auto"', '''parallel_scale = "auto"
projection = "perspective"
view_angle = 40.0
distance = "auto"''')


def test_perspective_keys_parse_and_make_the_view(default_mesh):
    s = Scene.from_dict(tomllib.loads(PERSPECTIVE))
    assert (s.projection, s.view_angle, s.distance) == ("perspective", 40.0, None)  # auto
    v = s.make_view(default_mesh)
    r = 0.5 * np.linalg.norm(np.ptp(default_mesh.bounds, 1))
    assert v.perspective and v.view_angle == 40.0
    assert v.distance == pytest.approx(r / np.sin(np.radians(20)))       # VTK's ResetCamera
    v = s.override(distance=3.5, focal_point=(0.1, 0.0, 0.2)).make_view(default_mesh)
    assert v.distance == 3.5 and np.allclose(v.camera_position(), [0.1, 0.0, 3.7])
    v = s.override(focal_point=(0.1, 0.0, 0.2)).make_view(default_mesh)   # given focal point
    assert v.distance == pytest.approx(r / np.sin(np.radians(20)))
    # a scene without the keys is parallel, as before
    assert not Scene.from_dict(tomllib.loads(LAYOUT)).make_view(default_mesh).perspective


@pytest.mark.parametrize("kw", [dict(projection="perspective"),
                                dict(projection="perspective", view_angle=55.0),
                                dict(projection="perspective", view_angle=20.0, distance=4.25),
                                dict(projection="parallel", view_angle=35.0)])
def test_round_trip_of_the_projection_keys(tmp_path, kw):
    s = Scene.from_dict(tomllib.loads(LAYOUT)).override(**kw)
    path = s.save(tmp_path / "scene.toml")
    back = Scene.load(path)
    assert back == s and back.to_dict() == s.to_dict()
    view = tomllib.loads((tmp_path / "scene.toml").read_text())["view"]
    for k, v in kw.items():
        assert view[k] == v
    if kw["projection"] == "perspective" and "distance" not in kw:
        assert view["distance"] == "auto"
    assert "distance" not in view or kw["projection"] == "perspective"


def test_scenes_without_projection_keys_write_none():
    """Existing scenes save as before: no new keys appear."""
    s = Scene.from_dict(tomllib.loads(LAYOUT))
    assert not {"projection", "view_angle", "distance"} & set(s.to_dict()["view"])


@pytest.mark.parametrize("text, match", [
    ('projection = "fisheye"', r"\[view\] projection must be one of parallel, perspective, "
                               "got 'fisheye'"),
    ("view_angle = 180.0", r"\[view\] view_angle must be a number in \(0, 180\), got 180.0"),
    ("view_angle = 0", r"\[view\] view_angle must be a number in \(0, 180\), got 0"),
    ('view_angle = "wide"', r"\[view\] view_angle must be a number in \(0, 180\), got 'wide'"),
    ("distance = -2.0", r"\[view\] distance must be positive or 'auto', got -2.0"),
    ('distance = "far"', r"\[view\] distance must be positive or 'auto', got 'far'"),
])
def test_bad_projection_keys_raise_clear_errors(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(LAYOUT.replace('parallel_scale = "auto"', 'parallel_scale = "auto"\n' + text))
    with pytest.raises(SceneError, match=match):
        Scene.load(p)


def test_cli_perspective_options_override_the_scene_file(tmp_path, capsys, gl_context):
    scene = tmp_path / "in.toml"
    scene.write_text(LAYOUT.replace("regions = 32", "regions = 12")
                     .replace("size = [512, 512]", "size = [24, 20]"))
    saved, img, img2 = tmp_path / "out.toml", tmp_path / "a.png", tmp_path / "b.png"
    rc, out = _run(capsys, "render", str(scene), "--view-angle", "45", "--repeat", "1",
                   "--save-scene", str(saved), "--out", str(img))
    assert rc == 0, out.err
    s = Scene.load(saved)
    assert (s.projection, s.view_angle, s.distance) == ("perspective", 45.0, None)
    rc, out = _run(capsys, "render", str(saved), "--repeat", "1", "--out", str(img2))
    assert rc == 0
    from slicer.images import load_png
    a, b = load_png(img), load_png(img2)
    assert np.array_equal(a, b)                      # the saved scene reproduces the image
    rc, out = _run(capsys, "render", str(saved), "--parallel", "--repeat", "1", "--out",
                   str(img2))
    assert rc == 0 and not np.array_equal(load_png(img2), a)
    rc, out = _run(capsys, "render", str(scene), "--perspective", "--repeat", "1", "--out",
                   str(img2), "--save-scene", str(saved))
    assert rc == 0 and Scene.load(saved).view_angle is None
    assert Scene.load(saved).make_view(__import__("slicer").load_mesh("default")).view_angle == 30


def test_cli_projection_errors_are_one_line(capsys):
    rc, out = _run(capsys, "render", "default", "--parallel", "--view-angle", "40")
    assert rc == 1 and out.err.strip().count("\n") == 0
    assert "--view-angle applies to perspective views" in out.err
    rc, out = _run(capsys, "reference", "default", "--view-angle", "200", "--size", "8x8")
    assert rc == 1
    assert out.err == "slicer: error: --view-angle must be a number in (0, 180), got 200\n"
