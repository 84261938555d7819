"""Performance: slicing, whole frames, memory, and VTK's mappers, in one run.

``python -m experiments.bench`` measures, per dataset (its registered default
view and transfer function, 512 x 512):

1. **slicing** at ``--regions`` (32): :func:`slicer.slice_mesh` per backend
   (``numpy``, ``jax``) and method (``zregion``, ``yagel``, and ``brute`` where
   predicted under ``--brute-budget``), plus the CPU share of GPU slicing
   (:func:`slicer.slicing.draw_plan`); the Nyquist count;
2. **frames**: :meth:`slicer.render.Renderer.render` by stage (``slice``,
   ``upload``, ``draw``, ``readback``, ``total``) with slicing on the CPU and
   on the GPU (geometry shader), and the triangles drawn;
3. **memory**: the peak of Python and NumPy allocations during one whole frame
   (``tracemalloc``: the stack, its upload copies and all temporaries; the GL
   driver's own buffers are not counted), against ``TetMesh.nbytes``;
4. **quality**: the exact reference (:mod:`slicer.reference`, cached under
   ``--out/cache``) and, for a ladder of region counts, the frame time and the
   CIEDE2000 Delta E (mean, p95) of our image against it;
5. **peers**: VTK's unstructured-grid mappers (:mod:`slicer.peers`, each in a
   subprocess with a timeout; crashes and timeouts are results), their median
   frame times and Delta E against the same reference;
6. **ratios**, printed explicitly: each peer's frame time over ours at the
   smallest region count whose mean Delta E is no worse than that peer's.

Timings are medians of ``--repeat`` runs after a warm-up run (excluded); our
frames are measured before *and* after the peers and pooled, because the
machine is shared. Outputs in ``--out`` (default ``experiments/results``):
``bench.json`` (everything, with the machine and library versions),
``bench.csv`` (one row per measurement), ``bench.md`` (the tables);
``--update-docs`` writes ``bench.md`` into ``docs/results.md`` between the
``bench`` markers. ``--quick`` (the tests): the embedded default mesh at
96 x 96, two runs, no peers, in well under a minute.
"""

from __future__ import annotations

import argparse
import csv
import gc
import hashlib
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATASETS = ("bluntfin", "spx", "big")
#: Datasets whose reference and peers are run (big: slicing, frames, memory only).
QUALITY_DATASETS = ("bluntfin", "spx", "default")
LADDER = (8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096)
#: The quality ladder stops before a stack predicted to exceed this many triangles.
MAX_TRIANGLES = 12_000_000
#: The issue's targets (Blunt fin; ``big`` for the last two).
TARGETS = {"slice_s": 0.015, "frame_s": 0.100, "peer_speedup": 5.0, "big_frame_s": 0.5,
           "big_memory_ratio": 3.0}
QUICK = dict(datasets=("default",), size=(96, 96), repeat=2, peers=(), ladder=(16, 32, 64),
             ladder_budget=20.0, brute_budget=2.0)


# ------------------------------------------------------------------ helpers
def median(xs):
    return float(statistics.median(xs)) if xs else None


def timed(fn, repeat, warmup=1):
    """(median, all times, last result) of ``fn()`` after ``warmup`` runs."""
    out = None
    for _ in range(warmup):
        out = None
        out = fn()
    times = []
    for _ in range(max(1, repeat)):
        out = None
        gc.collect()
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return median(times), times, out


def versions():
    out = {"python": platform.python_version(), "numpy": np.__version__}
    for name in ("jax", "moderngl", "vtk", "pyvista", "colour"):
        try:
            mod = __import__(name)
            out[name] = getattr(mod, "__version__", None) or getattr(mod, "VERSION", None)
        except Exception as exc:  # pragma: no cover
            out[name] = f"unavailable ({type(exc).__name__})"
    return out


def machine():
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=ROOT, timeout=10).stdout.strip() or None
    except Exception:  # pragma: no cover
        rev = None
    gl = None
    try:
        from slicer.render.gl import context_info
        gl = context_info()
    except Exception as exc:
        gl = {"error": f"{type(exc).__name__}: {exc}"}
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "gpu": "none lent to this task: OpenGL is Mesa's llvmpipe (software)",
            "gl": gl, "git": rev, "loadavg_start": list(os.getloadavg()),
            "versions": versions()}


def load_scene(name, size):
    """Mesh, view and transfer function of a dataset (its registered defaults)."""
    import slicer
    from slicer.scene import dataset_defaults
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # dropped degenerate cells are reported by `info`
        mesh = slicer.load_mesh(name)
        scene = dataset_defaults(name)
        view, tf = scene.make_view(mesh), scene.make_tf(mesh)
    if tf.range is None:
        tf = tf.with_range(*mesh.field_range(scene.field))
    return mesh, view, tf, scene.field


# ------------------------------------------------------------------ stages
def bench_slicing(mesh, view, field, regions, repeat, brute_budget, rows):
    """Slicing alone: backends and methods side by side."""
    from slicer import slice_mesh
    from slicer.slicing import draw_plan, mesh_arrays
    from slicer.spacing import make_regions, nyquist_count
    mesh.tet_edges
    mesh_arrays(mesh)  # per-mesh tables, once (excluded, like the edge table)
    zr = make_regions(mesh, view, regions=regions)
    out = {"regions": regions, "nyquist_regions": nyquist_count(mesh, view), "runs": {}}
    cases = [("zregion", "numpy"), ("zregion", "jax"), ("yagel", "numpy"), ("brute", "numpy")]
    reps = 2 * repeat + 1
    for method, backend in cases:
        key = f"{method}/{backend}"
        if method == "brute":
            base = out["runs"].get("zregion/numpy", {}).get("median_s") or 0.01
            # brute force examines every tet against every plane
            predicted = base * regions * mesh.n_tets / max(out["examined"], 1) * 3
            if predicted > brute_budget:
                out["runs"][key] = {"status": "skipped",
                                    "note": f"predicted {predicted:.0f} s > {brute_budget} s"}
                continue
        try:
            med, times, stack = timed(lambda: slice_mesh(mesh, view, zr, field=field,
                                                         method=method, backend=backend),
                                      reps if method != "brute" else 1)
        except Exception as exc:
            out["runs"][key] = {"status": "error", "note": f"{type(exc).__name__}: {exc}"}
            continue
        out["runs"][key] = {"status": "ok", "median_s": med, "min_s": min(times),
                            "times": times, "triangles": stack.n_triangles,
                            "vertices": stack.n_vertices}
        if key == "zregion/numpy":
            out["examined"] = stack.stats.examined_pairs
            out["triangles"] = stack.n_triangles
            out["avg_slices_per_tet"] = stack.stats.avg_slices_per_tet
        rows.append(dict(stage="slice", method=method, backend=backend, regions=regions,
                         median_s=med, min_s=min(times), triangles=stack.n_triangles))
        del stack
    med, times, plan = timed(lambda: draw_plan(mesh, view, zr), reps)
    out["runs"]["gpu-plan"] = {"status": "ok", "median_s": med, "min_s": min(times),
                               "times": times, "pairs": plan.n_pairs,
                               "note": "CPU share of GPU slicing (vertex ranks, draw plan)"}
    rows.append(dict(stage="slice", method="gpu-plan", backend="numpy", regions=regions,
                     median_s=med, min_s=min(times)))
    base = out["runs"]["zregion/numpy"].get("median_s")
    for k, r in out["runs"].items():
        if r.get("median_s") and base:
            r["ratio_to_numpy"] = r["median_s"] / base
    return out


#: Frame variants: slicing on the CPU (exact per-fragment classification), the
#: same with the corrected LUT (uniform spacing), slicing in a geometry shader.
FRAME_VARIANTS = ("cpu", "cpu+lut", "gpu")


def frame_once(renderer, mesh, view, regions, tf, field, slicing):
    res = renderer.render(mesh, view, regions, tf, field=field,
                          slicing="gpu" if slicing == "gpu" else "cpu",
                          corrected_lut=slicing == "cpu+lut")
    return res


def bench_frames(renderer, mesh, view, field, tf, regions, repeat, label, store):
    """Whole frames by stage, CPU and GPU slicing; appends to ``store``."""
    for slicing in FRAME_VARIANTS:
        entry = store.setdefault(slicing, {"runs": []})
        try:
            frame_once(renderer, mesh, view, regions, tf, field, slicing)  # warm-up
            for _ in range(repeat):
                gc.collect()
                res = frame_once(renderer, mesh, view, regions, tf, field, slicing)
                entry["runs"].append(dict(res.seconds, when=label))
                entry["triangles"] = res.n_triangles
        except Exception as exc:
            entry["error"] = f"{type(exc).__name__}: {exc}"
    for slicing, entry in store.items():
        if entry["runs"]:
            entry["median"] = {k: median([r[k] for r in entry["runs"]])
                               for k in ("slice", "upload", "draw", "readback", "total")}
    return store


def bench_memory(renderer, mesh, view, field, tf, regions):
    """Peak traced allocations during one whole frame (CPU slicing)."""
    gc.collect()
    frame_once(renderer, mesh, view, regions, tf, field, "cpu")  # caches and GL buffers exist
    gc.collect()
    tracemalloc.start()
    try:
        frame_once(renderer, mesh, view, regions, tf, field, "cpu")
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    from slicer.slicing import mesh_arrays
    caches = {"edge_table_bytes": int(mesh.edges.nbytes + mesh.tet_edges.nbytes),
              "kernel_arrays_bytes": mesh_arrays(mesh)["nbytes"]}
    return {"frame_peak_bytes": int(peak), "mesh_nbytes": int(mesh.nbytes),
            "ratio": peak / mesh.nbytes, "cached_per_mesh": caches,
            "note": "tracemalloc peak of one frame (stack, upload arrays, temporaries, "
                    "image); the per-mesh edge table and kernel arrays are built once "
                    "before and listed separately; GL driver memory is not traced"}


def reference_image(mesh, view, tf, field, size, cache_dir, name):
    """The exact reference (slicer.reference), cached on disk by scene."""
    from slicer.render.reference import render_reference
    key = json.dumps([name, mesh.n_tets, mesh.n_points, field, view.to_dict(),
                      tf.to_dict() if hasattr(tf, "to_dict") else repr(tf), list(size)],
                     sort_keys=True, default=str)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    path = Path(cache_dir) / f"reference_{name}_{digest}.npz"
    if path.exists():
        with np.load(path) as z:
            return z["rgba"], float(z["seconds"]), True
    t = time.perf_counter()
    res = render_reference(mesh, view, tf, size, field=field, progress=sys.stderr.isatty())
    sec = time.perf_counter() - t
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, rgba=res.rgba, seconds=sec)
    return res.rgba, sec, False


def image_of(rgba, background):
    from slicer.render.image import over_background
    return np.clip(over_background(np.asarray(rgba, np.float64), background), 0.0, 1.0)


def bench_quality(renderer, mesh, view, field, tf, ref_image, background, ladder, repeat,
                  budget, nyquist, max_triangles=MAX_TRIANGLES):
    """Frame time and Delta E against the reference for a ladder of region counts."""
    from slicer.metrics import compare
    out = []
    counts = sorted({k for k in ladder if k <= nyquist} | ({nyquist} if nyquist <= max(ladder)
                                                          else set()))
    for k in counts:
        if out and out[-1]["triangles"] * k / out[-1]["regions"] > max_triangles:
            out.append({"regions": k, "skipped": f"predicted > {max_triangles:,} triangles"})
            break
        med, times, res = timed(lambda: frame_once(renderer, mesh, view, k, tf, field, "cpu"),
                                repeat)
        d = compare(ref_image, image_of(res.rgba, background))
        out.append({"regions": k, "nyquist": k == nyquist, "frame_s": med, "times": times,
                    "triangles": res.n_triangles, "delta_e_mean": d.delta_e_mean,
                    "delta_e_p95": d.delta_e_p95, "psnr": d.psnr})
        if med > budget:
            break
    return out


def _measured(quality):
    return [q for q in quality if "skipped" not in q]


def bench_peers(mesh, view, tf, field, size, background, peers, repeat, timeout, ref_image):
    from slicer.metrics import compare
    from slicer.render.peers import render_peer
    out = {}
    for name in peers:
        try:
            r = render_peer(mesh, view, tf, name, size, field=field, background=background,
                            timeout=timeout, repeat=repeat)
        except Exception as exc:
            out[name] = {"status": "error", "message": f"{type(exc).__name__}: {exc}"}
            continue
        entry = r.to_dict()
        if r.ok:
            d = compare(ref_image, r.image)
            entry.update(delta_e_mean=d.delta_e_mean, delta_e_p95=d.delta_e_p95, psnr=d.psnr,
                         frame_s=r.seconds.get("median"))
        out[name] = entry
    return out


def ratios(quality, peers, frames):
    """Each ok peer's frame time over ours at the smallest count no worse in Delta E."""
    out = {}
    for name, p in peers.items():
        if p.get("status") != "ok" or p.get("frame_s") is None:
            continue
        match = next((q for q in _measured(quality) if q["delta_e_mean"] <= p["delta_e_mean"]),
                     None)
        r = {"peer_frame_s": p["frame_s"], "peer_delta_e_mean": p["delta_e_mean"]}
        if match is None:
            r.update(matched_regions=None, note="no region count in the ladder reaches the "
                                                "peer's Delta E")
        else:
            r.update(matched_regions=match["regions"], our_frame_s=match["frame_s"],
                     our_delta_e_mean=match["delta_e_mean"],
                     speedup=p["frame_s"] / match["frame_s"])
        cpu = frames.get("cpu", {}).get("median")
        if cpu:
            r["speedup_at_default_regions"] = p["frame_s"] / cpu["total"]
        out[name] = r
    return out


# ------------------------------------------------------------------ tables
def fmt_s(x, unit="ms"):
    if x is None:
        return "–"
    return f"{x * 1e3:.1f}" if unit == "ms" else f"{x:.3f}"


def markdown(results):
    lines = []
    m = results["machine"]
    lines.append(f"Machine: {m['cpu']}, {m['cores']} cores, "
                 f"{(m.get('gl') or {}).get('GL_RENDERER', 'no GL')}; no GPU lent to this task. "
                 f"Load average {m['loadavg_start'][0]:.1f} at the start, "
                 f"{results.get('loadavg_end', [0])[0]:.1f} at the end. git {m.get('git')}. "
                 f"Versions: " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()) + ".")
    lines.append("")
    lines.append("### Targets")
    lines.append("")
    lines.append("| target | measured | met |")
    lines.append("|---|---|---|")
    for t in results["targets"]:
        lines.append(f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else 'no'} |")
    for name, d in results["datasets"].items():
        if "error" in d:
            lines += ["", f"### {name}", "", f"Not measured: {d['error']}"]
            continue
        lines += ["", f"### {name}: {d['n_tets']:,} tets, {d['size'][0]}x{d['size'][1]}, "
                      f"{d['slicing']['regions']} regions (Nyquist count "
                      f"{d['slicing']['nyquist_regions']:,})", ""]
        lines.append("Slicing alone (median of runs after a warm-up):")
        lines.append("")
        lines.append("| method / backend | median ms | min ms | triangles | time / numpy z-region |")
        lines.append("|---|---|---|---|---|")
        for k, r in d["slicing"]["runs"].items():
            if r.get("status") != "ok":
                lines.append(f"| {k} | {r.get('status')}: {r.get('note', '')} | | | |")
                continue
            count = (f"{r['triangles']:,}" if "triangles" in r else
                     f"({r.get('pairs', 0):,} tet-plane pairs)")
            lines.append(f"| {k} | {fmt_s(r['median_s'])} | {fmt_s(r['min_s'])} | {count} | "
                         f"{r.get('ratio_to_numpy', 1.0):.2f} |")
        lines += ["", "Whole frame by stage (ms, medians):", ""]
        lines.append("| slicing | slice | upload | draw | read-back | total | triangles |")
        lines.append("|---|---|---|---|---|---|---|")
        for s, e in d["frames"].items():
            if "median" not in e:
                lines.append(f"| {s} | {e.get('error', 'not measured')} | | | | | |")
                continue
            md = e["median"]
            lines.append(f"| {s} | " + " | ".join(fmt_s(md[k]) for k in
                                                  ("slice", "upload", "draw", "readback",
                                                   "total")) + f" | {e.get('triangles', 0):,} |")
        mem = d.get("memory")
        if mem:
            lines += ["", f"Peak traced memory of one frame: {mem['frame_peak_bytes'] / 1e6:.1f} MB"
                          f" = {mem['ratio']:.2f} x the mesh's arrays "
                          f"({mem['mesh_nbytes'] / 1e6:.1f} MB); built once per mesh: edge "
                          f"table {mem['cached_per_mesh']['edge_table_bytes'] / 1e6:.1f} MB, "
                          f"kernel arrays {mem['cached_per_mesh']['kernel_arrays_bytes'] / 1e6:.1f}"
                          " MB."]
        q = d.get("quality")
        if q:
            lines += ["", f"Quality against the exact reference "
                          f"({'cached' if d.get('reference_cached') else 'computed'}, "
                          f"{d.get('reference_s', 0):.0f} s to compute):", ""]
            lines.append("| regions | frame s | ΔE mean | ΔE p95 | triangles |")
            lines.append("|---|---|---|---|---|")
            for r in q:
                if "skipped" in r:
                    lines.append(f"| {r['regions']} | skipped: {r['skipped']} | | | |")
                    continue
                lines.append(f"| {r['regions']}{' (Nyquist)' if r['nyquist'] else ''} | "
                             f"{r['frame_s']:.3f} | {r['delta_e_mean']:.2f} | "
                             f"{r['delta_e_p95']:.2f} | {r['triangles']:,} |")
        p = d.get("peers")
        if p:
            lines += ["", "VTK's mappers (same scene, each in a subprocess):", ""]
            lines.append("| mapper | status | frame s (median) | ΔE mean | ΔE p95 | "
                         "our regions at ≤ ΔE | our frame s | speed-up |")
            lines.append("|---|---|---|---|---|---|---|---|")
            for name, e in p.items():
                r = d.get("ratios", {}).get(name, {})
                if e.get("status") != "ok":
                    lines.append(f"| {name} | {e.get('status')} ({e.get('message', '')[:60]}) "
                                 "| | | | | | |")
                    continue
                lines.append(f"| {name} | ok | {e['frame_s']:.3f} | {e['delta_e_mean']:.2f} | "
                             f"{e['delta_e_p95']:.2f} | {r.get('matched_regions') or 'none'} | "
                             f"{fmt_s(r.get('our_frame_s'), 's')} | "
                             + (f"{r['speedup']:.1f}x" if r.get("speedup") else "–") + " |")
    return "\n".join(lines) + "\n"


def target_rows(results):
    rows = []
    d = results["datasets"].get("bluntfin")
    if d and "slicing" in d:
        s = d["slicing"]["runs"].get("zregion/numpy", {})
        v = s.get("median_s")
        rows.append(dict(target="Blunt fin slicing alone, 32 regions <= 15 ms",
                         measured=f"{fmt_s(v)} ms (numpy; jax "
                                  f"{fmt_s(d['slicing']['runs'].get('zregion/jax', {}).get('median_s'))} ms)",
                         met=bool(v is not None and v <= TARGETS["slice_s"])))
        best = min((e["median"]["total"] for e in d["frames"].values() if "median" in e),
                   default=None)
        rows.append(dict(target="Blunt fin whole frame, 32 regions <= 100 ms",
                         measured=f"{fmt_s(best)} ms (best of CPU/GPU slicing)",
                         met=bool(best is not None and best <= TARGETS["frame_s"])))
        rs = d.get("ratios", {})
        if rs:
            fastest = min(rs, key=lambda k: rs[k]["peer_frame_s"])
            sp = rs[fastest].get("speedup")
            rows.append(dict(target=">= 5x faster than the fastest VTK mapper at <= its ΔE",
                             measured=(f"{sp:.1f}x vs {fastest} at {rs[fastest]['matched_regions']}"
                                       " regions" if sp else f"{fastest}: "
                                       f"{rs[fastest].get('note')}"),
                             met=bool(sp is not None and sp >= TARGETS["peer_speedup"])))
    b = results["datasets"].get("big")
    if b and "frames" in b:
        best = min((e["median"]["total"] for e in b["frames"].values() if "median" in e),
                   default=None)
        rows.append(dict(target="big whole frame, 32 regions <= 0.5 s",
                         measured=f"{fmt_s(best, 's')} s", met=bool(best and best <= 0.5)))
        mem = b.get("memory")
        if mem:
            rows.append(dict(target="big peak memory <= 3x the mesh's arrays",
                             measured=f"{mem['ratio']:.2f}x", met=mem["ratio"] <= 3.0))
    return rows


CSV_COLUMNS = ("dataset", "stage", "method", "backend", "slicing", "regions", "median_s",
               "min_s", "triangles", "delta_e_mean", "delta_e_p95", "status")


def write_outputs(results, rows, out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(results, indent=1, default=str))
    with open(out / "bench.csv", "w", newline="") as f:
        w = csv.DictWriter(f, CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    (out / "bench.md").write_text(markdown(results))


def update_docs(out):
    doc = ROOT / "docs" / "results.md"
    text = doc.read_text()
    begin, end = "<!-- bench:begin -->", "<!-- bench:end -->"
    body = (Path(out) / "bench.md").read_text()
    if begin in text and end in text:
        a, b = text.index(begin) + len(begin), text.index(end)
        text = text[:a] + "\n" + body + text[b:]
    else:
        head = "## Performance against VTK's mappers"
        if head not in text:
            raise SystemExit(f"bench: {doc} has no section '{head}'")
        a = text.index(head) + len(head)
        nxt = text.find("\n## ", a)
        nxt = len(text) if nxt < 0 else nxt
        section = ("\n\nCommand: `python -m experiments.bench --update-docs` (outputs under "
                   "`experiments/results/`: `bench.json`, `bench.csv`, `bench.md`). How the "
                   "numbers are taken and what they mean: [performance.md](performance.md).\n\n"
                   f"{begin}\n{body}{end}\n")
        text = text[:a] + section + text[nxt:]
    doc.write_text(text)


# ------------------------------------------------------------------ main
def run(args):
    from slicer.render.gl import Renderer
    cfg = dict(datasets=tuple(args.datasets.split(",")) if args.datasets else DATASETS,
               size=tuple(args.size), repeat=args.repeat,
               peers=tuple(p for p in args.peers.split(",") if p) if args.peers is not None
               else None, ladder=tuple(args.ladder), ladder_budget=args.ladder_budget,
               brute_budget=args.brute_budget)
    if args.quick:
        cfg.update(QUICK)
    if cfg["peers"] is None:
        from slicer.render.peers import PEERS
        cfg["peers"] = PEERS
    results = {"machine": machine(), "config": {k: list(v) if isinstance(v, tuple) else v
                                                for k, v in cfg.items()}, "datasets": {}}
    rows = []
    renderer = Renderer(cfg["size"])
    for name in cfg["datasets"]:
        print(f"== {name}", flush=True)
        try:
            mesh, view, tf, field = load_scene(name, cfg["size"])
        except Exception as exc:
            results["datasets"][name] = {"error": f"{type(exc).__name__}: {exc}"}
            print(f"   skipped: {exc}", flush=True)
            continue
        d = results["datasets"][name] = {"n_tets": mesh.n_tets, "n_points": mesh.n_points,
                                         "mesh_nbytes": mesh.nbytes, "size": cfg["size"],
                                         "view": view.to_dict(), "field": field}
        slice_rows = []
        d["slicing"] = bench_slicing(mesh, view, field, args.regions, cfg["repeat"],
                                     cfg["brute_budget"], slice_rows)
        for r in slice_rows:
            rows.append(dict(r, dataset=name, status="ok"))
        for k, r in d["slicing"]["runs"].items():
            print(f"   slice {k:16s} " + (f"{r['median_s'] * 1e3:8.1f} ms  "
                                          f"(x{r.get('ratio_to_numpy', 1):.2f} numpy)"
                                          if r.get("median_s") else r.get("status", "")),
                  flush=True)
        frames = bench_frames(renderer, mesh, view, field, tf, args.regions, cfg["repeat"],
                              "before peers", {})
        d["memory"] = bench_memory(renderer, mesh, view, field, tf, args.regions)
        print(f"   memory: frame peak {d['memory']['frame_peak_bytes'] / 1e6:.1f} MB = "
              f"{d['memory']['ratio']:.2f} x mesh arrays", flush=True)
        background = (0.0, 0.0, 0.0)
        if name in QUALITY_DATASETS or args.all_quality:
            try:
                ref, ref_s, cached = reference_image(mesh, view, tf, field, cfg["size"],
                                                     Path(args.out) / "cache", name)
                ref_img = image_of(ref, background)
                d.update(reference_s=ref_s, reference_cached=cached)
                d["quality"] = bench_quality(renderer, mesh, view, field, tf, ref_img,
                                             background, cfg["ladder"], min(cfg["repeat"], 3),
                                             cfg["ladder_budget"],
                                             d["slicing"]["nyquist_regions"])
                for q in _measured(d["quality"]):
                    print(f"   {q['regions']:6d} regions: frame {q['frame_s']:.3f} s, "
                          f"dE mean {q['delta_e_mean']:.2f}", flush=True)
                    rows.append(dict(dataset=name, stage="quality", slicing="cpu",
                                     regions=q["regions"], median_s=q["frame_s"],
                                     triangles=q["triangles"], delta_e_mean=q["delta_e_mean"],
                                     delta_e_p95=q["delta_e_p95"], status="ok"))
                if cfg["peers"]:
                    d["peers"] = bench_peers(mesh, view, tf, field, cfg["size"], background,
                                             cfg["peers"], cfg["repeat"], args.peer_timeout,
                                             ref_img)
                    for pn, e in d["peers"].items():
                        print(f"   peer {pn:22s} {e.get('status')}" + (
                            f": {e['frame_s']:.3f} s, dE mean {e['delta_e_mean']:.2f}"
                            if e.get("status") == "ok" else f" {e.get('message', '')[:80]}"),
                            flush=True)
                        rows.append(dict(dataset=name, stage="peer", method=pn,
                                         median_s=e.get("frame_s"),
                                         delta_e_mean=e.get("delta_e_mean"),
                                         delta_e_p95=e.get("delta_e_p95"),
                                         status=e.get("status")))
            except Exception as exc:
                d["quality_error"] = f"{type(exc).__name__}: {exc}"
                print(f"   quality not measured: {exc}", flush=True)
        frames = bench_frames(renderer, mesh, view, field, tf, args.regions, cfg["repeat"],
                              "after peers", frames)
        d["frames"] = frames
        for s, e in frames.items():
            if "median" in e:
                md = e["median"]
                print(f"   frame ({s} slicing): " + ", ".join(
                    f"{k} {md[k] * 1e3:.1f}" for k in ("slice", "upload", "draw", "readback",
                                                        "total")) + " ms", flush=True)
                rows.append(dict(dataset=name, stage="frame", slicing=s, regions=args.regions,
                                 median_s=md["total"], triangles=e.get("triangles"),
                                 status="ok"))
        if d.get("peers") and d.get("quality"):
            d["ratios"] = ratios(d["quality"], d["peers"], frames)
            for pn, r in d["ratios"].items():
                if r.get("speedup"):
                    print(f"   RATIO {pn}: {r['peer_frame_s']:.3f} s / ours "
                          f"{r['our_frame_s']:.3f} s at {r['matched_regions']} regions "
                          f"(dE {r['our_delta_e_mean']:.2f} <= {r['peer_delta_e_mean']:.2f}) "
                          f"= {r['speedup']:.1f}x", flush=True)
                else:
                    print(f"   RATIO {pn}: {r.get('note')}", flush=True)
        del mesh
        gc.collect()
    renderer.release()
    results["loadavg_end"] = list(os.getloadavg())
    results["targets"] = target_rows(results)
    write_outputs(results, rows, args.out)
    for t in results["targets"]:
        print(f"TARGET {t['target']}: {t['measured']} -> {'met' if t['met'] else 'NOT met'}")
    print(f"wrote {Path(args.out) / 'bench.json'}, bench.csv, bench.md")
    if args.update_docs:
        update_docs(args.out)
        print("updated docs/results.md")
    return results


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.bench", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="default mesh, 96x96, no peers")
    p.add_argument("--datasets", help=f"comma-separated (default {','.join(DATASETS)})")
    p.add_argument("--size", type=int, nargs=2, default=(512, 512), metavar=("W", "H"))
    p.add_argument("--regions", type=int, default=32, help="region count of the targets")
    p.add_argument("--repeat", type=int, default=5, help="timed runs per measurement")
    p.add_argument("--peers", help="comma-separated VTK peers (default: all; '' for none)")
    p.add_argument("--peer-timeout", type=float, default=180.0, help="seconds per peer")
    p.add_argument("--ladder", type=int, nargs="+", default=LADDER,
                   help="region counts of the quality ladder")
    p.add_argument("--ladder-budget", type=float, default=30.0,
                   help="stop the ladder after a frame slower than this (s)")
    p.add_argument("--brute-budget", type=float, default=20.0,
                   help="skip brute force when predicted slower than this (s)")
    p.add_argument("--all-quality", action="store_true",
                   help="reference and peers for every dataset (also big)")
    p.add_argument("--out", default=str(ROOT / "experiments" / "results"))
    p.add_argument("--update-docs", action="store_true")
    return p.parse_args(argv)


def main(argv=None):
    return run(parse_args(argv))


if __name__ == "__main__":
    main()
