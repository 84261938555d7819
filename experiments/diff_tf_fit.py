"""Study: fit a transfer function to a target image made with a hidden one
(:mod:`slicer.diff`, ``docs/differentiable.md``).

The target is the default mesh rendered with a hidden TF (8 colour and 6
opacity control points); the fit starts from flat grey at a constant opacity
with the same control positions and runs Adam (optax) on the mean squared
error of the premultiplied RGBA. Colours are optimised through a sigmoid
(they stay in [0, 1]) and opacities through softplus (>= 0); the unit distance
is held fixed (only ``opacity / unit_distance`` is seen). Reported: the loss
curve, the image's CIEDE2000 against the target, and the recovered TF's
CIEDE2000 against the hidden one at the LUT nodes, over all of [0, 1] and
weighted by how often each value is drawn (colours of values no pixel shows
cannot be recovered).

    python -m experiments.diff_tf_fit              # 128 x 128, 32 planes, 200 steps
    python -m experiments.diff_tf_fit --modes lut linear smooth --update-docs
    python -m experiments.diff_tf_fit --quick      # 48 x 48, 12 planes, 60 steps

``--modes`` fits once per TF mode, each against its own mode's target image
(the figure shows the first mode's images and every mode's loss curve);
``--smoothing`` is the ``smooth`` mode's Gaussian width (a fraction of the TF
range); ``--allow-loaded`` writes the docs part even on a loaded machine (marked so);
``--update-docs`` writes its part of docs/results.md ("Differentiable
rendering"), ``--from-json`` rewrites it from the saved results.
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
FIG = ROOT / "docs" / "img" / "diff_tf_fit.png"
COLOR_POS = np.linspace(0, 1, 8)
OPACITY_POS = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
#: The goal: the loss falls by this fraction within this many steps.
GOAL_DROP, GOAL_STEPS = 0.9, 200


def hidden_tf(rng_seed=3):
    """The hidden TF: smooth random colours and a two-bump opacity."""
    import slicer
    rng = np.random.default_rng(rng_seed)
    cols = np.clip(0.5 + 0.45 * np.sin(np.outer(COLOR_POS, [2.0, 3.1, 4.3]) * np.pi
                                       + rng.uniform(0, np.pi, 3)), 0, 1)
    ops = np.array([0.0, 1.5, 0.3, 2.5, 0.8, 3.0])
    return slicer.TransferFunction(tuple(zip(COLOR_POS, map(tuple, cols))),
                                   tuple(zip(OPACITY_POS, ops)), (0.0, 1.0))


def start_tf():
    import slicer
    return slicer.TransferFunction(tuple((p, (0.5, 0.5, 0.5)) for p in COLOR_POS),
                                   tuple((p, 1.0) for p in OPACITY_POS), (0.0, 1.0))


def _inv_softplus(y):
    return np.log(np.expm1(np.maximum(y, 1e-6)))


def _logit(y):
    y = np.clip(y, 1e-4, 1 - 1e-4)
    return np.log(y / (1 - y))


def run(args, mode) -> tuple[dict, dict]:
    """One fit in TF ``mode``: its results, and what the figure draws of it."""
    import jax
    import jax.numpy as jnp
    import optax

    import slicer.diff as sd
    from slicer.colour.metrics import delta_e
    load0 = os.getloadavg()[0]
    hidden = hidden_tf()
    smoothing = args.smoothing if mode == "smooth" else None
    r = sd.make_renderer("default", regions=args.regions, size=(args.size, args.size),
                         tf=hidden, mode=mode, smoothing=smoothing)
    f = jnp.asarray(r.field_values)
    target = r(f, sd.tf_params(hidden))
    s0 = sd.tf_params(start_tf())
    u = s0["unit_distance"]
    raw = {"colors": jnp.asarray(_logit(np.asarray(s0["colors"]))),
           "opacity": jnp.asarray(_inv_softplus(np.asarray(s0["opacity"])))}

    def params(z):
        return {"colors": jax.nn.sigmoid(z["colors"]), "opacity": jax.nn.softplus(z["opacity"]),
                "unit_distance": u}

    def loss(z):
        return jnp.mean((r(f, params(z)) - target) ** 2)

    opt = optax.adam(args.lr)
    state = opt.init(raw)

    @jax.jit
    def step(z, state):
        value, g = jax.value_and_grad(loss)(z)
        upd, state = opt.update(g, state)
        return optax.apply_updates(z, upd), state, value

    losses = []
    t0 = time.perf_counter()
    z = raw
    for _ in range(args.steps):
        z, state, value = step(z, state)
        losses.append(float(value))
    losses.append(float(loss(z)))
    seconds = time.perf_counter() - t0
    fit = {k: np.asarray(v) for k, v in params(z).items()}
    start_img, fit_img = r(f, params(raw)), r(f, params(z))
    tf_de, tf_de_drawn, op_err = _tf_errors(r, hidden, fit)
    bg = np.zeros(3)
    img_de = delta_e(np.asarray(r.image(target, bg)), np.asarray(r.image(fit_img, bg)))
    res = {"size": args.size, "regions": args.regions, "steps": args.steps, "lr": args.lr,
           "mode": mode, "smoothing": smoothing, "loss_start": losses[0],
           "loss_end": losses[-1],
           "loss_drop": 1 - losses[-1] / losses[0],
           "steps_to_90pct": next((i for i, v in enumerate(losses)
                                   if v <= 0.1 * losses[0]), None),
           "image_delta_e_mean": float(img_de.mean()), "image_delta_e_p95":
           float(np.percentile(img_de, 95)), "tf_delta_e_mean": tf_de,
           "tf_delta_e_drawn": tf_de_drawn, "opacity_rel_error_drawn": op_err,
           "seconds": seconds, "load_start": load0, "load_end": os.getloadavg()[0],
           "losses": losses, "fit_colors": fit["colors"], "fit_opacity": fit["opacity"]}
    return res, {"r": r, "target": target, "start_img": start_img, "fit_img": fit_img,
                 "hidden": hidden, "fit": fit}


def _tf_errors(r, hidden, fit):
    """CIEDE2000 of the recovered TF's colours against the hidden one's at the LUT
    nodes (mean, and mean weighted by the drawn values' histogram) and the
    weighted relative opacity error."""
    import slicer.diff as sd
    from slicer.colour.metrics import delta_e
    rec = sd.TFModel(hidden, "lut")
    nodes = np.linspace(0, 1, rec.lut_size)
    true_rgb = rec.color_matrix @ hidden.color_values
    fit_rgb = rec.color_matrix @ fit["colors"]
    de = delta_e(true_rgb[None], fit_rgb[None])[0]
    fr = r.fragments
    live = fr.pixel < fr.n_pixels
    vt = r.stack.interpolate(r.mesh, r.field_values) * rec.scale + rec.offset
    t = np.clip(np.einsum("fk,fk->f", fr.bary[live], vt[fr.corners[live]]), 0, 1)
    w = np.bincount(np.minimum((t * (len(nodes) - 1)).round().astype(int), len(nodes) - 1),
                    minlength=len(nodes)).astype(float)
    w /= w.sum()
    a_true = rec.opacity_matrix @ hidden.opacity_values
    a_fit = rec.opacity_matrix @ fit["opacity"]
    op = float(np.sum(w * np.abs(a_fit - a_true)) / np.sum(w * np.abs(a_true)))
    return float(de.mean()), float(np.sum(w * de)), op


def _figure(path, r, target, start_img, fit_img, hidden, fit, res, runs):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 5, figsize=(17, 3.6))
    for a, img, title in zip(ax[:3], (start_img, fit_img, target),
                             ("start (grey TF)", f"fitted ({res['steps']} Adam steps)",
                              "target (hidden TF)")):
        a.imshow(np.clip(np.asarray(r.image(img)), 0, 1))
        a.set_title(title)
        a.axis("off")
    for run_ in runs:
        ax[3].semilogy(run_["losses"], label=_label(run_))
    ax[3].set_xlabel("step")
    ax[3].set_ylabel("MSE of RGBA")
    ax[3].set_title(f"loss ({res['mode']}) -{100 * res['loss_drop']:.1f}%")
    if len(runs) > 1:
        ax[3].legend(fontsize=7)
    t = np.linspace(0, 1, 256)
    m = __import__("slicer.diff", fromlist=["TFModel"]).TFModel(hidden, "linear")
    import jax.numpy as jnp
    rgb_h, a_h = m.classify(jnp.asarray(t), {"colors": hidden.color_values,
                                             "opacity": hidden.opacity_values})
    rgb_f, a_f = m.classify(jnp.asarray(t), {"colors": fit["colors"], "opacity": fit["opacity"]})
    ax[4].imshow(np.stack([np.asarray(rgb_h), np.asarray(rgb_f)]), aspect="auto",
                 extent=(0, 1, 0, np.max(a_h) * 1.1))
    ax[4].plot(t, a_h, "w-", lw=2, label="hidden opacity")
    ax[4].plot(t, a_f, "k--", lw=1.5, label="fitted opacity")
    ax[4].set_title(f"TF: hidden (top), fitted (bottom); dE {res['tf_delta_e_drawn']:.2f}",
                    fontsize=9)
    ax[4].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _label(r) -> str:
    """A run's TF mode, with the smooth mode's width."""
    return r["mode"] + (f" (σ {r['smoothing']:g})" if r.get("smoothing") else "")


def markdown(res) -> str:
    """The docs section: one row per TF mode, the figure, the goal."""
    first = res["runs"][0]
    lines = [f"`{res['command']}`: the default mesh at {first['size']}x{first['size']}, "
             f"{first['regions']} planes; {first['steps']} Adam steps (learning rate "
             f"{first['lr']}) from a flat grey TF at constant opacity, on the MSE of the "
             "premultiplied RGBA against the hidden TF's image.",
             "",
             "| TF mode | loss start | loss end | loss drop | steps to -90 % | image ΔE mean "
             "/ p95 | TF ΔE (drawn values) | TF ΔE (all of [0, 1]) | opacity error (drawn) "
             "| seconds |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["runs"]:
        lines.append(
            f"| {_label(r)} | {r['loss_start']:.2e} | {r['loss_end']:.2e} | "
            f"{100 * r['loss_drop']:.1f} % | {r['steps_to_90pct']} | "
            f"{r['image_delta_e_mean']:.2f} / {r['image_delta_e_p95']:.2f} | "
            f"{r['tf_delta_e_drawn']:.2f} | {r['tf_delta_e_mean']:.2f} | "
            f"{100 * r['opacity_rel_error_drawn']:.1f} % | {r['seconds']:.0f} |")
    met = [r["loss_drop"] >= GOAL_DROP and r["steps"] <= GOAL_STEPS for r in res["runs"]]
    drops = ", ".join(f"{_label(r)} {100 * r['loss_drop']:.1f} %" for r in res["runs"])
    if res.get("figure"):
        lines += ["", "![TF fit: start, fitted and target images, the loss curve, and the "
                  f"hidden and fitted TFs]({res['figure']})"]
    lines += ["", f"Goal: the loss falls by at least {100 * GOAL_DROP:.0f} % in at most "
              f"{GOAL_STEPS} steps: {'met' if all(met) else 'not met'} "
              f"({drops}). *TF ΔE*: CIEDE2000 between the hidden and the fitted TF's "
              "colours at the LUT nodes, weighted by how often each value is drawn, and unweighted (values "
              "no pixel shows cannot be recovered); *opacity error*: the drawn-weighted "
              "relative error of the opacity per unit distance; image ΔE: fitted against "
              "target image, on black."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--regions", type=int, default=32)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--lr", type=float, default=0.1)
    ap.add_argument("--modes", nargs="+", default=["lut"],
                    choices=("lut", "linear", "smooth"))
    ap.add_argument("--smoothing", type=float, default=None,
                    help="the smooth mode's Gaussian width, a fraction of the TF range "
                         "(default slicer.diff.tf.DEFAULT_SMOOTHING)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--figure", type=Path, default=FIG)
    ap.add_argument("--from-json", action="store_true")
    ap.add_argument("--update-docs", action="store_true")
    ap.add_argument("--allow-loaded", action="store_true",
                    help="write the docs section even above the load limit (marked so)")
    args = ap.parse_args(argv)
    if args.quick:
        args.size, args.regions, args.steps, args.figure = 48, 12, 60, None
    stem = "diff_tf_fit_quick" if args.quick else "diff_tf_fit"
    path = args.out / f"{stem}.json"
    if args.from_json:
        res = json.loads(path.read_text())
    else:
        load = os.getloadavg()
        if "smooth" in args.modes and args.smoothing is None:
            from slicer.diff.tf import DEFAULT_SMOOTHING
            args.smoothing = DEFAULT_SMOOTHING
        fits = [run(args, mode) for mode in args.modes]
        runs = [res_ for res_, _ in fits]
        if args.figure:
            _figure(args.figure, **fits[0][1], res=runs[0], runs=runs)
        command = "python -m experiments.diff_tf_fit " + " ".join(
            sys.argv[1:] if argv is None else argv)
        res = {"command": command.strip(), "runs": runs, "load": load,
               "machine": machine_info()}
        res["figure"] = (None if args.figure is None else
                         os.path.relpath(args.figure, RESULTS_MD.parent).replace(os.sep, "/"))
        args.out.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(res, indent=1, default=json_default))
    for r in res["runs"]:
        print(json.dumps({k: v for k, v in r.items() if not isinstance(v, (list, np.ndarray))},
                         indent=1, default=json_default))
    md = markdown(res)
    print(md)
    if args.update_docs:
        update_section(RESULTS_MD, "diff_tf_fit", md, load=res["load"], raw=[path],
                       allow_loaded=args.allow_loaded)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
