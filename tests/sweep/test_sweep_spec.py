"""Sweep specifications: parsing, ranges, the Cartesian product over dotted scene
keys, and the refusal of bad specifications before anything runs."""

import math
from decimal import Decimal

import pytest
from hypothesis import given, settings, strategies as st

from slicer.errors import SweepError
from slicer.pipeline.scene import Scene
from slicer.sweep.spec import (build_sweep, parse_values, parse_vary, reference_scene,
                               scene_hash)


# ------------------------------------------------------------------ parsing
def test_values_are_toml_literals_or_strings():
    key, values = parse_vary("slicing.regions=32, nyquist,64")
    assert key == "slicing.regions"
    assert values == (32, "nyquist", 64)
    assert type(values[0]) is int
    assert parse_values("k", '[0, 0, -1],[1.5, 0, 0],"a,b", true') == (
        [0, 0, -1], [1.5, 0, 0], "a,b", True)
    assert parse_values("k", "64x64") == ("64x64",)


def test_ranges_are_inclusive_and_exact():
    assert parse_vary("view.azimuth=0:90:30")[1] == (0, 30, 60, 90)
    assert all(type(v) is int for v in parse_vary("view.azimuth=0:90:30")[1])
    assert parse_vary("slicing.regions=4:6")[1] == (4, 5, 6)
    v = parse_vary("transfer.unit_distance=0:1:0.1")[1]
    assert v == tuple(i / 10 for i in range(11))           # 0.3, not 0.30000000000000004
    assert parse_vary("view.elevation=30:-30:-30")[1] == (30, 0, -30)
    assert parse_vary("view.azimuth=0:10:4")[1] == (0, 4, 8)  # b not on the grid: left out
    assert parse_vary("view.azimuth=5:5:1")[1] == (5,)
    assert all(type(x) is float for x in parse_vary("view.azimuth=0.0:2:1")[1])


@settings(max_examples=60, deadline=None)
@given(st.integers(-50, 50), st.integers(0, 60), st.integers(1, 9), st.integers(0, 2))
def test_range_matches_its_definition(a, span, step_digits, decimals):
    """Every value lies in [a, b], consecutive values differ by the step, and the
    next value would pass b."""
    step = Decimal(step_digits) / Decimal(10) ** decimals
    b = Decimal(a) + Decimal(span) / Decimal(10) ** decimals
    values = parse_vary(f"view.azimuth={a}:{b}:{step}")[1]
    dec = [Decimal(str(v)) for v in values]
    assert dec[0] == a and dec[-1] <= b < dec[-1] + step
    assert all(y - x == step for x, y in zip(dec, dec[1:]))
    assert len(values) == math.floor((b - a) / step) + 1


@pytest.mark.parametrize("text, match", [
    ("view.azimuth", "KEY=V1"),
    ("=1,2", "KEY=V1"),
    ("azimuth=1,2", "dotted scene key"),
    ("view..azimuth=1", "dotted scene key"),
    ("view.azimuth=", "no values"),
    ("view.azimuth=1,,2", "empty value"),
    ("view.direction=[0,0,-1", "unbalanced"),
    ("view.azimuth=10:0:5", "empty range"),
    ("view.azimuth=0:10:0", "must not be 0"),
    ("view.azimuth=0:100000000:1", "more than a sweep may have"),
])
def test_bad_vary_texts(text, match):
    with pytest.raises(SweepError, match=match):
        parse_vary(text)


# ------------------------------------------------------------------ building
def test_product_order_and_full_scenes():
    spec = build_sweep("default", ["view.azimuth=0,90", "slicing.regions=8,nyquist,16"])
    assert len(spec.combinations) == 6
    assert [tuple(c.values.values()) for c in spec.combinations] == [
        (0, 8), (0, "nyquist"), (0, 16), (90, 8), (90, "nyquist"), (90, 16)]
    c = spec.combinations[1]
    assert c.scene["view"]["azimuth"] == 0.0 and c.scene["slicing"]["regions"] == "nyquist"
    # the dataset's registered scene fills what is not varied
    registered = Scene.from_dict({"mesh": {"source": "default"}}).with_defaults(
        __import__("slicer").datasets.load_scene("default")).to_dict()
    assert c.scene["transfer"] == registered["transfer"]
    assert c.scene["view"]["elevation"] == registered["view"]["elevation"]
    assert len({c.key for c in spec.combinations}) == 6
    assert c.key == scene_hash(c.scene, "gl")


def test_each_source_gets_its_own_dataset_defaults():
    import slicer
    spec = build_sweep("default", ["mesh.source=default,spx"])
    for c in spec.combinations:
        registered = slicer.datasets.load_scene(c.values["mesh.source"]).to_dict()
        assert c.scene["view"] == registered["view"]
        assert c.scene["transfer"] == registered["transfer"]


def test_exclusive_slicing_keys_replace_the_datasets():
    """spx registers slicing.regions = 128: varying the spacing drops it (as
    Scene.override does), instead of refusing two of regions/spacing."""
    spec = build_sweep("spx", ["slicing.spacing=0.01,0.02"])
    for c in spec.combinations:
        assert "regions" not in c.scene["slicing"]
        assert c.scene["slicing"]["spacing"] == c.values["slicing.spacing"]


def test_scene_file_entries_win_over_the_dataset(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[mesh]\nsource = "default"\n[view]\nelevation = 10.0\n')
    spec = build_sweep(str(p), ["view.azimuth=0,5"])
    assert {c.scene["view"]["elevation"] for c in spec.combinations} == {10.0}


def test_lod_level_is_a_scene_key():
    spec = build_sweep("default", ["lod.level=0.5,low"])
    assert [c.scene["lod"]["level"] for c in spec.combinations] == [0.5, "low"]
    s = Scene.from_dict(spec.combinations[0].scene)
    assert s.lod == 0.5 and Scene.from_dict(s.to_dict()) == s
    with pytest.raises(SweepError, match="lod.level"):
        build_sweep("default", ["lod.level=1.5"])


@pytest.mark.parametrize("vary, match", [
    (["view.azimut=0,1"], r"unknown key 'azimut' in \[view\] has no effect; did you mean "
                          r"'azimuth'\?"),
    (["veiw.azimuth=0"], r"unknown table \[veiw\] has no effect; did you mean \[view\]\?"),
    (["view.azimuth=abc"], "view.azimuth=abc"),
    (["slicing.regions=1.5"], r"an integer in \[1, 10000000\] or 'nyquist'"),
    (["image.size=big"], "512x512"),
    (["view.direction=[1,2]"], "3 finite numbers"),
    (["mesh.cell_to_point=true"], "not a key the scene keeps"),
    (["view.azimuth=0,1", "view.azimuth=2"], "given twice"),
    (["view.azimuth=1,1.0"], "give the same scene"),
    (["slicing.clip=[1,0]"], "near <= far"),
    ([], "nothing to vary"),
    (["view.azimuth=0:999:1", "view.elevation=0:999:1"], "combinations, more than"),
])
def test_bad_specifications_are_refused(vary, match):
    with pytest.raises(SweepError, match=match):
        build_sweep("default", vary)


def test_missing_scene_file_is_refused(tmp_path):
    with pytest.raises(SweepError, match="no such scene file"):
        build_sweep(str(tmp_path / "none.toml"), ["view.azimuth=0"])


def test_hash_names_the_full_scene():
    a = build_sweep("default", ["view.azimuth=0,1"]).combinations
    b = build_sweep("default", ["view.azimuth=1,0"]).combinations
    assert a[0].key == b[1].key and a[1].key == b[0].key    # the scene, not the position
    assert scene_hash(a[0].scene, "gl") != scene_hash(a[0].scene, "software")
    assert build_sweep("default", ["view.azimuth=0"], renderer="software").combinations[0].key \
        == scene_hash(a[0].scene, "software")


def test_reference_scene_drops_slicing_but_not_clip():
    s = build_sweep("default", ["slicing.regions=8", "lod.level=0.5"]).combinations[0].scene
    r = reference_scene(s)
    assert "slicing" not in r and "lod" not in r and r["view"] == s["view"]
    s2 = build_sweep("default", ["slicing.clip=[0.1,0.5]"]).combinations[0].scene
    assert reference_scene(s2)["slicing"] == {"clip": [0.1, 0.5]}
    # different plane counts share one reference
    spec = build_sweep("default", ["slicing.regions=8,16"])
    assert len({scene_hash(reference_scene(c.scene), "reference")
                for c in spec.combinations}) == 1
