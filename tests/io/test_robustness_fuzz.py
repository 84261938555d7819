"""Replay every input the reader fuzzer kept (``tests/data/fuzz/``).

``experiments/fuzz_readers.py`` keeps the first input of each distinct defect
it finds (a crash, a hang, an exception that is not a SlicerError, an error not
naming the file), with ``--raw-vtk`` also the files on which VTK's readers
crash when :mod:`slicer.io.vtk_check` is bypassed. Each must now give a
``MeshError`` naming one of its files, or a valid mesh; each runs in a forked
child, so a regression is a failed test and not a dead test run.
"""

import json
from pathlib import Path

import pytest

from _isolated import run_isolated

FUZZ = Path(__file__).parents[1] / "data" / "fuzz"
MANIFEST = json.loads((FUZZ / "MANIFEST.json").read_text()) \
    if (FUZZ / "MANIFEST.json").is_file() else {}


def _load(path):
    import warnings
    warnings.simplefilter("ignore")
    import numpy as np
    import slicer
    m = slicer.load_mesh(path)
    return {"n_tets": m.n_tets, "finite": bool(np.isfinite(m.points).all())}


def test_the_manifest_lists_the_kept_files():
    on_disk = {p.name for p in FUZZ.iterdir() if p.name != "MANIFEST.json"} \
        if FUZZ.is_dir() else set()
    listed = {f for e in MANIFEST.values() for f in e["files"]}
    assert listed == on_disk
    assert MANIFEST, "the fuzzer has kept no input: run experiments/fuzz_readers.py"


@pytest.mark.parametrize("stem", sorted(MANIFEST))
def test_kept_fuzz_input_is_a_clean_error_or_a_mesh(stem):
    entry = MANIFEST[stem]
    files = [FUZZ / f for f in entry["files"]]
    main = next(f for f in files if f.name.endswith((".off", ".vtk", ".vtu", ".msh", "xyz.bin")))
    out = run_isolated(_load, str(main), timeout=60)
    assert not out.crashed, f"{stem} (found: {entry['found_detail']}): {out}"
    if out.kind == "ok":
        assert out.value["n_tets"] >= 1 and out.value["finite"]
        return
    assert "SlicerError" in out.mro, f"{stem}: {out}\n{out.traceback}"
    assert any(str(f) in out.message for f in files), out.message
