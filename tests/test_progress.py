"""Progress bars (slicer.progress): tqdm on stderr for long steps, silenced by
--quiet; JSON on stdout stays clean."""

import json

import pytest

from slicer import progress


@pytest.fixture
def shown(monkeypatch):
    """Bars shown at once, even on a non-terminal stderr."""
    monkeypatch.setattr(progress, "PROGRESS_DELAY_S", 0.0)
    monkeypatch.setattr(progress, "_FORCE", True)
    monkeypatch.setattr(progress, "_QUIET", [False])


def test_a_bar_is_shown_and_quiet_silences_it(shown, capsys):
    with progress.bar(10, "working", "step") as b:
        b.update(10)
    assert "working" in capsys.readouterr().err
    progress.set_quiet()
    with progress.bar(10, "working", "step") as b:
        b.update(10)
    assert capsys.readouterr().err == ""


def test_cli_quiet_and_json(shown, capsys, tmp_path):
    from slicer.cli import main
    args = ["info", "huge", "--stride", "40", "--json"]
    assert main(args) == 0
    out = capsys.readouterr()
    json.loads(out.out)                      # stdout: one JSON object only
    assert "edge table" in out.err           # the bars went to stderr
    assert main(args + ["--quiet"]) == 0
    out = capsys.readouterr()
    json.loads(out.out)
    assert out.err == ""
