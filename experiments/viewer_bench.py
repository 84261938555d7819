"""The interactive viewer, measured through a real browser (not a timed test).

For each dataset: start ``slicer view NAME --size WxH``, open it in headless
Chromium (Playwright on Debian's chromium), wait for the first still frame,
then a scripted orbit: press at the centre, move 4 px every 20 ms to the
right for ``--orbit-seconds`` and as far back, 2 px beside the way out (so
every position is visited once and a frame's input is known from it), then to
the start (the orbit, azimuth only, ends where it started), release. Measured in the page (``window.slicerViewer``, see
``slicer/viewer/static/slicer_viewer.js``):

* frames per second displayed during the orbit;
* server frame time of those frames (slice + draw + encode), median and p95;
* input-to-displayed-frame latency: from the pointer event whose position the
  frame's camera was made from to the frame on screen, median and p95;
* release to still: from the pointer release to the still (lossless) frame
  on screen, and that frame's planes and triangles (the Nyquist count capped
  by ``--max-triangles``);
* the still image's CIEDE2000 (mean over the foreground) against the exact
  reference (:func:`experiments._util.cached_reference`) and against
  ``slicer render`` of the viewer's ``scene.toml``.

    python -m experiments.viewer_bench                      # default, bluntfin, big at 512x512
    python -m experiments.viewer_bench --datasets default --size 256 --no-reference
    python -m experiments.viewer_bench --update-docs        # the table into docs/results.md
    python -m experiments.viewer_bench --window 1280x800    # frames fill a 1280x800 page

With ``--window WxH`` the viewer starts without ``--size``: frames fill the view
area of a WxH page (the size recorded in ``scene.toml``), and the results go to
``viewer_bench_window.{csv,json}``.

Writes ``experiments/results/viewer_bench.{csv,json}``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import tomllib
import urllib.request

import numpy as np

from experiments._util import RESULTS_MD, ROOT, cached_reference, json_default, machine_info, \
    machine_line, update_section, write_csv
from slicer.viewer.http import endpoint

OUT = ROOT / "experiments" / "results" / "viewer_bench"
CHROMIUM = os.environ.get("SLICER_CHROMIUM", "/usr/bin/chromium")
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

#: The issue's goals on a 2-core llvmpipe machine.
GOAL_FPS = 10.0           # frames per second while orbiting Blunt fin
GOAL_LATENCY_MS = 150.0   # median input-to-displayed-frame latency
GOAL_STILL_S = 3.0        # release to the still frame at the capped Nyquist target

COLUMNS = ["dataset", "tets", "size", "budget_ms", "fps", "frames", "server_ms_median",
           "server_ms_p95", "latency_ms_median", "latency_ms_p95", "release_to_still_s",
           "still_planes", "still_triangles", "nyquist", "interactive_planes_median",
           "delta_e_reference", "delta_e_render", "loadavg"]


def _get(url, timeout=120):
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return r.read()


def _status(page):
    return page.get_by_test_id("slicer-status").inner_text()


def _wait_still(page, timeout_ms):
    try:
        page.wait_for_function(
            "() => (document.querySelector('[data-testid=slicer-status]') || {}).innerText"
            "?.includes('state=still') && window.slicerViewer.frames.length && "
            "window.slicerViewer.frames.at(-1).state === 'still'", timeout=timeout_ms)
    except Exception:
        log = page.evaluate("window.slicerViewer")
        print(f"no still frame: status {_status(page)!r}; last frames "
              f"{[{k: f.get(k) for k in ('seq', 'state', 'planes', 'view')} for f in log['frames'][-5:]]}"
              f"; page errors {log.get('errors')}", file=sys.stderr)
        raise


def _latencies(frames, inputs):
    """For each frame made for input: display time minus the time of the page
    event at the frame's input position (each position is visited once)."""
    moves = [e for e in inputs if e["type"] == "pointermove"]
    out = []
    for f in frames:
        if not f.get("input"):
            continue
        x, y = f["input"]
        cand = [e for e in moves if abs(e["x"] - x) <= 1.0 and abs(e["y"] - y) <= 1.0
                and e["t"] <= f["displayed"]]
        if cand:
            out.append(f["displayed"] - cand[-1]["t"])
    return out


def run_dataset(pw, name, size, args):
    """One dataset's row."""
    import slicer
    from slicer.colour.metrics import compare, load_image

    window = _window(args)
    cmd = [sys.executable, "-m", "slicer", "view", name, "--no-browser"] + \
        ([] if window else ["--size", f"{size}x{size}"]) + \
        ["--budget-ms", str(args.budget_ms), "--max-triangles", str(args.max_triangles)]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    log = open(OUT.with_name(f"viewer_bench_{name}.log"), "w")
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=log,
                            text=True)
    try:
        info = json.loads(proc.stdout.readline())
        url = info["url"]
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        viewport = {"width": window[0], "height": window[1]} if window else \
            {"width": size + 420, "height": size + 160}
        page = browser.new_page(viewport=viewport, device_scale_factor=1)
        page.goto(url)
        img = page.get_by_test_id("slicer-image")
        img.wait_for(timeout=120_000)
        _wait_still(page, args.timeout * 1000)
        home = tomllib.loads(_get(endpoint(url, "scene.toml")).decode())
        box = img.bounding_box()
        x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.evaluate("window.slicerViewer.frames.length = 0; "
                      "window.slicerViewer.inputs.length = 0")
        page.mouse.move(x0, y0)
        page.mouse.down()
        steps = int(round(args.orbit_seconds / 0.02))
        path = [x0 + 4 * i for i in range(1, steps + 1)] + \
            [x0 + 4 * i + 2 for i in range(steps - 1, -1, -1)] + [x0]
        t_start = time.perf_counter()
        for i, x in enumerate(path):
            page.mouse.move(x, y0)
            # keep 50 moves a second (the drive itself takes time)
            delay = t_start + 0.02 * (i + 1) - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        page.mouse.up()
        _wait_still(page, args.timeout * 1000)
        log_ = page.evaluate("window.slicerViewer")
        frames, inputs = log_["frames"], log_["inputs"]
        t_down = next(e["t"] for e in inputs if e["type"] == "pointerdown")
        t_up = next(e["t"] for e in inputs if e["type"] == "pointerup")
        during = [f for f in frames if t_down <= f["displayed"] <= t_up]
        inter = [f for f in during if f["state"] == "interactive"]
        still = next(f for f in frames if f["displayed"] > t_up and f["state"] == "still")
        lat = _latencies(inter, inputs)
        png = _get(endpoint(url, "image.png"))
        scene_text = _get(endpoint(url, "scene.toml"))
        browser.close()
    finally:
        proc.terminate()
        proc.wait(60)
        log.close()
    tmp = OUT.with_name(f"viewer_bench_{name}")
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "still.png").write_bytes(png)
    (tmp / "scene.toml").write_bytes(scene_text)
    scene = slicer.Scene.load(tmp / "scene.toml")
    frame_wh = tuple(scene.image_size)
    ref_render = slicer.render(scene, renderer="gl")
    ref_render.save(tmp / "render.png")
    still_img = load_image(tmp / "still.png")
    d_render = compare(load_image(tmp / "render.png"), still_img, mask="foreground")
    d_ref = None
    sc, mesh, view, tf, _ = slicer.pipeline.front.resolve_parts(scene)
    wanted = args.reference is None or name in args.reference.split(",")
    if not args.no_reference and wanted:
        hv = slicer.Scene.from_dict(home).make_view(mesh)
        same = np.allclose(hv.direction, view.direction, atol=1e-9) and \
            np.allclose(hv.view_up, view.view_up, atol=1e-9)
        ref = cached_reference(mesh, hv if same else view, tf, frame_wh, field=sc.field,
                               name=f"{name}_viewer")
        from slicer.images import over_background
        d_ref = compare(over_background(ref.rgba, sc.image_background), still_img,
                        mask="foreground")
    ms = [f["ms"] for f in inter]
    dur = (t_up - t_down) / 1000.0
    return {
        "dataset": name, "tets": mesh.n_tets, "size": f"{frame_wh[0]}x{frame_wh[1]}",
        "budget_ms": args.budget_ms, "fps": len(during) / dur if dur > 0 else 0.0,
        "frames": len(during),
        "server_ms_median": float(np.median(ms)) if ms else None,
        "server_ms_p95": float(np.percentile(ms, 95)) if ms else None,
        "latency_ms_median": float(np.median(lat)) if lat else None,
        "latency_ms_p95": float(np.percentile(lat, 95)) if lat else None,
        "release_to_still_s": (still["displayed"] - t_up) / 1000.0,
        "still_planes": still["planes"], "still_triangles": still["triangles"],
        "nyquist": slicer.nyquist_count(mesh, view),
        "interactive_planes_median": float(np.median([f["planes"] for f in inter]))
        if inter else None,
        "delta_e_reference": None if d_ref is None else float(d_ref.delta_e_mean),
        "delta_e_render": float(d_render.delta_e_mean),
        "loadavg": round(os.getloadavg()[0], 2),
    }


def _window(args):
    """(w, h) of ``--window WxH``, or None."""
    if not getattr(args, "window", None):
        return None
    w, h = (int(x) for x in args.window.lower().split("x"))
    return w, h


def _fmt(v, spec):
    return "n/a" if v is None else format(v, spec)


def table(rows, machine, load0, load1, args) -> str:
    lines = [machine_line(machine, load0, load1), "",
             f"Command: `python -m experiments.viewer_bench --datasets "
             f"{','.join(r['dataset'] for r in rows)} "
             f"{'--window ' + args.window if _window(args) else '--size ' + str(args.size)}"
             f" --budget-ms "
             f"{args.budget_ms:g} --max-triangles {args.max_triangles}`. Orbit: "
             f"{2 * args.orbit_seconds:g} s of moves at 50 Hz, there and back; frames and "
             "latencies measured in the page. Still: the Nyquist count capped by "
             "`--max-triangles`.", "",
             "| dataset | tets | fps while orbiting | server ms (median / p95) | latency ms "
             "(median / p95) | planes while orbiting (median) | release to still (s) | still "
             "planes / Nyquist | still triangles | ΔE vs exact | ΔE vs `slicer render` |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(
            f"| {r['dataset']} | {r['tets']:,} | {r['fps']:.1f} | "
            f"{_fmt(r['server_ms_median'], '.0f')} / {_fmt(r['server_ms_p95'], '.0f')} | "
            f"{_fmt(r['latency_ms_median'], '.0f')} / {_fmt(r['latency_ms_p95'], '.0f')} | "
            f"{_fmt(r['interactive_planes_median'], '.0f')} | {r['release_to_still_s']:.2f} | "
            f"{r['still_planes']} / {r['nyquist']} | {r['still_triangles']:,} | "
            f"{_fmt(r['delta_e_reference'], '.2f')} | {r['delta_e_render']:.2f} |")
    lines += ["", "Goals on this machine:"]
    by = {r["dataset"]: r for r in rows}
    if "bluntfin" in by:
        f = by["bluntfin"]["fps"]
        lines.append(f"- at least {GOAL_FPS:g} frames/s while orbiting Blunt fin: "
                     f"{f:.1f} — {'met' if f >= GOAL_FPS else 'not met'}.")
    for r in rows:
        lat = r["latency_ms_median"]
        ok = lat is not None and lat <= GOAL_LATENCY_MS
        st = r["release_to_still_s"]
        lines.append(f"- {r['dataset']}: median latency <= {GOAL_LATENCY_MS:g} ms: "
                     f"{_fmt(lat, '.0f')} ms — {'met' if ok else 'not met'}; still within "
                     f"{GOAL_STILL_S:g} s: {st:.2f} s — "
                     f"{'met' if st <= GOAL_STILL_S else 'not met'}.")
    return "\n".join(lines) + "\n"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--datasets", default="default,bluntfin,big")
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--window", default=None, metavar="WxH",
                   help="frames fill a page of this size (no --size; e.g. 1280x800)")
    p.add_argument("--budget-ms", type=float, default=100.0)
    p.add_argument("--max-triangles", type=int, default=2_000_000)
    p.add_argument("--orbit-seconds", type=float, default=3.0,
                   help="seconds of the orbit's way out (it comes back as long)")
    p.add_argument("--timeout", type=float, default=600.0, help="seconds to wait for a still")
    p.add_argument("--no-reference", action="store_true", help="skip the exact reference")
    p.add_argument("--reference", default=None, metavar="NAMES",
                   help="datasets to compute the exact reference for (default: all; "
                        "big's takes tens of minutes on two cores)")
    p.add_argument("--allow-loaded", action="store_true",
                    help="write docs even if the load average was above experiments._util.MAX_LOAD (the section says so)")
    p.add_argument("--update-docs", action="store_true",
                   help=f"write the table into {RESULTS_MD.relative_to(ROOT)}")
    args = p.parse_args(argv)
    from playwright.sync_api import sync_playwright
    global OUT
    if _window(args):
        OUT = OUT.with_name("viewer_bench_window")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    machine = machine_info()
    # the gate of update_section is the load before the run: the browser and the
    # server keep both cores busy themselves, so the load at the end is the bench's own
    start = os.getloadavg()
    load0 = start[0]
    rows = []
    with sync_playwright() as pw:
        for name in args.datasets.split(","):
            row = run_dataset(pw, name.strip(), args.size, args)
            print(json.dumps(row, default=json_default), flush=True)
            rows.append(row)
    load1 = os.getloadavg()[0]
    write_csv(OUT.with_suffix(".csv"), rows, COLUMNS)
    OUT.with_suffix(".json").write_text(json.dumps(
        {"machine": machine, "args": vars(args), "rows": rows}, indent=1,
        default=json_default))
    text = table(rows, machine, load0, load1, args)
    print(text)
    if args.update_docs:
        update_section(RESULTS_MD, "viewer-window" if _window(args) else "viewer", text,
                       load=start, raw=[OUT.with_suffix(".json"), OUT.with_suffix(".csv")])
    return 0


if __name__ == "__main__":
    sys.exit(main())
