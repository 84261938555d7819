"""``slicer demo``: the embedded dataset at relaxed and Nyquist spacing, and their difference."""

from __future__ import annotations

import os

from ..files import atomic_write, check_output_path
from ._common import add_common, add_size, number
from .render import STAGES, add_renderer, frame_fn, renderer_backend


def register(sub):
    p = sub.add_parser(
        "demo", help="render the embedded dataset at relaxed and Nyquist spacing, side by side",
        description="Render the embedded default dataset with 32 regions (relaxed) and at the "
                    "Nyquist spacing (strictly below the shortest edge), write both, a "
                    "CIEDE2000 difference heat map and a side-by-side figure (demo.png) "
                    "into a folder, and print the timings.")
    p.add_argument("--out", default="demo_out", metavar="DIR",
                   help="output folder (default ./demo_out)")
    from ..planes.regions import MAX_REGIONS
    p.add_argument("--regions", type=number("--regions", integer=True, lo=1, hi=MAX_REGIONS),
                   default=32, metavar="N", help="regions of the relaxed image (default 32)")
    add_size(p, default="512x512")
    add_renderer(p)
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    import time


    from ..io import load_mesh
    from ..pipeline.scene import load_scene
    from ..pipeline.scene import Scene, parse_size
    from ..planes.spacing import make_regions
    from ..colour.transfer import default_transfer

    t_start = time.perf_counter()
    size = parse_size(args.size)
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        raise NotADirectoryError(f"--out {args.out}: is a file, not a folder")
    check_output_path(os.path.join(args.out, "demo.png"))  # before the renders
    renderer, backend = renderer_backend(args)
    scene = Scene(source="default").with_defaults(load_scene("default"))
    mesh = load_mesh("default")
    if scene.transfer is None:
        scene = scene.override(transfer=default_transfer(mesh))
    tf = scene.make_tf(mesh)
    view = scene.make_view(mesh)
    mesh.tet_edges
    runs = {"relaxed": make_regions(mesh, view, regions=args.regions),
            "nyquist": make_regions(mesh, view, nyquist=True)}
    scene = scene.override(size=size)
    frame = {name: frame_fn(renderer, mesh, view, regions, tf, scene, backend=backend)
             for name, regions in runs.items()}
    frame["relaxed"]()  # warm-up: shader compilation, buffer allocation
    results = {name: f() for name, f in frame.items()}

    os.makedirs(args.out, exist_ok=True)
    files = {}
    for name, res in results.items():
        files[name] = res.save(os.path.join(args.out, f"{name}.png"))
    relaxed, nyquist = results["relaxed"].image, results["nyquist"].image
    diff, stats = _difference(nyquist, relaxed, results, os.path.join(args.out,
                                                                      "difference.png"))
    files["difference"] = os.path.join(args.out, "difference.png")
    files["demo"] = _figure(os.path.join(args.out, "demo.png"), results, runs, diff, stats,
                            mesh.e_min)
    files["scene"] = scene.override(size=size, regions=args.regions).save(
        os.path.join(args.out, "scene.toml"))

    out = {"out": args.out, "files": files, "difference": stats,
           "seconds": time.perf_counter() - t_start}
    for name, res in results.items():
        sp = runs[name].spacing
        out[name] = {"n_planes": res.n_planes, "n_triangles": res.n_triangles,
                     "spacing": float(sp[0]), "seconds": res.seconds}
    if not args.json:
        w, h = size
        print(f"slicer demo: embedded dataset ({mesh.n_tets:,} tets, e_min {mesh.e_min:.4g}), "
              f"{w}x{h}, {renderer}")
        for name in runs:
            r = out[name]
            ms = ", ".join(f"{k} {r['seconds'][k] * 1e3:.0f}" for k in STAGES)
            print(f"  {name:8s} {r['n_planes']:4d} planes (spacing {r['spacing']:.4g}), "
                  f"{r['n_triangles']:>9,} triangles; ms: {ms}")
        if "delta_e_mean" in stats:
            print(f"  relaxed vs Nyquist: CIEDE2000 mean {stats['delta_e_mean']:.2f}, "
                  f"p95 {stats['delta_e_p95']:.2f} over {stats['n_pixels']:,} pixels")
        print(f"  wrote {', '.join(os.path.basename(f) for f in files.values())} into "
              f"{os.path.abspath(args.out)} ({out['seconds']:.1f} s in all)")
    return out


def _difference(reference, image, results, path):
    """The CIEDE2000 map of ``image`` against ``reference`` (written as a heat map)."""
    import numpy as np
    from ..colour import metrics
    mask = (results["relaxed"].alpha > 0) | (results["nyquist"].alpha > 0)
    d = metrics.compare(reference, image, mask=mask)
    with atomic_write(path, ".png") as tmp:
        metrics.write_heatmap(tmp, d.delta_e, mask=mask,
                              title=f"relaxed vs Nyquist, CIEDE2000: mean "
                                    f"{d.delta_e_mean:.2f}, p95 {d.delta_e_p95:.2f}")
    return np.where(mask, d.delta_e, np.nan), d.to_dict()


def _figure(path, results, runs, diff, stats, e_min):
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    h, w = results["relaxed"].image.shape[:2]
    # three panels at native size (dpi 100) plus a colour bar, titles above
    fig = plt.figure(figsize=(3 * w / 100 + 1.3, h / 100 + 0.75), dpi=100, facecolor="white")
    grid = fig.add_gridspec(1, 4, width_ratios=[w, w, w, 0.05 * w], wspace=0.04,
                            left=0.01, right=0.955, bottom=0.02, top=1 - 0.7 / (h / 100 + 0.75))
    axes = [fig.add_subplot(grid[0, i]) for i in range(3)]
    titles = {}
    for name, label in (("relaxed", "relaxed"), ("nyquist", "Nyquist")):
        r, sp = results[name], runs[name].spacing[0]
        titles[name] = (f"{label}: {r.n_planes} planes, spacing {sp:.4g}\n"
                        f"({sp / e_min:.3g} x shortest edge), {r.n_triangles:,} triangles")
    for ax, name in zip(axes[:2], ("relaxed", "nyquist")):
        ax.imshow(np.clip(results[name].image, 0, 1), interpolation="nearest")
        ax.set_title(titles[name], fontsize=9)
    vals = diff[np.isfinite(diff)]
    vmax = max(1.0, float(np.percentile(vals, 99.5))) if vals.size else 1.0
    cmap = matplotlib.colormaps["magma"].with_extremes(bad=(0.35, 0.35, 0.35))
    im = axes[2].imshow(np.ma.masked_invalid(diff), cmap=cmap, vmin=0, vmax=vmax,
                        interpolation="nearest")
    label = "CIEDE2000 $\\Delta E$" if stats else "|RGB difference|"
    t = "difference, relaxed vs Nyquist (grey: empty)"
    if stats:
        t += f"\nCIEDE2000 mean {stats['delta_e_mean']:.2f}, p95 {stats['delta_e_p95']:.2f}"
    axes[2].set_title(t, fontsize=9)
    cb = fig.colorbar(im, cax=fig.add_subplot(grid[0, 3]))
    cb.set_label(label, fontsize=8)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    try:
        with atomic_write(path, ".png") as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)
    return path
