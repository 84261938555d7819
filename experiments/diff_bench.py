"""Forward and gradient time of the differentiable renderer (:mod:`slicer.diff`)
against the NumPy software compositor, side by side in one run.

Per dataset (``default``, Spx, Blunt fin; their registered views and TFs) and
image size (256^2, 512^2), at 64 planes: the NumPy precomputation (slicing and
rasterising once), the software compositor's frame on the same stack
(rasterising included, as it does per frame), the jitted JAX forward, and the
jitted forward plus gradient with respect to the field and the TF values of
``sum(rgba ** 2)``; medians after one warm-up (compile) call. The goal on this
CPU: a gradient in at most 5x the forward's time.

    python -m experiments.diff_bench                  # writes results/diff_bench.{json,csv}
    python -m experiments.diff_bench --update-docs    # ... and its part of docs/results.md
    python -m experiments.diff_bench --quick          # default mesh, 64 x 64, 16 planes
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path

import numpy as np

from experiments._util import RESULTS_MD, ROOT, machine_info, report

DATASETS = ("default", "spx", "bluntfin")
SIZES = ((256, 256), (512, 512))
REGIONS = 64
GOAL = 5.0


def _median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), times


def _interleaved(fns, repeat):
    """Seconds of each of ``fns``, called in turn ``repeat`` times (so that a change
    of the machine's load falls on all of them alike)."""
    times = [[] for _ in fns]
    for _ in range(repeat):
        for fn, ts in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return times


def measure(name, size, regions, repeat) -> dict:
    """One row: precomputation, NumPy frame, JAX forward and forward + gradient."""
    import jax
    import jax.numpy as jnp

    import slicer.diff as sd
    from slicer.renderers.software import composite_stack
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    r = sd.make_renderer(name, regions=regions, size=size)
    t_make = time.perf_counter() - t0
    f, p = jnp.asarray(r.field_values), r.params
    forward = jax.jit(r)
    grad = jax.jit(jax.value_and_grad(lambda f, p: jnp.sum(r(f, p) ** 2), argnums=(0, 1)))
    mem_fwd, mem_grad = (_temp_mb(fn, f, p) for fn in (forward, grad))
    t0 = time.perf_counter()
    img = jax.block_until_ready(forward(f, p))
    t_fwd_compile = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(grad(f, p))
    t_grad_compile = time.perf_counter() - t0
    fwd_times, grad_times = _interleaved(
        [lambda: jax.block_until_ready(forward(f, p)),
         lambda: jax.block_until_ready(grad(f, p))], repeat)
    t_fwd, t_grad = float(np.median(fwd_times)), float(np.median(grad_times))
    one = sd.DiffRenderer(r.mesh, r.view, r.stack, r.tf_model, r.fragments, r.field_values,
                          r.size, opacity_model=r.opacity_model, block=r.fragments.n_layers,
                          seconds={})
    mem_one = _temp_mb(jax.jit(jax.value_and_grad(lambda f, p: jnp.sum(one(f, p) ** 2),
                                                  argnums=(0, 1))), f, p)
    sw_repeat = max(1, repeat // 2)
    t_sw, sw_times = _median_time(lambda: composite_stack(r.stack, r.view, r.tf, size),
                                  sw_repeat)
    sw = composite_stack(r.stack, r.view, r.tf, size).rgba
    return {"dataset": name, "size": f"{size[0]}x{size[1]}", "regions": regions,
            "n_layers": r.fragments.n_layers, "n_fragments": r.fragments.n_fragments,
            "fragment_mb": round(r.fragments.nbytes / 1e6, 1),
            "forward_temp_mb": mem_fwd, "grad_temp_mb": mem_grad,
            "block": r.block, "grad_temp_mb_one_block": mem_one,
            "slice_s": r.seconds["slice"], "raster_s": r.seconds["raster"],
            "make_s": t_make, "numpy_frame_s": t_sw, "jax_forward_s": t_fwd,
            "jax_grad_s": t_grad, "grad_over_forward": t_grad / t_fwd,
            "grad_over_forward_min": min(grad_times) / min(fwd_times),
            "numpy_over_forward": t_sw / t_fwd, "forward_compile_s": t_fwd_compile,
            "grad_compile_s": t_grad_compile,
            "max_abs_diff": float(np.abs(np.asarray(img) - sw).max()),
            "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6,
            "load_start": load0, "load_end": os.getloadavg()[0],
            "forward_times": fwd_times, "grad_times": grad_times, "numpy_times": sw_times}


def _temp_mb(fn, *args):
    """XLA's temporary buffers of jitted ``fn`` (MB; what it allocates beyond its
    inputs and outputs), from the compiled executable's memory analysis."""
    stats = fn.lower(*args).compile().memory_analysis()
    return round(stats.temp_size_in_bytes / 1e6, 1) if stats is not None else None


def run(args) -> dict:
    rows = []
    for name in args.datasets:
        for size in args.sizes:
            rows.append(measure(name, size, args.regions, args.repeat))
            print(f"{name} {size}: forward {rows[-1]['jax_forward_s']:.3f} s, grad "
                  f"{rows[-1]['jax_grad_s']:.3f} s, numpy {rows[-1]['numpy_frame_s']:.3f} s",
                  flush=True)
    return {"rows": rows, "machine": machine_info(), "goal_grad_over_forward": GOAL}


def markdown(res, command) -> str:
    lines = [f"`{command}` (one run, side by side; 1-min load average at start/end of each "
             "row; forward and gradient calls alternate, so the ratios are of one moment)",
             "",
             "| dataset | size | layers | fragments | NumPy frame s | JAX forward s | "
             "JAX fwd+grad s | grad / fwd (medians; minima) | NumPy / fwd | max abs diff | "
             "fragments MB | grad temp MB (unblocked) | peak RSS GB | load |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(
            f"| {r['dataset']} | {r['size']} | {r['n_layers']} | {r['n_fragments']:,} | "
            f"{r['numpy_frame_s']:.2f} | {r['jax_forward_s']:.3f} | {r['jax_grad_s']:.3f} | "
            f"{r['grad_over_forward']:.1f}x; {r['grad_over_forward_min']:.1f}x | "
            f"{r['numpy_over_forward']:.1f}x | {r['max_abs_diff']:.1e} | "
            f"{r['fragment_mb']:.0f} | {_mb(r.get('grad_temp_mb'))} "
            f"({_mb(r.get('grad_temp_mb_one_block'))}) | "
            f"{r['peak_rss_gb']:.1f} | "
            f"{r['load_start']:.1f}/{r['load_end']:.1f} |")
    worst = max(r["grad_over_forward"] for r in res["rows"])
    worst_min = max(r["grad_over_forward_min"] for r in res["rows"])
    goal = res["goal_grad_over_forward"]
    lines += ["", f"Worst gradient / forward ratio: {worst:.1f}x of the medians, "
              f"{worst_min:.1f}x of the minima (goal <= {goal:.0f}x: "
              f"{'met' if worst <= goal else 'not met'} by the medians, "
              f"{'met' if worst_min <= goal else 'not met'} by the minima). Forward and "
              "gradient calls alternate, so a change of load falls on both; the minimum is "
              "the least disturbed call. The NumPy frame rasterises each time; "
              "the JAX renderer rasterised once, in `make_renderer` (slice_s + raster_s in "
              "the JSON). *grad temp MB*: the XLA temporaries of the jitted forward plus "
              "gradient (beyond its inputs, the fragments, and outputs): one image per "
              "checkpointed block of layers plus one block's fragments, not every "
              "fragment's intermediates; in brackets the same gradient with all layers "
              "in one block (every layer's intermediates held at once). *peak RSS*: the "
              "process's high-water mark so far (rows run in order)."]
    return "\n".join(lines) + "\n"


def _mb(v):
    return "-" if v is None else f"{v:.0f}"


def _size(s):
    w, h = s.lower().split("x")
    return int(w), int(h)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datasets", nargs="+", default=list(DATASETS))
    ap.add_argument("--sizes", nargs="+", type=_size, default=list(SIZES))
    ap.add_argument("--regions", type=int, default=REGIONS)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="default mesh, 64 x 64, 16 planes")
    ap.add_argument("--out", type=Path, default=ROOT / "experiments" / "results")
    ap.add_argument("--from-json", action="store_true")
    ap.add_argument("--update-docs", action="store_true")
    ap.add_argument("--allow-loaded", action="store_true",
                    help="write the docs section even above the load limit (marked so)")
    args = ap.parse_args(argv)
    if args.quick:
        args.datasets, args.sizes, args.regions, args.repeat = ["default"], [(64, 64)], 16, 1
    return report(args, argv, "diff_bench", run, markdown, "rows", RESULTS_MD, "diff_bench")


if __name__ == "__main__":
    raise SystemExit(main())
