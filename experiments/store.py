"""The bricked Zarr store: convert speed, open time, first frame, a thin frame's RSS.

``python -m experiments.store`` builds a ``huge``-shaped mesh of ``--tets``
tetrahedra (default 10M; ``--quick``: 1M) and a tiny one, converts both to
stores (:func:`slicer.store.write_store`), then measures, each in a fresh
process (the interpreter and imports not counted, their time reported):

* **open**: :func:`slicer.store.open_store` (metadata and brick table);
* **first frame**: open plus a frame at ``--regions`` (32) planes
  (:func:`slicer.renderers.store.render_store`), against the same frame from the
  source (the generated mesh: what ``load_mesh("huge")`` does) in another
  fresh process;
* **thin-frame RSS**: the peak RSS a 2-plane frame of the big store adds above
  its process's RSS after the imports (``VmHWM`` reset then, ``VmRSS``), minus the
  same of the tiny store's, as a fraction of the big mesh's arrays;
* **convert**: the mesh's arrays written per second (bricks built, chunks
  compressed, every array written), and the seconds of the brick build alone;
* **distributed**: the frame on ``--workers`` (3) local Dask workers, each
  limited (``memory_limit``) to ``--worker-base`` (0.4 GB) plus
  ``--worker-fraction`` (0.6) of the mesh's arrays (huge: 1.8 GB, below its
  2.3 GB), each reading only its slab's bricks: the image
  against the single-process one, ``bytes_read`` of all workers against the
  store's arrays.

``--tets huge`` measures ``huge`` itself, from its store under ``$SLICER_CACHE``
(built once; the source frame then generates it, as ``SLICER_CACHE=off`` does).

Writes ``experiments/results/store.{csv,json}`` and, with ``--update-docs``,
the section "## The bricked store" of ``docs/performance.md``. The goals are
issue 28's; the machine is shared, so the load average is recorded beside
every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from experiments._util import report

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"
DOC = ROOT / "docs" / "performance.md"
SECTION = "## The bricked store"

_PROBE = """
import json, os, resource, sys, time
t0 = time.perf_counter()
import numpy as np
import zarr
import slicer
from slicer.renderers.store import render_store
from slicer.store import open_store
from slicer.model.view import View
t_import = time.perf_counter() - t0
mode, src, regions, size = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
regions = int(regions)
from experiments._util import proc_status_bytes
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")              # VmHWM from here (ru_maxrss carries the parent's peak)
rss0 = proc_status_bytes("VmRSS")
out = {"import_s": t_import, "rss_before": rss0}
t = time.perf_counter()
if mode == "store":
    s = open_store(src)
    out["open_s"] = time.perf_counter() - t
    out["open_bytes_read"] = s.bytes_read
    view = View.fit(s.bounds, direction=(0.3, -0.4, -1.0))
    from slicer.pipeline.frame import render_frame, resolve
    frame = resolve(src, view, regions=regions, size=(size, size), renderer="software")
    res = render_frame(frame)
    out["bytes_read"] = res.meta["store"]["bytes_read"] + s.bytes_read
    out["touched"] = res.meta["store"]["bricks"]["touched"]
    out["bricks"] = s.n_bricks
    if len(sys.argv) > 5:
        np.save(sys.argv[5], np.asarray(res.rgba, np.float32))
else:
    from slicer.io.huge import huge_mesh, huge_cells
    from slicer.colour.transfer import default_transfer
    mesh = huge_mesh() if src == "huge" else huge_mesh(huge_cells(float(src)))
    out["open_s"] = time.perf_counter() - t
    view = View.fit(mesh.bounds, direction=(0.3, -0.4, -1.0))
    res = slicer.render(mesh, view, default_transfer(mesh), regions=regions,
                        size=(size, size), renderer="software")
out["frame_s"] = time.perf_counter() - t
out["rss_peak"] = proc_status_bytes("VmHWM")
out["mean_rgb"] = float(np.asarray(res.image, float).mean())
print(json.dumps(out))
"""


def _probe(mode, src, regions, size, save=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    extra = [] if save is None else [str(save)]
    p = subprocess.run([sys.executable, "-c", _PROBE, mode, str(src), str(regions), str(size)]
                       + extra,
                       capture_output=True, text=True, env=env, timeout=1800)
    if p.returncode:
        raise SystemExit(f"probe {mode} {src} failed:\n{p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _convert(path, n_tets):
    from slicer.model.bricks import build_bricks
    from slicer.io.huge import huge_cells, huge_mesh
    from slicer.store import write_store
    mesh = huge_mesh(huge_cells(n_tets))
    t = time.perf_counter()
    build_bricks(mesh.points, mesh.tets)
    t_bricks = time.perf_counter() - t
    load = os.getloadavg()[0]
    res = write_store(path, mesh.points, mesh.tets, fields=dict(mesh.fields),
                      mesh_info={"positive": True, "grid": mesh.grid, "source": "huge-shaped",
                                 "e_min": mesh.e_min})
    return {"n_tets": mesh.n_tets, "n_points": mesh.n_points, "array_bytes": res["array_bytes"],
            "bytes": res["bytes"], "convert_s": res["seconds"], "bricks_s": t_bricks,
            "mb_per_s": res["array_bytes"] / 1e6 / res["seconds"],
            "mb_per_s_without_bricks": res["array_bytes"] / 1e6 / max(res["seconds"] - t_bricks,
                                                                      1e-9),
            "n_bricks": res["n_bricks"], "load": load}


def _distributed(big, regions, size, workers, fraction, base, array_bytes, want):
    """The frame on ``workers`` local workers limited to ``fraction`` of the arrays,
    through the resolver (:func:`slicer.pipeline.frame.resolve`, ``worker_memory``)."""
    import numpy as np

    from slicer.pipeline.frame import render_frame, resolve
    from slicer.store import open_store
    from slicer.model.view import View
    s = open_store(big)
    view = View.fit(s.bounds, direction=(0.3, -0.4, -1.0))
    limit = int(base + fraction * array_bytes)
    load = os.getloadavg()[0]
    t = time.perf_counter()
    frame = resolve(str(big), view, regions=regions, size=(size, size), renderer="software",
                    workers=workers, worker_memory=limit)
    res = render_frame(frame)
    seconds = time.perf_counter() - t
    d = res.meta["distributed"]
    ref = np.load(want)
    return {"what": f"distributed:{workers}", "workers": workers, "worker_memory": limit,
            "frame_s": seconds, "windows": [x["windows"] for x in d["slabs"]], "bytes_read": d["bytes_read"],
            "bytes_read_max_worker": d["bytes_read_max_worker"],
            "bytes_read_ratio": d["bytes_read"] / array_bytes,
            "max_diff_255": float(np.abs(np.asarray(res.rgba, np.float32) - ref).max() * 255),
            "load": load}


def _cached_huge():
    """``huge``'s store under ``$SLICER_CACHE`` (built now if not there), its convert."""
    from slicer.store import open_store
    from slicer.io import cached_store
    from slicer.store.cache import cached_store_path
    path = cached_store_path("huge")
    built = not path.exists()
    t = time.perf_counter()
    load = os.getloadavg()[0]
    cached_store("huge")
    seconds = time.perf_counter() - t
    s = open_store(path)
    from slicer.store import store_bytes
    ab = s.array_bytes
    return path, {"n_tets": s.n_tets, "n_points": s.n_points, "array_bytes": ab,
                  "bytes": store_bytes(path), "convert_s": seconds if built else float("nan"),
                  "bricks_s": float("nan"), "mb_per_s": ab / 1e6 / seconds if built
                  else float("nan"), "mb_per_s_without_bricks": float("nan"),
                  "n_bricks": s.n_bricks, "load": load, "built_now": built}


def run(args):
    huge = str(args.tets).strip().lower() == "huge" and not args.quick
    n = 1e6 if args.quick else ("huge" if huge else float(args.tets))
    start = os.getloadavg()   # the docs gate's: the workers below load both cores themselves
    with tempfile.TemporaryDirectory(prefix="slicer-store-bench-") as tmp:
        tiny = Path(tmp) / "tiny.zarr"
        rows = []
        if huge:
            big, conv = _cached_huge()
        else:
            big = Path(tmp) / "big.zarr"
            conv = _convert(big, n)
        rows.append(dict(conv, what="convert"))
        _convert(tiny, 1e4)
        image = Path(tmp) / "store.npy"
        for mode, src, regions in (("store", big, args.regions), ("source", n, args.regions),
                                   ("store", big, 2), ("store", tiny, 2)):
            load = os.getloadavg()[0]
            r = _probe(mode, src, regions, args.size,
                       image if (mode, src, regions) == ("store", big, args.regions) else None)
            rows.append(dict(r, what=f"{mode}:{'tiny' if src == tiny else 'big'}:{regions}",
                             load=load))
        dist = None
        if args.workers:
            try:
                dist = _distributed(big, args.regions, args.size, args.workers,
                                    args.worker_fraction, float(args.worker_base),
                                    conv["array_bytes"], image)
            except Exception as exc:  # noqa: BLE001 - recorded, the other rows kept
                dist = {"what": f"distributed:{args.workers}", "error": str(exc),
                        "workers": args.workers, "load": os.getloadavg()[0],
                        "worker_memory": int(float(args.worker_base) + args.worker_fraction
                                             * conv["array_bytes"])}
            rows.append(dist)
    first, base, thin, tiny_r = rows[1], rows[2], rows[3], rows[4]
    extra = (thin["rss_peak"] - thin["rss_before"]) - (tiny_r["rss_peak"] - tiny_r["rss_before"])
    return {"rows": rows, "n_tets": conv["n_tets"], "regions": args.regions, "size": args.size,
            "convert": conv, "open_s": first["open_s"], "first_frame_s": first["frame_s"],
            "source_first_frame_s": base["frame_s"], "thin_rss_extra": extra,
            "thin_rss_fraction": extra / conv["array_bytes"],
            "thin_touched": thin["touched"], "bricks": thin["bricks"], "distributed": dist,
            "dataset": "huge" if huge else "huge-shaped",
            "load": list(start), "loadavg_end": list(os.getloadavg())}


def markdown(res, command):
    c = res["convert"]
    rows = [
        ("store open (metadata + brick table)", f"{res['open_s']:.2f} s", "<= 1 s (huge)",
         res["rows"][1]["load"]),
        (f"first frame, {res['regions']} planes, fresh process, from the store",
         f"{res['first_frame_s']:.1f} s", "<= 10 s (huge)", res["rows"][1]["load"]),
        ("the same frame from the source (generated mesh)",
         f"{res['source_first_frame_s']:.1f} s", "(baseline)", res["rows"][2]["load"]),
        ("2-plane frame: peak RSS above a tiny store's, of the mesh's arrays",
         f"{res['thin_rss_fraction'] * 100:.0f}% ({res['thin_rss_extra'] / 1e6:.0f} MB; "
         f"{res['thin_touched']}/{res['bricks']} bricks)", "<= 40%", res["rows"][3]["load"]),
        ("convert: arrays written", f"{c['mb_per_s']:.0f} MB/s ({c['array_bytes'] / 1e6:.0f} MB "
         f"in {c['convert_s']:.1f} s; bricks {c['bricks_s']:.1f} s of it)", ">= 100 MB/s",
         c["load"]),
        ("convert without the brick build", f"{c['mb_per_s_without_bricks']:.0f} MB/s"
         if c["convert_s"] > c["bricks_s"] else "n/a (the load changed between them)", "",
         c["load"]),
        ("store on disk", f"{c['bytes'] / 1e6:.0f} MB (arrays {c['array_bytes'] / 1e6:.0f} MB)",
         "", c["load"]),
    ]
    d = res.get("distributed")
    if d and d.get("error"):
        rows.append((f"frame on {d['workers']} local workers, each limited to "
                     f"{d['worker_memory'] / 1e9:.2f} GB", f"failed: {d['error']}", "<= 1/255",
                     d["load"]))
    elif d:
        rows += [
            (f"frame on {d['workers']} local workers, each limited to "
             f"{d['worker_memory'] / 1e9:.2f} GB ({d['worker_memory'] / c['array_bytes']:.0%} "
             "of the arrays): largest difference from the single-process image",
             f"{d['max_diff_255']:.2g}/255 ({d['frame_s']:.1f} s; windows of bricks a slab: "
             f"{', '.join(map(str, d['windows']))})", "<= 1/255", d["load"]),
            ("the same: bytes_read of all workers, of the store's arrays",
             f"{d['bytes_read_ratio']:.2f}x ({d['bytes_read'] / 1e6:.0f} MB; the largest "
             f"worker {d['bytes_read_max_worker'] / 1e6:.0f} MB)", "<= 1.5x", d["load"])]
    lines = [SECTION, "",
             (f"`huge` ({res['n_tets']:,} tets, {c['n_bricks']:,} bricks of 256, from its "
              "store in the cache)" if res.get("dataset") == "huge" else
              f"A `huge`-shaped mesh of {res['n_tets']:,} tets ({c['n_bricks']:,} bricks of 256)")
             + f" and a tiny one, on the 2-core machine (the load average before each "
             f"measurement beside it; ratios side by side are what count). "
             f"Software compositor, {res['size']}x{res['size']}. `{command}`:", "",
             "| measure | figure | goal | load |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {g} | {ld:.1f} |" for a, b, g, ld in rows]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tets", default="1e7", help="tets of the big mesh (default 1e7)")
    p.add_argument("--regions", type=int, default=32)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--quick", action="store_true", help="1M tets")
    p.add_argument("--workers", type=int, default=3,
                   help="local workers of the distributed frame (0: none)")
    p.add_argument("--worker-fraction", type=float, default=0.6,
                   help="each worker's memory limit: --worker-base plus this fraction of the "
                        "mesh's arrays (huge: 0.4 GB + 0.6 x 2.3 GB = 1.8 GB)")
    p.add_argument("--worker-base", type=float, default=4e8,
                   help="bytes of a worker's own (its interpreter and imports)")
    p.add_argument("--allow-loaded", action="store_true",
                   help="write the docs section even on a loaded machine (marked so)")
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--from-json", action="store_true")
    p.add_argument("--update-docs", action="store_true")
    args = p.parse_args(argv)
    return report(args, argv, "store", run, markdown, "rows", DOC, SECTION)


if __name__ == "__main__":
    raise SystemExit(main())
