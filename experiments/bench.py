"""Performance: slicing, whole frames, memory, and VTK's mappers, in one run.

Per dataset (its registered scene, 512 x 512): slicing per method and backend,
frames by stage through :func:`slicer.render` (CPU and GPU slicing), the peak
memory of a frame, Delta E against the exact reference over a ladder of region
counts, VTK's mappers, and the speed-up at equal quality. What is measured and
how: ``docs/performance.md``.

    python -m experiments.bench                 # writes bench.json, .csv, .md in --out
    python -m experiments.bench --update-docs   # ... and the bench section of results.md
    python -m experiments.bench --quick         # the embedded mesh at 96 x 96 (the test)
    python -m experiments.bench --perspective   # ... with the perspective rows (bench_perspective)
    python -m experiments.bench --kernel        # only the kernel over plane counts
                                                # (experiments/bench_kernel.py)
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import shutil
import tracemalloc
from pathlib import Path
import numpy as np

import slicer
from experiments._util import (RESULTS_MD, ROOT, cached_reference, dataset_scene,
                               frame_seconds, json_default, machine_info, machine_line,
                               median_seconds, timed, update_section, write_csv)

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
STAGES = ("slice", "upload", "draw", "readback", "total")


# ------------------------------------------------------------------ stages
def bench_slicing(mesh, view, field, regions, repeat, brute_budget, rows):
    """Slicing alone: backends and methods side by side."""
    from slicer.slicing import draw_plan, kernel_mesh
    mesh.tet_edges
    kernel_mesh(mesh)  # per-mesh tables, once (excluded, like the edge table)
    zr = slicer.make_regions(mesh, view, regions=regions)
    out = {"regions": regions, "nyquist_regions": slicer.nyquist_count(mesh, view), "runs": {}}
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
            t = timed(lambda: slicer.slice_mesh(mesh, view, zr, field=field, method=method,
                                                backend=backend),
                      reps if method != "brute" else 1)
        except Exception as exc:  # a failing backend is a result of the benchmark
            out["runs"][key] = {"status": "error", "note": f"{type(exc).__name__}: {exc}"}
            continue
        stack = t.result
        out["runs"][key] = {"status": "ok", "median_s": t.median, "min_s": t.min,
                            "times": t.times, "triangles": stack.n_triangles,
                            "vertices": stack.n_vertices}
        if key == "zregion/numpy":
            out["examined"] = stack.stats.examined_pairs
            out["triangles"] = stack.n_triangles
            out["avg_slices_per_tet"] = stack.stats.avg_slices_per_tet
        rows.append(dict(stage="slice", method=method, backend=backend, regions=regions,
                         median_s=t.median, min_s=t.min, triangles=stack.n_triangles))
        del stack, t
    t = timed(lambda: draw_plan(mesh, view, zr), reps)
    out["runs"]["gpu-plan"] = {"status": "ok", "median_s": t.median, "min_s": t.min,
                               "times": t.times, "pairs": t.result.n_pairs,
                               "note": "CPU share of GPU slicing (vertex ranks, draw plan)"}
    rows.append(dict(stage="slice", method="gpu-plan", backend="numpy", regions=regions,
                     median_s=t.median, min_s=t.min))
    base = out["runs"]["zregion/numpy"].get("median_s")
    for k, r in out["runs"].items():
        if r.get("median_s") and base:
            r["ratio_to_numpy"] = r["median_s"] / base
    return out


#: Frame variants: slicing on the CPU (exact per-fragment classification), the
#: same with the corrected LUT (uniform spacing), slicing in a geometry shader.
FRAME_VARIANTS = ("cpu", "cpu+lut", "gpu")


def frame_once(renderer, mesh, view, tf, regions, field, slicing):
    """One frame through the front door, on ``renderer`` (its buffers are reused)."""
    return slicer.render(mesh, view, tf, regions=regions, field=field, renderer=renderer,
                         size=renderer.size, slicing="gpu" if slicing == "gpu" else "cpu",
                         corrected_lut=slicing == "cpu+lut")


def bench_frames(renderer, mesh, view, tf, field, regions, repeat, label, store):
    """Whole frames by stage, CPU and GPU slicing; appends to ``store``."""
    for slicing in FRAME_VARIANTS:
        entry = store.setdefault(slicing, {"runs": []})
        try:
            samples, res = frame_seconds(
                lambda: frame_once(renderer, mesh, view, tf, regions, field, slicing), repeat)
        except Exception as exc:  # e.g. no geometry shaders: a result of the benchmark
            entry["error"] = f"{type(exc).__name__}: {exc}"
            continue
        entry["runs"] += [dict(s, when=label) for s in samples]
        entry["triangles"] = res.n_triangles
    for slicing, entry in store.items():
        if entry["runs"]:
            entry["median"] = median_seconds(entry["runs"], STAGES)
    return store


def bench_memory(renderer, mesh, view, tf, field, regions):
    """Peak traced allocations during one whole frame (CPU slicing)."""
    from slicer.slicing import kernel_mesh
    gc.collect()
    frame_once(renderer, mesh, view, tf, regions, field, "cpu")  # caches and GL buffers exist
    gc.collect()
    tracemalloc.start()
    try:
        frame_once(renderer, mesh, view, tf, regions, field, "cpu")
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    caches = {"edge_table_bytes": int(mesh.edges.nbytes + mesh.tet_edges.nbytes),
              "kernel_arrays_bytes": kernel_mesh(mesh).nbytes}
    return {"frame_peak_bytes": int(peak), "mesh_nbytes": int(mesh.nbytes),
            "ratio": peak / mesh.nbytes, "cached_per_mesh": caches,
            "note": "tracemalloc peak of one frame (stack, upload arrays, temporaries, "
                    "image); the per-mesh edge table and kernel arrays are built once "
                    "before and listed separately; GL driver memory is not traced"}


def bench_quality(renderer, mesh, view, tf, field, ref_image, ladder, repeat, budget, nyquist,
                  max_triangles=MAX_TRIANGLES):
    """Frame time and Delta E against the reference for a ladder of region counts."""
    out = []
    counts = sorted({k for k in ladder if k <= nyquist} | ({nyquist} if nyquist <= max(ladder)
                                                          else set()))
    for k in counts:
        if out and out[-1]["triangles"] * k / out[-1]["regions"] > max_triangles:
            out.append({"regions": k, "skipped": f"predicted > {max_triangles:,} triangles"})
            break
        t = timed(lambda: frame_once(renderer, mesh, view, tf, k, field, "cpu"), repeat)
        d = slicer.compare(ref_image, t.result.image)
        out.append({"regions": k, "nyquist": k == nyquist, "frame_s": t.median, "times": t.times,
                    "triangles": t.result.n_triangles, "delta_e_mean": d.delta_e_mean,
                    "delta_e_p95": d.delta_e_p95, "psnr": d.psnr})
        if t.median > budget:
            break
    return out


def _measured(quality):
    return [q for q in quality if "skipped" not in q]


def bench_peers(mesh, view, tf, field, size, background, peers, repeat, timeout, ref_image):
    from slicer.renderers.peers import render_peer
    out = {}
    for name in peers:
        try:
            r = render_peer(mesh, view, tf, name, size, field=field, background=background,
                            timeout=timeout, repeat=repeat)
        except Exception as exc:  # a peer that fails is a result of the benchmark
            out[name] = {"status": "error", "message": f"{type(exc).__name__}: {exc}"}
            continue
        entry = r.to_dict()
        if r.ok:
            d = slicer.compare(ref_image, r.image)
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
    lines.append(machine_line(m, m["loadavg_start"][0], results.get("loadavg_end", [0])[0]))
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
        if "perspective" in d:
            from experiments.bench_perspective import markdown_dataset
            lines.append(markdown_dataset(name, d["perspective"]))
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


#: The figures of the benchmark (written beside bench.json, copied to docs/img by --update-docs).
FIGURES = ("bench_error_vs_time.png", "bench_frame_stages.png")


def plot_error_vs_time(rows, path):
    """ΔE against frame time: our quality ladder as a line per dataset, each VTK mapper
    as a labelled point (log-log; lower left is better). Returns False without data."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    names = sorted({r["dataset"] for r in rows if r.get("stage") in ("quality", "peer")})
    if not names:
        return False
    fig, axes = plt.subplots(1, len(names), figsize=(4.6 * len(names), 4.0), squeeze=False)
    markers = dict(zip(sorted({r["method"] for r in rows if r.get("stage") == "peer"}), "sD^vP*X"))
    for ax, name in zip(axes[0], names):
        ours = sorted((r for r in rows if r["dataset"] == name and r.get("stage") == "quality"
                       and r.get("delta_e_mean") is not None), key=lambda r: r["regions"])
        ax.plot([r["median_s"] for r in ours], [r["delta_e_mean"] for r in ours], "o-",
                color="C0", label="slicer (planes labelled)")
        for r in ours:
            ax.annotate(f"{r['regions']}", (r["median_s"], r["delta_e_mean"]), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
        for r in rows:
            if (r["dataset"] == name and r.get("stage") == "peer" and r.get("status") == "ok"
                    and r.get("median_s") and r.get("delta_e_mean") is not None):
                ax.plot(r["median_s"], r["delta_e_mean"], markers.get(r["method"], "s"),
                        color="C3", mfc="none", ms=7, label=f"VTK {r['method']}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):                  # plain numbers, no minor labels
            axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("frame time (s)")
        ax.set_ylabel("mean ΔE vs the exact reference (foreground)")
        ax.set_title(name, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def plot_frame_stages(results, path):
    """A stacked bar of a frame's stages (slice, upload, draw, read-back) per dataset and
    slicing device. Returns False without data."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    bars = [(f"{name}\n{s}", e["median"]) for name, d in results.get("datasets", {}).items()
            for s, e in d.get("frames", {}).items() if "median" in e]
    if not bars:
        return False
    fig, ax = plt.subplots(figsize=(1.2 * len(bars) + 2.5, 3.8))
    bottom = np.zeros(len(bars))
    for i, stage in enumerate(STAGES[:-1]):
        v = np.array([m[stage] * 1e3 for _, m in bars])
        ax.bar(range(len(bars)), v, bottom=bottom, color=f"C{i}", label=stage)
        bottom += v
    ax.set_xticks(range(len(bars)), [b for b, _ in bars], fontsize=8)
    ax.set_ylabel("ms (median frame)")
    ax.set_title("where a frame's time goes", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def write_outputs(results, rows, out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(results, indent=1, default=json_default))
    write_csv(out / "bench.csv", rows, CSV_COLUMNS)
    plot_error_vs_time(rows, out / FIGURES[0])
    plot_frame_stages(results, out / FIGURES[1])
    (out / "bench.md").write_text(markdown(results))


def update_docs(out, load=None, allow_loaded=False):
    """``bench.md`` into docs/results.md, between the ``bench`` markers (refused when
    ``load``, the load average before the run, is above the threshold)."""
    text = (Path(out) / "bench.md").read_text()
    img = RESULTS_MD.parent / "img"
    for f, alt in zip(FIGURES, ("ΔE against frame time, ours and each VTK mapper",
                                "a frame's stages")):
        if (Path(out) / f).is_file():
            img.mkdir(exist_ok=True)
            shutil.copyfile(Path(out) / f, img / f)
            text += f"\n![{alt}](img/{f})\n"
    update_section(RESULTS_MD, "bench", text,
                   raw=[Path(out) / "bench.json", Path(out) / "bench.csv"],
                   load=load, allow_loaded=allow_loaded)


def run_kernel(args):
    """The kernel over plane counts (:mod:`experiments.bench_kernel`); with
    ``--update-docs`` into docs/results.md and docs/performance.md (markers
    ``bench-kernel``)."""
    from experiments import bench_kernel
    machine = machine_info()
    datasets = tuple(args.datasets.split(",")) if args.datasets else bench_kernel.DATASETS
    counts = tuple(c if c == "nyquist" else int(c) for c in args.kernel_counts.split(","))
    kernel = bench_kernel.run(datasets, counts, args.repeat, args.max_stack_gb,
                              args.kernel_jax_up_to)
    line = machine_line(machine, machine["loadavg"][0], os.getloadavg()[0])
    text = bench_kernel.write(kernel, args.out, line)
    print(f"wrote {Path(args.out) / 'bench_kernel.json'}, bench_kernel.md")
    if args.update_docs:
        import shutil
        img = ROOT / "docs" / "img" / bench_kernel.FIGURE
        shutil.copyfile(Path(args.out) / bench_kernel.FIGURE, img)
        text = text.rstrip("\n") + (f"\n\n![Yagel / z-region and z-region / floor over plane "
                                    f"counts](img/{bench_kernel.FIGURE})\n")
        for path in (RESULTS_MD, ROOT / "docs" / "performance.md"):
            update_section(path, "bench-kernel", text, raw=[Path(args.out) / "bench_kernel.json"])
        print("updated docs/results.md and docs/performance.md")
    return kernel


# ------------------------------------------------------------------ main
def run(args):
    from slicer.renderers.gl import Renderer
    cfg = dict(datasets=tuple(args.datasets.split(",")) if args.datasets else DATASETS,
               size=tuple(args.size), repeat=args.repeat,
               peers=tuple(p for p in args.peers.split(",") if p) if args.peers is not None
               else None, ladder=tuple(args.ladder), ladder_budget=args.ladder_budget,
               brute_budget=args.brute_budget)
    if args.quick:
        cfg.update(QUICK)
    if cfg["peers"] is None:
        from slicer.renderers.peers import PEERS
        cfg["peers"] = PEERS
    machine = machine_info()
    machine["loadavg_start"] = machine.pop("loadavg")
    results = {"machine": machine, "config": {k: list(v) if isinstance(v, tuple) else v
                                                for k, v in cfg.items()}, "datasets": {}}
    rows = []
    renderer = Renderer(cfg["size"])
    for name in cfg["datasets"]:
        print(f"== {name}", flush=True)
        try:
            ds = dataset_scene(name)
        except slicer.DatasetError as exc:
            results["datasets"][name] = {"error": f"{type(exc).__name__}: {exc}"}
            print(f"   skipped: {exc}", flush=True)
            continue
        mesh, view, tf, field = ds.mesh, ds.view, ds.tf, ds.field
        del ds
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
        frames = bench_frames(renderer, mesh, view, tf, field, args.regions, cfg["repeat"],
                              "before peers", {})
        d["memory"] = bench_memory(renderer, mesh, view, tf, field, args.regions)
        print(f"   memory: frame peak {d['memory']['frame_peak_bytes'] / 1e6:.1f} MB = "
              f"{d['memory']['ratio']:.2f} x mesh arrays", flush=True)
        background = (0.0, 0.0, 0.0)
        if name in QUALITY_DATASETS or args.all_quality:
            try:
                ref = cached_reference(mesh, view, tf, cfg["size"], field=field, name=name)
                ref_img = ref.image
                d.update(reference_s=ref.seconds["total"], reference_cached=ref.meta["cached"])
                d["quality"] = bench_quality(renderer, mesh, view, tf, field, ref_img,
                                             cfg["ladder"], min(cfg["repeat"], 3),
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
            except slicer.SlicerError as exc:
                d["quality_error"] = f"{type(exc).__name__}: {exc}"
                print(f"   quality not measured: {exc}", flush=True)
        frames = bench_frames(renderer, mesh, view, tf, field, args.regions, cfg["repeat"],
                              "after peers", frames)
        d["frames"] = frames
        for s, e in frames.items():
            if "median" in e:
                md = e["median"]
                print(f"   frame ({s} slicing): " + ", ".join(
                    f"{k} {md[k] * 1e3:.1f}" for k in STAGES) + " ms", flush=True)
                rows.append(dict(dataset=name, stage="frame", slicing=s, regions=args.regions,
                                 median_s=md["total"], triangles=e.get("triangles"),
                                 status="ok"))
        if args.perspective and name in QUALITY_DATASETS:
            from experiments import bench_perspective
            d["perspective"] = bench_perspective.measure(renderer, name, dict(
                cfg, ladder=bench_perspective.LADDER, regions=args.regions,
                peer_timeout=args.peer_timeout))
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
        update_docs(args.out, load=machine["loadavg_start"], allow_loaded=args.allow_loaded)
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
    p.add_argument("--perspective", action="store_true",
                   help="also the perspective rows of the quality datasets "
                        "(experiments.bench_perspective)")
    p.add_argument("--out", default=str(ROOT / "experiments" / "results"))
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true")
    p.add_argument("--kernel", action="store_true",
                   help="only the slicing kernel over plane counts (z-region, Yagel, floor)")
    p.add_argument("--kernel-counts", default="32,100,1000,nyquist",
                   help="plane counts of --kernel (comma-separated; 'nyquist')")
    p.add_argument("--kernel-jax-up-to", type=int, default=1000,
                   help="--kernel: time backend='jax' up to this many planes (0: never)")
    p.add_argument("--max-stack-gb", type=float, default=4.0,
                   help="--kernel: skip stacks predicted larger (then the largest that fits)")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    return run_kernel(args) if args.kernel else run(args)


if __name__ == "__main__":
    main()
