"""Time series: a re-interpolated step against a re-sliced one, and a movie.

``python -m experiments.timeseries_bench`` measures, side by side in one run,
on Blunt fin, ``big`` and ``default-series`` at 32 regions and at 4x that:

* **step**: a frame of a new time step on the same stack
  (:class:`slicer.renderers.steps.StepRenderer`: gather + lerp of the stack's scalars,
  a scalars-only GL upload, draw, read back), the median over ``--steps``;
* **re-slice**: the same frame sliced from scratch (slice, full upload,
  draw, read back), the median over ``--reslices``, alternating with the
  steps (each on its own GL renderer) so both see the same machine load;
* the bytes each uploads (the scalars: 4 per slice vertex; the whole stack:
  16 per vertex and 12 per triangle) and the ratio of their frame times,
  plus the ratio of their CPU parts (everything but drawing and read-back).

Blunt fin and ``big`` are not time series: they get a travelling modulation
of their default field (:func:`modulated`), computed in memory. Then it
times ``slicer animate`` of ``default-series``: 100 steps to MP4 in one
process (the 100-step variant of the registered 50-step series) and the
command line on the registered series (interpreter start-up included).

Writes ``experiments/results/timeseries_bench.{csv,json}`` and, with
``--update-docs``, the ``timeseries`` section of ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

import slicer
from experiments._util import RESULTS_MD, json_default, machine_info, machine_line, \
    update_section, write_csv
from slicer.io import TimeSeries, load_series
from slicer.pipeline.scene import parse_size
from slicer.renderers.steps import StepRenderer, animate

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"
DATASETS = ("bluntfin", "big", "default-series")
STAGES = ("read", "slice", "interpolate", "upload", "draw", "readback", "total")


def modulated(mesh, field, n_steps=12):
    """A series on ``mesh``: its field times a wave travelling along x,
    ``f * (1 + 0.25 sin(2 pi (x / L - t)))``, at times ``0, 1/n, ...``."""
    f = np.asarray(mesh.field(field))
    x = mesh.points[:, 0]
    L = float(np.ptp(x)) or 1.0
    times = np.arange(n_steps) / n_steps
    return TimeSeries.from_function(
        mesh, times, lambda k: {field: f * (1.0 + 0.25 * np.sin(2 * np.pi * (x / L
                                                                          - times[k])))},
        source=f"{mesh.source} (modulated)")


def series_for(name, n_steps):
    scene = slicer.datasets.load_scene(name)
    if name == "default-series":
        return scene, load_series(name)
    mesh = slicer.load_mesh(name, field=scene.field)
    return scene, modulated(mesh, scene.field or mesh.field_name(), n_steps)


def measure(name, regions, size, steps, reslices):
    scene, series = series_for(name, steps + 2)
    mesh = series.mesh
    view = scene.make_view(mesh)
    tf = replace(scene.make_tf(mesh), range=None)
    # two renderers, so the re-slices (full uploads) leave the steps' stack on the
    # GPU; step and re-slice frames alternate, so both see the same machine load
    from slicer.renderers.gl import Renderer
    with Renderer(size) as gl_step, Renderer(size) as gl_fresh:
        sr = StepRenderer(series, view, tf, regions, field=scene.field, size=size,
                          renderer=gl_step)
        ref = StepRenderer(series, view, tf, regions, field=scene.field, size=size,
                           renderer=gl_fresh)
        first = sr.render(0)
        ref.reslice(0)  # warm-up
        stack = first.meta["stack"]
        per, re = [], []
        for i, k in enumerate(range(1, steps + 1)):
            per.append(sr.render(k))
            if i < reslices:
                re.append(ref.reslice(k))
    med = lambda rs: {k: float(statistics.median(r.seconds.get(k, 0.0) for r in rs))  # noqa
                      for k in STAGES}
    step, fresh = med(per), med(re)
    # per frame, then the median (medians of stages do not add up)
    cpu = lambda rs: float(statistics.median(  # noqa
        r.seconds["total"] - r.seconds["draw"] - r.seconds["readback"] for r in rs))
    return {"dataset": name, "regions": regions, "size": f"{size[0]}x{size[1]}",
            "n_tets": mesh.n_tets, "n_vertices": stack.n_vertices,
            "n_triangles": stack.n_triangles,
            "step_s": step["total"], "reslice_s": fresh["total"],
            "speedup": fresh["total"] / step["total"],
            "step_cpu_s": cpu(per), "reslice_cpu_s": cpu(re),
            "cpu_speedup": cpu(re) / cpu(per),
            "step_bytes": int(statistics.median(r.meta["uploaded_bytes"] for r in per)),
            "reslice_bytes": int(re[0].meta["uploaded_bytes"]),
            "step_stages": step, "reslice_stages": fresh,
            "paths": sorted({r.meta["path"] for r in per})}


def movie(n_steps, size, out):
    """Wall time of 100 (``n_steps``) steps of default-series to MP4, in this process."""
    from slicer.io.default_series import default_series
    t0 = time.perf_counter()
    series = default_series(n_steps=n_steps)
    scene = slicer.datasets.load_scene("default-series")
    view = scene.make_view(series.mesh)
    tf = replace(scene.make_tf(series.mesh), range=None)
    sr = StepRenderer(series, view, tf, scene.make_regions(series.mesh, view),
                      field=scene.field, size=size, renderer="gl")
    got = animate(sr, [(k, None) for k in range(n_steps)], out, progress=False, reslice=True)
    got["wall_s"] = time.perf_counter() - t0
    got["mp4_bytes"] = os.path.getsize(out)
    return got


def cli_movie(out):
    """Wall time of ``python -m slicer animate default-series --out X.mp4`` (50 steps)."""
    cmd = [sys.executable, "-m", "slicer", "animate", "default-series", "--out", str(out),
           "--json"]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    wall = time.perf_counter() - t0
    if p.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed: {p.stderr}")
    return {"wall_s": wall, "command": "python -m slicer animate default-series --out X.mp4",
            **json.loads(p.stdout)}


def markdown(rows, mov, cli, machine, load, args) -> str:
    lines = ["Re-interpolated step vs re-sliced frame, GL at "
             f"{args.size}, medians of {args.steps} steps and {args.reslices} re-slices "
             "(`python -m experiments.timeseries_bench --update-docs`), alternating. *step*: gather + "
             "lerp of the stack's scalars, scalars-only upload, draw, read-back; "
             "*re-slice*: slice, full upload, draw, read-back. *CPU* is the frame minus "
             "draw and read-back (what a GPU that draws in a millisecond would leave).", "",
             "| dataset | regions | tets | slice vertices | step ms | re-slice ms | speed-up "
             "| step CPU ms | re-slice CPU ms | CPU speed-up | bytes/step | bytes/re-slice |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(
            f"| {r['dataset']} | {r['regions']} | {r['n_tets']:,} | {r['n_vertices']:,} | "
            f"{r['step_s'] * 1e3:.1f} | {r['reslice_s'] * 1e3:.1f} | {r['speedup']:.2f}x | "
            f"{r['step_cpu_s'] * 1e3:.1f} | {r['reslice_cpu_s'] * 1e3:.1f} | "
            f"{r['cpu_speedup']:.1f}x | {r['step_bytes']:,} | {r['reslice_bytes']:,} |")
    lines += ["", "Stages (ms, medians):"]
    for r in rows:
        s, f = r["step_stages"], r["reslice_stages"]
        lines.append(f"- {r['dataset']} @ {r['regions']}: step read {s['read'] * 1e3:.1f}, "
                     f"interpolate {s['interpolate'] * 1e3:.1f}, upload {s['upload'] * 1e3:.1f}, "
                     f"draw {s['draw'] * 1e3:.1f}, readback {s['readback'] * 1e3:.1f}; "
                     f"re-slice slice {f['slice'] * 1e3:.1f}, upload {f['upload'] * 1e3:.1f}, "
                     f"draw {f['draw'] * 1e3:.1f}, readback {f['readback'] * 1e3:.1f}")
    bf = next((r for r in rows if r["dataset"] == "bluntfin" and r["regions"] == 32), None)
    if bf is not None:
        ok = "reached" if bf["speedup"] >= 3 else "**not reached**"
        lines += ["", f"Goal, a step >= 3x faster than re-slicing at 32 regions on Blunt fin: "
                      f"{ok} ({bf['speedup']:.2f}x for the whole frame; the CPU part "
                      f"{bf['cpu_speedup']:.1f}x). On llvmpipe the draw of the stack's "
                      "triangles dominates both frames and is the same in both."]
    lines += ["", f"Movie: {mov['frames']} steps of default-series (its 100-step variant, "
                  f"`default_series(n_steps=100)`) to MP4 at {args.size} in "
                  f"{mov['wall_s']:.1f} s in one process (goal: under 20 s: "
                  f"{'reached' if mov['wall_s'] < 20 else '**not reached**'}); first frame "
                  f"{mov['seconds']['first'] * 1e3:.0f} ms, per step "
                  f"{mov['seconds']['per_step'] * 1e3:.0f} ms, re-slice "
                  f"{mov['seconds']['reslice'] * 1e3:.0f} ms, encoding "
                  f"{mov['seconds']['encode']:.2f} s in all; "
                  f"{mov['uploaded_bytes']:,} bytes uploaded per step; MP4 "
                  f"{mov['mp4_bytes'] / 1e3:.0f} kB.",
              f"`{cli['command']}` (the registered 50 steps, 512x512, interpreter start "
              f"included): {cli['wall_s']:.1f} s.", "",
              machine_line(machine, *load)]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--datasets", default=",".join(DATASETS))
    ap.add_argument("--regions", default="32,128", help="region counts (default 32,128)")
    ap.add_argument("--size", default="512x512", help="image size (default 512x512)")
    ap.add_argument("--steps", type=int, default=10, help="steps timed (default 10)")
    ap.add_argument("--reslices", type=int, default=5, help="re-slices timed (default 5)")
    ap.add_argument("--movie-steps", type=int, default=100,
                    help="steps of the MP4 timing (default 100)")
    ap.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    ap.add_argument("--update-docs", action="store_true",
                    help="rewrite the timeseries section of docs/results.md")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    size = parse_size(args.size)
    load0 = os.getloadavg()[0]
    machine = machine_info()
    rows = []
    for name in [d.strip() for d in args.datasets.split(",") if d.strip()]:
        for regions in [int(r) for r in args.regions.split(",")]:
            if name != "default-series" and not slicer.datasets.is_present(name):
                print(f"{name}: not in the data directory, skipped", file=sys.stderr)
                continue
            r = measure(name, regions, size, args.steps, args.reslices)
            print(f"{name:15s} {regions:4d} regions: step {r['step_s'] * 1e3:7.1f} ms, "
                  f"re-slice {r['reslice_s'] * 1e3:7.1f} ms ({r['speedup']:.2f}x; CPU "
                  f"{r['cpu_speedup']:.1f}x), {r['step_bytes']:,} vs "
                  f"{r['reslice_bytes']:,} bytes", flush=True)
            rows.append(r)
    with tempfile.TemporaryDirectory() as tmp:
        mov = movie(args.movie_steps, size, Path(tmp) / "m.mp4")
        print(f"movie: {mov['frames']} steps to MP4 in {mov['wall_s']:.1f} s", flush=True)
        cli = cli_movie(Path(tmp) / "c.mp4")
        print(f"cli: {cli['wall_s']:.1f} s", flush=True)
    load = (load0, os.getloadavg()[0])
    OUT.mkdir(parents=True, exist_ok=True)
    flat = [{k: v for k, v in r.items() if not isinstance(v, (dict, list))} for r in rows]
    write_csv(OUT / "timeseries_bench.csv", flat)
    summary = {"rows": rows, "movie": {k: v for k, v in mov.items() if k != "out"},
               "cli": cli, "machine": machine, "load": load,
               "command": "python -m experiments.timeseries_bench " + " ".join(argv or
                                                                             sys.argv[1:])}
    (OUT / "timeseries_bench.json").write_text(json.dumps(summary, indent=1,
                                                          default=json_default) + "\n")
    text = markdown(rows, mov, cli, machine, load, args)
    print(text)
    if args.update_docs:
        update_section(RESULTS_MD, "timeseries", text, raw=[OUT / "timeseries_bench.json"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
