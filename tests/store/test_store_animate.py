"""Animating a store: the stack is sliced once, and each later step reads only the
chunks holding the stack's edge end points (``Store.values_at``), giving the same
frames as reading whole steps; ``slicer animate --steps`` for any series, with
``bytes_read`` in its JSON and one error line for steps out of range."""

import json

import numpy as np
import pytest

from _meshes import box_mesh
from _stores import vector_steps, write_mesh_store
from slicer.cli import main
from slicer.store import open_store

TIMES = [0.0, 0.5, 1.0, 1.5, 2.0]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    mesh = box_mesh((6, 6, 5))
    loc = tmp_path_factory.mktemp("s") / "s.zarr"
    write_mesh_store(loc, mesh, b=16, chunk=16, steps=vector_steps(mesh.points, len(TIMES)),
                     times=TIMES)
    return str(loc)


def _renderer(series, field, clip):
    from slicer.renderers.steps import StepRenderer
    from slicer.colour.transfer import preset
    from slicer.model.view import View
    view = View.default(series.mesh)
    return StepRenderer(series, view, preset("viridis"), 6, field=field, size=(40, 32),
                        renderer="software", clip=clip)


@pytest.mark.parametrize("field", ["v:x", "v:magnitude", "p"])
def test_steps_read_only_the_stacks_points_and_match_whole_steps(store, field):
    from slicer.io.timeseries import TimeSeries
    s = open_store(store)
    part = s.load_series(field)
    whole = TimeSeries.from_function(part.mesh, part.times,
                                     lambda k: open_store(store).step_fields(k, [field]))
    whole._ranges.update(part._ranges)
    from slicer.model.view import View
    z = View.default(part.mesh).depth(part.mesh.points)
    clip = (float(z.min()), float(z.min() + 0.3 * (z.max() - z.min())))   # the near planes
    a, b = _renderer(part, field, clip), _renderer(whole, field, clip)
    frames = []
    for k in range(len(TIMES)):
        ra, rb = a.render(k), b.render(k)
        np.testing.assert_array_equal(ra.image, rb.image)
        frames.append(ra)
    assert [f.meta["path"] for f in frames] == ["slice"] + ["reinterpolate"] * (len(TIMES) - 1)
    # what a re-interpolated step read: the chunks holding the stack's end points, once
    need = a._base[5][0]
    rows = s.store_rows()[need]
    arr = s._array("steps/" + s.field_spec(field)[0])
    per_row = int(np.prod(arr.chunks[2:])) * arr.dtype.itemsize
    cr = arr.chunks[1]
    ids = np.unique(rows // cr)
    want = int(np.minimum(cr, s.n_points - ids * cr).sum()) * per_row
    before = part.store.bytes_read
    a.render(2)
    assert part.store.bytes_read - before == want
    whole_step = s.n_points * per_row
    assert 0 < want < whole_step                         # the far chunks are not read


def test_animate_a_store_by_component_with_steps(store, capsys, tmp_path):
    code = main(["animate", store, "--field", "v:y", "--steps", "1:5:2", "--size", "40x32",
                 "--regions", "6", "--out", str(tmp_path / "f") + "/", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    assert d["frames"] == 2 and d["bytes_read"] > 0
    assert {"first", "per_step"} <= set(d["seconds"])
    assert sorted(p.name for p in (tmp_path / "f").glob("*.png")) == ["frame_00000.png",
                                                                      "frame_00001.png"]


@pytest.mark.parametrize("steps, msg", [("0:6", "steps out of range: the series has 5 steps"),
                                        ("5:", "steps out of range"),
                                        ("-1:3", "steps out of range"),
                                        ("3:1", "selects no step"),
                                        ("0:3:0", "STEP must be a positive integer"),
                                        ("a:b", "expected integers")])
def test_steps_out_of_range_are_one_line(store, capsys, tmp_path, steps, msg):
    code = main(["animate", store, f"--steps={steps}", "--size", "40x32", "--regions", "6",
                 "--out", str(tmp_path / "m.gif")])
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert code == 1 and len(err) == 1 and msg in err[0], err
    assert not (tmp_path / "m.gif").exists()


def test_steps_work_for_any_series(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("SLICER_CACHE", "off")     # the generated series, not its store
    code = main(["animate", "default-series", "--steps", "0:50:10", "--size", "40x32",
                 "--regions", "6", "--out", str(tmp_path / "m.gif"), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    assert d["frames"] == 5 and d["bytes_read"] == 5 * 8 * 20825
