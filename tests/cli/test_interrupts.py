"""Ctrl-C: exit 130, one line, the output folder as it was (no partial file, no
temporary file), whether the interrupt comes during the work or the write."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from slicer.cli import main


def listing(folder):
    return {p: (folder / p).read_bytes() for p in sorted(os.listdir(folder))}


def test_an_interrupted_render_exits_130_and_leaves_the_output_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.png").write_bytes(b"the previous image")
    before = listing(out)
    argv = ["render", "default", "--nyquist", "--size", "64x64", "--repeat", "100000",
            "--out", str(out / "old.png"), "--save-scene", str(out / "scene.toml")]
    code = ("import sys, slicer.cli; print('ready', flush=True); "
            f"sys.exit(slicer.cli.main({argv!r}))")
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert child.stdout.readline() == "ready\n"  # past the imports
        time.sleep(3.0)  # loading, slicing or rendering frames (100,000 of them)
        assert child.poll() is None, "the render ended before the interrupt"
        child.send_signal(signal.SIGINT)
        stdout, stderr = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 130
    assert stderr == "slicer: interrupted\n" and stdout == ""
    assert listing(out) == before


def _interrupt_halfway(real):
    """A writer that writes half of what ``real`` would, then is interrupted."""
    def write(target, *args, **kwargs):
        real(target, *args, **kwargs)
        path = target if isinstance(target, (str, os.PathLike)) else target.name
        size = os.path.getsize(path)
        with open(path, "r+b") as f:
            f.truncate(size // 2)
        raise KeyboardInterrupt
    return write


@pytest.mark.parametrize("command", ["render", "slice", "reference"])
def test_an_interrupt_during_the_write_leaves_the_old_file_and_no_temporary(
        command, tmp_path, capsys, monkeypatch, gl_context):
    import PIL.Image
    out = tmp_path / "out"
    out.mkdir()
    old = {"render": "x.png", "slice": "x.npz", "reference": "x.npy"}[command]
    (out / old).write_bytes(b"previous")
    before = listing(out)
    if command == "render":
        real = PIL.Image.Image.save

        def save(self, fp, *a, **k):
            _interrupt_halfway(lambda target: real(self, target, *a, **k))(fp)
        monkeypatch.setattr(PIL.Image.Image, "save", save)
        argv = ["render", "default", "-n", "4", "--size", "16x16", "--repeat", "1",
                "--out", out / old]
    elif command == "slice":
        monkeypatch.setattr(np, "savez_compressed", _interrupt_halfway(np.savez_compressed))
        argv = ["slice", "default", "-n", "4", "--repeat", "1", "--out", out / old]
    else:
        monkeypatch.setattr(np, "save", _interrupt_halfway(np.save))
        argv = ["reference", "default", "--size", "4x4", "--save-npy", out / old]
    assert main([str(a) for a in argv]) == 130
    assert capsys.readouterr().err.endswith("slicer: interrupted\n")
    assert listing(out) == before
