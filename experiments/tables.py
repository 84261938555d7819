"""The paper's Tables 1-5: z-regions vs Yagel et al. (1996) vs brute force.

Slices Spx, Blunt fin, the post (for the Delta wing, which could not be found)
and ``big`` at 32, 50, 72, 100 regions and the Nyquist count by the three
methods of :func:`slicer.slice_mesh`, in one run: median times after a warm-up,
memory in a fresh interpreter per configuration (``tracemalloc`` peak, resident
peak ``VmHWM``, the methods' own depth structures), the render time of each
stack, the view and counting checks and the drift of Yagel's incremental
intersections. Budgets skip what would take too long, and every output says
so. Writes ``tables_long.csv``, ``tables.csv``, ``tables.json``, ``tables.md``
and ``tables_time.png`` into ``--out``; the layout of the tables is
:mod:`experiments.tables_report`; the method: ``docs/yagel.md``.

    python -m experiments.tables                  # about 25 minutes
    python -m experiments.tables --update-docs    # ... and the tables section of results.md
    python -m experiments.tables --quick          # the embedded mesh, under a minute
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import slicer
from experiments import _runner
from experiments._util import (RESULTS_MD, ROOT, dataset_scene, frame_seconds, json_default,
                               machine_info, median_seconds, proc_status_bytes, timed,
                               update_section, write_csv)
from experiments.tables_report import (METHODS, PAPER, PAPER_FOR, TITLES, WIDE_COLUMNS,
                                       markdown, plot, trunc2, wide_rows)


DATASETS = ("spx", "bluntfin", "post", "big")
REGIONS = (32, 50, 72, 100, "nyquist")
QUICK = {"datasets": ("default",), "regions": (16, 32, "nyquist"), "repeat": 1,
         "memory": "largest", "chunk_study": False, "brute_budget": 2.0}

#: Seconds a single brute-force run may be predicted to take before it is skipped.
BRUTE_BUDGET_S = 30.0
#: Seconds a single render may be predicted to take before it is skipped.
RENDER_BUDGET_S = 120.0
#: Predicted slice-stack size (GB) above which a configuration is skipped.
MAX_STACK_GB = 4.0
#: A warm-up longer than this (s) reduces the timed runs to 3.
SLOW_RUN_S = 10.0
#: Render size (pixels) for the render-time column.
RENDER_SIZE = (512, 512)
#: Chunk sizes (candidate pairs) of the z-region kernel compared by --chunk-study.
CHUNK_STUDY = (2_000_000, 500_000, 200_000, 50_000)

LONG_COLUMNS = (
    "dataset", "n_tets", "n_degenerate", "regions", "n_planes", "spacing", "method", "status",
    "slice_s", "slice_s_min", "slice_s_max", "n_runs", "triangles", "vertices",
    "avg_slices_per_tet", "cut_planes_per_tet", "examined_per_tet", "missed_tets",
    "same_as_zregion", "struct_bytes", "stack_bytes", "traced_peak_bytes", "rss_before_bytes",
    "rss_peak_bytes", "probe_slice_s", "render_s", "render_draw_s", "render_note", "loadavg")
# ------------------------------------------------------------------ helpers
def default_data_dir():
    """``$SLICER_DATA``, else the shared ``../shared/data`` next to the repo (if any)."""
    env = os.environ.get("SLICER_DATA")
    if env:
        return env
    shared = ROOT.parent / "shared" / "data"
    return str(shared) if shared.is_dir() else None


def load(name, data_dir):
    """(dataset scene, None), or (None, why) when the dataset is missing."""
    try:
        return dataset_scene(name, data_dir), None
    except slicer.DatasetError as exc:
        return None, str(exc)


# --------------------------------------------------------------- renderer
class RenderTimer:
    """Render time of a stack through :func:`slicer.render` on one GL renderer."""

    def __init__(self, enabled=True):
        self.note = None
        self.renderer = None
        self.rate = None  # seconds per triangle, from the last render
        if not enabled:
            self.note = "render not requested (--no-render)"
            return
        from slicer.renderers.gl import Renderer
        try:
            self.renderer = Renderer(RENDER_SIZE)
        except slicer.RenderError as exc:  # no GL context: leave the column empty
            self.note = f"render time not measured: {type(exc).__name__}: {exc}"

    def time(self, stack, view, tf, repeat=3):
        """(median total s, median draw s, note) of rendering ``stack``."""
        if self.renderer is None:
            return None, None, self.note
        pred = None if self.rate is None else self.rate * stack.n_triangles
        if pred is not None and pred > RENDER_BUDGET_S:
            return None, None, (f"render skipped: predicted {pred:.0f} s > budget "
                                f"{RENDER_BUDGET_S:.0f} s")
        # one frame when slow: shaders and buffers are warm from earlier frames
        slow = pred is not None and pred > SLOW_RUN_S
        try:
            samples, _ = frame_seconds(
                lambda: slicer.render(stack, view, tf, renderer=self.renderer,
                                      size=RENDER_SIZE), 1 if slow else repeat,
                warmup=0 if slow else 1)
        except slicer.SlicerError as exc:
            return None, None, f"render failed: {type(exc).__name__}: {exc}"
        med = median_seconds(samples, ("total", "draw"))
        self.rate = med["total"] / max(stack.n_triangles, 1)
        return med["total"], med["draw"], None


# ------------------------------------------------------------ memory probe
def probe(spec):
    """Slice once in this (fresh) process and report its memory; prints JSON."""
    import tracemalloc

    import psutil

    from slicer import TetMesh, View, ZRegions, slice_mesh
    from slicer.planes.regions import ZRegionIndex

    d = np.load(spec["npz"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = TetMesh.from_arrays(d["points"], d["tets"], {"f": d["scalar"]})
    mesh.tet_edges
    view = View(np.array(spec["direction"]), np.array(spec["view_up"]),
                np.array(spec["focal_point"]), float(spec["parallel_scale"]))
    regions = ZRegions.uniform_regions(spec["z0"], spec["z1"], spec["n"])
    gc.collect()
    rss0 = psutil.Process().memory_info().rss
    tracemalloc.start()
    t = time.perf_counter()
    stack = slice_mesh(mesh, view, regions, method=spec["method"])
    dt = time.perf_counter() - t
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    if spec["method"] == "yagel":
        struct = stack.meta["yagel"]["struct_bytes"]
    elif spec["method"] == "zregion":
        z = view.depth(mesh.points)
        struct = ZRegionIndex.build(z[mesh.tets], regions).nbytes()
    else:
        struct = 0
    out = {"traced_peak_bytes": int(peak), "rss_before_bytes": int(rss0),
           "rss_peak_bytes": proc_status_bytes("VmHWM"), "stack_bytes": int(stack.nbytes),
           "struct_bytes": int(struct), "probe_slice_s": dt}
    print(json.dumps(out))


def run_probe(spec, timeout=3600):
    cmd = [sys.executable, "-m", "experiments.tables", "--probe", json.dumps(spec)]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"memory probe failed: {r.stderr.strip().splitlines()[-1:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------ drift
def drift_stats(stack, mesh, view, scalar, regions):
    """How far Yagel's incremental values are from a direct recomputation.

    For every non-welded vertex, x, y, scalar and weight recomputed from its
    edge's endpoints at the plane's depth (the z-region kernel's formula) are
    compared with the incremental ones. Returns maxima, in absolute units,
    relative to ``e_min`` (positions) and in units of ``eps * scale``.
    """
    from slicer.constants import PLANE_SNAP_RTOL
    from slicer.slicing import snap_depths

    vs = view.project(mesh.points)
    z = snap_depths(vs[:, 2], regions.planes, PLANE_SNAP_RTOL * (regions.z_max - regions.z_min))
    eps = np.finfo(np.float64).eps
    vplane = np.repeat(np.arange(stack.n_planes), np.diff(stack.vertex_offsets))
    dxy = ds = dw = 0.0
    steps = 0
    step = 4_000_000
    for a in range(0, stack.n_vertices, step):
        sl = slice(a, a + step)
        e = mesh.edges[stack.edge_ids[sl]]
        p = stack.plane_depths[vplane[sl]]
        za, zb = z[e[:, 0]], z[e[:, 1]]
        inner = np.maximum(za, zb) != p
        e, p, za, zb = e[inner], p[inner], za[inner], zb[inner]
        w = (p - za) / (zb - za)
        xy = vs[e[:, 0], :2] + w[:, None] * (vs[e[:, 1], :2] - vs[e[:, 0], :2])
        s = scalar[e[:, 0]] + w * (scalar[e[:, 1]] - scalar[e[:, 0]])
        if len(w):
            dxy = max(dxy, float(np.abs(stack.vertices[sl][inner, :2] - xy).max()))
            ds = max(ds, float(np.abs(stack.scalars[sl][inner] - s).max()))
            dw = max(dw, float(np.abs(stack.weights[sl][inner] - w).max()))
            first = np.searchsorted(regions.planes, np.minimum(za, zb), side="right")
            k = stack.plane_ids[vplane[sl][inner]]
            steps = max(steps, int((k - first).max()))
    sxy = float(np.abs(vs[:, :2]).max()) or 1.0
    ss = float(np.abs(scalar).max()) or 1.0
    return {"max_increments": steps, "max_dxy": dxy, "max_dscalar": ds, "max_dweight": dw,
            "max_dxy_over_e_min": dxy / mesh.e_min,
            "max_dxy_ulps": dxy / (eps * sxy), "max_dscalar_ulps": ds / (eps * ss),
            "max_dweight_ulps": dw / eps}


# ------------------------------------------------------- view / counting
def candidate_views(mesh, name):
    """Axis views and the dataset's registered view, by label."""
    out = {}
    for label, d, up in (("-z (default)", (0, 0, -1), (0, 1, 0)), ("+z", (0, 0, 1), (0, 1, 0)),
                         ("-x", (-1, 0, 0), (0, 1, 0)), ("+x", (1, 0, 0), (0, 1, 0)),
                         ("-y", (0, -1, 0), (0, 0, 1)), ("+y", (0, 1, 0), (0, 0, 1))):
        out[label] = slicer.View.fit(mesh.bounds, d, up)
    scene = slicer.datasets.load_scene(name)
    if scene.direction is not None:
        d = ", ".join(f"{c:g}" for c in scene.direction)
        out[f"registry view (direction ({d}), azimuth {scene.azimuth or 0:g}, elevation "
            f"{scene.elevation or 0:g})"] = scene.make_view(mesh)
    return out


def avg_slices(mesh, view, regions):
    from slicer.planes.regions import ZRegionIndex
    z = view.depth(mesh.points)
    return ZRegionIndex.build(z[mesh.tets], regions).avg_slices_per_tet


def view_check(mesh, name):
    """Avg slices/tet of each candidate view at 32, 50, 72, 100 against the paper."""
    from slicer.planes.spacing import depth_range
    from slicer.planes.regions import ZRegions
    paper = PAPER.get(PAPER_FOR.get(name, ""), None)
    rows = []
    for label, view in candidate_views(mesh, name).items():
        z0, z1 = depth_range(mesh, view)
        vals = {k: avg_slices(mesh, view, ZRegions.uniform_regions(z0, z1, k))
                for k in (32, 50, 72, 100)}
        row = {"view": label, "direction": view.direction.round(6).tolist(),
               **{f"avg_{k}": v for k, v in vals.items()}}
        if paper and name != "post":
            diffs = [abs(vals[k] - paper["rows"][k][1]) for k in vals]
            row["max_abs_diff"] = max(diffs)
            row["matches_truncated"] = all(trunc2(vals[k]) == paper["rows"][k][1] for k in vals)
        rows.append(row)
    return rows


def nyquist_hypotheses(mesh, view):
    """Spx: which region rule gives the paper's 164 planes and 8.02 slices/tet."""
    from slicer.planes.spacing import depth_range, nyquist_count
    from slicer.planes.regions import ZRegions
    z0, z1 = depth_range(mesh, view)
    e = mesh.e_min
    k_ours = nyquist_count(mesh, view)
    out = [{"rule": f"ours: K = floor(extent / e_min) + 1 = {k_ours}, uniform",
            "n_planes": k_ours,
            "avg_slices_per_tet": avg_slices(mesh, view, ZRegions.uniform_regions(z0, z1,
                                                                                  k_ours))},
           {"rule": "K = 164 uniform over the depth range (spacing > e_min)", "n_planes": 164,
            "avg_slices_per_tet": avg_slices(mesh, view, ZRegions.uniform_regions(z0, z1, 164))},
           {"rule": "spacing = e_min, 164 regions, the last one absorbing the remainder",
            "n_planes": 164,
            "avg_slices_per_tet": avg_slices(mesh, view, ZRegions.from_bounds(
                np.concatenate([z0 + e * np.arange(164), [z1]])))}]
    for r in out:
        r["trunc2"] = trunc2(r["avg_slices_per_tet"])
    out.append({"rule": "ceil(extent / e_min)", "n_planes": int(math.ceil((z1 - z0) / e)),
                "extent_over_e_min": (z1 - z0) / e})
    return out


# ------------------------------------------------------------- the run
def run(datasets=DATASETS, regions=REGIONS, methods=METHODS, repeat=5, data_dir=None,
        memory="all", render=True, brute_budget=BRUTE_BUDGET_S, max_stack_gb=MAX_STACK_GB,
        chunk_study=True, progress=True, log=print):
    """Run the experiment; returns the results dict (see module docstring)."""
    from tqdm import tqdm

    from slicer.planes.spacing import depth_range
    from slicer.planes.regions import ZRegionIndex

    data_dir = data_dir if data_dir is not None else default_data_dir()
    results = {"machine": machine_info(), "started": time.strftime("%Y-%m-%d %H:%M:%S"),
               "config": {"datasets": list(datasets), "regions": [str(r) for r in regions],
                          "methods": list(methods), "repeat": repeat, "memory": memory,
                          "brute_budget_s": brute_budget, "render_budget_s": RENDER_BUDGET_S,
                          "max_stack_gb": max_stack_gb, "render_size": list(RENDER_SIZE),
                          "data_dir": data_dir, "view": "View.default(mesh): looking down -z, "
                                                        "+y up, fitted to the bounds"},
               "datasets": {}, "skipped_datasets": {}, "rows": [], "notes": []}
    scenes = {}
    for name in datasets:
        ds, why = load(name, data_dir)
        if ds is None:
            log(f"tables: {name}: skipped, not available ({why})")
            results["skipped_datasets"][name] = why
            continue
        scenes[name] = ds
    timer = RenderTimer(render)
    if timer.note:
        results["notes"].append(timer.note)
    tasks = sum(len(regions) * len(methods) for _ in scenes)
    bar = tqdm(total=tasks, desc="tables", unit="run", disable=not progress, file=sys.stderr)
    tmp = tempfile.TemporaryDirectory(prefix="tables-")
    try:
        for name, ds in scenes.items():
            mesh = ds.mesh
            view = slicer.View.default(mesh)  # the paper's tables: looking down -z
            mesh.tet_edges  # derived data once, outside every timing
            field = mesh.field_name() if mesh.fields else None
            scalar = mesh.fields[field] if field else np.zeros(mesh.n_points)
            z0, z1 = depth_range(mesh, view)
            nyq = slicer.nyquist_count(mesh, view)
            info = {"title": TITLES.get(name, name), "n_tets": mesh.n_tets,
                    "n_points": mesh.n_points, "n_degenerate": mesh.n_degenerate,
                    "n_edges": int(len(mesh.edges)), "field": field, "e_min": mesh.e_min,
                    "depth_range": [z0, z1], "nyquist_regions": nyq,
                    "paper_nyquist_regions": PAPER.get(PAPER_FOR.get(name, ""), {}).get("nyquist"),
                    "view": view.to_dict(), "mesh_bytes": mesh.nbytes,
                    "view_check": view_check(mesh, name)}
            if name == "spx":
                info["nyquist_hypotheses"] = nyquist_hypotheses(mesh, view)
            results["datasets"][name] = info
            npz = Path(tmp.name) / f"{name}.npz"
            np.savez(npz, points=mesh.points, tets=mesh.tets, scalar=scalar)
            counts = sorted({nyq if r == "nyquist" else int(r) for r in regions})
            labels = {k: ("nyquist" if k == nyq and "nyquist" in regions else str(k))
                      for k in counts}
            prev = {}  # method -> (n_planes, seconds, stack bytes)
            for k in counts:
                reg = slicer.make_regions(mesh, view, regions=k)
                base = {"dataset": name, "n_tets": mesh.n_tets, "n_degenerate": mesh.n_degenerate,
                        "regions": labels[k], "n_planes": k, "spacing": float(reg.spacing[0])}
                ref = None
                big = [v for v in prev.values() if v[2]]
                if big:
                    kp, _, bp = max(big)
                    pred = bp * k / kp / 1e9
                    if pred > max_stack_gb:
                        why = (f"skipped: predicted stack {pred:.1f} GB > budget "
                               f"{max_stack_gb:g} GB (--max-stack-gb)")
                        for method in methods:
                            results["rows"].append({**base, "method": method, "status": why})
                            bar.update(1)
                        log(f"tables: {name} {labels[k]}: {why}")
                        continue
                for method in methods:
                    row = {**base, "method": method, "status": "ok"}
                    if method == "brute" and "brute" in prev:
                        kp, tp, _ = prev["brute"]
                        pred = tp * k / kp
                        if pred > brute_budget:
                            row["status"] = (f"skipped: predicted {pred:.0f} s per run > "
                                             f"budget {brute_budget:g} s (--brute-budget)")
                            results["rows"].append(row)
                            bar.update(1)
                            continue
                    bar.set_postfix_str(f"{name} {labels[k]} {method}")
                    try:
                        t = timed(lambda: slicer.slice_mesh(mesh, view, reg, field=field,
                                                            method=method), repeat,
                                  slow_s=SLOW_RUN_S)
                    except slicer.SlicingError as exc:  # e.g. no memory for it now
                        row["status"] = f"not run: {exc}"
                        results["rows"].append(row)
                        bar.update(1)
                        log(f"tables: {name} {labels[k]} {method}: {exc}")
                        continue
                    stack, st = t.result, t.result.stats
                    row.update(loadavg=os.getloadavg()[0], slice_s=t.median, slice_s_min=t.min,
                               slice_s_max=t.max, n_runs=len(t.times),
                               triangles=stack.n_triangles, vertices=stack.n_vertices,
                               avg_slices_per_tet=st.avg_slices_per_tet,
                               cut_planes_per_tet=st.cut_planes_per_tet,
                               examined_per_tet=st.examined_pairs / mesh.n_tets,
                               missed_tets=st.missed_tets, stack_bytes=stack.nbytes)
                    if ref is None:
                        ref = (stack.triangle_offsets.copy(), stack.vertex_offsets.copy())
                        row["same_as_zregion"] = True if method == "zregion" else None
                    if method != "zregion":
                        row["same_as_zregion"] = bool(
                            np.array_equal(ref[0], stack.triangle_offsets)
                            and np.array_equal(ref[1], stack.vertex_offsets))
                    if method == methods[0]:
                        r_s, r_draw, note = timer.time(stack, view, ds.tf)
                        row.update(render_s=r_s, render_draw_s=r_draw, render_note=note)
                        if note and note == timer.note and note not in results["notes"]:
                            results["notes"].append(note)
                    if method == "zregion":
                        z = view.depth(mesh.points)
                        row["struct_bytes"] = ZRegionIndex.build(z[mesh.tets], reg).nbytes()
                    if method == "yagel":
                        row["struct_bytes"] = stack.meta["yagel"]["struct_bytes"]
                        if k == counts[-1]:
                            info["drift"] = {"n_planes": k, **drift_stats(stack, mesh, view,
                                                                          scalar, reg)}
                    prev[method] = (k, row["slice_s"], stack.nbytes)
                    stack = st = t = None
                    gc.collect()
                    if memory == "all" or (memory == "largest" and k == counts[-1]):
                        bar.set_postfix_str(f"{name} {labels[k]} {method} (memory)")
                        spec = {"npz": str(npz), "method": method, "z0": z0, "z1": z1, "n": k,
                                **view.to_dict()}
                        try:
                            row.update(run_probe(spec))
                        except (RuntimeError, subprocess.SubprocessError) as exc:
                            row["status"] = f"ok; {exc}"
                    results["rows"].append(row)
                    bar.update(1)
        if chunk_study and "bluntfin" in scenes and "zregion" in methods:
            results["chunk_study"] = run_chunk_study(scenes["bluntfin"].mesh, repeat=3)
    finally:
        bar.close()
        tmp.cleanup()
    results["machine"]["loadavg_end"] = list(os.getloadavg())
    results["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    results["wide"] = wide_rows(results)
    return results


def run_on_workers(datasets, args, kw):
    """:func:`run`, one task per dataset through the sweep runner; the results merged."""
    from experiments.tables import run as run_one  # by its module's name, not __main__
    from slicer.sweep.runner import Task, run_tasks
    done = run_tasks([Task(f"tables-{n}", run_one, (), dict(kw, datasets=(n,)))
                      for n in datasets], **_runner.options(args), progress=not args.no_progress)
    bad = [f"{k}: {o.error}" for k, o in done.items() if not o.ok]
    if bad:
        raise SystemExit("tables: " + "; ".join(bad))
    parts = [o.value for o in done.values()]
    results = dict(parts[0], machine=machine_info(), notes=[], rows=[], datasets={},
                   skipped_datasets={})
    results["config"] = dict(results["config"], datasets=list(datasets),
                             runner={k: v for k, v in _runner.options(args).items()
                                     if k != "client"})
    for p in parts:
        for k in ("datasets", "skipped_datasets"):
            results[k].update(p[k])
        results["rows"] += p["rows"]
        results["notes"] += [n for n in p["notes"] if n not in results["notes"]]
        if "chunk_study" in p:
            results["chunk_study"] = p["chunk_study"]
    results["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    results["machine"]["loadavg_end"] = list(os.getloadavg())
    results["wide"] = wide_rows(results)
    return results


def run_chunk_study(mesh, n_planes=500, repeat=3):
    """z-region slicing time against the kernel's chunk size (max_pairs)."""
    view = slicer.View.default(mesh)
    reg = slicer.make_regions(mesh, view, regions=n_planes)
    out = []
    for mp in CHUNK_STUDY + (None,):
        kw = {"max_pairs": mp} if mp else {"method": "yagel"}  # Yagel for reference
        t = timed(lambda: slicer.slice_mesh(mesh, view, reg, **kw), repeat, slow_s=SLOW_RUN_S)
        out.append({"dataset": "bluntfin", "n_planes": n_planes, "max_pairs": mp,
                    **({} if mp else {"method": "yagel"}), "slice_s": t.median,
                    "n_runs": len(t.times), "triangles": t.result.n_triangles})
        t = None
    return out


def profile(spec, out, data_dir=None):
    """Line profiles of the z-region and Yagel kernels on one configuration.

    ``spec`` is ``DATASET:N`` (N a count or ``nyquist``). Writes
    ``profile_zregion.txt`` and ``profile_yagel.txt`` under ``out``.
    """
    import io
    try:
        from line_profiler import LineProfiler
    except ImportError:
        raise SystemExit("tables: --profile needs line_profiler "
                         "(python -m pip install line_profiler)") from None

    from slicer.slicing import runs as R
    from slicer.slicing import yagel as Y
    from slicer.slicing import zregion as Z
    name, _, n = spec.partition(":")
    ds, why = load(name, data_dir if data_dir is not None else default_data_dir())
    if ds is None:
        raise SystemExit(f"tables: {name}: not available ({why})")
    mesh = ds.mesh
    view = slicer.View.default(mesh)
    mesh.tet_edges
    reg = slicer.make_regions(mesh, view, regions=n or 100)
    kernels = {"zregion": [Z.slice_zregion, R.tet_runs, R.fill_planes, R._vertices,
                           R._triangles, Z.slice_planes_welded],
               "yagel": [Y.slice_yagel, Y._ActiveEdges.sweep_to, Y._ActiveCells.sweep_to,
                         Y._cross_reference, Y._direct, Y._weld]}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for method, fns in kernels.items():
        slicer.slice_mesh(mesh, view, reg, method=method)  # warm-up
        lp = LineProfiler()
        for f in fns:
            lp.add_function(f)
        lp.enable()
        t = time.perf_counter()
        slicer.slice_mesh(mesh, view, reg, method=method)
        dt = time.perf_counter() - t
        lp.disable()
        buf = io.StringIO()
        lp.print_stats(stream=buf, output_unit=1e-3)
        path = out / f"profile_{method}.txt"
        path.write_text(f"# {name}, {reg.num_regions} planes, {method}: {dt:.3f} s under the "
                        f"profiler\n" + buf.getvalue())
        print(f"wrote {path}", file=sys.stderr)


# ------------------------------------------------------------- outputs
def write_outputs(results, out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "tables_long.csv", results["rows"], LONG_COLUMNS)
    write_csv(out / "tables.csv", results["wide"], WIDE_COLUMNS)
    with open(out / "tables.json", "w") as f:
        json.dump(results, f, indent=1, default=json_default)
    (out / "tables.md").write_text(markdown(results))
    plot(results, out / "tables_time.png")
    return [out / n for n in ("tables_long.csv", "tables.csv", "tables.json", "tables.md",
                              "tables_time.png")]


def update_docs(results, out):
    """Write the generated tables into docs/results.md (between the ``tables``
    markers) and the plot into docs/img/."""
    update_section(RESULTS_MD, "tables", markdown(results) + "\n![slicing time vs num_regions, "
                   "per method and dataset](img/tables_time.png)\n\n",
                   raw=[Path(out) / "tables.json", Path(out) / "tables.csv", Path(out) / "tables_long.csv"])
    (ROOT / "docs" / "img").mkdir(exist_ok=True)
    shutil.copy(Path(out) / "tables_time.png", ROOT / "docs" / "img" / "tables_time.png")


# ------------------------------------------------------------------- CLI
def parse_args(argv=None):
    p = argparse.ArgumentParser(
        prog="python -m experiments.tables",
        description="Reproduce the paper's Tables 1-5: z-regions vs Yagel et al. (1996) vs "
                    "brute force, side by side in one run.")
    p.add_argument("--out", default=str(ROOT / "experiments" / "results"),
                   help="output directory (default experiments/results)")
    p.add_argument("--quick", action="store_true",
                   help="the embedded default mesh only, 16/32/Nyquist regions, one run each "
                        "(under a minute; used by the tests)")
    p.add_argument("--datasets", help=f"comma-separated (default {','.join(DATASETS)})")
    p.add_argument("--regions", help="comma-separated counts and/or 'nyquist' "
                                     "(default 32,50,72,100,nyquist)")
    p.add_argument("--methods", help=f"comma-separated (default {','.join(METHODS)})")
    p.add_argument("--repeat", type=int, help="timed runs per configuration (default 5)")
    p.add_argument("--memory", choices=("all", "largest", "none"),
                   help="memory probes: every configuration, the largest count per dataset, "
                        "or none (default all)")
    p.add_argument("--no-render", action="store_true", help="leave the render column empty")
    p.add_argument("--no-chunk-study", action="store_true",
                   help="skip the z-region chunk-size study on Blunt fin")
    p.add_argument("--brute-budget", type=float, metavar="S",
                   help=f"skip brute force where a run is predicted to exceed S seconds "
                        f"(default {BRUTE_BUDGET_S:g}; {QUICK['brute_budget']:g} with --quick)")
    p.add_argument("--max-stack-gb", type=float, default=MAX_STACK_GB, metavar="G",
                   help=f"skip configurations whose stack is predicted above G GB "
                        f"(default {MAX_STACK_GB:g})")
    p.add_argument("--data-dir", help="dataset directory (default $SLICER_DATA or "
                                      "../shared/data)")
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true",
                   help="write the tables into docs/results.md and the plot into docs/img/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--profile", metavar="DATASET:N",
                   help="only line-profile the z-region and Yagel kernels on one "
                        "configuration (e.g. bluntfin:1000), writing profile_*.txt")
    p.add_argument("--probe", help=argparse.SUPPRESS)
    _runner.add_arguments(p)  # on workers: one task per dataset (times then not comparable)
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    if args.probe:
        probe(json.loads(args.probe))
        return 0
    if args.profile:
        profile(args.profile, args.out, args.data_dir)
        return 0
    cfg = dict(QUICK) if args.quick else {"datasets": DATASETS, "regions": REGIONS,
                                          "repeat": 5, "memory": "all", "chunk_study": True,
                                          "brute_budget": BRUTE_BUDGET_S}
    if args.brute_budget is not None:
        cfg["brute_budget"] = args.brute_budget
    if args.datasets:
        cfg["datasets"] = tuple(s.strip() for s in args.datasets.split(",") if s.strip())
    if args.regions:
        cfg["regions"] = tuple(s.strip().lower() if s.strip().lower() == "nyquist"
                               else int(s) for s in args.regions.split(",") if s.strip())
    if args.repeat:
        cfg["repeat"] = args.repeat
    if args.memory:
        cfg["memory"] = args.memory
    methods = tuple(s.strip() for s in args.methods.split(",")) if args.methods else METHODS
    methods = tuple(sorted(set(methods), key=lambda m: METHODS.index(m) if m in METHODS else -1))
    bad = [m for m in methods if m not in METHODS]
    if bad or "zregion" not in methods:
        raise SystemExit(f"tables: methods must include zregion and be among "
                         f"{', '.join(METHODS)}; got {', '.join(methods)}")
    kw = dict(regions=cfg["regions"], methods=methods,
              repeat=cfg["repeat"], data_dir=args.data_dir, memory=cfg["memory"],
              render=not args.no_render, brute_budget=cfg["brute_budget"],
              max_stack_gb=args.max_stack_gb,
              chunk_study=cfg["chunk_study"] and not args.no_chunk_study,
              progress=not args.no_progress)
    if _runner.in_process(args):
        results = run(datasets=cfg["datasets"], log=lambda s: print(s, file=sys.stderr), **kw)
    else:
        results = run_on_workers(cfg["datasets"], args, dict(kw, progress=False))
    files = write_outputs(results, args.out)
    if args.update_docs:
        update_docs(results, args.out)
    print(markdown(results))
    for f in files:
        print(f"wrote {f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
