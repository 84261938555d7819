"""Scale: time and peak memory from load to the first frame, 10^5 to 10^8 tets.

``python -m experiments.scale`` renders, each in a fresh interpreter, generated
meshes of the ``huge`` shape (:func:`slicer.io.huge.huge_mesh`, 0.1M to 100M
tets) and the datasets Blunt fin, post and big, at 32 regions and, where the
prediction fits ``--time-budget``, at their registered view's Nyquist count.
Per row: the load (generation or reading) and the edge table, then the first
frame through :func:`slicer.render` (512 x 512, GL; streamed when the stack
exceeds the memory budget), with the process's peak resident memory
(``VmHWM``, reset after a warm-up frame) above the baseline (interpreter,
libraries, GL context, compiled shaders), against ``TetMesh.nbytes``.

Options: ``--sizes 1e5,1e6,...``, ``--datasets bluntfin,post,big``,
``--budget auto|0.3x|2GB`` (``Nx``: N times the mesh's arrays), ``--no-nyquist``,
``--update-docs``. Writes ``experiments/results/scale.{json,csv}``, the plot
``docs/img/scale.png`` (seconds and peak RSS against tets, log-log) and, with
``--update-docs``, the table into ``docs/results.md`` and ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from experiments._util import ROOT, machine_info, update_section, write_csv

OUT = ROOT / "experiments" / "results"
SIZES = (1e5, 3e5, 1e6, 3e6, 1e7, 3e7, 1e8)
DATASETS = ("bluntfin", "post", "big")
SIZE = (512, 512)
MARKER = "scale"


def _reset_peak():
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def _status(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    return None


def _budget(spec, mesh):
    if spec is None or spec == "auto":
        return None
    if str(spec).endswith("x"):
        return max(1, int(float(spec[:-1]) * mesh.nbytes))
    return spec


def measure(source, regions=32, budget="auto", size=SIZE, nyquist=False, time_budget=600.0):
    """Child: one row (and the Nyquist row when asked and predicted to fit)."""
    import warnings

    import numpy as np

    import slicer
    from slicer.io.huge import huge_cells, huge_mesh
    from slicer.renderers.gl import shared_renderer
    from slicer.renderers.stream import plan_stream

    warnings.simplefilter("ignore")
    r = shared_renderer(size)
    # the baseline includes a warm-up frame of 0.5M triangles: llvmpipe's binning pools
    # (tens of MB, a fixed cost of the driver) reach their steady size
    warm = huge_mesh(huge_cells(1e6), source="warm-up")
    slicer.render(warm, renderer=r, regions=32, size=size)
    slicer.render(warm, renderer=r, regions=32, size=size, stream=True, memory_budget="4MB")
    del warm
    from slicer.memory import release_free_memory
    release_free_memory()
    _reset_peak()
    base = _status("VmRSS")
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    if source.startswith("gen:"):
        mesh = huge_mesh(huge_cells(float(source[4:])), source=source)
        scene = slicer.load_scene("huge")
    else:
        mesh = slicer.load_mesh(source)
        scene = slicer.load_scene(source)
    t_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    table = mesh.edge_table
    t_edges = time.perf_counter() - t0
    view = scene.make_view(mesh)
    tf = scene.make_tf(mesh)
    nb = _budget(budget, mesh)
    rows = []

    def frame(reg, label):
        t1 = time.perf_counter()
        res = slicer.render(mesh, view, tf, regions=reg, renderer=r, size=size,
                            field=scene.field, memory_budget=nb)
        sec = time.perf_counter() - t1
        st = res.meta.get("stats") or res.meta["stack"].stats
        peak = _status("VmHWM") - base
        rows.append({
            "source": source, "regions": label, "n_tets": mesh.n_tets,
            "n_points": mesh.n_points, "mesh_bytes": mesh.nbytes,
            "edge_table_bytes": table.nbytes, "n_planes": res.n_planes,
            "cut_pairs": st.cut_pairs, "n_triangles": res.n_triangles,
            "streamed": bool(res.meta.get("streamed")), "windows": res.meta.get("windows", 1),
            "memory_budget": res.meta.get("memory_budget"), "load_s": t_load,
            "edges_s": t_edges, "frame_s": sec,
            "total_s": t_load + t_edges + sec if label == "32" else sec,
            "seconds": res.seconds, "peak_rss": peak, "peak_ratio": peak / mesh.nbytes,
            "load_avg": [load0, os.getloadavg()[0]],
            "image_mean": float(np.asarray(res.image).mean())})
        return res, st
    res, st = frame(regions, str(regions))
    if nyquist:
        from slicer.planes.spacing import make_regions
        nyq = make_regions(mesh, view, regions="nyquist")
        from slicer.slicing import bricks_setting
        with bricks_setting(0):   # the exact cut pairs (a bricked plan bounds them)
            plan = plan_stream(mesh, view, nyq, field=scene.field, stream=True,
                               window_planes=1)
        rate = st.cut_pairs / max(rows[0]["frame_s"], 1e-9)
        predicted = plan.pairs / rate
        del plan
        if predicted <= time_budget:
            _reset_peak()
            frame(nyq, "nyquist")
        else:
            rows.append({"source": source, "regions": "nyquist", "n_tets": mesh.n_tets,
                         "n_planes": nyq.num_regions, "skipped": True,
                         "predicted_s": predicted, "mesh_bytes": mesh.nbytes})
    return rows


def _child(*args, timeout=3600):
    code = (f"import json, sys; sys.path.insert(0, {str(ROOT)!r}); "
            f"from experiments.scale import measure; "
            f"print('@@' + json.dumps(measure(*{args!r})))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       env=dict(os.environ, PYTHONWARNINGS="ignore", SLICER_QUIET="1"),
                       timeout=timeout)
    if r.returncode != 0:
        return [{"source": args[0], "error": r.stderr.strip().splitlines()[-1:]}]
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("@@"))
    return json.loads(line[2:])


def mb(n):
    return f"{n / 1e6:,.0f}"


def markdown(res) -> str:
    head = ("| mesh | tets | planes | triangles | windows | load + edges (s) | first frame (s) "
            "| µs per tet | peak RSS (MB) | peak / mesh arrays |\n|---|---|---|---|---|---|---|"
            "---|---|---|")
    lines = [head]
    for row in res["rows"]:
        if row.get("error") or row.get("skipped"):
            what = (f"skipped: predicted {row['predicted_s']:.0f} s" if row.get("skipped")
                    else f"failed: {row['error']}")
            lines.append(f"| {row['source']} ({row.get('regions', '')}) | "
                         f"{row.get('n_tets', 0):,} | {row.get('n_planes', '')} | {what} "
                         "| | | | | | |")
            continue
        per = 1e6 * (row["load_s"] + row["edges_s"] + row["frame_s"]) / row["n_tets"] \
            if row["regions"] == "32" else 1e6 * row["frame_s"] / row["n_tets"]
        lines.append(
            f"| {row['source']} ({row['regions']}) | {row['n_tets']:,} | {row['n_planes']:,} | "
            f"{row['n_triangles']:,} | {row['windows'] if row['streamed'] else 'whole'} | "
            f"{row['load_s'] + row['edges_s']:.1f} | {row['frame_s']:.1f} | {per:.2f} | "
            f"{mb(row['peak_rss'])} | {row['peak_ratio']:.2f} |")
    m = res["machine"]
    lines += ["", f"`{res['command']}`; budget {res['budget']}; {m.get('cpu', '')} "
                  f"({m.get('cores', '?')} cores, shared), load average "
                  f"{res['load_avg'][0]:.1f} at start, {res['load_avg'][1]:.1f} at end. "
                  "µs per tet: load, edge table and first frame (Nyquist rows: the frame)."]
    return "\n".join(lines)


def plot(res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for r in res["rows"] if "peak_rss" in r and r["regions"] == "32"]
    gen = [r for r in rows if r["source"].startswith("gen:")]
    other = [r for r in rows if not r["source"].startswith("gen:")]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for rs, mk, lab in ((gen, "o-", "generated (huge shape)"), (other, "s", "datasets")):
        if not rs:
            continue
        n = [r["n_tets"] for r in rs]
        ax[0].loglog(n, [r["load_s"] + r["edges_s"] + r["frame_s"] for r in rs], mk,
                     label=lab + ": load + first frame")
        ax[0].loglog(n, [r["frame_s"] for r in rs], mk, alpha=0.5, label=lab + ": frame")
        ax[1].loglog(n, [r["peak_rss"] / 1e6 for r in rs], mk, label=lab + ": peak RSS")
        ax[1].loglog(n, [2.5 * r["mesh_bytes"] / 1e6 for r in rs], "k:", alpha=0.5)
    ax[0].set(xlabel="tets", ylabel="seconds", title="time, 32 regions, 512 x 512")
    ax[1].set(xlabel="tets", ylabel="MB above baseline", title="peak RSS (dotted: 2.5x mesh)")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default=",".join(f"{s:g}" for s in SIZES))
    ap.add_argument("--datasets", default=",".join(DATASETS))
    ap.add_argument("--budget", default="auto", help="auto, Nx (times the mesh) or bytes")
    ap.add_argument("--no-nyquist", action="store_true")
    ap.add_argument("--time-budget", type=float, default=600.0,
                    help="skip a Nyquist frame predicted to take longer (s)")
    ap.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    ap.add_argument("--update-docs", action="store_true")
    ap.add_argument("--out", default=str(OUT / "scale"))
    ap.add_argument("--plot", default=str(ROOT / "docs" / "img" / "scale.png"))
    a = ap.parse_args(argv)
    sources = [f"gen:{float(s):g}" for s in a.sizes.split(",") if s.strip()] + \
        [d for d in a.datasets.split(",") if d.strip()]
    res = {"command": "python -m experiments.scale " + " ".join(argv or sys.argv[1:]),
           "machine": machine_info(), "budget": a.budget, "load_avg": [os.getloadavg()[0]],
           "rows": []}
    for src in sources:
        nyq = not a.no_nyquist and not (src.startswith("gen:") and float(src[4:]) > 1e6)
        rows = _child(src, 32, a.budget, SIZE, nyq, a.time_budget)
        res["rows"] += rows
        for row in rows:
            print(json.dumps({k: row.get(k) for k in ("source", "regions", "n_tets", "frame_s",
                                                       "peak_rss", "peak_ratio", "windows",
                                                       "error", "skipped")}), flush=True)
    res["load_avg"].append(os.getloadavg()[0])
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1) + "\n")
    flat = [{k: v for k, v in r.items() if not isinstance(v, (dict, list))} for r in res["rows"]]
    write_csv(out.with_suffix(".csv"), flat)
    png = Path(a.plot)
    png.parent.mkdir(parents=True, exist_ok=True)
    plot(res, png)
    text = markdown(res)
    print(text)
    if a.update_docs:
        for doc in ("results.md", "performance.md"):
            update_section(ROOT / "docs" / doc, MARKER,
                           text + f"\n\n![time and peak memory against tets]"
                                  f"({os.path.relpath(png, ROOT / 'docs')})",
                           raw=[out, out.with_suffix(".csv")])
    return 0


if __name__ == "__main__":
    sys.exit(main())
