"""Perspective rows of the VTK comparison: ours and each VTK mapper under a perspective camera.

Per dataset (Blunt fin, Spx): its registered scene with ``projection =
"perspective"`` (30 degrees, VTK's ``ResetCamera`` distance), the exact perspective
reference, our frame time and Delta E against it over a ladder of region counts
(up to 4x the Nyquist count where the triangle budget allows), the same for each
VTK mapper, the speed-up at equal quality, and our perspective frame against the
parallel one at the same region count, side by side. Optics: ``docs/optics.md``
(Perspective views); the tables: ``docs/results.md``.

    python -m experiments.bench_perspective                 # writes bench_perspective.{json,md}
    python -m experiments.bench_perspective --update-docs   # ... and its section of results.md
    python -m experiments.bench_perspective --quick         # the embedded mesh, 48 x 48 (the test)
    python -m experiments.bench --perspective               # the same rows in the full bench
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import slicer
from experiments import bench
from experiments._util import (RESULTS_MD, ROOT, cached_reference, dataset_scene,
                               frame_seconds, json_default, machine_info, machine_line,
                               median_seconds, timed, update_section)

DATASETS = ("bluntfin", "spx")
LADDER = (32, 64, 128, 256, 512)
QUICK = dict(datasets=("default",), size=(48, 48), repeat=1, peers=(), ladder=(8, 16),
             nyquist_rows=False)


def perspective_view(scene, mesh):
    """The registered scene's camera made perspective (focal point at the bounds'
    centre, VTK's ``ResetCamera`` distance for 30 degrees)."""
    return scene.override(projection="perspective").make_view(mesh)


def ladder_for(ladder, nyquist, nyquist_rows=True):
    """Region counts: the ladder, and the Nyquist count and 4x it (sorted, unique)."""
    return sorted(set(ladder) | ({nyquist, 4 * nyquist} if nyquist_rows else set()))


def quality(renderer, mesh, view, tf, field, ref_image, counts, repeat, budget,
            max_triangles=bench.MAX_TRIANGLES, nyquist=None):
    """Frame time and Delta E against the reference per region count (stops after a
    frame slower than ``budget`` s, or before a stack predicted over ``max_triangles``)."""
    out = []
    for k in counts:
        if out and out[-1]["triangles"] * k / out[-1]["regions"] > max_triangles:
            out.append({"regions": k, "skipped": f"predicted > {max_triangles:,} triangles"})
            break
        t = timed(lambda: bench.frame_once(renderer, mesh, view, tf, k, field, "cpu"), repeat)
        d = slicer.compare(ref_image, t.result.image)
        out.append({"regions": k, "nyquist": k == nyquist, "frame_s": t.median,
                    "times": t.times, "triangles": t.result.n_triangles,
                    "n_planes": t.result.n_planes, "delta_e_mean": d.delta_e_mean,
                    "delta_e_p95": d.delta_e_p95, "psnr": d.psnr})
        if t.median > budget:
            break
    return out


def overhead(renderer, mesh, parallel, perspective, tf, field, regions, repeat):
    """Whole frames (CPU slicing) of the parallel and the perspective view, alternated."""
    out = {"regions": regions}
    for label, view in (("parallel", parallel), ("perspective", perspective),
                        ("parallel", parallel), ("perspective", perspective)):
        samples, _ = frame_seconds(
            lambda: bench.frame_once(renderer, mesh, view, tf, regions, field, "cpu"), repeat)
        out.setdefault(label, []).extend(samples)
    for label in ("parallel", "perspective"):
        out[label] = median_seconds(out[label], bench.STAGES)
    out["ratio"] = out["perspective"]["total"] / out["parallel"]["total"]
    return out


def measure(renderer, name, cfg):
    """Every perspective row of one dataset (a dict; ``error`` when it is absent)."""
    try:
        ds = dataset_scene(name)
    except slicer.DatasetError as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}
    mesh, tf, field = ds.mesh, ds.tf, ds.field
    view = perspective_view(ds.scene, mesh)
    nyquist = slicer.nyquist_count(mesh, view)
    d = {"n_tets": mesh.n_tets, "size": list(cfg["size"]), "view": view.to_dict(),
         "nyquist_regions": nyquist}
    ref = cached_reference(mesh, view, tf, cfg["size"], field=field, name=f"{name}-perspective")
    d.update(reference_s=ref.seconds["total"], reference_cached=ref.meta["cached"],
             reference_stats=ref.meta.get("stats"))
    print(f"   perspective reference: {ref.seconds['total']:.0f} s "
          f"({'cached' if ref.meta['cached'] else 'computed'})", flush=True)
    d["quality"] = quality(renderer, mesh, view, tf, field, ref.image,
                           ladder_for(cfg["ladder"], nyquist, cfg.get("nyquist_rows", True)),
                           min(cfg["repeat"], 3),
                           cfg["ladder_budget"], nyquist=nyquist)
    for q in bench._measured(d["quality"]):
        print(f"   perspective {q['regions']:6d} regions: frame {q['frame_s']:.3f} s, "
              f"dE mean {q['delta_e_mean']:.3f}", flush=True)
    d["overhead"] = overhead(renderer, mesh, ds.view, view, tf, field, cfg["regions"],
                             cfg["repeat"])
    print(f"   perspective / parallel frame at {cfg['regions']} regions: "
          f"{d['overhead']['ratio']:.2f}", flush=True)
    if cfg["peers"]:
        d["peers"] = bench.bench_peers(mesh, view, tf, field, cfg["size"], (0.0, 0.0, 0.0),
                                       cfg["peers"], cfg["repeat"], cfg["peer_timeout"],
                                       ref.image)
        for pn, e in d["peers"].items():
            print(f"   perspective peer {pn:22s} {e.get('status')}" + (
                f": {e['frame_s']:.3f} s, dE mean {e['delta_e_mean']:.2f}"
                if e.get("status") == "ok" else f" {e.get('message', '')[:80]}"), flush=True)
        d["ratios"] = bench.ratios(d["quality"], d["peers"], {})
    return d


def markdown_dataset(name, d):
    """The perspective tables of one dataset."""
    if "error" in d:
        return f"\n#### {name}, perspective\n\nNot measured: {d['error']}\n"
    v = d["view"]
    lines = ["", f"#### {name}, perspective: {d['n_tets']:,} tets, {d['size'][0]}x{d['size'][1]}, "
                 f"view angle {v['view_angle']:g}°, distance {v['distance']:.4g} "
                 f"(Nyquist count {d['nyquist_regions']:,})", "",
             f"Exact perspective reference ({'cached' if d.get('reference_cached') else 'computed'}"
             f", {d.get('reference_s', 0):.0f} s to compute). Ours and VTK's mappers against it:",
             "", "| renderer | regions | frame s | ΔE mean | ΔE p95 | triangles |",
             "|---|---|---|---|---|---|"]
    for r in d["quality"]:
        if "skipped" in r:
            lines.append(f"| ours | {r['regions']} | skipped: {r['skipped']} | | | |")
            continue
        tag = " (Nyquist)" if r["nyquist"] else (" (4x Nyquist)" if r["regions"] == 4 *
                                                   d["nyquist_regions"] else "")
        lines.append(f"| ours | {r['regions']}{tag} | {r['frame_s']:.3f} | "
                     f"{r['delta_e_mean']:.3f} | {r['delta_e_p95']:.2f} | {r['triangles']:,} |")
    for pn, e in (d.get("peers") or {}).items():
        if e.get("status") != "ok":
            lines.append(f"| {pn} | – | {e.get('status')} ({e.get('message', '')[:50]}) | | | |")
            continue
        r = d.get("ratios", {}).get(pn, {})
        match = (f"; ours {r['speedup']:.1f}x faster at {r['matched_regions']} regions"
                 if r.get("speedup") else "; no region count of ours reaches its ΔE" if r else "")
        lines.append(f"| {pn}{match} | – | {e['frame_s']:.3f} | {e['delta_e_mean']:.3f} | "
                     f"{e['delta_e_p95']:.2f} | |")
    o = d.get("overhead")
    if o:
        lines += ["", f"Whole frame at {o['regions']} regions (CPU slicing, ms, medians, "
                      "parallel and perspective alternated):", "",
                  "| view | slice | upload | draw | read-back | total |",
                  "|---|---|---|---|---|---|"]
        for label in ("parallel", "perspective"):
            md = o[label]
            lines.append(f"| {label} | " + " | ".join(f"{md[k] * 1e3:.1f}" for k in bench.STAGES)
                         + " |")
        lines.append(f"\nPerspective / parallel: {o['ratio']:.2f}.")
    return "\n".join(lines) + "\n"


def markdown(results):
    m = results["machine"]
    text = machine_line(m, m["loadavg_start"][0], results.get("loadavg_end", [0])[0]) + "\n"
    for name, d in results["datasets"].items():
        text += markdown_dataset(name, d)
    return text


def run(args):
    from slicer.renderers.gl import Renderer
    from slicer.renderers.peers import PEERS
    cfg = dict(datasets=tuple(args.datasets.split(",")) if args.datasets else DATASETS,
               size=tuple(args.size), repeat=args.repeat, regions=args.regions,
               ladder=tuple(args.ladder), ladder_budget=args.ladder_budget,
               peer_timeout=args.peer_timeout,
               peers=PEERS if args.peers is None else tuple(p for p in args.peers.split(",")
                                                            if p))
    if args.quick:
        cfg.update(QUICK)
    machine = machine_info()
    machine["loadavg_start"] = machine.pop("loadavg")
    results = {"machine": machine, "config": {k: list(v) if isinstance(v, tuple) else v
                                                for k, v in cfg.items()}, "datasets": {}}
    renderer = Renderer(cfg["size"])
    try:
        for name in cfg["datasets"]:
            print(f"== {name}", flush=True)
            results["datasets"][name] = measure(renderer, name, cfg)
    finally:
        renderer.release()
    results["loadavg_end"] = list(os.getloadavg())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_perspective.json").write_text(json.dumps(results, indent=1,
                                                           default=json_default))
    (out / "bench_perspective.md").write_text(markdown(results))
    print(f"wrote {out / 'bench_perspective.json'}, bench_perspective.md")
    if args.update_docs:
        update_section(RESULTS_MD, "bench-perspective", markdown(results),
                       raw=[out / "bench_perspective.json"],
                       load=machine["loadavg_start"], allow_loaded=args.allow_loaded)
        print("updated docs/results.md")
    return results


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.bench_perspective",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="default mesh, 48x48, no peers")
    p.add_argument("--datasets", help=f"comma-separated (default {','.join(DATASETS)})")
    p.add_argument("--size", type=int, nargs=2, default=(512, 512), metavar=("W", "H"))
    p.add_argument("--regions", type=int, default=32,
                   help="region count of the parallel/perspective frame comparison")
    p.add_argument("--repeat", type=int, default=5, help="timed runs per measurement")
    p.add_argument("--peers", help="comma-separated VTK peers (default: all; '' for none)")
    p.add_argument("--peer-timeout", type=float, default=180.0, help="seconds per peer")
    p.add_argument("--ladder", type=int, nargs="+", default=LADDER,
                   help="region counts (the Nyquist count and 4x it are added)")
    p.add_argument("--ladder-budget", type=float, default=30.0,
                   help="stop the ladder after a frame slower than this (s)")
    p.add_argument("--out", default=str(ROOT / "experiments" / "results"))
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true")
    return p.parse_args(argv)


def main(argv=None):
    return run(parse_args(argv))


if __name__ == "__main__":
    main()
