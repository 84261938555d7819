"""Side by side with pyvista: the same scenes, the same arguments.

Per scene, one dict of pyvista's arguments (``cmap``, ``opacity``, ``clim``,
``n_colors``, ``opacity_unit_distance``, ``window_size``, ``camera_position``,
``parallel_projection``) goes to ``pyvista.Plotter(off_screen=True).add_volume(grid,
mapper="ugrid", ...)`` (the unstructured mapper pyvista offers; it picks it for
every ``UnstructuredGrid``: VTK's ``vtkUnstructuredGridVolumeRayCastMapper``, in a
subprocess with VTK's EGL window) and to ``slicer.render(mesh, ...)`` (OpenGL, 32
and 128 regions and the Nyquist count, at most 1024). Both are compared with the exact reference
(CIEDE2000 over the foreground) and timed (median of ``--repeat`` frames; pyvista's
first frame apart). Writes ``vs_pyvista.{json,csv}``, side-by-side PNGs in
``docs/img/`` and, with ``--update-docs``, the results section of ``docs/pyvista.md``.

    python -m experiments.vs_pyvista                  # default, spx, bluntfin at 256 x 256
    python -m experiments.vs_pyvista --update-docs
    python -m experiments.vs_pyvista --quick          # the embedded mesh at 48 x 48 (the test)
    python -m experiments.vs_pyvista --paraview-colormaps ColorMaps.json  # ParaView's maps vs VTK
    python -m experiments.vs_pyvista --modes maximum,shade   # MIP and shaded frames (issue 33)

``--modes``: ``maximum`` passes ``blending="maximum"``, ``shade`` passes ``shade=True``
(pyvista's lighting defaults) to both; the reference is the exact one of that mode. The
pyvista worker also renders the frame without them and records whether its image
differs (VTK's unstructured-grid ray caster ignores both); outputs are
``vs_pyvista_<mode>.{json,csv,md}`` and ``vs_pyvista_<scene>_<mode>.png``.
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

import numpy as np

import slicer
from experiments._util import (ROOT, cached_reference, json_default, machine_info,
                               machine_line, refuse_loaded, timed, update_section,
                               write_csv)

DOC = ROOT / "docs" / "pyvista.md"
IMG = ROOT / "docs" / "img"
#: The scenes: a dataset and the pyvista arguments both renderers get.
SCENES = {
    "default": dict(cmap="viridis", opacity="sigmoid_5", camera_position="iso",
                    parallel_projection=True, unit_fraction=0.05),
    "spx": dict(cmap="magma", opacity=[0.0, 0.3, 0.6, 1.0], camera_position=(1.0, 1.0, 0.5),
                parallel_projection=True, unit_fraction=0.01),
    "bluntfin": dict(cmap="coolwarm", opacity="linear", clim=[0.8, 2.6],
                     camera_position=[(-20.0, -18.0, 16.0), (3.3, 4.2, 2.9), (0.0, 0.0, 1.0)],
                     parallel_projection=False, unit_fraction=0.1),
}
#: Most regions rendered (Blunt fin's Nyquist count, thousands, would not fit in memory).
MAX_REGIONS = 1024
#: ``--modes``: the extra arguments of each mode (pyvista's names).
MODES = {"composite": {}, "maximum": {"blending": "maximum"}, "shade": {"shade": True}}
QUICK = dict(scenes=("default",), size=(48, 48), repeat=1)


def arguments(name, mesh, size):
    """The scene's pyvista arguments for ``mesh`` (the unit distance a fraction of
    its bounds diagonal: pyvista would leave VTK's 1.0 for an unstructured grid)."""
    a = dict(SCENES[name])
    a["opacity_unit_distance"] = a.pop("unit_fraction") * mesh.diagonal
    a["window_size"] = tuple(size)
    return a


# ------------------------------------------------------------- pyvista side
def pyvista_frames(mesh, field, args, background, repeat, timeout=900):
    """pyvista's image and frame times in a subprocess (``python -m
    experiments.vs_pyvista --worker``): ``{"status", "image", "first", "frames"}``."""
    with tempfile.TemporaryDirectory(prefix="vs-pyvista-") as tmp:
        job, out = os.path.join(tmp, "job.npz"), os.path.join(tmp, "out.npz")
        np.savez(job, points=mesh.points, tets=mesh.tets, scalar=mesh.scalar(field)[1],
                 args=json.dumps(args, default=json_default), background=np.asarray(background),
                 repeat=repeat)
        env = dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow")
        try:
            p = subprocess.run([sys.executable, "-m", "experiments.vs_pyvista", "--worker", job,
                                out], capture_output=True, text=True, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            return {"status": f"timeout after {timeout:.0f} s"}
        if p.returncode != 0 or not os.path.exists(out):
            return {"status": f"failed ({p.returncode}): {p.stderr.strip()[-300:]}"}
        with np.load(out) as z:
            return {"status": "ok", "image": z["image"], "first": float(z["first"]),
                    "frames": z["frames"].tolist(),
                    "same_as_composite": int(z["same_as_composite"])
                    if "same_as_composite" in z else -1}


def _worker(job_path, out_path):  # pragma: no cover - runs in the subprocess
    import pyvista as pv
    job = np.load(job_path)
    args = json.loads(str(job["args"]))
    cells = np.hstack([np.full((len(job["tets"]), 1), 4), job["tets"]]).ravel()
    grid = pv.UnstructuredGrid(cells, np.full(len(job["tets"]), pv.CellType.TETRA),
                               job["points"])
    grid["scalar"] = job["scalar"]
    pl = pv.Plotter(off_screen=True, window_size=args["window_size"])
    pl.background_color = tuple(job["background"])
    extra = {k: args[k] for k in ("blending", "shade") if k in args}
    plain = None
    if extra:   # the frame without them: does the mapper honour them?
        plain = _pyvista_image(pv, grid, args, job, {})
    actor = pl.add_volume(grid, scalars="scalar", cmap=args["cmap"], opacity=args["opacity"],
                          clim=args.get("clim"), n_colors=args.get("n_colors", 256),
                          opacity_unit_distance=args["opacity_unit_distance"], mapper="ugrid",
                          show_scalar_bar=False, **extra)
    pl.camera_position = args["camera_position"]
    if args["parallel_projection"]:
        pl.enable_parallel_projection()
    t = time.perf_counter()
    pl.show(auto_close=False)  # the first frame: pyvista's render() does nothing before it
    first = time.perf_counter() - t
    frames = []
    for _ in range(int(job["repeat"])):
        actor.mapper.Modified()
        t = time.perf_counter()
        pl.render_window.Render()
        frames.append(time.perf_counter() - t)
    image = pl.screenshot(return_img=True)
    same = -1 if plain is None else int(np.array_equal(plain, image))
    np.savez(out_path, image=image, first=first, frames=frames, same_as_composite=same)
    pl.close()


def _pyvista_image(pv, grid, args, job, extra):  # pragma: no cover - in the subprocess
    pl = pv.Plotter(off_screen=True, window_size=args["window_size"])
    pl.background_color = tuple(job["background"])
    pl.add_volume(grid, scalars="scalar", cmap=args["cmap"], opacity=args["opacity"],
                  clim=args.get("clim"), n_colors=args.get("n_colors", 256),
                  opacity_unit_distance=args["opacity_unit_distance"], mapper="ugrid",
                  show_scalar_bar=False, **extra)
    pl.camera_position = args["camera_position"]
    if args["parallel_projection"]:
        pl.enable_parallel_projection()
    pl.show(auto_close=False)
    image = pl.screenshot(return_img=True)
    pl.close()
    return image


# ------------------------------------------------------------------ a scene
def run_scene(name, size, repeat, data_dir=None, mode="composite"):
    """Reference, pyvista and slicer (32, 128 regions, Nyquist) for one scene, in
    one of :data:`MODES`."""
    from slicer.renderers.blending import Lighting
    scene = slicer.datasets.load_scene(name, data_dir)
    mesh = slicer.load_mesh(scene.source, field=scene.field, data_dir=data_dir)
    field = mesh.field_name(scene.field) if mesh.fields else None
    args = arguments(name, mesh, size)
    kw = {k: v for k, v in args.items()}
    _, _, view, tf, _ = slicer.pipeline.front.resolve_parts(mesh, field=field, pyvista=kw)
    extra = MODES[mode]
    ref = cached_reference(mesh, view, tf, size, field=field, name=f"vs_pyvista_{name}",
                           blending=extra.get("blending", "composite"),
                           lighting=Lighting() if extra.get("shade") else None)
    black = (0.0, 0.0, 0.0)
    rows, images = [], {"reference": ref.image}
    pv_out = pyvista_frames(mesh, field, dict(args, **extra), black, repeat)
    row = {"scene": name, "mode": mode, "renderer": "pyvista ugrid", "regions": None,
           "status": pv_out["status"]}
    if pv_out.get("same_as_composite", -1) >= 0:
        row["pyvista_honours_mode"] = not pv_out["same_as_composite"]
    kw.update(extra)
    if pv_out["status"] == "ok":
        d = slicer.compare(ref.image, pv_out["image"], mask="foreground")
        row.update(first_s=pv_out["first"], frame_s=float(np.median(pv_out["frames"])),
                   delta_e_mean=d.delta_e_mean, delta_e_p95=d.delta_e_p95)
        images["pyvista ugrid"] = pv_out["image"] / 255.0
    rows.append(row)
    nyq = slicer.nyquist_count(mesh, view)
    for k in sorted({32, 128, min(nyq, MAX_REGIONS)}):
        t = timed(lambda: slicer.render(mesh, field=field, regions=k, renderer="gl",
                                        background=black, **kw), repeat)
        d = slicer.compare(ref.image, t.result.image, mask="foreground")
        label = f"slicer {k}" + (" (Nyquist)" if k == nyq else "")
        rows.append({"scene": name, "mode": mode, "renderer": label, "regions": k,
                     "status": "ok",
                     "frame_s": t.median, "delta_e_mean": d.delta_e_mean,
                     "delta_e_p95": d.delta_e_p95, "triangles": t.result.n_triangles})
        images[label] = t.result.image
    return {"scene": name, "mode": mode, "n_tets": mesh.n_tets, "size": list(size),
            "nyquist": nyq, "arguments": dict(args, **extra),
            "reference_s": ref.seconds.get("total"), "rows": rows, "images": images}


def side_by_side(result, path):
    """One PNG: the reference, pyvista's image and ours, titled with Delta E and time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    imgs = result["images"]
    rows = {r["renderer"]: r for r in result["rows"]}
    fig, axes = plt.subplots(1, len(imgs), figsize=(2.6 * len(imgs), 3.0), dpi=100)
    for ax, (label, im) in zip(np.atleast_1d(axes), imgs.items()):
        ax.imshow(np.clip(im, 0, 1))
        ax.set_axis_off()
        r = rows.get(label)
        sub = "exact" if r is None else f"ΔE {r['delta_e_mean']:.2f}, {r['frame_s'] * 1e3:.0f} ms"
        ax.set_title(f"{label}\n{sub}", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path)
    plt.close(fig)
    return path


def markdown(results) -> str:
    m = results["machine"]
    out = [machine_line(m, results["load_start"], results["load_end"]), ""]
    for r in results["scenes"]:
        a = {k: v for k, v in r["arguments"].items()}
        args = ", ".join(f"{k}={v!r}" if not isinstance(v, float) else f"{k}={v:.4g}"
                         for k, v in a.items())
        out += [f"**{r['scene']}** ({r['n_tets']:,} tets, {r['size'][0]} x {r['size'][1]}, "
                f"Nyquist {r['nyquist']} regions): `{args}`", "",
                f"![{r['scene']}](img/vs_pyvista_{r['scene']}"
                f"{'' if r.get('mode', 'composite') == 'composite' else '_' + r['mode']}.png)",
                "",
                "| renderer | ΔE mean | ΔE p95 | frame (ms) | first frame (ms) |",
                "|---|---:|---:|---:|---:|"]
        for row in r["rows"]:
            if row["status"] != "ok":
                out.append(f"| {row['renderer']} | {row['status']} | | | |")
                continue
            first = f"{row['first_s'] * 1e3:.0f}" if "first_s" in row else ""
            out.append(f"| {row['renderer']} | {row['delta_e_mean']:.2f} | "
                       f"{row['delta_e_p95']:.2f} | {row['frame_s'] * 1e3:.1f} | {first} |")
        out.append("")
    return "\n".join(out)


# --------------------------------------------------- ParaView presets vs VTK
def paraview_colormaps(path):
    """Every RGBPoints entry of a ParaView colormap file, ours against VTK's
    vtkColorTransferFunction at the LUT nodes: max CIEDE2000 per colour space."""
    import vtk
    from slicer.colour.paraview import read_colormaps, write_colormaps
    worst = {}
    for cm in read_colormaps(path, skip_categorical=True):
        with tempfile.TemporaryDirectory() as tmp:
            one = os.path.join(tmp, "one.json")
            pts = np.c_[cm.x, cm.rgb].ravel().tolist()
            write_colormaps(one, [{"Name": cm.name, "ColorSpace": cm.color_space,
                                   "HSVWrap": int(cm.hsv_wrap), "RGBPoints": pts}])
            ours = slicer.TransferFunction.from_paraview(one).with_range(0, 1).lut()[:, :3]
        ctf = vtk.vtkColorTransferFunction()
        getattr(ctf, "SetColorSpaceTo" + {"Lab/CIEDE2000": "LabCIEDE2000",
                                          "CIELAB": "Lab"}.get(cm.color_space, cm.color_space))()
        ctf.SetHSVWrap(int(cm.hsv_wrap))
        for x, c in zip(cm.x, cm.rgb):
            ctf.AddRGBPoint(float(x), *map(float, c))
        theirs = np.zeros(3 * len(ours))
        ctf.GetTable(float(cm.x[0]), float(cm.x[-1]), len(ours), theirs)
        d = slicer.compare(np.clip(theirs.reshape(1, -1, 3), 0, 1), ours[None].astype(float),
                           mask="all")
        w = worst.setdefault(cm.color_space, {"maps": 0, "delta_e_max": 0.0, "worst": None,
                                              "over_0.1": 0})
        w["maps"] += 1
        w["over_0.1"] += int(d.delta_e_max > 0.1)
        if d.delta_e_max > w["delta_e_max"]:
            w.update(delta_e_max=d.delta_e_max, worst=cm.name)
    return worst


# -------------------------------------------------------------------- main
def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.vs_pyvista",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the embedded mesh at 48 x 48")
    p.add_argument("--scenes", help=f"comma-separated (default {','.join(SCENES)})")
    p.add_argument("--size", type=int, nargs=2, default=(256, 256), metavar=("W", "H"))
    p.add_argument("--repeat", type=int, default=3, help="timed frames per renderer")
    p.add_argument("--out", default=str(ROOT / "experiments" / "results"))
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true")
    p.add_argument("--paraview-colormaps", metavar="FILE",
                   help="compare every entry of a ParaView ColorMaps.json with VTK instead")
    p.add_argument("--modes", default="composite",
                   help=f"comma-separated, of {', '.join(MODES)} (default composite)")
    p.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    return p.parse_args(argv)


def main(argv=None):
    a = parse_args(argv)
    if a.worker:
        return _worker(*a.worker)
    if a.paraview_colormaps:
        worst = paraview_colormaps(a.paraview_colormaps)
        print(json.dumps(worst, indent=1))
        return worst
    scenes = QUICK["scenes"] if a.quick else tuple((a.scenes or ",".join(SCENES)).split(","))
    size = QUICK["size"] if a.quick else tuple(a.size)
    repeat = QUICK["repeat"] if a.quick else a.repeat
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    modes = a.modes.split(",")
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise SystemExit(f"--modes: unknown {bad[0]!r} (one of {', '.join(MODES)})")
    for mode in modes:
        results = _run_mode(a, mode, scenes, size, repeat, out)
    return results


def _run_mode(a, mode, scenes, size, repeat, out):
    tag = "" if mode == "composite" else f"_{mode}"
    # the docs gate is the load before the run (pyvista's worker and ours then keep the
    # cores busy themselves); checked first, so that a refused run writes no image
    start = os.getloadavg()
    if a.update_docs:
        refuse_loaded(DOC, start, a.allow_loaded)
    results = {"machine": machine_info(), "load_start": start[0], "mode": mode,
               "scenes": []}
    for name in scenes:
        r = run_scene(name, size, repeat, mode=mode)
        img_dir = IMG if a.update_docs else out
        r["png"] = str(side_by_side(r, img_dir / f"vs_pyvista_{name}{tag}.png"))
        results["scenes"].append({k: v for k, v in r.items() if k != "images"})
        for row in r["rows"]:
            print(f"{name} {mode}: {row['renderer']}: " + (
                f"ΔE {row['delta_e_mean']:.2f}, {row['frame_s'] * 1e3:.1f} ms"
                if row["status"] == "ok" else row["status"])
                + ("" if "pyvista_honours_mode" not in row else
                   f" (pyvista's image {'differs from' if row['pyvista_honours_mode'] else 'is'}"
                   " its composite one)"), flush=True)
    results["load_end"] = os.getloadavg()[0]
    (out / f"vs_pyvista{tag}.json").write_text(json.dumps(results, indent=1,
                                                          default=json_default))
    write_csv(out / f"vs_pyvista{tag}.csv",
              [row for r in results["scenes"] for row in r["rows"]])
    md = markdown(results)
    (out / f"vs_pyvista{tag}.md").write_text(md)
    if a.update_docs:   # composite: "vs-pyvista"; a mode: "vs-pyvista-<mode>"
        update_section(DOC, "vs-pyvista" + (f"-{mode}" if tag else ""), md, load=start,
                       raw=[out / f"vs_pyvista{tag}.json", out / f"vs_pyvista{tag}.csv"])
    return results


if __name__ == "__main__":
    main()
