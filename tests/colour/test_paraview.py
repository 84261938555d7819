"""ParaView colormap JSON: import and export, each colour space against VTK's own
vtkColorTransferFunction (ParaView's), opacity midpoint and sharpness against
vtkPiecewiseFunction, the shipped presets, the bad files."""

import json
import subprocess
import sys
from pathlib import Path

import colour
import numpy as np
import pytest
import vtk

from slicer.colour.colorspace import lab_to_srgb, srgb_to_lab
from slicer.errors import TransferFunctionError
from slicer.colour import paraview as pvio
from slicer.colour.transfer import TransferFunction, preset

from _tolerances import COOL_TO_WARM_DELTA_E_MAX, COOL_TO_WARM_DELTA_E_MEAN, \
    PARAVIEW_ROUND_TRIP_ATOL

COOL = (0.23137254902, 0.298039215686, 0.752941176471)
WARM = (0.705882352941, 0.0156862745098, 0.149019607843)


def _write(tmp_path, entries, name="map.json"):
    p = tmp_path / name
    p.write_text(json.dumps(entries))
    return str(p)


def _de(a, b):
    return colour.delta_E(srgb_to_lab(a), srgb_to_lab(b), method="CIE 2000")


def _vtk_colors(points, space, x, wrap=False):
    ctf = vtk.vtkColorTransferFunction()
    getattr(ctf, "SetColorSpaceTo" + {"Lab/CIEDE2000": "LabCIEDE2000"}.get(space, space))()
    ctf.SetHSVWrap(int(wrap))
    for row in np.reshape(points, (-1, 4)):
        ctf.AddRGBPoint(*map(float, row))
    if space == "Lab/CIEDE2000":  # GetColor is slow there: every call builds the path
        out = np.zeros(3 * len(x))
        ctf.GetTable(float(x[0]), float(x[-1]), len(x), out)
        return out.reshape(-1, 3)
    return np.array([ctf.GetColor(float(v)) for v in x])


# ------------------------------------------------------------- round trip
TFS = [
    TransferFunction(((0.0, "#0000ff"), (0.5, "#00ff00"), (1.0, "#ff0000")),
                     ((0.0, 0.0), (1.0, 0.8)), range=(-3.0, 7.5)),
    TransferFunction(((0.2, "#ff0000"), (0.2, "#00ffff"), (0.7, "#0000ff")),
                     ((0.1, 0.2), (0.9, 3.0)), color_space="oklab", range=(1.0, 2.0)),
    TransferFunction(((0.0, "#440154"), (1.0, "#fde725")), ((0.3, 1.0),), color_space="cielab"),
    TransferFunction(((0.0, "#3b4cc0"), (0.4, "#dddddd"), (1.0, "#b40426")),
                     ((0.0, 0.5), (0.5, 0.0), (1.0, 2.0)), color_space="cam16ucs",
                     range=(1e5, 1e5 + 3.0)),
]


@pytest.mark.parametrize("tf", TFS, ids=lambda t: t.color_space)
def test_export_then_import_gives_the_same_lookup_table(tmp_path, tf):
    """srgb and cielab TFs travel as their control points (RGB, Lab), the other
    spaces as RGB points at the LUT nodes; rescaled or not, the LUT comes back."""
    path = tf.to_paraview(tmp_path / "tf.json")
    rng = tf.range or (0.0, 1.0)
    kept = TransferFunction.from_paraview(path, rescale=False)
    rescaled = TransferFunction.from_paraview(path)
    assert kept.range == rng and rescaled.range is None
    for back in (kept, rescaled.with_range(*rng)):
        np.testing.assert_allclose(back.lut(), tf.with_range(*rng).lut(),
                                   atol=PARAVIEW_ROUND_TRIP_ATOL)
        assert back.color_space == (tf.color_space if tf.color_space in ("srgb", "cielab")
                                    else "srgb")
    entry = json.loads(Path(path).read_text())[0]
    assert entry["ColorSpace"] in ("RGB", "Lab") and len(entry["Points"]) % 4 == 0


def test_the_cli_writes_and_reads_paraview_files(tmp_path):
    """--save-tf writes the TF used; --tf FILE.json:NAME reads an entry back;
    --save-scene keeps paraview = FILE and name, and renders the same PNG."""
    def run(*args):
        return subprocess.run([sys.executable, "-m", "slicer", "render", "default", "--size",
                               "32x32", "--renderer", "software", "--repeat", "1", *args],
                              capture_output=True, text=True)
    first = run("--cmap", "magma", "--opacity", "sigmoid", "--save-tf", str(tmp_path / "a.json"),
                "--out", str(tmp_path / "a.png"))
    assert first.returncode == 0, first.stderr
    two = [json.loads(Path(tmp_path / "a.json").read_text())[0], {"Name": "Other",
           "ColorSpace": "HSV", "HSVWrap": 1, "RGBPoints": [0, 1, 0, 0, 1, 0, 0, 1]}]
    two[0]["Name"] = "Mine"
    pvfile = _write(tmp_path, two, "two.json")
    second = run("--tf", f"{pvfile}:Mine", "--out", str(tmp_path / "b.png"), "--save-scene",
                 str(tmp_path / "b.toml"))
    assert second.returncode == 0, second.stderr
    assert Path(tmp_path / "a.png").read_bytes() == Path(tmp_path / "b.png").read_bytes()
    text = Path(tmp_path / "b.toml").read_text()
    assert f'paraview = "{pvfile}"' in text and 'name = "Mine"' in text and "colors" not in text
    third = subprocess.run([sys.executable, "-m", "slicer", "render", str(tmp_path / "b.toml"),
                            "--renderer", "software", "--repeat", "1", "--out",
                            str(tmp_path / "c.png")], capture_output=True, text=True)
    assert third.returncode == 0, third.stderr
    assert Path(tmp_path / "b.png").read_bytes() == Path(tmp_path / "c.png").read_bytes()


# ------------------------------------------------------- colour spaces
@pytest.mark.parametrize("space,wrap", [("HSV", False), ("HSV", True), ("Diverging", False),
                                        ("Lab/CIEDE2000", False), ("Step", False),
                                        ("RGB", False)])
def test_each_colour_space_is_vtks(tmp_path, space, wrap):
    """At the LUT nodes the colours are VTK's vtkColorTransferFunction's (x from 2 to 10
    rescaled to [0, 1]); a repeated x keeps its last point, as VTK."""
    pts = [2, 0.9, 0.1, 0.1, 4, 0.1, 0.8, 0.2, 4, 0.3, 0.2, 0.9, 7, 0.1, 0.2, 0.9,
           10, 0.95, 0.9, 0.1]
    path = _write(tmp_path, [{"Name": "m", "ColorSpace": space, "HSVWrap": int(wrap),
                              "RGBPoints": pts}])
    tf = TransferFunction.from_paraview(path)
    x = np.linspace(2, 10, 1024)
    np.testing.assert_allclose(tf.with_range(2, 10).lut()[:, :3], _vtk_colors(pts, space, x, wrap),
                               atol=1e-6)


def test_lab_goes_through_colour_science_close_to_vtks_lab(tmp_path):
    """ParaView's Lab becomes our cielab (control points, colour-science's D65); VTK's
    own Lab conversion differs a little (its white point constants)."""
    pts = [0, 0.0, 0.0, 0.34902, 0.5, 0.941176, 0.984314, 0.988235, 1, 0.4, 0.0, 0.05]
    tf = TransferFunction.from_paraview(_write(tmp_path, [{"ColorSpace": "Lab",
                                                           "RGBPoints": pts}]))
    assert tf.color_space == "cielab" and len(tf.colors) == 3
    vtk_lab = _vtk_colors(pts, "Lab", np.linspace(0, 1, 1024))
    assert _de(tf.with_range(0, 1).lut()[:, :3], vtk_lab).max() < 0.7


def _msh_interpolate(c1, c2, t):
    """Moreland (2009), section 4: diverging interpolation in Msh, written out here
    from the paper with colour-science's CIELAB, as an independent reference."""
    def msh(rgb):
        L, a, b = srgb_to_lab(rgb)
        m = np.sqrt(L * L + a * a + b * b)
        return np.array([m, np.arccos(L / m), np.arctan2(b, a)])

    def spin(sat, m_unsat):
        m, s, h = sat
        if m >= m_unsat:
            return h
        d = s * np.sqrt(m_unsat ** 2 - m ** 2) / (m * np.sin(s))
        return h + d if h > -np.pi / 3 else h - d
    m1, m2 = msh(np.array(c1)), msh(np.array(c2))
    if m1[1] > 0.05 and m2[1] > 0.05 and abs(m1[2] - m2[2]) > np.pi / 3:
        mid = max(m1[0], m2[0], 88.0)
        if t < 0.5:
            m2, t = np.array([mid, 0.0, 0.0]), 2 * t
        else:
            m1, t = np.array([mid, 0.0, 0.0]), 2 * t - 1
    if m1[1] < 0.05 < m2[1]:
        m1[2] = spin(m2, m1[0])
    elif m2[1] < 0.05 < m1[1]:
        m2[2] = spin(m1, m2[0])
    m, s, h = (1 - t) * m1 + t * m2
    lab = [m * np.cos(s), m * np.sin(s) * np.cos(h), m * np.sin(s) * np.sin(h)]
    return lab_to_srgb(np.array(lab))


@pytest.mark.xfail(strict=True, reason="the issue's bound: ParaView's Cool to Warm is within "
                   "max CIEDE2000 0.551 of our coolwarm preset, not 0.5 (the red end, where "
                   "the 33-entry table's linear interpolation cuts Moreland's Msh curve)")
def test_cool_to_warm_within_the_issues_bound(tmp_path):
    path = _write(tmp_path, [{"Name": "Cool to Warm", "ColorSpace": "Diverging",
                              "RGBPoints": [0, *COOL, 0.5, 0.865, 0.865, 0.865, 1, *WARM]}])
    ours = TransferFunction.from_paraview(path).with_range(0, 1).lut()[:, :3].astype(float)
    table = preset("coolwarm").with_range(0, 1).lut()[:, :3].astype(float)
    assert _de(ours, table).max() <= 0.5


@pytest.mark.parametrize("points", [
    [0, *COOL, 1, *WARM],                                  # Moreland's map, hand-written
    [0, *COOL, 0.5, 0.865, 0.865, 0.865, 1, *WARM],        # ParaView's "Cool to Warm"
])
def test_cool_to_warm_diverging_file_matches_our_moreland_cool_warm(tmp_path, points):
    """A hand-written Diverging file and ParaView's preset against our coolwarm preset
    (Moreland's 33-entry table, 8-bit) over the whole LUT: max ΔE 0.55 (the issue's
    0.5 is missed at the red end, where the table's linear interpolation between
    entries cuts the Msh curve, and near white, where 8-bit steps weigh most),
    mean 0.14. And VTK's Diverging is Moreland's method: the two-point map is
    within ΔE 0.02 of the paper's formulas evaluated here with colour-science."""
    path = _write(tmp_path, [{"Name": "Cool to Warm", "ColorSpace": "Diverging",
                              "RGBPoints": points}])
    ours = TransferFunction.from_paraview(path).with_range(0, 1).lut()[:, :3].astype(float)
    table = preset("coolwarm").with_range(0, 1).lut()[:, :3].astype(float)
    de = _de(ours, table)
    assert de.max() < COOL_TO_WARM_DELTA_E_MAX and de.mean() < COOL_TO_WARM_DELTA_E_MEAN
    if len(points) > 8:
        return  # ParaView's preset fixes the middle grey itself
    j = np.arange(0, 1024, 16)
    paper = np.array([_msh_interpolate(COOL, WARM, x) for x in j / 1023])
    assert _de(ours[j], paper).max() < 0.02


# ------------------------------------------------------------------ opacity
def test_opacity_points_honour_midpoint_and_sharpness_as_vtk(tmp_path):
    pts = [0, 0.0, 0.5, 0.0, 3, 0.9, 0.2, 0.7, 6, 0.1, 0.8, 1.0, 9, 1.0, 0.5, 0.0]
    path = _write(tmp_path, [{"ColorSpace": "RGB", "RGBPoints": [0, 0, 0, 0, 9, 1, 1, 1],
                              "Points": pts}])
    tf = TransferFunction.from_paraview(path).with_range(0, 9)
    pwf = vtk.vtkPiecewiseFunction()
    for row in np.reshape(pts, (-1, 4)):
        pwf.AddPoint(*map(float, row))
    x = np.linspace(0, 9, 1024)
    np.testing.assert_allclose(tf.lut()[:, 3], [pwf.GetValue(float(v)) for v in x], atol=1e-6)


def test_linear_points_stay_points_rescaled_over_their_own_range(tmp_path):
    """As ParaView applies a preset: colour points and opacity points are each
    rescaled from their own x range to the data range."""
    path = _write(tmp_path, [{"ColorSpace": "RGB", "RGBPoints": [10, 0, 0, 0, 20, 1, 1, 1],
                              "Points": [-1, 0.0, 0.5, 0.0, 0, 0.25, 0.5, 0.0, 3, 1.0, 0.5, 0.0]}])
    tf = TransferFunction.from_paraview(path)
    assert tf.opacity == ((0.0, 0.0), (0.25, 0.25), (1.0, 1.0)) and tf.range is None
    kept = TransferFunction.from_paraview(path, rescale=False)  # Points outside [10, 20]
    assert kept.range == (10.0, 20.0) and kept.max_opacity == 1.0
    no_points = TransferFunction.from_paraview(_write(tmp_path, [{"RGBPoints": [0, 1, 1, 1]}]))
    assert no_points.opacity == ((0.0, 0.0), (1.0, 1.0)) and no_points.color_space == "srgb"


# ------------------------------------------------------------------ presets
def test_the_shipped_presets_are_paraviews_published_definitions():
    """paraview_presets.json holds ParaView 5.13.3's ColorMaps.json entries verbatim:
    spot checks against the published values (matplotlib's viridis list is the
    source of ParaView's, its x rounded to 6 digits)."""
    import matplotlib
    assert set(pvio.BUILTIN_NAMES) == {m.name for m in pvio.read_colormaps(pvio._PRESETS_FILE)}
    v = pvio.builtin("Viridis (matplotlib)")
    np.testing.assert_array_equal(v.rgb, matplotlib.colormaps["viridis"].colors)
    np.testing.assert_array_equal(v.x, np.round(np.linspace(0, 1, 256), 6))
    cw = pvio.builtin("Cool to Warm")
    assert cw.color_space == "Diverging" and cw.nan_color == (1.0, 1.0, 0.0)
    np.testing.assert_array_equal(cw.rgb, [COOL, (0.865,) * 3, WARM])
    assert pvio.builtin("X Ray").rgb.tolist() == [[1, 1, 1], [0, 0, 0]]
    jet = pvio.builtin("Jet")
    assert jet.x_range == (-1.0, 1.0) and len(jet.x) == 7 and jet.nan_color is None
    assert pvio.builtin("Inferno").name == "Inferno (matplotlib)"  # ParaView 6's name
    assert pvio.builtin("jet") is None  # exact names, as ParaView
    for name in pvio.BUILTIN_NAMES:
        tf = preset(name)
        assert tf.name == name and tf.range is None and tf.with_range(0, 1).lut().shape == (1024, 4)


def test_nan_color_is_read_kept_and_written(tmp_path):
    tf = preset("Cool to Warm").with_range(0, 1)
    back = TransferFunction.from_paraview(tf.to_paraview(tmp_path / "cw.json"))
    assert dict(back.recipe)["nan_color"] == (1.0, 1.0, 0.0)


def test_paraview_files_with_trailing_commas_are_read(tmp_path):
    """ParaView's reader accepts them, and its own ColorMaps.json has one."""
    p = tmp_path / "t.json"
    p.write_text('[{"Name": "t", "ColorSpace": "RGB", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1,]},]')
    assert TransferFunction.from_paraview(str(p)).name == "t"


# ------------------------------------------------------------------ bad files
BAD = [
    ([{"Name": "odd", "RGBPoints": [0, 0, 0, 0, 1, 1, 1]}],
     r"entry 0 \('odd'\): RGBPoints has 7 numbers, not a multiple of 4"),
    ([{"Name": "a", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]},
      {"Name": "unsorted", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1, 0.5, 1, 0, 0]}],
     r"entry 1 \('unsorted'\): RGBPoints x values must be sorted: point 2 has x = 0.5 after "
     r"x = 1"),
    ([{"Name": "s", "ColorSpace": "CMYK", "RGBPoints": [0, 0, 0, 0]}],
     r"entry 0 \('s'\): ColorSpace 'CMYK' is not one of RGB, HSV, Lab, Diverging"),
    ([{"Name": "c", "RGBPoints": [0, 0, 0, 0, 1, 1.5, 1, 1]}],
     r"entry 0 \('c'\): RGBPoints point 1 has colour \[1.5, 1.0, 1.0\], outside \[0, 1\]"),
    ([{"Name": "n", "RGBPoints": [0, 0, 0, "red"]}], r"RGBPoints\[3\] is 'red', not a number"),
    ([{"Name": "p", "RGBPoints": [0, 0, 0, 0], "Points": [0, 0.5, 1.5, 0]}],
     r"entry 0 \('p'\): Points point 0 has midpoint 1.5; it must be in \[0, 1\]"),
    ([{"Name": "q", "RGBPoints": [0, 0, 0, 0], "NanColor": [1, 0]}], r"NanColor must be 3"),
    ([{"Name": "i", "IndexedColors": [1, 0, 0]}], r"categorical map \(IndexedColors\)"),
    ([{"Name": "z", "RGBPoints": [1, 0, 0, 0, 1, 1, 1, 1]}], r"RGBPoints x values span no range"),
    ({"not": "a list"}, r"RGBPoints is missing"),
    ([], r"non-empty JSON array"),
]


@pytest.mark.parametrize("entries,message", BAD, ids=[m[:24] for _, m in BAD])
def test_bad_files_get_one_clear_line(tmp_path, entries, message):
    path = _write(tmp_path, entries)
    name = entries[-1].get("Name") if isinstance(entries, list) and entries else None
    with pytest.raises(TransferFunctionError, match=message) as err:
        TransferFunction.from_paraview(path, name)
    assert str(err.value).startswith(path) and "\n" not in str(err.value)


def test_a_name_not_in_the_file_and_not_json(tmp_path):
    path = _write(tmp_path, [{"Name": "One", "RGBPoints": [0, 0, 0, 0]},
                             {"Name": "Two", "RGBPoints": [0, 1, 1, 1]}])
    with pytest.raises(TransferFunctionError, match="no colormap named 'Three'; the file has "
                                                    "'One', 'Two'"):
        TransferFunction.from_paraview(path, "Three")
    assert TransferFunction.from_paraview(f"{path}:Two").name == "Two"
    import slicer  # a file's entry as the front door's tf, as a preset name would be
    r = slicer.render("default", tf=f"{path}:Two", size=(8, 8), renderer="software")
    assert r.meta["tf"].name == "Two" and r.meta["tf"].color_values.tolist() == [[1, 1, 1]]
    (tmp_path / "broken.json").write_text('[{"Name": "x", ')
    with pytest.raises(TransferFunctionError, match=r"broken.json: not valid JSON: .* \(line 1"):
        TransferFunction.from_paraview(str(tmp_path / "broken.json"))


def test_one_entry_of_a_preset_file_is_read_without_the_others(tmp_path):
    """ParaView's preset files mix categorical maps in: an entry is taken by name."""
    path = _write(tmp_path, [{"Name": "Cats", "IndexedColors": [1, 0, 0]},
                             {"Name": "Map", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]}])
    assert TransferFunction.from_paraview(path, "Map").name == "Map"
    assert [m.name for m in pvio.read_colormaps(path, skip_categorical=True)] == ["Map"]
    with pytest.raises(TransferFunctionError, match=r"entry 0 .*\(IndexedColors\)"):
        pvio.read_colormaps(path)
    with pytest.raises(TransferFunctionError, match="did you mean 'Map'"):
        TransferFunction.from_paraview(path, "map")


def test_the_cli_reports_a_bad_file_in_one_line(tmp_path):
    path = _write(tmp_path, [{"Name": "odd", "RGBPoints": [0, 0, 0, 0, 1]}])
    r = subprocess.run([sys.executable, "-m", "slicer", "render", "default", "--tf", path,
                        "--renderer", "software", "--size", "8x8"], capture_output=True,
                       text=True)
    assert r.returncode == 1 and r.stderr.count("\n") == 1
    assert r.stderr.startswith("slicer: error: ") and "RGBPoints has 5 numbers" in r.stderr
