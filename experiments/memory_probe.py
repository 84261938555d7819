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

``--planes-sweep`` measures instead the peak memory of slicing against the plane
count for the three CPU methods (``slice_mesh(..., method="zregion" | "yagel" |
"brute")``, z-regions flat and in bricks), each point in a fresh interpreter:
the peak of Python/NumPy allocations (``tracemalloc``) and the process's peak
resident memory above its baseline (``VmHWM``, reset just before slicing), both
against the stack's own bytes (``SliceStack.nbytes``). The per-mesh arrays every
frame shares (the edge table, the kernels' index arrays, the bricks) are built
before the baseline and reported apart. It writes ``memory_planes.json``,
``memory_planes.csv`` and ``memory_planes.md`` under ``--out``, the figure
``memory_planes.png``, and with ``--update-docs`` the section of
``docs/results.md`` between its ``memory-planes`` markers.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from experiments._util import (RESULTS_MD, ROOT, dataset_scene, machine_info,
                               machine_summary, proc_status_bytes, update_section, write_csv)

OUT = ROOT / "experiments" / "results" / "memory_probe.json"
SWEEP_OUT = ROOT / "experiments" / "results"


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


# ------------------------------------------------------------------ --planes-sweep
#: The methods of the sweep: (label, ``slice_mesh`` method, ``bricks``).
SWEEP_METHODS = (("zregion", "zregion", 0), ("zregion-bricked", "zregion", "brick"),
                 ("yagel", "yagel", 0), ("brute", "brute", 0))
SWEEP_COUNTS = (8, 32, 128, 512, 1000, 2000)
SWEEP_DATASETS = ("default", "bluntfin")
#: Brute force examines every tet at every plane (about 30 s a frame at 1,000 planes of
#: either mesh here); larger counts are skipped.
SWEEP_BRUTE_UP_TO = 1000
SWEEP_FIGURE = "memory_planes.png"
SWEEP_CSV_COLUMNS = ("dataset", "n_tets", "method", "bricks", "planes", "cut_pairs",
                     "examined_pairs", "stack_bytes", "traced_peak_bytes", "traced_over_stack",
                     "rss_peak_bytes", "rss_over_stack", "tracemalloc_own_bytes",
                     "per_mesh_bytes", "seconds")


def sweep_mesh(source):
    """``(mesh, view, field)`` of a sweep's mesh: a dataset name (its registered scene),
    or ``default:NRxNTxNZ``, the embedded default mesh generated at other sizes (cells in
    radius, angle and height) and seen by the default dataset's scene."""
    import slicer
    if source.startswith("default:"):
        from slicer.io.default_mesh import default_mesh
        nr, nt, nz = (int(x) for x in source.split(":", 1)[1].split("x"))
        scene = slicer.datasets.load_scene("default")
        mesh = default_mesh(nr, nt, nz)
        return mesh, scene.make_view(mesh), scene.field
    ds = dataset_scene(source)
    return ds.mesh, ds.view, ds.field


def planes_point(source, method, planes, bricks=0):
    """Child: one sliced frame of ``source`` (:func:`sweep_mesh`) with ``planes``
    uniform planes by ``method``; its peaks (tracemalloc, VmHWM above the baseline)."""
    import gc
    import tracemalloc

    import numpy as np

    import slicer
    from slicer.constants import BRICK_TETS
    from slicer.memory import release_free_memory
    from slicer.slicing import slice_mesh
    from slicer.slicing._mesh import compact_index, kernel_mesh
    mesh, view, field = sweep_mesh(source)
    bricks = BRICK_TETS if bricks == "brick" else int(bricks)
    # per-mesh arrays, built once and shared by every frame of the mesh: not the frame's
    per_mesh = mesh.edge_table.nbytes
    index = compact_index(mesh) if method == "yagel" else np.int64
    per_mesh += kernel_mesh(mesh, index).nbytes
    if bricks:
        br = mesh.bricks(bricks)
        per_mesh += sum(a.nbytes for a in vars(br).values() if isinstance(a, np.ndarray))
    # the kernels' modules and process-wide tables: one frame of a tiny mesh first
    from slicer.io.default_mesh import default_mesh
    tiny = default_mesh(2, 4, 2)
    slice_mesh(tiny, slicer.View.default(tiny), 2, method=method, bricks=bricks and 16)
    del tiny
    gc.collect()
    release_free_memory()
    can_reset = _reset_peak()
    base = proc_status_bytes("VmRSS")
    tracemalloc.start()
    t0 = time.perf_counter()
    stack = slice_mesh(mesh, view, int(planes), field=field, method=method, bricks=bricks)
    sec = time.perf_counter() - t0
    traced = tracemalloc.get_traced_memory()[1]
    own = tracemalloc.get_tracemalloc_memory()
    hwm = proc_status_bytes("VmHWM")
    tracemalloc.stop()
    nb = stack.nbytes
    return {"dataset": source, "n_tets": mesh.n_tets, "mesh_nbytes": mesh.nbytes,
            "method": method, "bricks": bricks, "planes": int(planes),
            "n_planes": stack.n_planes, "n_triangles": stack.n_triangles,
            "cut_pairs": stack.stats.cut_pairs, "examined_pairs": stack.stats.examined_pairs,
            "stack_bytes": nb, "traced_peak_bytes": traced, "traced_over_stack": traced / nb,
            "rss_baseline_bytes": base, "rss_peak_bytes": hwm - base,
            "rss_over_stack": (hwm - base) / nb, "peak_reset": can_reset,
            "tracemalloc_own_bytes": own, "per_mesh_bytes": int(per_mesh), "seconds": sec,
            "bricks_touched": stack.meta.get("bricks", {}).get("touched")}


def planes_sweep(datasets=SWEEP_DATASETS, counts=SWEEP_COUNTS, brute_up_to=SWEEP_BRUTE_UP_TO,
                 methods=SWEEP_METHODS, progress=print):
    """Parent: :func:`planes_point` for every dataset, method and count, each in a
    fresh interpreter; brute force only up to ``brute_up_to`` planes."""
    load_start = os.getloadavg()
    rows, skipped = [], []
    for ds in datasets:
        for planes in counts:
            for label, method, bricks in methods:
                if method == "brute" and planes > brute_up_to:
                    skipped.append({"dataset": ds, "method": label, "planes": planes,
                                    "why": f"brute force beyond {brute_up_to} planes"})
                    continue
                r = _child("planes_point", ds, method, planes, bricks)
                r["method"] = label
                r["load"] = os.getloadavg()[0]
                rows.append(r)
                if progress:
                    progress(f"{ds} {label} {planes}: traced {r['traced_peak_bytes'] / 1e6:.1f} "
                             f"MB, RSS {r['rss_peak_bytes'] / 1e6:.1f} MB, stack "
                             f"{r['stack_bytes'] / 1e6:.1f} MB, {r['seconds']:.2f} s")
    return {"rows": rows, "skipped": skipped, "counts": list(counts),
            "brute_up_to": brute_up_to, "machine": machine_info(),
            "load": [load_start[0], os.getloadavg()[0]], "loadavg_start": list(load_start)}


def _sweep_by(res):
    """{dataset: {planes: {method label: row}}}."""
    out = {}
    for r in res["rows"]:
        out.setdefault(r["dataset"], {}).setdefault(r["planes"], {})[r["method"]] = r
    return out


def yagel_ratios(res):
    """{dataset: {planes: (traced Yagel / z-region, RSS Yagel / z-region)}} (flat z-regions)."""
    out = {}
    for ds, by in _sweep_by(res).items():
        for k, m in by.items():
            if "yagel" in m and "zregion" in m:
                y, z = m["yagel"], m["zregion"]
                out.setdefault(ds, {})[k] = (y["traced_peak_bytes"] / z["traced_peak_bytes"],
                                             y["rss_peak_bytes"] / max(z["rss_peak_bytes"], 1))
    return out


_SWEEP_NAMES = {"zregion": "z-region", "zregion-bricked": "z-region, bricks",
                "yagel": "Yagel", "brute": "brute force"}


def sweep_markdown(res, command) -> str:
    labels = [m[0] for m in SWEEP_METHODS]
    ratios = yagel_ratios(res)
    lo, hi = res["load"]
    lines = [f"Command: `{command}`. Machine: {machine_summary(res['machine'])}; load "
             f"average {lo:.1f} at the start, {hi:.1f} at the end (memory does not depend "
             "on the machine's load: these figures are the same on a quiet machine).", "",
             "Each cell: the peak of Python/NumPy allocations while slicing (`tracemalloc`) "
             "/ the peak resident memory above the baseline (`VmHWM`), in MB, and in "
             "parentheses the traced peak over the stack's own bytes (`SliceStack.nbytes`, "
             "which every method's stack shares). The per-mesh arrays (edge table, the "
             "kernels' index arrays, the bricks) exist before the baseline and are not "
             "counted; *Yagel / z-region*: the traced peaks' ratio (RSS peaks' ratio)."]
    for ds, by in _sweep_by(res).items():
        first = next(iter(next(iter(by.values())).values()))
        per_mesh = {m: r["per_mesh_bytes"] for k in by.values() for m, r in k.items()}
        lines += ["", f"**{ds}**: {first['n_tets']:,} tets, `TetMesh.nbytes` "
                      f"{first['mesh_nbytes'] / 1e6:.1f} MB; per-mesh arrays "
                      + ", ".join(f"{_SWEEP_NAMES[m]} {b / 1e6:.1f} MB"
                                  for m, b in per_mesh.items()) + ".", "",
                  "| planes | cut pairs | stack MB | "
                  + " | ".join(_SWEEP_NAMES[m] for m in labels) + " | Yagel / z-region |",
                  "|---:|---:|---:|" + "---:|" * len(labels) + "---:|"]
        for k in sorted(by):
            m = by[k]
            any_row = next(iter(m.values()))
            cells = []
            for label in labels:
                r = m.get(label)
                cells.append("–" if r is None else
                             f"{r['traced_peak_bytes'] / 1e6:.1f} / {r['rss_peak_bytes'] / 1e6:.1f}"
                             f" ({r['traced_over_stack']:.2f}×)")
            rt = ratios.get(ds, {}).get(k)
            lines.append(f"| {k:,} | {any_row['cut_pairs']:,} | "
                         f"{any_row['stack_bytes'] / 1e6:.1f} | " + " | ".join(cells)
                         + f" | {'–' if rt is None else f'{rt[0]:.2f} ({rt[1]:.2f})'} |")
    for ds, by in ratios.items():
        ks = sorted(by)
        less = [k for k in ks if by[k][0] > 1]
        z = _sweep_by(res)[ds]
        top = ks[-1]
        lines += ["", f"{ds}: Yagel's traced peak over z-region's "
                      + ", ".join(f"{by[k][0]:.2f} at {k:,}" for k in ks)
                      + "; z-regions need less than Yagel at "
                      + (", ".join(f"{k:,}" for k in less) if less else "no count")
                      + f" planes; at {top:,} planes z-region's peak is "
                      f"{z[top]['zregion']['traced_over_stack']:.2f}× its stack, Yagel's "
                      f"{z[top]['yagel']['traced_over_stack']:.2f}×."]
    if res["skipped"]:
        lines += ["", f"–: not run (brute force beyond {res['brute_up_to']:,} planes, "
                      "`--brute-up-to`: it examines every tet at every plane, about 30 s "
                      "a frame at 1,000 planes here, twice that at 2,000)."]
    if not all(r["peak_reset"] for r in res["rows"]):
        lines += ["", "The peak RSS could not be reset (no `/proc/self/clear_refs`): RSS "
                      "peaks include loading the mesh."]
    lines += ["", f"![Peak memory of slicing against the plane count](img/{SWEEP_FIGURE})"]
    return "\n".join(lines)


def plot_sweep(res, path):
    """Traced peak MB against planes, log-log, one line per method, one panel per
    dataset; the stack's own bytes dashed: ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import (FixedLocator, FuncFormatter, LogLocator, NullFormatter,
                                   NullLocator)
    by = _sweep_by(res)
    fig, axes = plt.subplots(1, len(by), figsize=(5.2 * len(by), 4.0), dpi=100, squeeze=False)
    for ax, (ds, d) in zip(axes[0], by.items()):
        ks = sorted(d)
        for label, marker in zip([m[0] for m in SWEEP_METHODS], "osD^"):
            pts = [(k, d[k][label]) for k in ks if label in d[k]]
            if pts:
                ax.plot([k for k, _ in pts], [r["traced_peak_bytes"] / 1e6 for _, r in pts],
                        marker + "-", label=f"{_SWEEP_NAMES[label]} (traced peak)")
        stack = [(k, next(iter(d[k].values()))["stack_bytes"] / 1e6) for k in ks]
        ax.plot([k for k, _ in stack], [v for _, v in stack], "--", color="0.4",
                label="the stack's own bytes")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_major_locator(FixedLocator(ks))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:,.0f}"))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("planes")
        ax.set_ylabel("peak MB while slicing (tracemalloc)")
        ax.set_title(f"{ds}: {next(iter(d[ks[0]].values()))['n_tets']:,} tets")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def planes_sweep_main(a, argv):
    """``--planes-sweep``: run (or ``--from-json``), write the outputs, update the docs."""
    out = Path(a.out)
    stem = "memory_planes"
    if a.from_json:
        res = json.loads((out / f"{stem}.json").read_text())
    else:
        counts = tuple(int(x) for x in a.counts.split(",") if x.strip())
        res = planes_sweep(tuple(x for x in a.datasets.split(",") if x.strip()), counts,
                           a.brute_up_to)
        res["command"] = ("python -m experiments.memory_probe "
                          + " ".join(argv if argv is not None else sys.argv[1:])).strip()
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{stem}.json").write_text(json.dumps(res, indent=1) + "\n")
        write_csv(out / f"{stem}.csv", res["rows"], SWEEP_CSV_COLUMNS)
    md = sweep_markdown(res, res["command"])
    (out / f"{stem}.md").write_text(md + "\n")
    plot_sweep(res, out / SWEEP_FIGURE)
    print(md)
    if a.update_docs:
        import shutil
        if a.allow_loaded:
            os.environ["SLICER_ALLOW_LOADED"] = "1"
        img = Path(a.doc).parent / "img"
        img.mkdir(exist_ok=True)
        shutil.copyfile(out / SWEEP_FIGURE, img / SWEEP_FIGURE)
        update_section(a.doc, "memory-planes", md, load=res.get("loadavg_start", res["load"][0]),
                       raw=[out / f"{stem}.json", out / f"{stem}.csv"])
    return res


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
    sw = ap.add_argument_group("--planes-sweep: peak memory of slicing against the plane count")
    sw.add_argument("--planes-sweep", action="store_true",
                    help="z-region (flat, bricked), Yagel and brute force over plane counts")
    sw.add_argument("--datasets", default=",".join(SWEEP_DATASETS),
                    help="datasets (or default:NRxNTxNZ, a generated default mesh)")
    sw.add_argument("--counts", default=",".join(map(str, SWEEP_COUNTS)), help="plane counts")
    sw.add_argument("--brute-up-to", type=int, default=SWEEP_BRUTE_UP_TO,
                    help="largest plane count brute force runs at")
    sw.add_argument("--out", default=str(SWEEP_OUT), help="folder of the sweep's outputs")
    sw.add_argument("--from-json", action="store_true", help="reuse the sweep's saved JSON")
    sw.add_argument("--update-docs", action="store_true",
                    help="write the section of docs/results.md and the figure")
    sw.add_argument("--allow-loaded", action="store_true",
                    help="write the section even when measured at a high load average")
    sw.add_argument("--doc", default=str(RESULTS_MD), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.planes_sweep:
        planes_sweep_main(a, argv)
        return 0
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
