"""``slicer render --legend`` and scene ``[image] legend = true``: the PNG gains a legend
panel on the right, the rendered part is the image without it, bit for bit."""

import json

import numpy as np

from slicer.cli import main
from slicer.images import load_png
from slicer.renderers.legend import legend_panel
from slicer.pipeline.frame import render_frame, resolve
from slicer.pipeline.scene import Scene

ARGS = ("render", "default", "--regions", "8", "--size", "72x96", "--renderer", "software",
        "--json")


def _render(capsys, *extra):
    code = main([*ARGS, *extra])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_legend_appends_the_panel_and_leaves_the_image(capsys, tmp_path):
    plain, with_legend = tmp_path / "plain.png", tmp_path / "legend.png"
    scene = tmp_path / "scene.toml"
    _render(capsys, "--out", str(plain))
    _render(capsys, "--legend", "--out", str(with_legend), "--save-scene", str(scene))
    a, b = load_png(plain), load_png(with_legend)
    h, w = a.shape[:2]
    assert (w, h) == (72, 96)
    frame = resolve(str(scene))
    panel_w = legend_panel(frame.tf, h).shape[1]
    assert b.shape[:2] == (h, w + panel_w)
    np.testing.assert_array_equal(b[:, :w], a)      # the image part unchanged
    assert np.ptp(b[:, w:]) > 0                      # the panel draws something
    # the scene written keeps the legend, and rendering it gives the same PNG
    assert Scene.load(scene).legend is True
    again = tmp_path / "again.png"
    code = main(["render", str(scene), "--renderer", "software", "--out", str(again), "--json"])
    capsys.readouterr()
    assert code == 0
    np.testing.assert_array_equal(load_png(again), b)


def test_scene_legend_key_round_trips(tmp_path):
    s = Scene.from_dict({"mesh": {"source": "default"}, "image": {"legend": True}})
    assert s.legend is True and s.to_dict()["image"]["legend"] is True
    assert Scene.from_dict(s.to_dict()) == s
    assert "legend" not in Scene(source="default").to_dict().get("image", {})
    off = Scene.from_dict({"mesh": {"source": "default"}, "image": {"legend": False}})
    assert off.legend is False and Scene.from_dict(off.to_dict()) == off


def test_a_frame_without_a_legend_saves_the_image_alone(tmp_path):
    frame = resolve("default", regions=8, size=(40, 30), renderer="software")
    assert frame.image.legend is False and frame.key()["legend"] is False
    res = render_frame(frame)
    res.save(tmp_path / "a.png")
    assert load_png(tmp_path / "a.png").shape[:2] == (30, 40)
    framed = resolve("default", regions=8, size=(40, 30), renderer="software", legend=True)
    assert framed.key()["legend"] is True
    res2 = render_frame(framed)
    np.testing.assert_array_equal(res2.rgba, res.rgba)
    res2.save(tmp_path / "b.png")
    b = load_png(tmp_path / "b.png")
    assert b.shape[0] == 30 and b.shape[1] > 40
    np.testing.assert_array_equal(b[:, :40], load_png(tmp_path / "a.png"))
