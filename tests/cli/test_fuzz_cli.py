"""The CLI fuzzer (``experiments/fuzz_cli.py``): a short campaign over every
subcommand, the kept cases replayed, and the checker shown to catch defects.

``SLICER_FUZZ_EXAMPLES=N`` sets the campaign's size (default 60 command lines;
``python -m experiments.fuzz_cli --seconds 600`` runs a long one)."""

import os
import pkgutil
import time

import pytest

import slicer.cli
from experiments import fuzz_cli
from slicer.errors import SlicerError

EXAMPLES = int(os.environ.get("SLICER_FUZZ_EXAMPLES", "60"))


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    with fuzz_cli.offline():
        yield fuzz_cli.Workspace(tmp_path_factory.mktemp("fuzz-cli"))


def test_every_subcommand_is_enumerated_from_the_parser():
    names = {p[0] for p, _ in fuzz_cli.subcommands()}
    modules = {m.name for m in pkgutil.iter_modules(slicer.cli.__path__)
               if not m.name.startswith("_")}
    assert names == modules  # each module registers one command
    assert ("datasets", "fetch") in {p for p, _ in fuzz_cli.subcommands()}
    _, opts = fuzz_cli.options(dict(fuzz_cli.subcommands())[("render",)])
    flags = {s for a in opts for s in a.option_strings}
    assert {"--azimuth", "--size", "--clip", "--strict", "-q", "--json"} <= flags
    assert "--debug" not in flags  # the developers' traceback switch is not fuzzed


@pytest.mark.parametrize("defect, expected", [
    ("raise", "exception"), ("two-errors", "2 error lines"), ("partial", "output written on error"),
    ("temporary", "temporary file left"), ("bad-json", "stdout is not JSON"), ("hang", "hang"),
    ("truncated-png", "incomplete output"),
])
def test_the_checker_catches_each_kind_of_defect(workspace, monkeypatch, defect, expected):
    import sys

    def run(args):
        out = workspace.root / "out"
        if defect == "raise":
            [][1]
        if defect == "two-errors":
            print("slicer: error: one", file=sys.stderr)
            raise SlicerError("two")
        if defect == "partial":
            (out / "half.png").write_bytes(b"\x89PNG")
            raise SlicerError("failed after writing")
        if defect == "temporary":
            (out / "a.png.tmp123.png").write_bytes(b"")
            return None
        if defect == "bad-json":
            print("not json")
            return None
        if defect == "hang":
            time.sleep(30)
        if defect == "truncated-png":
            (out / "t.png").write_bytes((workspace.root / "in" / "a.png").read_bytes()[:40])
            return None
    monkeypatch.setattr(slicer.cli.info, "run", run)
    workspace.write_scene("")
    problems, _, _ = fuzz_cli.check(workspace, ["info", "x.off", "--json"], timeout=1.0)
    assert any(p.startswith(expected) for p in problems), problems


def test_a_command_that_serves_is_only_parsed(workspace, monkeypatch):
    def serve_forever(args):
        time.sleep(30)
    monkeypatch.setattr(slicer.cli.info, "run", serve_forever)
    real = slicer.cli.info.register

    def register(sub):
        real(sub)
        sub.choices["info"].set_defaults(fuzz="parse")
    monkeypatch.setattr(slicer.cli.info, "register", register)
    problems, code, _ = fuzz_cli.check(workspace, ["info", "x.off"], timeout=2.0)
    assert problems == [] and code == 0


def test_kept_cases_replay_clean():
    now = fuzz_cli.replay(fuzz_cli.KEEP)
    assert {k: v for k, v in now.items() if v} == {}


def test_a_short_campaign_over_every_subcommand_is_clean():
    """A reproducible campaign (fixed seed; ``SLICER_FUZZ_SEED`` draws others), stopped
    after 120 s on a slow machine."""
    seed = int(os.environ.get("SLICER_FUZZ_SEED", "21"))
    summary = fuzz_cli.fuzz(seconds=120, examples=EXAMPLES, keep=None, json_out=None,
                            timeout=60.0, seed=seed)
    assert summary["runs"] >= min(EXAMPLES, 10)
    assert summary["defects"] == [], fuzz_cli.markdown(summary)
    assert set(summary["exit_codes"]) <= {"0", "1", "2"}
    assert {"0", "1", "2"} <= set(summary["exit_codes"]) or EXAMPLES < 20  # all three seen
