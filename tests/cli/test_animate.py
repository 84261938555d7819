"""``slicer animate``, ``render --time/--time-index``, the ``[time]`` scene table
and ``slicer info`` of a series: JSON keys, movies, and one-line errors that
name the file and the step."""

import json

import numpy as np

from _series import MESH, field_at, pvd_series
from slicer.cli import main

SMALL = ("--size", "48x40", "--regions", "12")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def error_line(capsys, *argv):
    code, out, err = run(capsys, *argv)
    assert code == 1, (out, err)
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("slicer: error: "), err
    return lines[0]


def test_animate_json_and_mp4(capsys, tmp_path, monkeypatch):
    import imageio.v2 as iio
    monkeypatch.setenv("SLICER_CACHE", "off")     # the generated series (not its store)
    out = tmp_path / "movie.mp4"
    code, stdout, _ = run(capsys, "animate", "default-series", "--time-index", "0:5", *SMALL,
                          "--out", out, "--json")
    assert code == 0
    d = json.loads(stdout)
    assert set(d) == {"frames", "seconds", "out", "deforming", "bytes_read"}
    assert d["bytes_read"] == 5 * 8 * 20825  # five steps of the field, float64
    assert set(d["seconds"]) == {"first", "per_step", "reslice"}
    assert d["frames"] == 5 and d["out"] == str(out) and d["deforming"] is False
    assert all(v > 0 for v in d["seconds"].values())
    reader = iio.get_reader(str(out), format="FFMPEG")
    try:
        assert reader.count_frames() == 5 and reader.get_meta_data()["size"] == (48, 40)
    finally:
        reader.close()
    assert not list(tmp_path.glob("*.tmp*"))  # written under a temporary name, renamed


def test_png_frames_are_the_steps_rendered_alone(capsys, tmp_path):
    from slicer.images import load_png
    code, out, _ = run(capsys, "animate", "default-series", "--time", "0.2:0.6:2", *SMALL,
                       "--out", f"{tmp_path}/frames/")
    assert code == 0 and "3 frames (2 reinterpolate, 1 slice)" in out
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert [f.name for f in frames] == ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    for i, k in enumerate((2, 4, 6)):  # times 0.2, 0.4, 0.6
        png = tmp_path / f"step{k}.png"
        code, _, _ = run(capsys, "render", "default-series", "--time-index", k, *SMALL,
                         "--out", png, "--repeat", "1")
        assert code == 0
        # the re-interpolated frame is the freshly sliced step (8-bit rounding aside)
        assert np.abs(load_png(frames[i]) - load_png(png)).max() <= 1 / 255


def test_gif_and_orbit(capsys, tmp_path):
    from PIL import Image
    gif = tmp_path / "o.gif"
    code, out, _ = run(capsys, "animate", "default", "--orbit", "90", "--frames", "4", *SMALL,
                       "--out", gif, "--fps", "5")
    assert code == 0 and "4 frames (4 slice)" in out
    with Image.open(gif) as im:
        assert im.n_frames == 4 and im.size == (48, 40) and im.info["duration"] == 200
        im.seek(0)
        a = np.asarray(im.convert("RGB"), float)
        im.seek(2)
        b = np.asarray(im.convert("RGB"), float)
    assert np.abs(a - b).max() > 10  # the camera turned


def test_a_deforming_series_is_detected(capsys, tmp_path):
    path = pvd_series(tmp_path, move=(2,))
    code, stdout, _ = run(capsys, "animate", path, "--field", "p", *SMALL, "--out",
                          tmp_path / "m.gif", "--json")
    assert code == 0
    d = json.loads(stdout)
    assert d["deforming"] is True and d["frames"] == 4
    code, out, _ = run(capsys, "animate", path, "--field", "p", *SMALL, "--out",
                       tmp_path / "m.gif")
    assert "the points move" in out and "(3 reinterpolate, 1 slice)" not in out


def test_animate_errors_are_one_line(capsys, tmp_path):
    path = pvd_series(tmp_path)
    gif = tmp_path / "x.gif"
    line = error_line(capsys, "animate", path, "--time-index", "9", "--out", gif)
    assert "run.pvd: step 9 is out of range: the series has 4 steps (0 to 3)" in line
    assert "selects no step" in error_line(capsys, "animate", path, "--time", "5:9", "--out",
                                           gif)
    assert "--time '2:1'" in error_line(capsys, "animate", path, "--time", "2:1", "--out", gif)
    assert "--time-index '0:4:0'" in error_line(capsys, "animate", path, "--time-index",
                                                "0:4:0", "--out", gif)
    assert "--time-index 'a:b'" in error_line(capsys, "animate", path, "--time-index", "a:b",
                                              "--out", gif)
    assert "--fps must be a positive" in error_line(capsys, "animate", path, "--fps", "0",
                                                    "--out", gif)
    assert "--frames is for orbiting" in error_line(capsys, "animate", path, "--frames", "3",
                                                    "--out", gif)
    assert ".mp4 or .gif" in error_line(capsys, "animate", path, "--out", tmp_path / "x.avi")
    assert not gif.exists()


def test_a_bad_step_is_one_line_naming_the_file_and_step(capsys, tmp_path):
    (tmp_path / "a").mkdir()
    other = pvd_series(tmp_path / "a", other_mesh=(2,))
    line = error_line(capsys, "animate", other, "--field", "p", "--out", tmp_path / "x.gif")
    assert "run.pvd: step 2 (time 1.25" in line and "step_2.vtu" in line and "points" in line
    (tmp_path / "b").mkdir()
    missing = pvd_series(tmp_path / "b", drop_field=(1,))
    line = error_line(capsys, "render", missing, "--field", "p", "--time-index", "1",
                      "--out", tmp_path / "x.png")
    assert "run.pvd: step 1 (time 0.5" in line and "step_1.vtu" in line and "'p'" in line


def test_render_time_options_and_the_time_table(capsys, tmp_path):
    from slicer.images import load_png
    path = pvd_series(tmp_path)
    a, b, c = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "c.png"
    scene = tmp_path / "saved.toml"
    code, _, _ = run(capsys, "render", path, "--field", "p", "--time-index", "2", *SMALL,
                     "--out", a, "--save-scene", scene, "--repeat", "1")
    assert code == 0
    text = scene.read_text()
    assert "[time]" in text and "index = 2" in text
    code, _, _ = run(capsys, "render", path, "--field", "p", "--time", "1.3", *SMALL,
                     "--out", b, "--repeat", "1")
    assert code == 0 and np.array_equal(load_png(a), load_png(b))  # 1.3 -> step 2 (t=1.25)
    code, _, _ = run(capsys, "render", scene, "--out", c, "--repeat", "1")
    assert code == 0 and np.array_equal(load_png(a), load_png(c))
    code, _, _ = run(capsys, "render", path, "--field", "p", "--time-index", "3", *SMALL,
                     "--out", c, "--repeat", "1")
    assert not np.array_equal(load_png(a), load_png(c))  # another step, another image
    assert "run.pvd: step 7 is out of range" in error_line(
        capsys, "render", path, "--time-index", "7")
    assert "time 9 is outside the series' times [0, 2]" in error_line(
        capsys, "render", path, "--time", "9")
    assert "--time must be finite" in error_line(capsys, "render", path, "--time", "nan")
    assert "--time-index must be at least 0" in error_line(capsys, "render", path,
                                                           "--time-index", "-1")
    assert "not a time series" in error_line(capsys, "render", "default", "--time-index", "0")
    bad = tmp_path / "bad.toml"
    bad.write_text(f'[mesh]\nsource = "{path}"\n[time]\nindex = 1\nvalue = 0.5\n')
    assert "[time] takes one of index or value" in error_line(capsys, "render", bad)
    bad.write_text(f'[mesh]\nsource = "{path}"\n[time]\nindex = "two"\n')
    assert "[time] index must be an integer at least 0, got 'two'" in error_line(capsys, "render",
                                                                              bad)


def test_transfer_range_all_and_step(capsys, tmp_path):
    path = pvd_series(tmp_path)
    scene = tmp_path / "s.toml"
    scene.write_text(f'[mesh]\nsource = "{path}"\nfield = "p"\n[time]\nindex = 1\n'
                     '[transfer]\nrange = "step"\n')
    saved = tmp_path / "saved.toml"
    code, _, _ = run(capsys, "render", scene, *SMALL, "--save-scene", saved, "--repeat", "1",
                     "--out", tmp_path / "s.png")
    assert code == 0 and 'range = "step"' in saved.read_text()
    from slicer.pipeline.front import resolve_parts as resolve
    from slicer.pipeline.scene import Scene
    *_, tf, _ = resolve(Scene.load(scene))
    v = field_at(MESH.points, 1)
    assert tf.range == (v.min(), v.max())  # the step's own range
    from dataclasses import replace
    *_, tf_all, _ = resolve(replace(Scene.load(scene), transfer_range=None))
    lo = min(field_at(MESH.points, k).min() for k in range(4))
    hi = max(field_at(MESH.points, k).max() for k in range(4))
    assert tf_all.range == (lo, hi)  # default: over every step


def test_info_lists_the_steps(capsys, tmp_path):
    path = pvd_series(tmp_path)
    code, out, _ = run(capsys, "info", path, "--json")
    d = json.loads(out)
    assert d["n_steps"] == 4 and d["times"] == [0.0, 0.5, 1.25, 2.0]
    assert d["n_points"] == MESH.n_points
    code, out, _ = run(capsys, "info", path)
    assert "4 time steps" in out and "2: 1.25" in out
    code, out, _ = run(capsys, "info", "default", "--json")
    assert "n_steps" not in json.loads(out)  # a mesh's JSON is unchanged
