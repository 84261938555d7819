"""The slicing kernel over plane counts: z-regions against Yagel et al. and the
memory-bandwidth floor, measured side by side in one run.

``python -m experiments.bench --kernel`` (what it measures and why:
``docs/performance.md``, "The z-region kernel"). Per dataset, with the view
``slicer slice`` uses (``View.default``: down -z) and 32, 100, 1,000 and the
Nyquist number of planes: ``slice_mesh`` with ``method="zregion"`` and
``method="yagel"`` (the same call as ``slicer slice --method ...``, projection
included, fresh output pages included), and the *floor*: allocating arrays of
the stack's sizes and writing every byte once (fresh pages, as a stack gets
them; ``warm``: into pages already touched, the bare bandwidth). The methods
run round-robin, so that the machine's load is shared alike; ratios are the
median over rounds of the ratio within a round (wall time, and in brackets
CPU time, which a loaded machine disturbs less); the load average is recorded
per row. The per-mesh precomputation (edge table, kernel arrays)
is timed separately, on a fresh copy of the mesh.
"""

from __future__ import annotations

import gc
import os
import time
from pathlib import Path

import numpy as np

import slicer

DATASETS = ("bluntfin", "big")
COUNTS = (32, 100, 1000, "nyquist")
#: Stacks predicted larger than this are not sliced (the largest count that
#: fits is measured instead of the Nyquist count).
MAX_STACK_GB = 4.0
#: Bytes of a stack per vertex (x, y, depth, scalar, edge id, weight) and per triangle.
VERTEX_BYTES, TRIANGLE_BYTES = 48, 24


def stack_arrays(n_v, n_t):
    """Fresh (never touched) arrays of a stack's sizes."""
    return (np.empty((n_v, 3)), np.empty(n_v), np.empty(n_v, np.int64), np.empty(n_v),
            np.empty((n_t, 3), np.int64))


def fill(arrays):
    """Write every byte of ``arrays`` once."""
    for a in arrays:
        a.fill(1)
    return arrays


def per_mesh(name, data_dir=None):
    """Seconds and bytes of the per-mesh precomputation, on a fresh copy of the mesh:
    the edge table (``mesh.edges``, ``mesh.tet_edges``: the mesh's, a sort of the
    edge keys) and the kernel arrays (:func:`slicer.slicing.kernel_mesh`: O(n)
    copies, the transposed tets and the orientation check)."""
    from slicer.slicing import kernel_mesh
    loaded = slicer.load_mesh(name, data_dir=data_dir)
    mesh = slicer.TetMesh.from_arrays(loaded.points, loaded.tets, dict(loaded.fields))
    del loaded
    t0 = time.perf_counter()
    mesh.tet_edges
    t1 = time.perf_counter()
    km = kernel_mesh(mesh)
    t2 = time.perf_counter()
    return {"n_points": mesh.n_points, "n_tets": mesh.n_tets, "n_edges": int(len(mesh.edges)),
            "edge_table_s": t1 - t0, "kernel_arrays_s": t2 - t1,
            "edge_table_bytes": int(mesh.edges.nbytes + mesh.tet_edges.nbytes),
            "kernel_arrays_bytes": km.nbytes}


def predicted_size(mesh, view, regions):
    """``(n_vertices, n_triangles)`` of the stack, from the kernel's O(n) count."""
    from slicer.slicing._mesh import project
    from slicer.slicing.zregion import stack_size
    _, pm = project(mesh, view, regions)
    return stack_size(pm, regions)


def largest_count(mesh, view, nyquist, max_bytes):
    """The most planes (up to ``nyquist``) whose stack is predicted under ``max_bytes``."""
    lo, hi = 1, nyquist
    while lo < hi:
        mid = (lo + hi + 1) // 2
        nv, nt = predicted_size(mesh, view, slicer.make_regions(mesh, view, regions=mid))
        if nv * VERTEX_BYTES + nt * TRIANGLE_BYTES <= max_bytes:
            lo = mid
        else:
            hi = mid - 1
    return lo


def round_robin(fns, repeat):
    """Wall and CPU seconds of each of ``fns`` (name -> callable), ``repeat`` rounds
    after one warm-up round, one result alive at a time."""
    times = {k: [] for k in fns}
    cpu = {k: [] for k in fns}
    for r in range(repeat + 1):
        for k, fn in fns.items():
            gc.collect()
            c0, t0 = time.process_time(), time.perf_counter()
            out = fn()
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            del out
            if r:
                times[k].append(dt)
                cpu[k].append(dc)
    return times, cpu


def paired(a, b):
    """Median over rounds of ``a[i] / b[i]`` (a ratio of figures of the same round,
    steadier than the ratio of medians when the machine's load changes)."""
    return float(np.median(np.asarray(a) / np.asarray(b)))


def bench_dataset(name, counts=COUNTS, repeat=5, max_stack_gb=MAX_STACK_GB, jax_up_to=1000,
                  data_dir=None, log=print):
    """The table of one dataset: one row per plane count."""
    from slicer.slicing import kernel_mesh
    mesh = slicer.load_mesh(name, data_dir=data_dir)
    view = slicer.View.default(mesh)
    mesh.tet_edges
    kernel_mesh(mesh)
    nyquist = slicer.nyquist_count(mesh, view)
    out = {"n_tets": mesh.n_tets, "nyquist": nyquist, "view": "View.default (looking down -z)",
           "per_mesh": per_mesh(name, data_dir), "rows": []}
    for count in counts:
        k = nyquist if count == "nyquist" else int(count)
        regions = slicer.make_regions(mesh, view, regions=k)
        nv, nt = predicted_size(mesh, view, regions)
        nbytes = nv * VERTEX_BYTES + nt * TRIANGLE_BYTES
        row = {"count": count, "planes": k}
        if nbytes > max_stack_gb * 1e9:
            row["skipped"] = (f"predicted stack {nbytes / 1e9:.1f} GB > {max_stack_gb:g} GB "
                              "(--max-stack-gb)")
            log(f"   {name} {k} planes: {row['skipped']}")
            out["rows"].append(row)
            if count != "nyquist":
                continue
            k = largest_count(mesh, view, nyquist, max_stack_gb * 1e9)
            regions = slicer.make_regions(mesh, view, regions=k)
            nv, nt = predicted_size(mesh, view, regions)
            nbytes = nv * VERTEX_BYTES + nt * TRIANGLE_BYTES
            row = {"count": "largest", "planes": k}
        try:
            stack = slicer.slice_mesh(mesh, view, regions)  # exact sizes (welds drop some)
        except slicer.SlicingError as exc:  # e.g. not enough memory free now
            row["skipped"] = f"not run: {exc}"
            log(f"   {name} {k} planes: {row['skipped']}")
            out["rows"].append(row)
            continue
        nv, nt, nbytes = stack.n_vertices, stack.n_triangles, stack.nbytes
        del stack
        warm = fill(stack_arrays(nv, nt))
        fns = {"zregion": lambda: slicer.slice_mesh(mesh, view, regions),
               "yagel": lambda: slicer.slice_mesh(mesh, view, regions, method="yagel"),
               "floor": lambda: fill(stack_arrays(nv, nt)),
               "floor_warm": lambda: fill(warm)}
        if jax_up_to and k <= jax_up_to:
            fns["jax"] = lambda: slicer.slice_mesh(mesh, view, regions, backend="jax")
        load0 = os.getloadavg()[0]
        try:
            times, cpu = round_robin(fns, repeat if k <= 1000 else min(repeat, 3))
        except slicer.SlicingError as exc:
            row["skipped"] = f"not run: {exc}"
            log(f"   {name} {k} planes: {row['skipped']}")
            out["rows"].append(row)
            continue
        finally:
            warm = None  # the warm arrays freed before the next row
        row.update(n_vertices=nv, n_triangles=nt, stack_bytes=nbytes,
                   loadavg=[load0, os.getloadavg()[0]],
                   **{f"{m}_s": float(np.median(t)) for m, t in times.items()},
                   **{f"{m}_min_s": float(np.min(t)) for m, t in times.items()},
                   **{f"{m}_cpu_s": float(np.median(t)) for m, t in cpu.items()},
                   times=times, cpu_times=cpu)
        z = times["zregion"]
        row["yagel_over_zregion"] = paired(times["yagel"], z)
        row["yagel_over_zregion_cpu"] = paired(cpu["yagel"], cpu["zregion"])
        row["zregion_over_floor"] = paired(z, times["floor"])
        row["zregion_over_floor_warm"] = paired(z, times["floor_warm"])
        log(f"   {name} {k:6d} planes: z-region {row['zregion_s'] * 1e3:8.1f} ms, Yagel "
            f"{row['yagel_s'] * 1e3:8.1f} ms ({row['yagel_over_zregion']:.2f}x), floor "
            f"{row['floor_s'] * 1e3:7.1f} ms (z-region {row['zregion_over_floor']:.2f}x), "
            f"load {load0:.1f}", flush=True)
        out["rows"].append(row)
        gc.collect()
    return out


def run(datasets=DATASETS, counts=COUNTS, repeat=5, max_stack_gb=MAX_STACK_GB,
        jax_up_to=1000, data_dir=None, log=print):
    """Every dataset's table (``DatasetError``: recorded, not raised)."""
    res = {}
    for name in datasets:
        log(f"== {name} (kernel)", flush=True)
        try:
            res[name] = bench_dataset(name, counts, repeat, max_stack_gb, jax_up_to, data_dir,
                                      log)
        except slicer.DatasetError as exc:
            res[name] = {"error": f"{type(exc).__name__}: {exc}"}
    return res


def _ms(x):
    return "–" if x is None else f"{x * 1e3:,.1f}"


def markdown(kernel, machine_line=""):
    """The kernel tables (one per dataset) in Markdown."""
    lines = [machine_line, ""] if machine_line else []
    for name, d in kernel.items():
        if "error" in d:
            lines += [f"**{name}**: not measured ({d['error']})", ""]
            continue
        pm = d["per_mesh"]
        lines += [f"**{name}**: {d['n_tets']:,} tets, {d['view']}; Nyquist count "
                  f"{d['nyquist']:,}. Per-mesh precomputation (once, not in the times below): "
                  f"edge table {pm['edge_table_s'] * 1e3:.0f} ms "
                  f"({pm['edge_table_bytes'] / 1e6:.0f} MB), kernel arrays "
                  f"{pm['kernel_arrays_s'] * 1e3:.0f} ms ({pm['kernel_arrays_bytes'] / 1e6:.0f} MB).",
                  ""]
        jax = any("jax_s" in r for r in d["rows"])
        lines.append("| planes | triangles | stack MB | z-region ms | Yagel ms | floor ms "
                     "(fresh / warm) | Yagel / z-region (CPU time) | z-region / floor (warm)"
                     + (" | jax (CPU) ms" if jax else "") + " | load |")
        lines.append("|---:|---:|---:|---:|---:|---:|---:|---:|" + ("---:|" if jax else "")
                     + "---:|")
        for r in d["rows"]:
            label = (f"{r['planes']:,}" + (" (Nyquist)" if r["count"] == "nyquist" else "")
                     + (" (largest under the budget)" if r["count"] == "largest" else ""))
            if "skipped" in r:
                lines.append(f"| {label} | skipped: {r['skipped']} |" + " |" * (7 + jax))
                continue
            lines.append(
                f"| {label} | {r['n_triangles']:,} | {r['stack_bytes'] / 1e6:,.0f} | "
                f"{_ms(r['zregion_s'])} | {_ms(r['yagel_s'])} | {_ms(r['floor_s'])} / "
                f"{_ms(r['floor_warm_s'])} | {r['yagel_over_zregion']:.2f} "
                f"({r['yagel_over_zregion_cpu']:.2f}) | "
                f"{r['zregion_over_floor']:.2f} ({r['zregion_over_floor_warm']:.1f})"
                + (f" | {_ms(r.get('jax_s'))}" if jax else "")
                + f" | {r['loadavg'][0]:.1f} |")
        lines.append("")
    return "\n".join(lines)


def write(kernel, out, machine_line=""):
    """``bench_kernel.json`` and ``bench_kernel.md`` under ``out``."""
    import json
    from experiments._util import json_default
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_kernel.json").write_text(json.dumps(kernel, indent=1, default=json_default))
    text = markdown(kernel, machine_line)
    (out / "bench_kernel.md").write_text(text)
    plot_ratios(kernel, out / FIGURE)
    return text


#: The figure :func:`write` draws beside the tables.
FIGURE = "bench_kernel_ratios.png"


def plot_ratios(kernel, path):
    """Yagel / z-region and z-region / floor (warm) against the plane count, one
    line per dataset (log axes; the paper's 4x marked): ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, d) in enumerate(sorted(kernel.items())):
        rows = [r for r in d.get("rows", []) if "yagel_over_zregion" in r]
        if not rows:
            continue
        k = [r["planes"] for r in rows]
        c = colours[i % len(colours)]
        ax.plot(k, [r["yagel_over_zregion"] for r in rows], "o-", color=c,
                label=f"{name}: Yagel / z-region")
        ax.plot(k, [r["zregion_over_floor_warm"] for r in rows], "s--", color=c,
                label=f"{name}: z-region / floor (warm)")
    ax.axhline(4.0, color="0.5", lw=1, ls=":", label="the paper's 4x")
    ax.axhline(1.0, color="0.8", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("planes")
    ax.set_ylabel("time ratio (median of paired rounds)")
    ax.set_title("slicing time ratios over plane counts")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
