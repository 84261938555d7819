"""``experiments.viewer_frames``: the viewer's view jobs timed without a browser."""

import pytest

from experiments import viewer_frames

pytestmark = pytest.mark.usefixtures("gl_context")


def test_rows_per_cap_draw_at_most_the_cap(tmp_path):
    rows = viewer_frames.measure("default", (48, 40), [1, 4], frames=2, warmup=1)
    assert [r["cap"] for r in rows] == [1, 4]
    for r in rows:
        assert 1 <= r["planes"] <= r["cap"] and r["size"] == "48x40"
        assert r["wall_ms"] >= r["slice_ms"] + r["draw_ms"] - 1e-6 > 0
    assert viewer_frames.main(["--datasets", "default", "--size", "32x32", "--caps", "2",
                               "--frames", "1", "--out", str(tmp_path)]) == 0
    import json
    saved = json.loads((tmp_path / "viewer_frames.json").read_text())
    assert [(r["dataset"], r["cap"], r["size"]) for r in saved["rows"]] == [("default", 2, "32x32")]
