"""Memory of slicing and rendering: bytes per slice pair, and the ``big`` mesh's peak.

``python -m experiments.memory_probe`` measures, each in a fresh interpreter:

1. **Bytes per tet-plane pair** on the embedded default mesh at several region
   counts: the stack's own bytes (``SliceStack.nbytes``) and the peak of
   Python/NumPy allocations while slicing (``tracemalloc``), each divided by
   the cut pairs. These are the constants :mod:`slicer.memory` estimates with
   (``STACK_BYTES_PER_PAIR``, ``SLICING_PEAK_BYTES_PER_PAIR``).
2. **The big mesh** (``slicer.load_mesh("big")``, >= 1M tets): the process's
   peak resident memory (``VmHWM`` from ``/proc/self/status``, reset between
   phases through ``/proc/self/clear_refs``) above the baseline (interpreter,
   libraries and the GL context, before the mesh exists) for loading, for
   slicing with its registered scene's regions (and each ``--regions``), and
   for rendering the stack at 512 x 512, against ``TetMesh.nbytes``. The
   target of the performance issue: peak <= 3 x the mesh's own arrays.

It writes ``experiments/results/memory_probe.json`` and prints a Markdown table
(``docs/robustness.md`` shows it with this command).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from experiments._util import ROOT, dataset_scene, proc_status_bytes

OUT = ROOT / "experiments" / "results" / "memory_probe.json"


def _reset_peak():
    """Reset VmHWM to the current RSS (Linux >= 4.0)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def per_pair(regions=(32, 246, 1000, 3000)):
    """Child: bytes per pair on the default mesh."""
    import tracemalloc

    import slicer
    from slicer.slicing import kernel_mesh
    m = slicer.load_mesh("default")
    v = slicer.View.default(m, azimuth=30, elevation=20)
    m.tet_edges
    kernel_mesh(m)
    rows = []
    for n in regions:
        tracemalloc.start()
        t0 = time.perf_counter()
        s = slicer.slice_mesh(m, v, n)
        sec = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        cut = s.stats.cut_pairs
        rows.append({"regions": n, "cut_pairs": cut, "examined_pairs": s.stats.examined_pairs,
                     "stack_bytes": s.nbytes, "stack_bytes_per_pair": s.nbytes / cut,
                     "peak_bytes": peak, "peak_bytes_per_pair": peak / cut, "seconds": sec})
        del s
    return rows


def big(regions=(), size=(512, 512)):
    """Child: phases of the big mesh, VmHWM above the baseline."""
    import slicer
    from slicer.renderers.gl import Renderer, get_context
    get_context()
    can_reset = _reset_peak()
    base = proc_status_bytes("VmRSS")
    out = {"baseline_rss": base, "peak_reset": can_reset, "phases": []}

    def phase(name, fn):
        _reset_peak()
        before = proc_status_bytes("VmRSS")
        t0 = time.perf_counter()
        res = fn()
        sec = time.perf_counter() - t0
        out["phases"].append({"phase": name, "rss_before": before - base,
                              "peak": proc_status_bytes("VmHWM") - base,
                              "rss_after": proc_status_bytes("VmRSS") - base, "seconds": sec})
        return res

    ds = phase("load", lambda: dataset_scene("big"))
    mesh, scene, view, tf = ds.mesh, ds.scene, ds.view, ds.tf
    phase("derived data (edges, tet_edges)", lambda: mesh.tet_edges)
    out["mesh"] = {"n_points": mesh.n_points, "n_tets": mesh.n_tets, "nbytes": mesh.nbytes,
                   "fields": list(mesh.fields), "source": mesh.source}
    default_regions = scene.make_regions(mesh, view)
    out["scene_regions"] = int(default_regions.num_regions)
    runs = [("scene", default_regions)] + [(str(n), n) for n in regions]
    r = Renderer(size)
    for label, reg in runs:
        stack = phase(f"slice ({label} regions)",
                      lambda: slicer.slice_mesh(mesh, view, reg, field=scene.field))
        out.setdefault("stacks", []).append({"regions": label, "n_planes": stack.n_planes,
                                             "nbytes": stack.nbytes,
                                             "cut_pairs": stack.stats.cut_pairs})
        phase(f"render {size[0]}x{size[1]} ({label} regions)",
              lambda: slicer.render(stack, view, tf, renderer=r, size=size))
        stack = None
    r.release()
    return out


def _child(fn_name, *args):
    """Run one measurement in a fresh interpreter; returns its JSON."""
    code = (f"import json, sys; sys.path.insert(0, {str(ROOT)!r}); "
            f"from experiments.memory_probe import {fn_name}; "
            f"print('@@' + json.dumps({fn_name}(*{args!r})))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=ROOT, env=dict(os.environ, PYTHONWARNINGS="ignore"))
    if r.returncode != 0:
        raise SystemExit(f"{fn_name} failed ({r.returncode}):\n{r.stderr[-3000:]}")
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("@@"))
    return json.loads(line[2:])


def mb(n):
    return f"{n / 1e6:,.0f}"


def markdown(res) -> str:
    lines = ["Bytes per cut tet-plane pair, default mesh (110,592 tets), fresh interpreter:", "",
             "| regions | cut pairs | stack bytes/pair | slicing peak bytes/pair (tracemalloc) |",
             "|---|---|---|---|"]
    for row in res["per_pair"]:
        lines.append(f"| {row['regions']} | {row['cut_pairs']:,} | "
                     f"{row['stack_bytes_per_pair']:.1f} | {row['peak_bytes_per_pair']:.1f} |")
    b = res.get("big")
    if b:
        nb = b["mesh"]["nbytes"]
        lines += ["", f"`big`: {b['mesh']['n_tets']:,} tets, {b['mesh']['n_points']:,} points, "
                      f"{len(b['mesh']['fields'])} fields; `TetMesh.nbytes` = {mb(nb)} MB; "
                      f"scene regions {b['scene_regions']}. Resident memory above the "
                      f"baseline ({mb(b['baseline_rss'])} MB: interpreter, libraries, GL "
                      "context), peak per phase (VmHWM, reset per phase):", "",
                  "| phase | RSS before (MB) | peak (MB) | peak / mesh nbytes | RSS after (MB) "
                  "| seconds |", "|---|---|---|---|---|---|"]
        for p in b["phases"]:
            lines.append(f"| {p['phase']} | {mb(p['rss_before'])} | {mb(p['peak'])} | "
                         f"{p['peak'] / nb:.2f} | {mb(p['rss_after'])} | {p['seconds']:.1f} |")
        worst = max(p["peak"] for p in b["phases"])
        lines += ["", f"Largest peak: {mb(worst)} MB = {worst / nb:.2f} x the mesh's own arrays "
                      f"(target <= 3)."]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--regions", default="", help="extra region counts for big, e.g. 100,246")
    ap.add_argument("--no-big", action="store_true", help="skip the big mesh")
    ap.add_argument("--json", default=str(OUT))
    a = ap.parse_args(argv)
    res = {"per_pair": _child("per_pair"),
           "command": "python -m experiments.memory_probe " + " ".join(argv or sys.argv[1:])}
    if not a.no_big:
        extra = tuple(int(x) for x in a.regions.split(",") if x.strip())
        res["big"] = _child("big", extra)
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=1) + "\n")
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
