"""The paper's Tables 1-5: z-regions vs Yagel et al. (1996) vs brute force.

``python -m experiments.tables`` slices Spx, Blunt fin, the post (in place of
the Delta wing, which could not be found) and the generated ``big`` mesh with
num_regions = 32, 50, 72, 100 and the Nyquist count, by the three methods of
:func:`slicer.slice_mesh`, all in one run on one machine, and writes

* ``tables_long.csv``: one row per (dataset, num_regions, method);
* ``tables.csv``: one row per (dataset, num_regions), the methods side by
  side with the paper's figures in adjacent columns;
* ``tables.json``: everything, with the machine, the configuration, the
  Nyquist counts, the view/counting check and the drift of Yagel's
  incremental intersections;
* ``tables.md``: the tables laid out like the paper's Tables 1-5;
* ``tables_time.png``: slicing time vs num_regions, per method and dataset.

Timings are the median of ``--repeat`` runs after one warm-up (3 runs when a
warm-up took more than :data:`SLOW_RUN_S`). Memory is measured in a fresh
interpreter per (dataset, num_regions, method): the peak bytes of Python and
NumPy allocations during the call (``tracemalloc``, output included), the
process's resident size before the call and its peak (``ru_maxrss``), and the
bytes of each method's own depth data structures. ``brute`` is skipped where
a run is predicted (from its smaller counts, pairs scale as num_regions) to
exceed ``--brute-budget`` seconds; every method is skipped where the stack is
predicted to exceed ``--max-stack-gb``. Skips are stated in every output.

``--quick`` runs the embedded default mesh only, in well under a minute (the
tests use it). ``--update-docs`` writes the generated tables into
``docs/results.md`` (between the section's markers) and the plot into
``docs/img/tables_time.png``.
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
from experiments._util import (RESULTS_MD, ROOT, dataset_scene, frame_seconds, json_default,
                               machine_info, machine_summary, median_seconds, proc_status_bytes, timed,
                               update_section, write_csv)


#: The paper's figures (SGI R10000 194 MHz): per dataset its tet count and, per
#: num_regions, (slicing time in s, avg slices/tet). Spx's Nyquist row is 164.
PAPER = {
    "spx": {"tets": 12936, "nyquist": 164,
            "rows": {32: (0.09, 2.34), 50: (0.15, 3.12), 72: (0.17, 4.04), 100: (0.24, 5.25),
                     164: (0.42, 8.02)}},
    "bluntfin": {"tets": 187395, "nyquist": None,
                 "rows": {32: (1.00, 2.00), 50: (1.42, 2.58), 72: (1.85, 3.29),
                          100: (2.69, 4.19)}},
    "delta": {"tets": 1005675, "nyquist": None,
              "rows": {32: (1.43, 1.11), 50: (1.74, 1.18), 72: (2.04, 1.26), 100: (2.53, 1.36)}},
}
#: Whose paper figures stand beside each of our datasets.
PAPER_FOR = {"spx": "spx", "bluntfin": "bluntfin", "post": "delta"}
TITLES = {"spx": "Spx", "bluntfin": "Blunt fin", "post": "Post (for Delta wing)",
          "big": "big (generated)", "default": "default (embedded)"}

DATASETS = ("spx", "bluntfin", "post", "big")
REGIONS = (32, 50, 72, 100, "nyquist")
METHODS = ("zregion", "yagel", "brute")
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
WIDE_COLUMNS = (
    "dataset", "regions", "n_planes", "n_tets", "paper_tets", "triangles",
    "avg_slices_per_tet", "avg_slices_per_tet_trunc2", "paper_avg_slices_per_tet",
    "cut_planes_per_tet", "zregion_s", "yagel_s", "brute_s", "paper_s", "render_s",
    "speed_ratio_zregion_yagel", "speed_ratio_zregion_brute", "speed_ratio_zregion_yagel_min",
    "speed_ratio_zregion_brute_min", "zregion_s_min", "yagel_s_min", "brute_s_min",
    "zregion_struct_bytes",
    "yagel_struct_bytes", "zregion_traced_peak_bytes", "yagel_traced_peak_bytes",
    "brute_traced_peak_bytes", "zregion_rss_peak_bytes", "yagel_rss_peak_bytes",
    "brute_rss_peak_bytes", "notes")


# ------------------------------------------------------------------ helpers
def trunc2(x):
    """``x`` truncated (not rounded) to two decimals, as the paper's figures are."""
    return math.floor(x * 100 + 1e-9) / 100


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
        from slicer.render.gl import Renderer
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
    from slicer.zregion import ZRegionIndex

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
    from slicer.zregion import ZRegionIndex
    z = view.depth(mesh.points)
    return ZRegionIndex.build(z[mesh.tets], regions).avg_slices_per_tet


def view_check(mesh, name):
    """Avg slices/tet of each candidate view at 32, 50, 72, 100 against the paper."""
    from slicer.spacing import depth_range
    from slicer.zregion import ZRegions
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
    from slicer.spacing import depth_range, nyquist_count
    from slicer.zregion import ZRegions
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

    from slicer.spacing import depth_range
    from slicer.zregion import ZRegionIndex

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
                    t = timed(lambda: slicer.slice_mesh(mesh, view, reg, field=field,
                                                        method=method), repeat, slow_s=SLOW_RUN_S)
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
    kernels = {"zregion": [Z.slice_zregion, Z.tet_planes, Z.slice_planes,
                           Z.slice_planes_welded],
               "yagel": [Y.slice_yagel, Y._direct, Y._weld]}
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


def wide_rows(results):
    """One row per (dataset, num_regions): methods side by side, paper adjacent."""
    out = []
    by = {}
    for r in results["rows"]:
        by.setdefault((r["dataset"], r["regions"], r["n_planes"]), {})[r["method"]] = r
    for (name, label, k), ms in by.items():
        paper = PAPER.get(PAPER_FOR.get(name, ""))
        pk = k if label != "nyquist" else (paper or {}).get("nyquist")
        prow = (paper or {}).get("rows", {}).get(pk) if pk else None
        first = next((m for m in ms.values() if m.get("triangles") is not None), {})
        row = {"dataset": name, "regions": label, "n_planes": k,
               "n_tets": results["datasets"][name]["n_tets"],
               "paper_tets": paper["tets"] if paper else None,
               "triangles": first.get("triangles"),
               "avg_slices_per_tet": first.get("avg_slices_per_tet"),
               "avg_slices_per_tet_trunc2": (trunc2(first["avg_slices_per_tet"])
                                             if first.get("avg_slices_per_tet") else None),
               "paper_avg_slices_per_tet": prow[1] if prow else None,
               "cut_planes_per_tet": first.get("cut_planes_per_tet"),
               "paper_s": prow[0] if prow else None,
               "render_s": first.get("render_s")}
        for m in METHODS:
            r = ms.get(m, {})
            row[f"{m}_s"] = r.get("slice_s")
            row[f"{m}_s_min"] = r.get("slice_s_min")
            row[f"{m}_struct_bytes"] = r.get("struct_bytes")
            row[f"{m}_traced_peak_bytes"] = r.get("traced_peak_bytes")
            row[f"{m}_rss_peak_bytes"] = r.get("rss_peak_bytes")
        tz = row["zregion_s"]
        row["speed_ratio_zregion_yagel"] = (row["yagel_s"] / tz) if tz and row["yagel_s"] \
            else None
        row["speed_ratio_zregion_brute"] = (row["brute_s"] / tz) if tz and row["brute_s"] \
            else None
        tz = row["zregion_s_min"]
        for m in ("yagel", "brute"):
            tm = row[f"{m}_s_min"]
            row[f"speed_ratio_zregion_{m}_min"] = (tm / tz) if tz and tm else None
        notes = [f"{m}: {r['status']}" for m, r in ms.items() if r["status"] != "ok"]
        notes += [r["render_note"] for r in ms.values() if r.get("render_note")
                  and r["render_note"] not in results["notes"]]
        notes += [f"{m}: output differs from zregion" for m, r in ms.items()
                  if r.get("same_as_zregion") is False]
        row["notes"] = "; ".join(notes) or None
        out.append({c: row.get(c) for c in WIDE_COLUMNS})
    return out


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


def _f(x, fmt="{:.3f}", none="–"):
    return none if x is None else fmt.format(x)


def _mb(x):
    return "–" if x is None else f"{x / 1e6:,.1f}"


def markdown(results):
    """The paper's Tables 1-5 with our figures beside the paper's."""
    L = []
    m = results["machine"]
    L.append(f"Machine: {machine_summary(m)}, numpy {m['numpy']}, code at {m.get('git')}; "
             f"load average {m['loadavg'][0]:.1f} at start, "
             f"{m.get('loadavg_end', [0])[0]:.1f} at end. Run {results['started']} – {results.get('finished', '')}. "
             f"View: {results['config']['view']}. Times: median of up to "
             f"{results['config']['repeat']} runs after one warm-up; the paper's: SGI R10000 "
             "194 MHz. Speed ratio zregion/yagel = t_yagel / t_zregion (> 1: z-regions are "
             "faster), of the medians and, in brackets, of the fastest runs. Avg slices/tet: mean over tets of r1 − r0 + 1, ours to 3 decimals, the "
             "paper's (truncated to 2).")
    L.append("")
    for name, why in results["skipped_datasets"].items():
        L.append(f"- **{name} skipped**: {why}")
    for n in results["notes"]:
        L.append(f"- note: {n}")
    L.append("")
    wide = results["wide"]
    fixed = [k for k in (32, 50, 72, 100) if any(r["regions"] == str(k) for r in wide)]
    for t, k in enumerate(fixed, 1):
        L.append(f"**Table {t}** (numRegions = {k})" if k in (32, 50, 72, 100) else "")
        L.append("")
        L += _table(wide, lambda r, k=k: r["regions"] == str(k), first="dataset")
        L.append("")
    spx = [r for r in wide if r["dataset"] == ("spx" if any(x["dataset"] == "spx" for x in wide)
                                                else wide[0]["dataset"] if wide else "")]
    if spx:
        sp = spx[0]["dataset"]
        L.append(f"**Table 5** ({TITLES.get(sp, sp)}, every numRegions" +
                 ("; * the Nyquist count, ours (the paper's)" if sp == "spx" else
                  "; * the Nyquist count") + ")")
        L.append("")
        L += _table(spx, lambda r: True, first="regions")
        L.append("")
    nyq = [r for r in wide if r["regions"] == "nyquist"]
    if nyq:
        L.append("**Nyquist slicing** (every dataset at its Nyquist count; the paper reports "
                 "it for Spx only)")
        L.append("")
        L += _table(nyq, lambda r: True, first="dataset+planes")
        L.append("")
    L.append("**Nyquist counts** (ours: floor(depth extent / e_min) + 1, spacing strictly "
             "below e_min)")
    L.append("")
    L.append("| Dataset | Tets (dropped) | e_min | depth extent | Nyquist count | paper |")
    L.append("|---|---:|---:|---:|---:|---:|")
    for name, d in results["datasets"].items():
        L.append(f"| {d['title']} | {d['n_tets']:,} ({d['n_degenerate']}) | {d['e_min']:.6g} | "
                 f"{d['depth_range'][1] - d['depth_range'][0]:.6g} | {d['nyquist_regions']:,} | "
                 f"{d['paper_nyquist_regions'] or '–'} |")
    L.append("")
    if "spx" in results["datasets"] and "nyquist_hypotheses" in results["datasets"]["spx"]:
        L.append("**Spx: which rule gives the paper's 164 planes and 8.02 slices/tet**")
        L.append("")
        L.append("| Rule | planes | avg slices/tet | truncated |")
        L.append("|---|---:|---:|---:|")
        for h in results["datasets"]["spx"]["nyquist_hypotheses"]:
            if "avg_slices_per_tet" in h:
                L.append(f"| {h['rule']} | {h['n_planes']} | {h['avg_slices_per_tet']:.4f} | "
                         f"{h['trunc2']:.2f} |")
            else:
                L.append(f"| {h['rule']} (extent / e_min = {h['extent_over_e_min']:.2f}) | "
                         f"{h['n_planes']} | | |")
        L.append("")
    L.append("**View check**: avg slices/tet at 32 / 50 / 72 / 100 regions for other views "
             "(the paper does not state its view)")
    L.append("")
    L.append("| Dataset | View | 32 | 50 | 72 | 100 | max \\|ours − paper\\| | = paper "
             "(truncated) |")
    L.append("|---|---|---:|---:|---:|---:|---:|:---:|")
    for name, d in results["datasets"].items():
        for v in d["view_check"]:
            L.append(f"| {d['title']} | {v['view']} | " + " | ".join(
                f"{v[f'avg_{k}']:.3f}" for k in (32, 50, 72, 100)) + " | "
                f"{_f(v.get('max_abs_diff'))} | "
                f"{'yes' if v.get('matches_truncated') else ('no' if 'matches_truncated' in v else '–')} |")
    L.append("")
    L.append("**Peak memory** (MB): the method's own depth structures (z-regions: r0, r1, "
             "bucket order and offsets; Yagel: sorted edge and cell lists, entry pointers, "
             "the edge → AEL cross-reference and the active lists at their largest), the "
             "peak of Python/NumPy allocations during the call (tracemalloc, output stack "
             "included) and the process's peak resident size (fresh process per run; its "
             "size before slicing in brackets)")
    L.append("")
    L.append("| Dataset | numRegions | method | structures | stack | traced peak | RSS peak "
             "(before) |")
    L.append("|---|---:|---|---:|---:|---:|---:|")
    for r in results["rows"]:
        if r.get("traced_peak_bytes") is None:
            continue
        L.append(f"| {TITLES.get(r['dataset'], r['dataset'])} | {r['regions']} | {r['method']} | "
                 f"{_mb(r.get('struct_bytes'))} | {_mb(r.get('stack_bytes'))} | "
                 f"{_mb(r.get('traced_peak_bytes'))} | {_mb(r.get('rss_peak_bytes'))} "
                 f"({_mb(r.get('rss_before_bytes'))}) |")
    L.append("")
    drift = {n: d["drift"] for n, d in results["datasets"].items() if "drift" in d}
    if drift:
        L.append("**Drift of Yagel's incremental intersections** against direct "
                 "recomputation, at each dataset's largest plane count (ulps: units of "
                 "eps × the largest magnitude of the quantity)")
        L.append("")
        L.append("| Dataset | planes | max increments | max \\|Δxy\\| | / e_min | ulps | "
                 "scalar ulps | weight ulps |")
        L.append("|---|---:|---:|---:|---:|---:|---:|---:|")
        for n, d in drift.items():
            L.append(f"| {TITLES.get(n, n)} | {d['n_planes']:,} | {d['max_increments']:,} | "
                     f"{d['max_dxy']:.3g} | {d['max_dxy_over_e_min']:.2g} | "
                     f"{d['max_dxy_ulps']:.0f} | {d['max_dscalar_ulps']:.0f} | "
                     f"{d['max_dweight_ulps']:.0f} |")
        L.append("")
    if results.get("chunk_study"):
        L.append("**z-region kernel chunk size** (Blunt fin, "
                 f"{results['chunk_study'][0]['n_planes']} planes; `max_pairs` of "
                 "`slice_mesh`, default 2,000,000)")
        L.append("")
        L.append("| max_pairs | slice (s) |")
        L.append("|---:|---:|")
        for c in results["chunk_study"]:
            lab = f"{c['max_pairs']:,}" if c["max_pairs"] else "Yagel (for reference)"
            L.append(f"| {lab} | {c['slice_s']:.2f} |")
        L.append("")
    return "\n".join(L) + "\n"


def _table(wide, keep, first):
    head = ("| {} | Tets (paper) | Triangles | z-region (s) | Yagel (s) | brute (s) | paper (s) "
            "| render (s) | avg slices/tet (paper) | cut planes/tet | zregion/yagel (min) | "
            "zregion/brute (min) | notes |")
    L = [head.format({"dataset": "Dataset", "dataset+planes": "Dataset, planes"}.get(
        first, "numRegions (paper)")),
         "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in wide:
        if not keep(r):
            continue
        if first == "dataset":
            c0 = TITLES.get(r["dataset"], r["dataset"])
        elif first == "dataset+planes":
            c0 = f"{TITLES.get(r['dataset'], r['dataset'])}, {r['n_planes']:,}"
        else:
            pk = PAPER.get(PAPER_FOR.get(r["dataset"], ""), {}).get("nyquist")
            c0 = f"{r['n_planes']}" + (f"* ({pk}*)" if r["regions"] == "nyquist" and pk else
                                       ("*" if r["regions"] == "nyquist" else ""))
        tets = f"{r['n_tets']:,}" + (f" ({r['paper_tets']:,})" if r["paper_tets"] else "")
        avg = _f(r["avg_slices_per_tet"]) + (f" ({r['paper_avg_slices_per_tet']:.2f})"
                                             if r["paper_avg_slices_per_tet"] else "")
        L.append(f"| {c0} | {tets} | {_f(r['triangles'], '{:,}')} | {_f(r['zregion_s'])} | "
                 f"{_f(r['yagel_s'])} | {_f(r['brute_s'])} | {_f(r['paper_s'], '{:.2f}')} | "
                 f"{_f(r['render_s'])} | {avg} | {_f(r['cut_planes_per_tet'])} | "
                 f"{_ratio(r, 'yagel')} | {_ratio(r, 'brute')} | {r['notes'] or ''} |")
    return L


def _ratio(r, m):
    med, low = r[f"speed_ratio_zregion_{m}"], r.get(f"speed_ratio_zregion_{m}_min")
    if med is None:
        return "–"
    return f"{med:.2f}" + (f" ({low:.2f})" if low is not None else "")


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(results["datasets"])
    n = max(1, len(names))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False)
    styles = {"zregion": ("C0", "o"), "yagel": ("C1", "s"), "brute": ("C2", "^")}
    for ax, name in zip(axes[0], names):
        for method, (c, mk) in styles.items():
            pts = sorted((r["n_planes"], r["slice_s"]) for r in results["rows"]
                         if r["dataset"] == name and r["method"] == method
                         and r.get("slice_s") is not None)
            if pts:
                ax.plot(*zip(*pts), marker=mk, color=c, label=method)
        rend = sorted((r["n_planes"], r["render_s"]) for r in results["rows"]
                      if r["dataset"] == name and r.get("render_s") is not None)
        if rend:
            ax.plot(*zip(*rend), ls=":", color="0.4", marker=".", label="render")
        paper = PAPER.get(PAPER_FOR.get(name, ""))
        if paper:
            pts = sorted(paper["rows"].items())
            ax.plot([k for k, _ in pts], [v[0] for _, v in pts], ls="--", color="k", marker="x",
                    label=f"paper ({'Delta wing' if name == 'post' else 'SGI R10000'})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(TITLES.get(name, name))
        ax.set_xlabel("num_regions (planes)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("time (s)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def update_docs(results, out):
    """Write the generated tables into docs/results.md (between the ``tables``
    markers) and the plot into docs/img/."""
    update_section(RESULTS_MD, "tables", markdown(results) + "\n![slicing time vs num_regions, "
                   "per method and dataset](img/tables_time.png)\n\n")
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
    p.add_argument("--update-docs", action="store_true",
                   help="write the tables into docs/results.md and the plot into docs/img/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--profile", metavar="DATASET:N",
                   help="only line-profile the z-region and Yagel kernels on one "
                        "configuration (e.g. bluntfin:1000), writing profile_*.txt")
    p.add_argument("--probe", help=argparse.SUPPRESS)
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
    results = run(datasets=cfg["datasets"], regions=cfg["regions"], methods=methods,
                  repeat=cfg["repeat"], data_dir=args.data_dir, memory=cfg["memory"],
                  render=not args.no_render, brute_budget=cfg["brute_budget"],
                  max_stack_gb=args.max_stack_gb,
                  chunk_study=cfg["chunk_study"] and not args.no_chunk_study,
                  progress=not args.no_progress,
                  log=lambda s: print(s, file=sys.stderr))
    files = write_outputs(results, args.out)
    if args.update_docs:
        update_docs(results, args.out)
    print(markdown(results))
    for f in files:
        print(f"wrote {f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
