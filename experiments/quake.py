"""The paper's scenario, measured on ``quake-small`` and scaled to ``quake``.

``python -m experiments.quake`` uses the ``quake-small`` store under
``$SLICER_CACHE`` (built on first use: 1/64 of the paper's 69M tets, 800 steps)
and measures, each command in a fresh process:

* **store**: its bytes on disk (mesh and steps), a fresh build of
  ``--build-steps`` steps (mesh seconds, seconds a step), and the choice of the
  steps' dtype: float32, float16 and a per-step scaled int16, each compressed as
  the store compresses chunks, with their error against the float32 field;
* **animation**: ``slicer animate quake-small --steps ... --size --regions`` to
  MP4 (``seconds.first``, ``seconds.per_step``, ``bytes_read``, wall, peak RSS);
* **workers**: the same on 1 and on 2 local Dask workers (``--workers``);
* **viewer**: its GL thread's frames (no browser): orbiting view frames, and a
  step change at a still camera (re-interpolated, only the scalars uploaded).

The full ``quake`` (69M tets) is **not** run: its figures are estimates scaled
from these (the slice triangles of a plane grow as the tets to the 2/3, the
slicing and the steps' bytes as the tets). Writes
``experiments/results/quake.{csv,json}`` and, with ``--update-docs``, the
section "## The paper's scenario" of ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from experiments._util import RESULTS_MD, machine_info, report

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"
SECTION = "## The paper's scenario"
#: Full scale over quake-small: tets, and the triangles of a plane (tets^(2/3)).
SCALE_TETS = 69_171_408 / 1_092_114
SCALE_TRIANGLES = SCALE_TETS ** (2 / 3)


def _slicer(argv, timeout=3600):
    """(JSON of ``slicer argv --json``, wall seconds, peak RSS bytes of the process tree)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), SLICER_QUIET="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "slicer", *map(str, argv), "--json"],
                       capture_output=True, text=True, env=env, timeout=timeout)
    wall = time.perf_counter() - t
    if p.returncode:
        raise SystemExit(f"slicer {' '.join(map(str, argv))} failed:\n{p.stderr[-2000:]}")
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return json.loads(p.stdout), wall, max(rss, before) * 1024


def _dtype_rows(store, n_sample=10):
    """Compressed bytes and error of float32, float16 and scaled int16 steps: the
    largest error against the peak over the sampled steps (the scale a transfer
    function's range over every step has), and the largest relative error of the
    values above 1e-3 of that peak."""
    import numcodecs
    from slicer.io.quake import QuakeField
    codec = numcodecs.Blosc(cname="zstd", clevel=1, shuffle=numcodecs.Blosc.SHUFFLE)
    pid = store.source_point_ids()
    pts = np.empty((store.n_points, 3))
    pts[pid] = store._read("points")
    field = QuakeField(pts)
    chunk = int(store.meta["point_chunk"])
    names = ("float32", "float16", "int16 (per-step scale)")
    out = {k: {"bytes": 0, "raw": 0, "err": []} for k in names}
    steps = np.linspace(0, store.n_steps - 1, n_sample).round().astype(int)
    peaks = []
    for k in steps:
        v = field(store.times[k])[pid]
        peak = float(np.abs(v).max())
        peaks.append(peak)
        scale = (peak or 1.0) / 32767.0
        q = np.round(v / scale).astype(np.int16)
        cand = {"float32": (v, v), "float16": (v.astype(np.float16), v.astype(np.float16)),
                "int16 (per-step scale)": (q, q * scale)}
        for name, (stored, back) in cand.items():
            o = out[name]
            for s in range(0, len(stored), chunk):
                o["bytes"] += len(codec.encode(np.ascontiguousarray(stored[s:s + chunk])))
            o["raw"] += stored.nbytes
            v64 = v.astype(np.float64)
            err = np.abs(np.asarray(back, np.float64) - v64)
            o["err"].append((err, np.abs(v64)))
    top = max(peaks) or 1.0
    rows = []
    for name, o in out.items():
        e_peak = max(float(e.max()) for e, _ in o["err"]) / top
        rel = [float((e[a > 1e-3 * top] / a[a > 1e-3 * top]).max()) for e, a in o["err"]
               if (a > 1e-3 * top).any()]
        rows.append(dict(dtype=name, steps_sampled=len(steps), ratio=o["bytes"] / o["raw"],
                         bytes_per_step=o["bytes"] / len(steps), bytes=o["bytes"], raw=o["raw"],
                         err_abs_rel_peak=e_peak, err_rel_point=max(rel) if rel else 0.0,
                         peak=top))
    return rows


def _build(n_steps):
    """A fresh quake-small build of ``n_steps`` steps: (summary, mesh seconds)."""
    from slicer.io import quake
    with tempfile.TemporaryDirectory(prefix="slicer-quake-") as tmp:
        t = time.perf_counter()
        pts, tets = quake.quake_mesh(quake.QUAKE_SMALL)
        quake.e_min(pts, tets)
        t_mesh = time.perf_counter() - t
        del pts, tets
        res = quake.write_quake_store(Path(tmp) / "q.zarr", "quake-small", steps=n_steps)
    return res, t_mesh


def _viewer_rows(size, orbit_planes=4, frames=10, still_planes=100):
    """The viewer's GL-thread frames on quake-small (server side: no browser, no
    encoding): orbiting view frames at ``orbit_planes``, and a step change at a
    still camera (re-interpolation, a scalars-only upload, the draw) of a still
    stack of ``still_planes``."""
    from dataclasses import replace
    from slicer.viewer import open_viewer
    from slicer.viewer.frames import FrameMaker
    from slicer.viewer.scheduler import Job
    load = os.getloadavg()[0]
    v = open_viewer("quake-small", size=(size, size))
    step = max(1, v.n_steps // 2)
    maker = FrameMaker(v.series.mesh_at(step), series=v.series, step=step)
    base = replace(v.request, size=(size, size), step=step)
    seq, tpp, times, planes = 0, None, [], []
    try:
        for i in range(frames + 2):          # two warm-up frames, then an orbit
            seq += 1
            req = replace(base, view=base.view.azimuth(3.0 * i), triangles_per_plane=tpp)
            t = time.perf_counter()
            f = maker.run(Job(seq, "view", seq, 0, "interactive", max_planes=orbit_planes),
                          req, lambda j: True)
            if i >= 2:
                times.append(time.perf_counter() - t)
                planes.append(f.result.planes)
            tpp = f.result.triangles_per_plane or tpp
        seq += 1
        req = replace(base, view=base.view.azimuth(3.0 * (frames + 2)), quality=still_planes)
        still = maker.run(Job(seq, "view", seq, 0, "still", max_planes=still_planes), req,
                          lambda j: True)
        reads = []
        for k in range(3):                   # reading a step's values alone
            t = time.perf_counter()
            v.series.mesh_at(min(v.n_steps - 1, step + 4 + k))
            reads.append(time.perf_counter() - t)
        changes = []
        for k in range(3):
            s = step + 1 + k
            t = time.perf_counter()
            maker.run(Job(seq + 1 + k, "redraw", seq, k + 1, "still", level=0),
                      replace(req, step=s), lambda j: True)
            changes.append(time.perf_counter() - t)
        return [dict(what="viewer orbit", frames=frames, planes=float(np.median(planes)),
                     frame_s=float(np.median(times)), load=load),
                dict(what="viewer step", planes=still.result.planes,
                     triangles=still.result.triangles, step_s=float(np.median(changes)),
                     read_s=float(np.median(reads)),
                     scalar_uploads=maker.scalar_uploads, load=load)]
    finally:
        maker.release()


def run(args):
    from slicer.store import open_cached, store_bytes
    m = machine_info()
    load0 = os.getloadavg()[0]
    t = time.perf_counter()
    store = open_cached("quake-small")
    t_open = time.perf_counter() - t
    total = store_bytes(store.location)
    steps_dir = store_bytes(os.path.join(store.location, "steps"))
    rows = [dict(what="store", bytes=total, steps_bytes=steps_dir, mesh_bytes=total - steps_dir,
                 n_steps=store.n_steps, n_tets=store.n_tets, n_points=store.n_points,
                 open_or_build_s=t_open, load=os.getloadavg()[0])]
    dtypes = _dtype_rows(store)
    rows += [dict(what="dtype", **r) for r in dtypes]
    built, t_mesh = _build(args.build_steps)
    per_step_build = (built["seconds"] - t_mesh) / args.build_steps
    rows.append(dict(what="build", n_steps=args.build_steps, seconds=built["seconds"],
                     mesh_s=t_mesh, per_step_s=per_step_build, bytes=built["bytes"],
                     load=os.getloadavg()[0]))
    rows += _viewer_rows(args.size)
    with tempfile.TemporaryDirectory(prefix="slicer-quake-movie-") as tmp:
        load = os.getloadavg()[0]
        anim, wall, rss = _slicer(["animate", "quake-small", "--steps", args.steps,
                                   "--size", f"{args.size}x{args.size}", "--regions",
                                   args.regions, "--out", Path(tmp) / "quake.mp4"])
        rows.append(dict(what="animate", steps=args.steps, frames=anim["frames"],
                         first_s=anim["seconds"]["first"], per_step_s=anim["seconds"]["per_step"],
                         bytes_read=anim["bytes_read"], wall_s=wall, rss_peak=rss, load=load))
        for w in (1, 2):
            load = os.getloadavg()[0]
            d, wall, rss = _slicer(["animate", "quake-small", "--steps", args.worker_steps,
                                    "--size", f"{args.size}x{args.size}", "--regions",
                                    args.regions, "--workers", w,
                                    "--out", Path(tmp) / f"w{w}.mp4"])
            rows.append(dict(what=f"workers={w}", steps=args.worker_steps, frames=d["frames"],
                             first_s=d["seconds"]["first"], per_step_s=d["seconds"]["per_step"],
                             wall_s=wall, bytes_read=d["bytes_read"], rss_peak=rss, load=load))
    return {"rows": rows, "machine": m, "load": [load0] + list(os.getloadavg())[:2],
            "size": args.size, "regions": args.regions, "steps": args.steps,
            "worker_steps": args.worker_steps, "build_steps": args.build_steps,
            "n_steps": store.n_steps, "per_step_bytes": store.n_points * 3 * 2}


def markdown(res, command):
    rows = {r["what"]: r for r in res["rows"]}
    st, b, a = rows["store"], rows["build"], rows["animate"]
    w1, w2 = rows["workers=1"], rows["workers=2"]
    vo, vs = rows.get("viewer orbit"), rows.get("viewer step")
    n = res["n_steps"]
    movie_small = a["first_s"] + (n - 1) * a["per_step_s"]
    speedup = (w1["wall_s"] / w2["wall_s"]) if w2["wall_s"] else float("nan")
    steady = (w1["per_step_s"] / w2["per_step_s"] * 2) if w2["per_step_s"] else float("nan")
    full_store = st["mesh_bytes"] * SCALE_TETS + st["steps_bytes"] * SCALE_TETS
    full_build = (b["mesh_s"] + n * b["per_step_s"]) * SCALE_TETS
    full_step = a["per_step_s"] * SCALE_TRIANGLES
    full_first = a["first_s"] * SCALE_TETS
    lines = [SECTION, "",
             f"The paper's motivating scenario (11.8M points, 69M tets, 800 steps of a vector "
             f"field) is the generated `quake` dataset; what runs here is `quake-small`, the "
             f"same generator at 1/64 ({st['n_tets']:,} tets, {st['n_points']:,} points, "
             f"{n} steps of a 3-component velocity). **The full 69M-tet run was not done**: its "
             f"column is scaled from `quake-small` (slicing and bytes by the tets, "
             f"{SCALE_TETS:.1f}x; a plane's triangles, hence a step's interpolation and draw, by "
             f"the tets to the 2/3, {SCALE_TRIANGLES:.1f}x). {res['size']}x{res['size']}, "
             f"{res['regions']} regions, GL through Mesa's llvmpipe; the load average before "
             f"each measurement beside it. "
             f"`{command}`:", "",
             "| measure | quake-small (measured) | quake (scaled estimate) | goal | load |",
             "|---|---|---|---|---|",
             f"| store on disk, mesh + {n} steps | {st['bytes'] / 1e6:.0f} MB (steps "
             f"{st['steps_bytes'] / 1e6:.0f} MB) | {full_store / 1e9:.1f} GB | <= 20 GB | "
             f"{st['load']:.1f} |",
             f"| generation | mesh {b['mesh_s']:.1f} s + {b['per_step_s'] * 1e3:.0f} ms a step "
             f"({b['n_steps']} steps built: {b['seconds']:.0f} s) | {full_build / 60:.0f} min "
             f"| <= 30 min | {b['load']:.1f} |",
             f"| animation, first frame (slice + draw) | {a['first_s']:.1f} s | "
             f"{full_first / 60:.1f} min | | {a['load']:.1f} |",
             f"| animation, a step after the first (`--steps {a['steps']}`, {a['frames']} "
             f"frames) | {a['per_step_s']:.2f} s | {full_step:.1f} s | <= 1.5 s | "
             f"{a['load']:.1f} |",
             f"| all {n} steps to MP4 | {movie_small / 60:.1f} min (from the two above) | "
             f"{(full_first + (n - 1) * full_step) / 60:.0f} min | <= 20 min | {a['load']:.1f} |",
             f"| bytes read a step | {a['bytes_read'] / a['frames'] / 1e6:.2f} MB (a whole "
             f"step: {res['per_step_bytes'] / 1e6:.2f} MB) | | | |",
             f"| peak RSS of the animation | {a['rss_peak'] / 1e9:.2f} GB | "
             f"{a['rss_peak'] * SCALE_TETS / 1e9:.0f} GB (linear bound) | <= 8 GB | "
             f"{a['load']:.1f} |",
             f"| 1 worker: wall of `--steps {w1['steps']}` ({w1['frames']} frames) | "
             f"{w1['wall_s']:.0f} s ({w1['per_step_s']:.2f} s a step) | | | {w1['load']:.1f} |",
             f"| 2 local workers: wall, speed-up | {w2['wall_s']:.0f} s ({w2['per_step_s']:.2f} s "
             f"a step per worker), {speedup:.2f}x (steady state {steady:.2f}x) | | >= 1.6x | "
             f"{w2['load']:.1f} |"]
    if vo is not None and vs is not None:
        lines += [
            f"| viewer (GL thread, no browser): orbiting at {vo['planes']:.0f} planes | "
            f"{vo['frame_s'] * 1e3:.0f} ms a view frame ({1 / vo['frame_s']:.1f} frames/s) | "
            f"{vo['frame_s'] * SCALE_TETS:.1f} s ({1 / (vo['frame_s'] * SCALE_TETS):.2f} "
            f"frames/s; by the tets) | >= 2 fps | {vo['load']:.1f} |",
            f"| viewer: a step change at a still camera ({vs['planes']} planes, "
            f"{vs['triangles']:,} triangles; re-interpolated, scalars-only upload) | "
            f"{vs['step_s'] * 1e3:.0f} ms (reading the step {vs['read_s'] * 1e3:.0f} ms) | "
            f"{vs['step_s'] + vs['read_s'] * (SCALE_TETS - 1):.1f} s (the still keeps its "
            f"2M-triangle cap; the read by the points) | <= 1 s | {vs['load']:.1f} |"]
    lines += ["",
             "Reading the rows: on this 2-core machine Mesa's llvmpipe already spreads each "
             "draw over both cores, so a second local worker adds little steady-state "
             "throughput (1.0x to 1.4x across runs here) and loses on wall time (each worker "
             "loads the mesh and slices once, in a cluster started for the run); the 1.6x "
             "goal needs more cores or a GPU per worker. The "
             "animation holds the whole mesh, its edge table and the stack in one process "
             "(the store's brick-wise frame is not used for animations yet), so its peak "
             "RSS grows with the tets: the full scenario would not fit the 8 GB goal. The "
             "per-step estimate at full scale is dominated by drawing about 16x the "
             "triangles with software OpenGL (not measured on a GPU). The viewer's rows are "
             "its GL thread's own times (`slicer view quake-small` adds encoding and the "
             "browser's latency): a new view is sliced from the opened bricks, a new step "
             "of a still view re-interpolates its slices and uploads only the scalars; the "
             "viewer caps a still at 2M triangles, so at full scale a step change grows "
             "with the step's read, and an orbit frame with the tets its bricks open "
             "(scaled by all the tets here: an upper bound).", "",
             "The steps' dtype (10 steps sampled evenly; Blosc zstd level 1, byte shuffle, "
             "chunks of the store's size; error against the float32 field, relative to the "
             "peak over the steps, the scale of a transfer function's range over every "
             "step):", "",
             "| dtype | compressed / raw | bytes a step | max error / peak | max relative "
             "error (values above 1e-3 of the peak) |", "|---|---|---|---|---|"]
    for r in res["rows"]:
        if r["what"] == "dtype":
            lines.append(f"| {r['dtype']} | {r['ratio']:.3f} | {r['bytes_per_step'] / 1e3:.0f} kB "
                         f"| {r['err_abs_rel_peak']:.1e} | {r['err_rel_point']:.1e} |")
    lines += ["", "The store keeps float16: under 60% of float32's compressed bytes, "
              "and a relative error within 2^-11 (4.9e-4) at every value in float16's "
              "normal range (above 6.1e-5 cm/s; smaller ones are within 3e-8 cm/s), far "
              "below one 8-bit colour step of a transfer function. A per-step scaled "
              "int16 is smaller still, but its error is relative to each step's peak: "
              "the quiet parts of a step lose their digits (the last column)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", default="0:800:8", help="the animation's --steps (default "
                                                      "every 8th of 800: 100 frames)")
    p.add_argument("--worker-steps", default="0:800:20",
                   help="the steps of the 1- and 2-worker runs (default 40 frames)")
    p.add_argument("--build-steps", type=int, default=50,
                   help="steps of the fresh build timed (default 50)")
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--regions", type=int, default=32)
    p.add_argument("--quick", action="store_true",
                   help="fewer frames: --steps 0:800:80, --worker-steps 0:800:100, "
                        "--build-steps 10")
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--from-json", action="store_true")
    p.add_argument("--update-docs", action="store_true")
    p.add_argument("--allow-loaded", action="store_true",
                   help="write the docs section even on a loaded machine (it says so)")
    args = p.parse_args(argv)
    if args.quick:
        args.steps, args.worker_steps, args.build_steps = "0:800:80", "0:800:100", 10
    return report(args, argv, "quake", run, markdown, "rows", RESULTS_MD, SECTION)


if __name__ == "__main__":
    raise SystemExit(main())
