"""Fuzz the command line: hypothesis draws command lines for every subcommand
and runs each in-process (:func:`slicer.cli.main`).

``python -m experiments.fuzz_cli --seconds 600`` (``tests/cli/test_fuzz_cli.py``
runs a short, fixed-size campaign in CI and replays the kept cases). The
subcommands and their options are read from the parser
(:func:`slicer.cli.build_parser`), so a new subcommand is fuzzed as soon as it
is registered. Values come from pools chosen by an option's type (numbers:
valid, zero, negative, NaN, inf, 1e309, huge, ``1_0``, Arabic-Indic digits,
text), choices (each, and a wrong one) and name (sizes, colours, LoD levels,
fields, output paths, data directories); meshes are small files, dataset
names, scene files with random tables, keys and TOML types, and odd paths (a
directory, ``/dev/null``, a FIFO, missing, empty and garbage files). Arguments
are left out, doubled or added at random.

Every run must end with exit status 0, 1 or 2; on 1 or 2 stderr holds exactly
one ``slicer: error:`` line (besides one-line warnings and progress bars) and
the output folder is as it was; on 0 every file written is complete (PNG,
``.npz``, ``.npy`` and TOML files are read back) and ``--json`` prints one JSON
object; never a traceback, never a temporary file left. A run over
``--timeout`` seconds is a hang.

A command that serves until interrupted (a viewer) opts out of being run:
``p.set_defaults(fuzz="parse")`` makes the fuzzer check only how its options
parse. Downloads (``slicer datasets fetch``) are replaced by an offline error.

The first case of each distinct defect is kept in
``tests/data/fuzz_cli/cases.json`` (argv with ``{ws}`` for the workspace, the
scene file's text); the test replays every kept case.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import time
import tomllib
import traceback
from pathlib import Path
from unittest import mock

import numpy as np

from experiments.fuzz_cli_draws import argv_strategy, options, subcommands  # noqa: F401

ROOT = Path(__file__).resolve().parents[1]
KEEP = ROOT / "tests" / "data" / "fuzz_cli" / "cases.json"
JSON_OUT = ROOT / "experiments" / "results" / "fuzz_cli.json"

#: Commands whose exit 1 may leave complete outputs: a sweep writes the combinations that
#: succeeded (and its table) and fails for the others. Their files must be complete.
WRITES_ON_FAILURE = {"sweep"}


class FuzzTimeout(BaseException):
    """Raised in the run by the watchdog (a BaseException: the CLI must not catch it)."""


# ------------------------------------------------------------ workspace
class Workspace:
    """A folder of inputs (meshes, images, odd paths) and an output folder reset per run."""

    def __init__(self, root: Path):
        from PIL import Image

        from slicer.io.off import write_off
        from slicer.io.structured import structured_tets
        self.root = Path(root)
        (self.root / "in").mkdir(parents=True, exist_ok=True)
        a = np.linspace(0.0, 1.0, 3)
        x, y, z = np.meshgrid(a, a, a, indexing="ij")
        pts = np.stack([x.ravel("F"), y.ravel("F"), z.ravel("F")], axis=1)
        tets = structured_tets((3, 3, 3))
        write_off(self.path("in/tiny.off"), pts, tets, pts[:, 0] + pts[:, 1])
        from slicer.io import to_pyvista
        from slicer.model.mesh import TetMesh
        to_pyvista(TetMesh.from_arrays(pts, tets, {"s": pts[:, 2]})).save(
            self.path("in/tiny.vtu"))
        img = (np.arange(8 * 8 * 3) % 251).astype(np.uint8).reshape(8, 8, 3)
        Image.fromarray(img).save(self.path("in/a.png"))
        Image.fromarray(img[::-1].copy()).save(self.path("in/b.png"))
        Image.fromarray(img[:4].copy()).save(self.path("in/small.png"))
        Path(self.path("in/empty.off")).write_bytes(b"")
        Path(self.path("in/garbage.vtu")).write_bytes(b"<VTKFile>\x00\xff garbage")
        Path(self.path("in/notes.txt")).write_text("not a mesh\n")
        Path(self.path("in/bad.toml")).write_text("[view\nazimuth = ")
        Path(self.path("in/noext")).write_bytes(b"2 1\n0 0 0 0\n")
        (self.root / "in" / "folder.off").mkdir(exist_ok=True)
        fifo = self.root / "in" / "pipe.vtk"
        if not fifo.exists():
            os.mkfifo(fifo)
        self.scene_text = None

    def path(self, rel) -> str:
        return str(self.root / rel)

    def reset_out(self):
        out = self.root / "out"
        shutil.rmtree(out, ignore_errors=True)
        out.mkdir()
        (out / "existing.png").write_bytes((self.root / "in" / "a.png").read_bytes())
        (out / "afile").write_text("a file, not a folder\n")
        (out / "adir").mkdir()

    def write_scene(self, text):
        Path(self.path("in/scene.toml")).write_text(text)
        self.scene_text = text

    def expand(self, argv):
        return [a.replace("{ws}", str(self.root)) for a in argv]


# -------------------------------------------------------------- one run
_TMP = re.compile(r"\.tmp\d+")
_PROGRESS = re.compile(r"\r|\d+%\||it/s|level/s")


def snapshot(root: Path) -> dict:
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            try:
                p.lstat()
            except OSError:
                continue
            if p.is_file():
                out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest()
            else:
                out[str(p)] = "dir" if p.is_dir() else "other"
    return out


def complete(path: Path) -> str | None:
    """Why a written file is not a complete file of its kind (told by its first bytes:
    ``--save-scene x.png`` writes TOML), or None."""
    head = path.read_bytes()[:8]
    try:
        if head.startswith(b"\x89PNG"):
            from PIL import Image
            with Image.open(path) as im:
                im.load()
        elif head.startswith(b"PK"):
            with np.load(path) as z:
                [z[k] for k in z.files]
        elif head.startswith(b"\x93NUMPY"):
            np.load(path)
        elif path.suffix.lower() == ".json":
            json.loads(path.read_text())
        elif path.suffix.lower() == ".csv":
            import csv
            rows = list(csv.reader(io.StringIO(path.read_text())))
            if not rows or any(len(r) != len(rows[0]) for r in rows):
                return "rows of different lengths"
        else:  # the only other text output is a scene (whatever its name)
            tomllib.loads(path.read_text())
    except Exception as exc:  # noqa: BLE001 - any failure is the finding
        return f"{type(exc).__name__}: {exc}"
    return None


def run_argv(argv, timeout=60.0):
    """Run ``main(argv)`` in-process: ``(code, stdout, stderr, exception traceback or None)``."""
    from slicer.cli import main
    out, err = io.StringIO(), io.StringIO()
    import slicer.cli
    real_build = slicer.cli.build_parser

    def build_parser():  # a command that serves until interrupted opts out of being run
        parser = real_build()
        for _, sub in subcommands(parser):
            if sub.get_default("fuzz") == "parse":
                sub.set_defaults(func=lambda args: None)
        return parser
    patches = [mock.patch.object(slicer.cli, "build_parser", build_parser)]

    def alarm(signum, frame):
        raise FuzzTimeout(f"over {timeout:g} s")
    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    exc = None
    code = None
    try:
        with contextlib.ExitStack() as stack:
            for p in patches:
                stack.enter_context(p)
            stack.enter_context(contextlib.redirect_stdout(out))
            stack.enter_context(contextlib.redirect_stderr(err))
            code = main(argv)
    except SystemExit as e:  # main() returns its code; a SystemExit is argparse's exit
        code = e.code if isinstance(e.code, int) else 0 if e.code is None else 2
    except FuzzTimeout as e:
        exc = f"hang: {e}"
    except BaseException:  # noqa: BLE001 - a traceback is the finding
        exc = traceback.format_exc(limit=12)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return code, out.getvalue(), err.getvalue(), exc


def check(ws: Workspace, argv, timeout=60.0):
    """Run one case; returns ``(problems, code, stderr)`` (no problems: the run is clean)."""
    import pyvista  # noqa: F401 - imported before the timing starts
    ws.reset_out()
    outdir = ws.root / "out"
    before = snapshot(outdir)
    cwd = os.getcwd()
    os.chdir(ws.root / "out" / "adir")  # relative defaults (demo_out) land in the workspace
    try:
        code, out, err, exc = run_argv(ws.expand(argv), timeout)
    finally:
        os.chdir(cwd)
    after = snapshot(outdir)
    problems = []
    if exc is not None:
        problems.append("hang" if exc.startswith("hang") else "exception")
        err = err + "\n" + exc
    elif code not in (0, 1, 2):
        problems.append(f"exit {code}")
    if "Traceback" in err:
        problems.append("traceback")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("slicer: error:")]
    other = [ln for ln in lines if not ln.startswith(("slicer: error:", "slicer: warning:"))
             and not _PROGRESS.search(ln) and ln.strip() != "(no --out given: nothing written)"]
    if code in (1, 2):
        if len(errors) != 1:
            problems.append(f"{len(errors)} error lines")
        if other:
            problems.append("stray stderr")
        written = [p for p, h in after.items() if h not in ("dir", "other")
                   and before.get(p) != h]  # files (an empty folder left is no partial file)
        if written and argv[0] not in WRITES_ON_FAILURE:
            problems.append("output written on error")
        for p in written if argv[0] in WRITES_ON_FAILURE else ():
            why = complete(Path(p))
            if why:
                problems.append(f"incomplete output {Path(p).name}: {why}")
    if code == 0:
        if errors:
            problems.append("error line on success")
        for p, h in after.items():
            if before.get(p) != h and h not in ("dir", "other"):
                why = complete(Path(p))
                if why:
                    problems.append(f"incomplete output {Path(p).name}: {why}")
        help_ = any(a in ("-h", "--help", "--version") for a in argv)
        if "--json" in argv and not help_ and out.strip():
            try:
                json.loads(out)
            except ValueError:
                problems.append("stdout is not JSON")
    leftovers = [p for p in after if _TMP.search(Path(p).name)]
    if leftovers:
        problems.append("temporary file left")
    return problems, code, err


def signature(argv, problems, err) -> str:
    cmd = next((a for a in argv if not a.startswith("-")), "")
    tail = err.strip().splitlines()[-1] if err.strip() else ""
    tail = re.sub(r"/\S+", "<path>", tail)
    tail = re.sub(r"'[^']*'|\d+(\.\d+)?(e[-+]?\d+)?", "N", tail)[:80]
    return f"{cmd}|{'+'.join(sorted(problems))}|{tail}"


# ------------------------------------------------------------- campaign
class Campaign:
    def __init__(self, ws: Workspace, keep: Path | None = KEEP, timeout=60.0):
        self.ws, self.keep, self.timeout = ws, keep, timeout
        self.runs, self.clean, self.by_code = 0, 0, {}
        self.defects, self.seen, self.repeats = {}, set(), 0
        self.cases = json.loads(keep.read_text()) if keep and keep.exists() else {}

    def one(self, argv, scene):
        case = (tuple(argv), scene if "{ws}/in/scene.toml" in argv else "")
        if case in self.seen:  # hypothesis repeats small examples: run each once
            self.repeats += 1
            return None
        self.seen.add(case)
        self.ws.write_scene(scene)
        problems, code, err = check(self.ws, argv, self.timeout)
        self.runs += 1
        self.by_code[str(code)] = self.by_code.get(str(code), 0) + 1
        if not problems:
            self.clean += 1
            return None
        sig = signature(argv, problems, err)
        d = self.defects.setdefault(sig, {"argv": argv, "scene": scene, "problems": problems,
                                          "stderr": err[-600:], "hits": 0})
        d["hits"] += 1
        if d["hits"] == 1 and self.keep is not None:
            self.save(sig, d)
        return problems

    def save(self, sig, d):
        key = hashlib.sha256(sig.encode()).hexdigest()[:10]
        self.cases[key] = {"argv": d["argv"], "scene": d["scene"], "found": d["problems"],
                           "found_stderr": d["stderr"][-300:],
                           "found_on": time.strftime("%Y-%m-%d")}
        self.keep.parent.mkdir(parents=True, exist_ok=True)
        self.keep.write_text(json.dumps(self.cases, indent=1, sort_keys=True) + "\n")
        print(f"  DEFECT {'+'.join(d['problems'])}: {' '.join(d['argv'])[:150]}\n"
              f"    {d['stderr'].strip().splitlines()[-1][:200] if d['stderr'].strip() else ''}",
              flush=True)


def fuzz(seconds=60.0, examples=None, keep=KEEP, timeout=60.0, batch=500, json_out=JSON_OUT,
         root=None, seed=None):
    """Run campaigns until ``seconds`` pass (or ``examples`` runs); returns the summary.

    ``seed`` (with ``examples``): one reproducible campaign of those examples (CI)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as fix_seed

    with tempfile.TemporaryDirectory(prefix="fuzz-cli-", dir=root) as tmp, \
            offline():
        ws = Workspace(Path(tmp))
        camp = Campaign(ws, Path(keep) if keep else None, timeout)
        strategy = argv_strategy()
        t0 = time.monotonic()

        # hypothesis starts each call with small examples (repeats, skipped by the
        # campaign): large batches, and 4 draws per wanted run in a seeded campaign
        @settings(max_examples=4 * examples if seed is not None else batch, deadline=None,
                  database=None, phases=[Phase.generate],
                  suppress_health_check=list(HealthCheck))
        @given(case=strategy)
        def one(case):
            if (examples is not None and camp.runs >= examples) or \
                    time.monotonic() - t0 > seconds:
                return
            camp.one(*case)
        if seed is not None:
            one = fix_seed(seed)(one)

        last = t0
        while time.monotonic() - t0 < seconds and (examples is None or camp.runs < examples):
            one()
            if seed is not None:
                break
            if time.monotonic() - last > 30:
                last = time.monotonic()
                print(f"  {last - t0:6.0f} s: {camp.runs} runs, {len(camp.defects)} distinct "
                      f"defects", flush=True)
        elapsed = time.monotonic() - t0
    summary = {"seconds": round(elapsed, 1), "runs": camp.runs, "clean": camp.clean,
               "skipped_repeats": camp.repeats,
               "exit_codes": camp.by_code,
               "subcommands": [" ".join(p) for p, _ in subcommands()],
               "defects": [dict(v, signature=k) for k, v in camp.defects.items()],
               "command": "python -m experiments.fuzz_cli " + " ".join(sys.argv[1:])}
    if json_out:
        Path(json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(json_out).write_text(json.dumps(summary, indent=1) + "\n")
    print(markdown(summary))
    return summary


@contextlib.contextmanager
def offline():
    """``slicer datasets fetch`` raises a DatasetError instead of downloading."""
    from slicer.errors import DatasetError
    from slicer.io import datasets

    def no_download(url, dest, *a, **k):
        raise DatasetError(f"offline while fuzzing: not downloading {url}")
    with mock.patch.object(datasets, "download", no_download):
        yield


def replay(keep=KEEP, timeout=60.0, root=None):
    """Run every kept case again; returns ``{key: problems}`` (empty lists: fixed)."""
    cases = json.loads(Path(keep).read_text()) if Path(keep).exists() else {}
    now = {}
    with tempfile.TemporaryDirectory(prefix="fuzz-cli-", dir=root) as tmp, offline():
        ws = Workspace(Path(tmp))
        for key, case in sorted(cases.items()):
            ws.write_scene(case["scene"])
            now[key] = check(ws, case["argv"], timeout)[0]
    return now


def markdown(summary) -> str:
    codes = ", ".join(f"exit {k}: {v:,}" for k, v in sorted(summary["exit_codes"].items()))
    lines = [f"Fuzzed the CLI for {summary['seconds']:.0f} s: {summary['runs']:,} command lines "
             f"over {len(summary['subcommands'])} subcommands "
             f"({', '.join(summary['subcommands'])}); {codes}; clean {summary['clean']:,} "
             f"(repeated draws skipped: {summary.get('skipped_repeats', 0):,}).",
             "", f"{len(summary['defects'])} distinct defects" + (":" if summary["defects"]
                                                                  else ".")]
    for d in summary["defects"]:
        last = d["stderr"].strip().splitlines()[-1][:150] if d["stderr"].strip() else ""
        lines.append(f"- {'+'.join(d['problems'])} ({d['hits']} hits): "
                     f"`{' '.join(d['argv'])[:120]}`: {last}")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="fuzzing time (default 60)")
    ap.add_argument("--examples", type=int, default=None, help="stop after N command lines")
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="seconds before a run counts as a hang (default 60)")
    ap.add_argument("--keep", default=str(KEEP), help="JSON file of kept cases")
    ap.add_argument("--json", default=str(JSON_OUT), help="summary JSON")
    ap.add_argument("--replay", action="store_true", help="re-run the kept cases only")
    a = ap.parse_args(argv)
    if a.replay:
        for key, problems in replay(a.keep, a.timeout).items():
            print(f"{key}: {'clean' if not problems else ', '.join(problems)}")
        return 0
    fuzz(a.seconds, a.examples, keep=a.keep, timeout=a.timeout, json_out=a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
