"""Golden capture: the bytes a refactor must not change.

Runs a fixed list of CLI commands (PNGs, JSON minus timings, slice stacks, saved
scenes) into a folder and writes ``golden.json``: the SHA-256 of every file and the
timing-free JSON of every command. Compare two captures to see what changed::

    python -m experiments.golden capture out/golden-before
    # ... change the code ...
    python -m experiments.golden capture out/golden-after
    python -m experiments.golden diff out/golden-before out/golden-after

Datasets missing from the data directory are skipped (and listed).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

#: (name, needs dataset, CLI arguments); {out} is the capture folder.
COMMANDS = [
    ("render_default", None, ["render", "default", "--out", "{out}/render_default.png",
                              "--save-scene", "{out}/render_default.toml"]),
    ("render_default_sw", None, ["render", "default", "--renderer", "software", "--size", "96x80",
                                 "--out", "{out}/render_default_sw.png"]),
    ("render_default_nyquist", None, ["render", "default", "--nyquist", "--size", "256x256",
                                      "--out", "{out}/render_default_nyquist.png"]),
    ("render_default_persp", None, ["render", "default", "--perspective", "--azimuth", "30",
                                    "--regions", "48", "--size", "200x160", "--cmap", "coolwarm",
                                    "--out", "{out}/render_default_persp.png"]),
    ("render_default_lod", None, ["render", "default", "--lod", "0.75", "--size", "256x256",
                                  "--out", "{out}/render_default_lod.png"]),
    ("render_default_gpu", None, ["render", "default", "--slicing", "gpu", "--size", "256x256",
                                  "--out", "{out}/render_default_gpu.png"]),
    ("render_default_stream", None, ["render", "default", "--regions", "200", "--size", "128x128",
                                     "--memory-budget", "3000000", "--out", "{out}/render_default_stream.png"]),
    ("slice_default", None, ["slice", "default", "--regions", "24", "--azimuth", "20",
                             "--out", "{out}/slice_default.npz"]),
    ("slice_default_yagel", None, ["slice", "default", "--regions", "24", "--method", "yagel",
                                   "--out", "{out}/slice_default_yagel.npz"]),
    ("info_default", None, ["info", "default"]),
    ("render_series", None, ["render", "default-series", "--time-index", "7", "--size", "128x128",
                             "--out", "{out}/render_series.png"]),
    ("render_spx", "spx", ["render", "spx", "--regions", "64", "--size", "256x256",
                           "--out", "{out}/render_spx.png"]),
    ("render_bluntfin", "bluntfin", ["render", "bluntfin", "--regions", "32", "--size", "256x256",
                                     "--out", "{out}/render_bluntfin.png"]),
    ("slice_bluntfin", "bluntfin", ["slice", "bluntfin", "--regions", "16",
                                    "--out", "{out}/slice_bluntfin.npz"]),
]

#: JSON keys that vary from run to run.
VOLATILE = {"seconds", "out", "path", "frames_timed", "peak_rss", "rss", "load", "loadavg"}


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _npz_digest(path):
    import numpy as np
    h = hashlib.sha256()
    with np.load(path, allow_pickle=False) as z:
        for k in sorted(z.files):
            a = np.ascontiguousarray(z[k])
            h.update(f"{k}:{a.dtype.str}:{a.shape}".encode())
            h.update(a.tobytes())
    return h.hexdigest()


def _present(name, data_dir):
    return name is None or (Path(data_dir) / name).exists()


def capture(out: Path, data_dir: str) -> dict:
    """Run :data:`COMMANDS` into ``out``; return (and write) the manifest."""
    out.mkdir(parents=True, exist_ok=True)
    manifest = {"commands": {}, "files": {}, "skipped": []}
    for name, needs, args in COMMANDS:
        if not _present(needs, data_dir):
            manifest["skipped"].append(name)
            continue
        argv = [sys.executable, "-m", "slicer", *[a.format(out=out) for a in args], "--json", "-q",
                "--data-dir", data_dir]
        r = subprocess.run(argv, capture_output=True, text=True)
        try:
            js = _strip(json.loads(r.stdout)) if r.stdout.strip() else None
        except json.JSONDecodeError:
            js = r.stdout
        manifest["commands"][name] = {"rc": r.returncode, "json": js,
                                      "stderr": r.stderr.strip().splitlines()[-1:] if r.returncode else []}
        print(f"{name}: rc {r.returncode}", file=sys.stderr)
    for f in sorted(out.iterdir()):
        if f.suffix in (".png", ".toml"):
            manifest["files"][f.name] = hashlib.sha256(f.read_bytes()).hexdigest()
        elif f.suffix == ".npz":                 # the arrays, not the zip (it stamps the time)
            manifest["files"][f.name] = _npz_digest(f)
    (out / "golden.json").write_text(json.dumps(manifest, indent=1, sort_keys=True))
    return manifest


def diff(a: Path, b: Path) -> int:
    """Print what differs between two captures; return the number of differences."""
    ma = json.loads((a / "golden.json").read_text())
    mb = json.loads((b / "golden.json").read_text())
    n = 0
    for kind in ("files", "commands"):
        for k in sorted(set(ma[kind]) | set(mb[kind])):
            if ma[kind].get(k) != mb[kind].get(k):
                n += 1
                print(f"{kind[:-1]} {k} differs:\n  before {json.dumps(ma[kind].get(k))[:600]}\n"
                      f"  after  {json.dumps(mb[kind].get(k))[:600]}")
    print(f"{n} difference(s); skipped before {ma['skipped']}, after {mb['skipped']}")
    return n


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("capture")
    c.add_argument("out", type=Path)
    c.add_argument("--data-dir", default=os.environ.get("SLICER_DATA", "../shared/data"))
    d = sub.add_parser("diff")
    d.add_argument("before", type=Path)
    d.add_argument("after", type=Path)
    args = p.parse_args(argv)
    if args.cmd == "capture":
        capture(args.out, args.data_dir)
        return 0
    return 1 if diff(args.before, args.after) else 0


if __name__ == "__main__":
    raise SystemExit(main())
