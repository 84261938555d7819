"""The paper's Tables 1-5 as :mod:`experiments.tables` lays them out: the
paper's figures, one wide row per (dataset, num_regions), the Markdown tables
and the time plot."""

from __future__ import annotations

import math

from experiments._util import machine_line

#: The methods side by side in every table.
METHODS = ("zregion", "yagel", "brute")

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




def trunc2(x):
    """``x`` truncated (not rounded) to two decimals, as the paper's figures are."""
    return math.floor(x * 100 + 1e-9) / 100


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


def _f(x, fmt="{:.3f}", none="–"):
    return none if x is None else fmt.format(x)


def _mb(x):
    return "–" if x is None else f"{x / 1e6:,.1f}"


def markdown(results):
    """The paper's Tables 1-5 with our figures beside the paper's."""
    L = []
    m = results["machine"]
    L.append(machine_line(m, m["loadavg"][0], m.get("loadavg_end", [0])[0])
             + f" Run {results['started']} – {results.get('finished', '')}. View: "
             f"{results['config']['view']}. Times: median of up to "
             f"{results['config']['repeat']} runs after one warm-up; the paper's: SGI R10000 "
             "194 MHz. Speed ratio zregion/yagel = t_yagel / t_zregion (> 1: z-regions are "
             "faster), of the medians and, in brackets, of the fastest runs. Avg slices/tet: "
             "mean over tets of r1 − r0 + 1, ours to 3 decimals, the paper's (truncated to 2).")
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
