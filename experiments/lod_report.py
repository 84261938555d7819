"""The LoD study's tables, plots and image strips (``python -m experiments.lod_study``)."""

from __future__ import annotations

import os
import shutil

import numpy as np

from experiments._util import machine_summary

SECTION = "## Levels of detail"
#: The hand-written reading after this line of the section is kept by --update-docs.
NOTES_MARKER = "<!-- lod:notes (kept by --update-docs) -->"


def _f(x, fmt):
    return "–" if x is None or (isinstance(x, float) and x != x) else format(x, fmt)


def _groups(rows, key=("dataset", "spacing")):
    out = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in key), []).append(r)
    return out


# ------------------------------------------------------------------ plots
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def write_plots(out, rows, fewer):
    """Per dataset, image error against triangles: decimated planes (both outline
    modes, every spacing) and fewer full planes on the same axes; and draw time."""
    plt = _plt()
    written = []
    key = "delta_e_mean_ref" if any("delta_e_mean_ref" in r for r in rows) else \
        "delta_e_mean_full"
    what = "the exact reference" if key == "delta_e_mean_ref" else "full resolution"
    for ds in dict.fromkeys(r["dataset"] for r in rows):
        mine = [r for r in rows if r["dataset"] == ds and key in r]
        if not mine:
            continue
        fig, ax = plt.subplots(figsize=(6.2, 4.2))
        for (sp, mode), g in _groups(mine, ("spacing", "outline")).items():
            style = "o-" if mode == "pinned" else "s--"
            what_outline = "outline pinned" if mode == "pinned" else "outline simplified"
            ax.plot([r["n_triangles"] for r in g], [r[key] for r in g], style,
                    label=f"{sp} planes, decimated ({what_outline})")
        f = sorted((r for r in fewer if r["dataset"] == ds and key in r),
                   key=lambda r: r["n_triangles"])
        full = sorted({(r["n_triangles"], r[key], r["n_planes"]) for r in mine
                       if r["reduction"] == 0.0})
        pts = sorted([(r["n_triangles"], r[key], r["n_planes"]) for r in f] + full)
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "k^:",
                    label="fewer planes, full resolution")
            for n, e, k in pts:
                ax.annotate(str(k), (n, e), fontsize=6, xytext=(2, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_xlabel("triangles in the stack")
        ax.set_ylabel(f"mean ΔE2000 vs {what}")
        ax.set_title(f"{ds}: image error vs triangles (numbers: planes)", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        name = f"lod_error_{ds}.png"
        fig.savefig(os.path.join(out, name), dpi=110)
        plt.close(fig)
        written.append(name)
    timed = [r for r in rows if "draw_ms" in r]
    if timed:
        fig, ax = plt.subplots(figsize=(6.2, 4.2))
        for (ds, sp), g in _groups([r for r in timed if r["outline"] == "pinned"]).items():
            ax.plot([r["n_triangles"] for r in g], [r["draw_ms"] for r in g], "o-",
                    label=f"{ds}, {sp}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("triangles in the stack")
        ax.set_ylabel("draw time (ms, fastest frame)")
        ax.set_title("draw time vs triangles (pinned-outline levels)", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "lod_time_vs_triangles.png"), dpi=110)
        plt.close(fig)
        written.append("lod_time_vs_triangles.png")
    return written


def write_strip(path, images, rows, stacks, title, tf=None):
    """The rendered levels side by side, and under each the triangles of the middle plane;
    a colour bar for each row (the transfer function's, when ``tf`` is given, and the
    plane scalars')."""
    plt = _plt()
    from matplotlib.tri import Triangulation
    n = len(images)
    fig, axes = plt.subplots(2, n, figsize=(2.6 * n, 5.4), squeeze=False)
    k = stacks[0].n_planes // 2
    full = stacks[0].plane(k)
    lo, hi = (float(full.scalars.min()), float(full.scalars.max())) if full.n_triangles else (0, 1)
    for j, (img, row, st) in enumerate(zip(images, rows, stacks)):
        ax = axes[0, j]
        ax.imshow(np.clip(img[..., :3], 0, 1), interpolation="nearest")  # premultiplied, black
        ax.set_axis_off()
        de = row.get("delta_e_mean_full", float("nan"))
        tag = "" if row["outline"] == "pinned" else ", outline"
        draw = row.get("draw_ms")
        draw = "" if draw is None or draw != draw else f"draw {draw:.0f} ms, "
        ax.set_title(f"r={row['reduction']:g}{tag}: {row['n_triangles']:,} tris\n"
                     f"{draw}dE {de:.2f}", fontsize=8)
        ax = axes[1, j]
        p = st.plane(k)
        if p.n_triangles:
            tri = Triangulation(p.vertices[:, 0], p.vertices[:, 1], p.triangles)
            ax.tripcolor(tri, p.scalars, shading="gouraud", cmap="viridis", vmin=lo, vmax=hi)
            ax.triplot(tri, color="k", lw=0.1, alpha=0.35)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"plane {k}: {p.n_triangles:,} triangles", fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    if tf is not None and tf.range is not None:
        from slicer.renderers.legend import colormap
        cmap, norm = colormap(tf)
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=list(axes[0]), fraction=0.02,
                     pad=0.01, label=f"{stacks[0].field or 'scalar'} (image colours)")
    fig.colorbar(ScalarMappable(norm=Normalize(lo, hi), cmap="viridis"), ax=list(axes[1]),
                 fraction=0.02, pad=0.01, label="plane scalar")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def copy_figures(figures, out, img_dir, rename):
    img_dir.mkdir(exist_ok=True)
    for f in figures:
        shutil.copyfile(os.path.join(out, f), img_dir / rename(f))


# ------------------------------------------------------------ comparisons
def equal_triangles(rows, fewer, key="delta_e_mean_ref"):
    """For every stack of fewer full-resolution planes (the uniform alternative, and
    the full levels of the smaller spacings), the decimated levels' error of each
    stack with more planes at its triangle count (interpolated in log triangles)."""
    full = [dict(r, outline="fewer planes") for r in rows
            if r["reduction"] == 0.0 and r["outline"] == "pinned"]
    out = []
    for f in sorted(fewer + full, key=lambda r: (r["dataset"], -r["n_planes"])):
        if key not in f:
            continue
        entry = {"dataset": f["dataset"], "n_planes": f["n_planes"],
                 "n_triangles": f["n_triangles"], "fewer": f[key]}
        found = False
        for mode in ("pinned", "outline"):
            best = None
            for (ds, sp), g in _groups([r for r in rows if r["outline"] == mode
                                        and key in r]).items():
                if ds != f["dataset"] or g[0]["n_planes"] <= f["n_planes"]:
                    continue
                g = sorted(g, key=lambda r: r["n_triangles"])
                x = np.log([r["n_triangles"] for r in g])
                if not x[0] <= np.log(f["n_triangles"]) <= x[-1]:
                    continue
                e = float(np.interp(np.log(f["n_triangles"]), x, [r[key] for r in g]))
                if best is None or e < best[0]:
                    best = (e, g[0]["n_planes"])
            entry[mode], entry[f"{mode}_planes"] = best if best else (None, None)
            found |= best is not None
        if found:
            out.append(entry)
    return out


# --------------------------------------------------------------- markdown
def markdown(rows, fewer, stacks, extra, notes, command, figures, machine, args):
    load0, load1 = machine["loadavg"][0], machine.get("loadavg_end", [float("nan")])[0]
    L = [SECTION, "", f"Command: `{command}` (writes everything below; `--update-docs` "
         f"pastes this section). Machine: {machine_summary(machine)}, load average "
         f"{load0:.1f} at the start and {load1:.1f} at the end (other work shared the "
         f"cores); the whole study took {machine.get('seconds', float('nan')):.0f} s. "
         "Run, cut and replay times are the fastest of `--timing-repeat` runs; frames of "
         "all stacks are interleaved and a draw time is the fastest of `--repeat` frames "
         "(medians in the CSV). The simplified outline is within "
         f"{args.outline:g} pixel of the original ({args.size} px images).", ""]
    L += [f"- {n}" for n in notes]
    if notes:
        L.append("")
    if stacks:
        levels = [float(x) for x in args.levels.split(",") if float(x) > 0]
        L += ["**lod against fast-simplification alone**, side by side on the same lifted "
              "stack: *run* is `lod.simplify_stack` (everything the records need) against one "
              "`fast_simplification.simplify(..., return_collapses=True)` with the same "
              "target; *cut* is a level from the records (prefix, fold-over repair, a "
              "`SliceStack`) against `replay_simplification` of the same prefix. Ratios of "
              "this process's CPU time (what the shared machine's load disturbs least), "
              "wall-time ratios in brackets. Reach: the largest reduction the records get "
              "to with the outline pinned / simplified.", "",
              "| dataset | planes | triangles | fs run s | lod run s | ratio | cut / replay "
              "ratio at " + ", ".join(f"{x:g}" for x in levels) + " | reach pinned / outline "
              "| outline run s (passes) |", "|---|---|---|---|---|---|---|---|---|"]
        for s in stacks:
            cut = [r for r in rows if r["dataset"] == s["dataset"] and
                   r["spacing"] == s["spacing"] and r["outline"] == "pinned" and
                   r["reduction"] > 0]
            ratios = " / ".join(f"{_f(r.get('cut_cpu_ratio'), '.2f')} "
                                f"({_f(r.get('cut_ratio'), '.2f')})" for r in cut)
            L.append(f"| {s['dataset']} | {s['spacing']} | {s['n_triangles']:,} | "
                     f"{s['fs_run_cpu_s']:.2f} | {s['lod_run_cpu_s']:.2f} | "
                     f"{s['run_cpu_ratio']:.2f} ({s['run_ratio']:.2f}) | "
                     f"{ratios} | {s['records_reach']:.3f} ({s['records_stop']}) / "
                     f"{s['outline_records_reach']:.3f} | {s['outline_run_cpu_s']:.2f} "
                     f"({s['outline_passes']}) |")
        L.append("")
        L += ["Answered from the records (CPU time; wall in brackets): a budget "
              "(`for_budget`, a cut) in "
              + ", ".join(f"{s['dataset']} {s['spacing'].split()[1]}: "
                          f"{s['budget_cpu_ms']:.0f} ({s['budget_ms']:.0f})" for s in stacks)
              + " ms; `for_error(max_delta_e)` once every stored level's errors are measured "
              "(" + ", ".join(f"{s['errors_cpu_s']:.1f}" for s in stacks) + " s, once) in "
              + ", ".join(f"{s['for_error_cpu_ms']:.0f}" for s in stacks) + " ms.", ""]
    L += ["| dataset | planes | outline | reduction asked | triangles | achieved | stop | "
          "outline err px | cut s | draw ms | speed-up | ΔE mean / p95 vs full | ΔE vs exact "
          "| proxy ΔE mean | scalar RMS / max (of range) | volume change |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(
            f"| {r['dataset']} | {r['spacing']} | {r['outline']} | {r['reduction']:g} | "
            f"{r['n_triangles']:,} | {r['achieved_reduction']:.3f} | {r['stop']} | "
            f"{r['outline_error_px']:.2f} | {r['cut_s']:.2f} | {_f(r.get('draw_ms'), '.1f')} | "
            f"{_f(r.get('draw_speedup'), '.2f')} | {_f(r.get('delta_e_mean_full'), '.2f')} / "
            f"{_f(r.get('delta_e_p95_full'), '.2f')} | {_f(r.get('delta_e_mean_ref'), '.2f')} "
            f"| {r['colour_mean']:.2f} | {r['rms_error_rel']:.4f} / {r['max_error_rel']:.3f} | "
            f"{r['volume_change']:+.1e} |")
    L.append("")
    eq = equal_triangles(rows, fewer)
    if eq:
        L += ["**Fewer planes or decimated planes?** Each stack of fewer full-resolution "
              "planes against the decimated levels of a stack with more planes at the same "
              "triangle count (mean ΔE against the exact reference, interpolated between "
              "levels in log triangles; the lowest over the stacks with more planes):", "",
              "| dataset | fewer planes | triangles | ΔE fewer planes | ΔE decimated, pinned "
              "(of planes) | ΔE decimated, outline (of planes) | lower |",
              "|---|---|---|---|---|---|---|"]
        for e in eq:
            cands = [(e["fewer"], "fewer planes")] + [(e[m], f"decimated ({m})")
                                                      for m in ("pinned", "outline")
                                                      if e[m] is not None]
            lower = min(cands)[1]
            if lower == "decimated (outline)" and e["pinned"] == e["outline"]:
                lower = "decimated"
            L.append(f"| {e['dataset']} | {e['n_planes']} | {e['n_triangles']:,} | "
                     f"{e['fewer']:.2f} | {_f(e['pinned'], '.2f')} ({e['pinned_planes']}) | "
                     f"{_f(e['outline'], '.2f')} ({e['outline_planes']}) | "
                     f"{lower} |")
        L.append("")
    ts = extra.get("timeseries")
    if ts:
        L += [f"**Time series** ({extra['timeseries_dataset']}, {ts[0]['steps']} steps of an "
              "analytic field, each drawn): re-slicing every step (timed over the first "
              f"{ts[0]['timed_steps']} steps) against re-interpolating one stack's vertices "
              "(one gather a step, `lod.FieldGather`); *prepare* is the one-off decimation "
              "and cut.", "",
              "| method | triangles | prepare s | steps s | frames per second |",
              "|---|---|---|---|---|"]
        for r in ts:
            L.append(f"| {r['method']} | {_f(r['n_triangles'], ',')} | "
                     f"{_f(r.get('prepare_s'), '.2f')} | {r['seconds']:.2f} | "
                     f"{r['fps']:.1f} |")
        L.append("")
    fo = extra.get("fs_options")
    if fo:
        L += ["**fast-simplification's options** (first dataset, relaxed, outline pinned; "
              "reach: the largest reduction the records get to; the level asked is 0.75):",
              "", "| option | seconds | reach | triangles at 0.75 | scalar RMS |",
              "|---|---|---|---|---|"]
        for r in fo:
            L.append(f"| {r['option']} | {r['seconds']:.2f} | {r['reach']:.3f} | "
                     f"{_f(r['n_triangles'], ',')} | {_f(r['rms_error_rel'], '.4f')} |")
        L.append("")
    w = extra.get("weights")
    if w:
        L += ["**Lifting weight** (scalar error relative to the range at equal triangle "
              "counts; reach = largest reduction the records get to):", "",
              "| weight | reduction | triangles | scalar RMS | scalar max | reach | decimation s |",
              "|---|---|---|---|---|---|---|"]
        for r in w:
            L.append(f"| {r['weight']:g} | {r['reduction']:g} | {r['n_triangles']:,} | "
                     f"{r['rms_error_rel']:.4f} | {r['max_error_rel']:.3f} | "
                     f"{r['max_reach']:.3f} | {r['decimation_s']:.2f} |")
        L.append("")
    for f in figures:
        L.append(f"![{f}]({f})")
    L.append("")
    return "\n".join(L)
