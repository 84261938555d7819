"""Transfer functions: control points, LUT, colour spaces, presets, validation."""

import warnings

import colour
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slicer.errors import SlicerError, TransferFunctionError
from slicer.colour.transfer import COLOR_SPACES, PRESETS, TransferFunction, parse_color, preset, \
    slab_alpha

RGB3 = [[0.0, "#0000ff"], [0.5, "#00ff00"], [1.0, "#ff0000"]]


def tf3(space="srgb", **kw):
    return TransferFunction.from_dict({"colors": RGB3, "opacity": [[0.0, 0.0], [1.0, 0.8]],
                                       "color_space": space, "range": [0.0, 2.0], **kw})


# ------------------------------------------------------------- control points
@pytest.mark.parametrize("space", COLOR_SPACES)
def test_control_points_hit_exactly(space):
    tf = TransferFunction.from_dict({
        "colors": [[0.0, "#204060"], [0.3, [0.9, 0.1, 0.3]], [0.7, "gold"], [1.0, "#ffffff"]],
        "opacity": [[0.0, 0.1], [0.25, 2.0], [1.0, 0.0]], "color_space": space})
    rgb, a = tf.evaluate([0.0, 0.3, 0.7, 1.0])
    np.testing.assert_array_equal(rgb, [parse_color("#204060"), [0.9, 0.1, 0.3],
                                        parse_color("gold"), [1, 1, 1]])
    _, a = tf.evaluate([0.0, 0.25, 1.0])
    np.testing.assert_array_equal(a, [0.1, 2.0, 0.0])


def test_lut_spans_the_range_end_to_end():
    tf = tf3()
    lut = tf.lut(1024)
    assert lut.shape == (1024, 4) and lut.dtype == np.float32
    np.testing.assert_array_equal(lut[0], [0, 0, 1, 0])
    np.testing.assert_allclose(lut[-1], [1, 0, 0, 0.8], rtol=1e-7)
    # node j sits at t = j / (n - 1); the opacity ramp is linear in t
    np.testing.assert_allclose(lut[:, 3], 0.8 * np.linspace(0, 1, 1024), atol=1e-7)


def test_sample_is_linear_interpolation_of_the_lut_and_clamps():
    tf = tf3()  # range [0, 2]
    lut = tf.lut().astype(np.float64)
    s = np.array([-5.0, 0.0, 1.0, 2.0, 7.0, 0.0037])
    rgb, a = tf.sample(s)
    u = np.clip(s / 2.0, 0, 1) * 1023
    i = np.minimum(np.floor(u).astype(int), 1022)
    f = u - i
    want = lut[i] * (1 - f)[:, None] + lut[i + 1] * f[:, None]
    np.testing.assert_allclose(rgb, want[:, :3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a, want[:, 3], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rgb[0], rgb[1])  # clamped below
    np.testing.assert_array_equal(rgb[3], rgb[4])  # clamped above
    np.testing.assert_allclose(tf.extinction(s), a / tf.unit_distance)


def test_extinction_scales_with_unit_distance():
    a = tf3(unit_distance=1.0).extinction([1.5])
    b = tf3(unit_distance=0.25).extinction([1.5])
    np.testing.assert_allclose(b, 4 * a)


def test_sample_keeps_shape():
    rgb, a = tf3().sample(np.zeros((3, 5)))
    assert rgb.shape == (3, 5, 3) and a.shape == (3, 5)


def test_zero_width_range_maps_to_the_middle():
    tf = tf3().with_range(3.0, 3.0)
    rgb, _ = tf.sample([3.0, 100.0, -1.0])
    lut = tf.lut().astype(np.float64)  # t = 0.5 is u = 511.5, half-way between two nodes
    np.testing.assert_allclose(rgb, np.repeat([0.5 * (lut[511, :3] + lut[512, :3])], 3, 0),
                               atol=1e-12)


def test_unset_range_must_be_resolved():
    tf = TransferFunction.from_dict({"colors": RGB3, "opacity": [[0, 1]], "range": "auto"})
    assert tf.range is None
    with pytest.raises(TransferFunctionError, match="range"):
        tf.sample([0.5])
    assert tf.resolve((1.0, 4.0)).range == (1.0, 4.0)
    assert tf.with_range(0, 1).resolve((1.0, 4.0)).range == (0.0, 1.0)


# ------------------------------------------------------------- colour spaces
def _srgb_to(space, rgb):
    """Independent route through colour-science's own sRGB conversions."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        xyz = colour.sRGB_to_XYZ(rgb)
        return {"oklab": colour.XYZ_to_Oklab, "cielab": colour.XYZ_to_Lab,
                "cam16ucs": colour.XYZ_to_CAM16UCS}[space](xyz)


@pytest.mark.parametrize("space", ["oklab", "cielab", "cam16ucs"])
def test_interpolation_is_linear_in_the_colour_space(space):
    c0, c1 = np.array([0.1, 0.3, 0.9]), np.array([0.9, 0.7, 0.2])  # in gamut throughout
    tf = TransferFunction(((0.0, tuple(c0)), (1.0, tuple(c1))), ((0.0, 1.0),),
                          range=(0.0, 1.0), color_space=space)
    t = np.linspace(0, 1, 11)
    rgb, _ = tf.evaluate(t)
    got = _srgb_to(space, rgb)
    a, b = _srgb_to(space, c0), _srgb_to(space, c1)
    want = a[None] * (1 - t[:, None]) + b[None] * t[:, None]
    scale = np.abs(b - a).max()
    # slicer.colour.colorspace and colour-science's sRGB_to_XYZ use the same published matrix and
    # D65 white: they agree to rounding (the TF's colours are float64, not the float32 LUT)
    np.testing.assert_allclose(got, want, atol=1e-9 * scale)
    # and srgb interpolation is really different from it
    srgb, _ = TransferFunction(tf.colors, tf.opacity, range=(0, 1)).evaluate(t)
    assert np.abs(_srgb_to(space, srgb) - want).max() > 4e-2 * scale


def test_srgb_interpolates_encoded_values_as_vtk():
    rgb, _ = tf3().evaluate([0.25, 0.75])
    np.testing.assert_allclose(rgb, [[0, 0.5, 0.5], [0.5, 0.5, 0]], atol=1e-15)


def test_out_of_gamut_interpolation_is_clipped_to_srgb():
    tf = tf3("cielab")
    rgb, _ = tf.evaluate(np.linspace(0, 1, 101))
    assert rgb.min() >= 0 and rgb.max() <= 1


# ------------------------------------------------------------- presets
@pytest.mark.parametrize("name", ["viridis", "cividis", "coolwarm"])
def test_presets_match_published_maps(name):
    from matplotlib import colormaps  # holds the published tables
    t = np.arange(256) / 255  # matplotlib's 256 entries (x = k / 255 looks up entry k)
    rgb, _ = preset(name).evaluate(t)
    ref = colormaps[name](t)[:, :3]
    # 8-bit hex control points: at most half a step of rounding
    assert np.abs(rgb - ref).max() <= 0.5 / 255 + 1e-12


def test_coolwarm_endpoints_and_grey_middle():
    rgb, _ = preset("coolwarm").evaluate([0.0, 0.5, 1.0])
    np.testing.assert_allclose(rgb * 255, [[59, 76, 192], [221, 221, 221], [180, 4, 38]],
                               atol=1e-9)


def test_presets_are_valid_and_named():
    assert {"viridis", "coolwarm"} <= set(PRESETS)
    for name, tf in PRESETS.items():
        assert tf.name == name and tf.range is None
        assert tf.with_range(0, 1).lut().shape == (1024, 4)
    assert preset("  ViriDis ") is PRESETS["viridis"]
    with pytest.raises(TransferFunctionError, match="unknown transfer function preset"):
        preset("jet")


# ------------------------------------------------------------- I/O
def test_dict_round_trip():
    tf = TransferFunction.from_dict({
        "colors": [[0.0, "#0000ff"], [0.5, [0.1, 0.2, 0.3]], [1.0, "red"]],
        "opacity": [[0.0, 0.0], [0.4, 0.5], [1.0, 4.0]], "range": [2.0, 5.0],
        "color_space": "oklab", "unit_distance": 0.5})
    d = tf.to_dict()
    assert d["colors"][0] == [0.0, "#0000ff"] and d["colors"][1] == [0.5, [0.1, 0.2, 0.3]]
    assert TransferFunction.from_dict(d) == tf
    auto = TransferFunction.from_dict(dict(d, range="auto"))
    assert auto.range is None and auto.to_dict()["range"] == "auto"


def test_preset_key_supplies_the_rest():
    tf = TransferFunction.from_dict({"preset": "coolwarm", "opacity": [[0, 0], [1, 3]]})
    assert tf.colors == PRESETS["coolwarm"].colors and tf.opacity == ((0.0, 0.0), (1.0, 3.0))


def test_unknown_keys_warn():
    with pytest.warns(UserWarning, match="colour_space"):
        TransferFunction.from_dict({"colors": RGB3, "opacity": [[0, 1]], "colour_space": "x"})


# ------------------------------------------------------------- validation
@pytest.mark.parametrize("d, match", [
    ({"colors": [[0.5, "#fff"], [0.2, "#000"]], "opacity": [[0, 1]]}, "sorted"),
    ({"colors": [[0, "#fff"]], "opacity": [[0.8, 1], [0.1, 1]]}, "sorted"),
    ({"colors": [[1.5, "#fff"]], "opacity": [[0, 1]]}, "outside"),
    ({"colors": [[0, "#fff"]], "opacity": [[-0.1, 1]]}, "outside"),
    ({"colors": [[0, "#fff"]], "opacity": [[0, -1]]}, ">= 0"),
    ({"colors": [[0, "#fff"]], "opacity": [[0, float("nan")]]}, ">= 0"),
    ({"colors": [[0, "blurple"]], "opacity": [[0, 1]]}, "unknown colour"),
    ({"colors": [[0, "#12345"]], "opacity": [[0, 1]]}, "unknown colour"),
    ({"colors": [[0, [1, 2, 0]]], "opacity": [[0, 1]]}, r"\[0, 1\]"),
    ({"colors": [[0, [1, 0]]], "opacity": [[0, 1]]}, "three"),
    ({"colors": [[0, "#fff"]], "opacity": [[0, 1]], "color_space": "hsv"}, "colour space"),
    ({"colors": [], "opacity": [[0, 1]]}, "at least one"),
    ({"colors": [[0, "#fff"]]}, "opacity"),
    ({"colors": [[0, "#fff"]], "opacity": [[0, 1]], "range": [2, 1]}, "lo <= hi"),
    ({"colors": [[0, "#fff"]], "opacity": [[0, 1]], "range": "full"}, "auto"),
    ({"colors": [[0, "#fff"]], "opacity": [[0, 1]], "unit_distance": 0}, "positive"),
    ({"colors": [[0, "#fff", 3]], "opacity": [[0, 1]]}, "position, value"),
])
def test_invalid_transfer_functions_raise_clear_errors(d, match):
    with pytest.raises(TransferFunctionError, match=match) as info:
        TransferFunction.from_dict(d)
    assert isinstance(info.value, SlicerError) and isinstance(info.value, ValueError)


def test_step_from_equal_positions():
    tf = TransferFunction(((0, "#000000"), (0.5, "#000000"), (0.5, "#ffffff"), (1, "#ffffff")),
                          ((0, 1),), range=(0, 1))
    rgb, _ = tf.evaluate([0.4999, 0.5, 0.6])
    np.testing.assert_array_equal(rgb[:, 0], [0, 1, 1])


# ------------------------------------------------------------- slab opacity
def test_slab_alpha_models():
    np.testing.assert_allclose(slab_alpha(0.8, 0.5, 2.0), 1 - np.exp(-0.2))
    np.testing.assert_allclose(slab_alpha(0.8, 0.5, 2.0, "vtk-image"), 1 - 0.2 ** 0.25)
    with pytest.raises(TransferFunctionError):
        slab_alpha(0.8, 0.5, 2.0, "linear")


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=8),
       st.floats(0.0, 10.0), st.floats(1e-3, 10.0))
def test_exponential_slabs_compose(parts, a, unit):
    """Splitting a slab into any pieces leaves its opacity unchanged (Max's model)."""
    ds = np.array(parts) + 1e-3
    whole = slab_alpha(a, ds.sum(), unit)
    pieces = 1 - np.prod(1 - slab_alpha(a, ds, unit))
    assert abs(whole - pieces) < 1e-12


# ------------------------------------------------ presets and names through matplotlib
# sha256 of the concatenated "rrggbb" of each preset's control points: the published 8-bit
# tables the presets held as literals before they came from matplotlib.colormaps.
PUBLISHED_TABLES = {
    "viridis": (256, "72942e76104083026a0d8c47d0d67c9291e38a8b82b2735483d9689a85c42e97"),
    "cividis": (256, "d4c8b1cb933d5ed8c295486b3ca346bb67c905126d6a65ac9328f0c156848827"),
    "coolwarm": (33, "743341e71e90eefc2e0f49d7969af11d679caf8b159bbe0b6fd43ad40dc9c871"),
}


@pytest.mark.parametrize("name", sorted(PUBLISHED_TABLES))
def test_colormap_presets_are_the_published_tables(name):
    import hashlib
    n, digest = PUBLISHED_TABLES[name]
    tf = PRESETS[name]
    assert [p for p, _ in tf.colors] == [i / (n - 1) for i in range(n)]
    hexes = "".join("%02x%02x%02x" % tuple(round(x * 255) for x in c) for _, c in tf.colors)
    assert hashlib.sha256(hexes.encode()).hexdigest() == digest
    # the 8-bit values exactly (k / 255), as the hex tables gave them
    vals = tf.color_values * 255
    np.testing.assert_array_equal(vals, np.round(vals))
    assert PRESETS[name] is tf  # made once


def test_colormap_points_ends_and_errors():
    from slicer.colour.transfer import colormap_points
    assert colormap_points("viridis", 256)[0] == (0.0, "#440154")
    assert colormap_points("viridis", 256)[-1] == (1.0, "#fde725")
    assert [c for _, c in colormap_points("coolwarm", 33)[::16]] == ["#3b4cc0", "#dddddd",
                                                                      "#b40426"]
    with pytest.raises(TransferFunctionError, match="no colormap"):
        colormap_points("nope", 5)


def test_presets_mapping():
    assert list(PRESETS) == ["viridis", "cividis", "coolwarm", "rainbow", "grayscale"]
    assert len(PRESETS) == 5 and "rainbow" in PRESETS and "nope" not in PRESETS
    with pytest.raises(TransferFunctionError, match="choose from viridis, cividis"):
        preset("nope")


@pytest.mark.parametrize("spec, want", [
    ("steelblue", (70 / 255, 130 / 255, 180 / 255)), ("Steel Blue", (70 / 255, 130 / 255, 180 / 255)),
    ("  GOLD ", (1.0, 215 / 255, 0.0)), ("rebeccapurple", (102 / 255, 51 / 255, 153 / 255)),
    ("#0a0B0c", (10 / 255, 11 / 255, 12 / 255)), ("0a0b0c", (10 / 255, 11 / 255, 12 / 255)),
    ("#fa0", (1.0, 170 / 255, 0.0))])
def test_parse_color_names_and_hex(spec, want):
    assert parse_color(spec) == want


@pytest.mark.parametrize("spec", ["C0", "tab:blue", "xkcd:sky blue", "#ff000080", "0.5", "fa0",
                                  "notacolour", "#ggg"])
def test_parse_color_rejects_other_matplotlib_specs(spec):
    """Only hex and CSS/X11 names: no property-cycle ('C0', depends on rcParams), no alpha."""
    with pytest.raises(TransferFunctionError, match="unknown colour"):
        parse_color(spec)
