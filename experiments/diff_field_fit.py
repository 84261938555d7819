"""Study: recover a point field from renders of a few views of a small mesh,
starting from a constant field (:mod:`slicer.diff`, ``docs/differentiable.md``).

A jittered 6 x 6 x 6 box of tets (343 points, 1296 tets) carries a smooth
field (two Gaussian blobs); ``k`` views (azimuths around the box and
alternating elevations) are rendered with a fixed, known TF (a colour ramp and
a moderate opacity) as targets. From the constant field at the mid value, Adam
(optax) minimises the summed MSE of the views' premultiplied RGBA over the
point values. Reported: the loss, the field's relative L2 error and RMS error
over the scalar range, at the start and at the end, and the error on a
held-out view (the same view for every ``k``).

    python -m experiments.diff_field_fit                 # 6 views, 40 x 40, 14 planes, 150 steps
    python -m experiments.diff_field_fit --views 4 6 8   # one fit (one row) per view count
    python -m experiments.diff_field_fit --quick         # 4 views, 32 x 32, 10 planes, 60 steps
    python -m experiments.diff_field_fit --update-docs   # ... and its part of docs/results.md

``--views`` takes one or more view counts (4 to 8), one fit each; the figure
shows the first. The JSON holds every fit under ``runs`` and, at its top level,
the first fit's keys. ``--from-json`` rewrites the docs part from the saved
results; ``--allow-loaded`` writes it even on a loaded machine (marked so).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from experiments._util import RESULTS_MD, ROOT, json_default, machine_info, update_section

OUT = ROOT / "experiments" / "results"
FIG = ROOT / "docs" / "img" / "diff_field_fit.png"


def small_mesh(n=6, jitter=0.25, seed=0):
    """A jittered box of ``n^3`` hexes (6 tets each) with a two-blob field in [0, 1]."""
    from slicer.io.structured import structured_tets
    from slicer.model.mesh import TetMesh, signed_volumes
    ax = np.linspace(0.0, 1.0, n + 1)
    X, Y, Z = np.meshgrid(ax, ax, ax, indexing="ij")
    pts = np.stack([X.ravel(order="F"), Y.ravel(order="F"), Z.ravel(order="F")], axis=1)
    tets = structured_tets((n + 1,) * 3)
    inner = np.all((pts > 1e-9) & (pts < 1 - 1e-9), axis=1)
    rng = np.random.default_rng(seed)
    moved = pts.copy()
    moved[inner] += jitter / n * rng.uniform(-1, 1, (inner.sum(), 3))
    if signed_volumes(moved, tets).min() > 0:
        pts = moved
    blob = lambda c, s: np.exp(-np.sum((pts - c) ** 2, axis=1) / (2 * s * s))  # noqa: E731
    field = 0.9 * blob(np.array([0.3, 0.35, 0.6]), 0.18) + 0.7 * blob(
        np.array([0.7, 0.65, 0.35]), 0.15)
    return TetMesh.from_arrays(pts, tets, {"s": field / field.max()})


#: (azimuth, elevation) of the held-out view: between the views of every count 4-8.
HELD_OUT = (22.5, 50.0)


def views(mesh, k):
    """``k`` views around the box (azimuth steps, elevations +-25 degrees), and the
    held-out one (:data:`HELD_OUT`)."""
    from slicer.model.view import View
    out = [View.fit(mesh.bounds, azimuth=360.0 * i / k, elevation=25.0 * (-1) ** i)
           for i in range(k)]
    return out, View.fit(mesh.bounds, azimuth=HELD_OUT[0], elevation=HELD_OUT[1])


def known_tf():
    import slicer
    return slicer.TransferFunction(((0, "#2c1a6b"), (0.35, "#1f9e89"), (0.7, "#f2c12e"),
                                    (1, "#ffffff")), ((0, 0.4), (1, 4.0)), (0.0, 1.0),
                                   unit_distance=0.5)


def run(args, k) -> tuple[dict, dict]:
    """One fit from ``k`` views: its results, and what the figure draws of it."""
    import jax
    import jax.numpy as jnp
    import optax

    import slicer.diff as sd
    load0 = os.getloadavg()[0]
    mesh = small_mesh()
    tf = known_tf()
    vs, held = views(mesh, k)
    size = (args.size, args.size)
    rs = [sd.make_renderer(mesh, v, regions=args.regions, size=size, tf=tf) for v in vs]
    r_held = sd.make_renderer(mesh, held, regions=args.regions, size=size, tf=tf)
    p = sd.tf_params(tf)
    truth = jnp.asarray(mesh.field("s"))
    targets = [r(truth, p) for r in rs]

    def loss(f):
        return sum(jnp.mean((r(f, p) - t) ** 2) for r, t in zip(rs, targets)) / len(rs)

    opt = optax.adam(args.lr)
    f = jnp.full(mesh.n_points, 0.5)
    state = opt.init(f)

    @jax.jit
    def step(f, state):
        value, g = jax.value_and_grad(loss)(f)
        upd, state = opt.update(g, state)
        return jnp.clip(optax.apply_updates(f, upd), 0.0, 1.0), state, value

    f0 = f
    losses = []
    t0 = time.perf_counter()
    for _ in range(args.steps):
        f, state, value = step(f, state)
        losses.append(float(value))
    losses.append(float(loss(f)))
    seconds = time.perf_counter() - t0
    err = lambda g: np.asarray(g) - np.asarray(truth)  # noqa: E731
    rel = lambda g: float(np.linalg.norm(err(g)) / np.linalg.norm(np.asarray(truth)))  # noqa
    rms = lambda g: float(np.sqrt(np.mean(err(g) ** 2)))  # noqa: E731 (range is [0, 1])
    seen = _seen_points(mesh, rs)
    held_t = r_held(truth, p)
    held_mse = lambda g: float(jnp.mean((r_held(g, p) - held_t) ** 2))  # noqa: E731
    res = {"views": k, "size": args.size, "regions": args.regions,
           "steps": args.steps, "lr": args.lr, "n_points": mesh.n_points,
           "n_tets": mesh.n_tets, "loss_start": losses[0], "loss_end": losses[-1],
           "loss_drop": 1 - losses[-1] / losses[0],
           "field_rel_l2_start": rel(f0), "field_rel_l2_end": rel(f),
           "field_rms_start": rms(f0), "field_rms_end": rms(f),
           "field_rms_end_seen": float(np.sqrt(np.mean(err(f)[seen] ** 2))),
           "points_seen": int(seen.sum()),
           "held_out_mse_start": held_mse(f0), "held_out_mse_end": held_mse(f),
           "seconds": seconds, "load_start": load0, "load_end": os.getloadavg()[0],
           "losses": losses}
    return res, {"r0": rs[0], "r_held": r_held, "truth": truth, "f0": f0, "f": f, "p": p,
                 "target0": targets[0], "losses": losses}


def _seen_points(mesh, rs):
    """Points whose edges feed at least one drawn fragment of some view."""
    seen = np.zeros(mesh.n_points, bool)
    for r in rs:
        fr = r.fragments
        corners = np.unique(fr.corners[fr.pixel < fr.n_pixels])
        e = mesh.edges[r.stack.edge_ids[corners]]
        seen[e.ravel()] = True
    return seen


def _figure(path, r0, r_held, truth, f0, f, p, target0, losses, res):
    """Views from the start, recovered and target, the held-out view, and the
    recovered against the true point values."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 6, figsize=(19, 3.4))
    imgs = [(r0(f0, p), "view 1: constant start"), (r0(f, p), "view 1: recovered"),
            (target0, "view 1: target"), (r_held(f, p), "held-out view: recovered"),
            (r_held(truth, p), "held-out view: true")]
    for a, (img, title) in zip(ax[:5], imgs):
        rr = r_held if "held" in title else r0
        a.imshow(np.clip(np.asarray(rr.image(img)), 0, 1))
        a.set_title(title, fontsize=9)
        a.axis("off")
    ax[5].scatter(np.asarray(truth), np.asarray(f), s=4)
    ax[5].plot([0, 1], [0, 1], "k--", lw=1)
    ax[5].set_xlabel("true point value")
    ax[5].set_ylabel("recovered")
    ax[5].set_title(f"{res['views']} views: field RMS {res['field_rms_start']:.3f} -> "
                    f"{res['field_rms_end']:.3f}", fontsize=9)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def markdown(res) -> str:
    """The docs section: one row per view count, and the figure."""
    r = res
    runs = res.get("runs") or [res]
    counts = ", ".join(str(x["views"]) for x in runs)
    lines = [f"`{r['command']}`: a jittered box of {r['n_tets']:,} tets ({r['n_points']} "
             f"points) with a two-blob field; {counts} views at {r['size']}x{r['size']}, "
             f"{r['regions']} planes each, a known TF; {r['steps']} Adam steps (learning "
             f"rate {r['lr']}) on the point values from the constant 0.5, clipped to [0, 1]; "
             f"one fit per view count, the held-out view the same for all (azimuth "
             f"{HELD_OUT[0]}°, elevation {HELD_OUT[1]:.0f}°).",
             "",
             "| views | steps | loss start | loss end | field RMS start | field RMS end | "
             "field rel. L2 end | RMS end, points seen (count) | held-out MSE start | "
             "held-out MSE end | seconds |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for x in runs:
        lines.append(
            f"| {x['views']} | {x['steps']} | {x['loss_start']:.2e} | {x['loss_end']:.2e} "
            f"| {x['field_rms_start']:.3f} | {x['field_rms_end']:.3f} | "
            f"{x['field_rel_l2_end']:.3f} | {x['field_rms_end_seen']:.3f} "
            f"({x['points_seen']}) | {x['held_out_mse_start']:.2e} | "
            f"{x['held_out_mse_end']:.2e} | {x['seconds']:.0f} |")
    lines += ["", "*loss*: the mean over the views of the MSE of their RGBA; *field RMS*: "
              "over all points, on the field's range [0, 1]; *points seen*: those some drawn "
              "fragment of some view depends on (the others keep their start value); "
              "*held-out MSE*: of a view no fit saw."]
    if r.get("figure"):
        lines += ["", f"![field fit ({runs[0]['views']} views): view 1 from the constant start, "
                  "recovered and target, a held-out view recovered and true, recovered "
                  f"against true point values]({r['figure']})"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--views", type=int, nargs="+", default=None, choices=range(4, 9),
                    metavar="K", help="view counts (4-8), one fit each (default 6; 4 "
                    "with --quick)")
    ap.add_argument("--size", type=int, default=None, help="default 40 (32 with --quick)")
    ap.add_argument("--regions", type=int, default=None, help="default 14 (10 with --quick)")
    ap.add_argument("--steps", type=int, default=None, help="default 150 (60 with --quick)")
    ap.add_argument("--lr", type=float, default=0.02)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--figure", type=Path, default=FIG)
    ap.add_argument("--from-json", action="store_true")
    ap.add_argument("--update-docs", action="store_true")
    ap.add_argument("--allow-loaded", action="store_true",
                    help="write the docs section even above the load limit (marked so)")
    args = ap.parse_args(argv)
    # --quick's sizes, unless given
    for key, full, quick in (("views", [6], [4]), ("size", 40, 32), ("regions", 14, 10),
                             ("steps", 150, 60)):
        if getattr(args, key) is None:
            setattr(args, key, quick if args.quick else full)
    if args.quick:
        args.figure = None
    stem = "diff_field_fit_quick" if args.quick else "diff_field_fit"
    path = args.out / f"{stem}.json"
    if args.from_json:
        res = json.loads(path.read_text())
    else:
        load = os.getloadavg()
        fits = [run(args, k) for k in args.views]
        if args.figure:
            _figure(args.figure, **fits[0][1], res=fits[0][0])
        command = "python -m experiments.diff_field_fit " + " ".join(
            sys.argv[1:] if argv is None else argv)
        res = dict(fits[0][0], runs=[x for x, _ in fits])
        res.update(command=command.strip(), load=load, machine=machine_info())
        res["figure"] = (None if args.figure is None else
                         os.path.relpath(args.figure, RESULTS_MD.parent).replace(os.sep, "/"))
        args.out.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(res, indent=1, default=json_default))
    for x in res.get("runs") or [res]:
        print(json.dumps({k: v for k, v in x.items() if not isinstance(v, (list, dict))},
                         indent=1, default=json_default))
    md = markdown(res)
    print(md)
    if args.update_docs:
        update_section(RESULTS_MD, "diff_field_fit", md, load=res["load"], raw=[path],
                       allow_loaded=args.allow_loaded)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
