"""``slicer render``: slice a mesh (or a scene file) and composite it into a PNG."""

from __future__ import annotations

import os
import statistics
import sys

from ..constants import BACKENDS, CLI_RENDERER, COLOR_SPACES, OPACITY_MODELS, RENDERERS, \
    SLICING_DEVICES, SLICING_METHODS
from ..errors import SlicerError, SlicingError
from ..files import check_output_path
from . import _blending; from . import _distributed
from ._common import add_clip, add_common, add_repeat, add_scene, add_spacing, background_arg, \
    lod_level, parse_background, positive, projection_of

STAGES = ("slice", "upload", "draw", "readback", "total")


def register(sub):
    p = sub.add_parser(
        "render", help="render a mesh or a scene file to a PNG",
        description="Slice a mesh with planes of constant view depth and composite the "
                    "slices back to front (OpenGL). MESH may be a .toml scene file; every "
                    "option overrides it. JSON keys: n_planes, n_triangles, spacing, "
                    "seconds (slice, upload, draw, readback, total: of the one frame, or "
                    "medians of --repeat frames after one warm-up), frames_timed, out; streamed (true, when the stack was "
                    "rendered window by window within --memory-budget) and windows; with "
                    "--quality or --quality-p95 also "
                    "quality, quality_p95, predicted_delta_e, predicted_delta_e_p95, "
                    "pilot_planes, quality_reached and seconds.pilot; with --scheduler, "
                    "--workers or --slabs also workers, slabs, slab_planes, bytes_moved, "
                    "bytes_to_client, seconds.load and seconds.composite (of a store: also "
                    "bytes_read, all workers together, and bytes_read_max_worker); of a "
                    "store (X.zarr) also store (bricks, bytes_read, tets_read).")
    add_scene(p, planes=(add_spacing, add_quality), size=True)
    p.add_argument("--preset", metavar="NAME",
                   help="colour map preset (viridis, cividis, coolwarm, rainbow, grayscale); "
                        "replaces the colours, keeps the opacity of the scene or dataset")
    add_pyvista_transfer(p)
    p.add_argument("--color-space", choices=COLOR_SPACES, help="colour interpolation space")
    p.add_argument("--unit-distance", type=positive("--unit-distance"), metavar="U",
                   help="world distance the opacity values refer to")
    p.add_argument("--background", metavar="COLOR", type=background_arg(),
                   help="background colour: '#rrggbb', a CSS name or 'r,g,b' in [0, 1] "
                        "(default black)")
    add_clip(p, help="slice only the planes with view depth in [NEAR, FAR]")
    p.add_argument("--method", choices=SLICING_METHODS, help="slicing method (default zregion)")
    p.add_argument("--opacity-model", choices=OPACITY_MODELS,
                   help="slab opacity: 1-exp(-a ds/u) (VTK unstructured mappers, default) or "
                        "1-(1-a)^(ds/u) (VTK's image-data GPU ray caster)")
    add_renderer(p)
    _blending.add_blending(p)
    p.add_argument("--lod", metavar="LEVEL", type=lod_level("--lod"),
                   help="decimate the slices first (lod.apply_lod): a reduction in [0, 1) "
                        "or full|high|medium|low|lowest; the decimation is done once, "
                        "outside the frame timings, and reported as seconds.lod")
    p.add_argument("--slicing", choices=SLICING_DEVICES, default="cpu",
                   help="slice on the CPU (default) or in a geometry shader (GL only)")
    add_bricks(p)
    add_time(p)
    _distributed.add_distributed(p)
    p.add_argument("--memory-budget", metavar="BYTES", default=None,
                   help="memory a window of planes may use (e.g. 2GB, 800MiB; default auto: "
                        "a quarter of the memory available, at most 0.4x the mesh's arrays "
                        "but 512 MB); a stack larger than it is rendered streamed, window "
                        "by window back to front (the same image)")
    add_repeat(p, help="for benchmarks: time K frames after one warm-up and report medians "
                       "(default: draw one frame and report its times)", default=None)
    p.add_argument("--out", metavar="image.png", help="write the image as an 8-bit PNG")
    p.add_argument("--legend", action="store_true", default=None,
                   help="append a colour legend (field, range, ticks, opacity curve) on the "
                        "right of the PNG; the image's own pixels are unchanged (scene "
                        "[image] legend = true)")
    p.add_argument("--units", metavar="TEXT",
                   help="the field's units, shown in the legend (scene [mesh] units; "
                        "default: the file's, VTK's UNITS_LABEL)")
    p.add_argument("--save-scene", metavar="FILE", help="write the scene used as TOML")
    p.add_argument("--save-tf", metavar="FILE.json",
                   help="write the transfer function used as a ParaView colormap file")
    add_common(p)
    p.set_defaults(func=run)


def add_pyvista_transfer(p):
    """``--cmap``, ``--n-colors``, ``--clim``, ``--opacity`` (pyvista's add_volume
    arguments) and ``--tf`` (a ParaView colormap)."""
    p.add_argument("--cmap", metavar="NAME",
                   help="colours as pyvista's cmap: a matplotlib colormap (magma, coolwarm, "
                        "...), a preset or a ParaView preset, sampled at --n-colors nodes")
    p.add_argument("--n-colors", type=int, metavar="N",
                   help="entries of the colour and opacity tables (pyvista's n_colors, 256)")
    p.add_argument("--clim", type=float, nargs="+", metavar="V",
                   help="scalar range: LO HI, or C meaning [-C, C] (pyvista's clim)")
    p.add_argument("--opacity", metavar="OPACITY",
                   help="pyvista's opacity: linear, linear_r, geom, sigmoid, sigmoid_1 .. "
                        "sigmoid_20, foreground (and _r forms), or values 'a,b,c' "
                        "interpolated over the range")
    p.add_argument("--tf", metavar="FILE.json[:NAME]",
                   help="colours (and opacity, if it has Points) from a ParaView colormap "
                        "file's entry NAME (default the first), or a ParaView preset name "
                        "('Cool to Warm', 'Jet', ...); x is rescaled to the range")


def scene_overrides(args) -> dict:
    """The scene entries of the command line (None: not given)."""
    from ..pipeline.scene import parse_size
    regions = "nyquist" if getattr(args, "nyquist", False) else getattr(args, "regions", None)
    projection, view_angle = projection_of(args)
    return dict(
        field=args.field, azimuth=args.azimuth, elevation=args.elevation,
        projection=projection, view_angle=view_angle,
        size=parse_size(args.size) if args.size is not None else None,
        background=parse_background(args.background), clip=tuple(args.clip) if args.clip else None,
        method=args.method, regions=regions, spacing=args.spacing,
        stride=getattr(args, "stride", None),
        opacity_model=args.opacity_model, quality=getattr(args, "quality", None),
        quality_p95=getattr(args, "quality_p95", None),
        max_planes=getattr(args, "max_planes", None), bricks=getattr(args, "bricks", None),
        time_index=getattr(args, "time_index", None), time_value=getattr(args, "time", None),
        legend=getattr(args, "legend", None) or None, units=getattr(args, "units", None),
        **_blending.overrides(args))


def transfer_options(args) -> dict:
    """--preset, --color-space, --unit-distance, --cmap, --n-colors, --clim,
    --opacity and --tf as :func:`slicer.resolve` takes them."""
    from ..errors import TransferFunctionError
    opacity, clim = getattr(args, "opacity", None), getattr(args, "clim", None)
    if clim is not None:
        if len(clim) not in (1, 2):
            raise TransferFunctionError(f"--clim takes LO HI or one number C, got {len(clim)} "
                                        "numbers")
        clim = clim[0] if len(clim) == 1 else clim
    if opacity is not None and "," in opacity:
        try:
            opacity = [float(x) for x in opacity.split(",")]
        except ValueError:
            raise TransferFunctionError(f"--opacity values must be numbers, got "
                                        f"{args.opacity!r}") from None
    if getattr(args, "tf", None) and getattr(args, "preset", None):
        raise TransferFunctionError("--tf and --preset both give the colours; give one")
    return {"preset": getattr(args, "preset", None) or None,
            "color_space": getattr(args, "color_space", None) or None,
            "unit_distance": getattr(args, "unit_distance", None),
            "cmap": getattr(args, "cmap", None), "n_colors": getattr(args, "n_colors", None),
            "clim": clim, "opacity": opacity, "paraview": getattr(args, "tf", None)}


def resolve_args(args, source=None, **options):
    """The :class:`~slicer.pipeline.frame.Frame` of the command line (:func:`slicer.resolve`
    with the command line's scene rules)."""
    from ..pipeline.frame import resolve
    return resolve(args.mesh if source is None else source, complete_scene=True,
                   scene=scene_overrides(args), data_dir=getattr(args, "data_dir", None),
                   cell_to_point=bool(getattr(args, "cell_to_point", False)),
                   **transfer_options(args), **options)


def run(args):
    check_render_args(args)
    renderer, backend = renderer_backend(args)
    frame = resolve_args(args, renderer=renderer, backend=backend, slicing=args.slicing,
                         memory_budget=args.memory_budget)
    if frame.planes.target:
        from dataclasses import replace
        return _run_quality(args, frame.replace(planes=replace(frame.planes,
                                                               adaptive=args.adaptive)))
    if args.adaptive or args.max_planes is not None:
        raise SlicingError(f"{'--adaptive' if args.adaptive else '--max-planes'} applies to "
                           "a quality target: give --quality or --quality-p95")
    if not getattr(frame.mesh, "lazy_store", False):  # a store reads only its bricks
        frame.mesh.edge_table  # derived data once, outside the timing
    result, seconds, distributed = _frames(args, frame)
    out = _outputs(args, frame, result, seconds)
    out.update(distributed)
    if not args.json:
        _print(args, frame, out, seconds, distributed)
    return out


def check_render_args(args):
    """Every option that can be checked before loading, checked (one clear line)."""
    if args.repeat is not None and args.repeat < 1:
        raise SlicingError(f"--repeat must be at least 1, got {args.repeat}")
    for path, opt in ((args.out, "--out"), (args.save_scene, "--save-scene"),
                      (args.save_tf, "--save-tf")):
        if path is not None:
            check_output_path(path, opt, suffix=".json" if opt == "--save-tf" else ".png")
    renderer_backend(args)
    check_quality_args(args)
    from ..memory import parse_budget
    parse_budget(args.memory_budget)  # a bad value fails now, not after loading
    scene = _scene_before_loading(args)
    _blending.options(scene)  # one line for --shade with a non-composite mode
    if _distributed.wanted(args):
        _distributed.check(args, scene)


def _scene_before_loading(args):
    """The scene of the command line, its mesh not loaded (for the checks)."""
    from ..pipeline.frame import scene_of
    return scene_of(args.mesh, getattr(args, "data_dir", None), True).override(
        **scene_overrides(args))


def n_frames(args) -> int:
    """Frames drawn: one, or one warm-up and ``--repeat`` timed."""
    return 1 if args.repeat is None else 1 + args.repeat


def _frames(args, frame):
    """``(last frame, seconds, distributed extras)`` of the frames drawn."""
    from ..pipeline.frame import render_frame
    from ..renderers.protocol import drawer
    lod_seconds, distributed = None, {}
    if _distributed.wanted(args):
        result, seconds, distributed = _distributed.frames(args, frame, STAGES, n_frames(args))
    else:
        if args.lod is not None or frame.lod is not None:
            stack, t_slice, lod_seconds = _lod_stack(args, frame)
            d = drawer(frame.execution.renderer, frame.image.size)

            def one():
                return d.draw_stack(stack, frame).with_slicing(t_slice)
        else:
            def one():
                return render_frame(frame)
        frames = [one() for _ in range(n_frames(args))]
        timed = frames[1:] or frames
        seconds = {k: statistics.median(f.seconds[k] for f in timed) for k in STAGES}
        result = frames[-1]
    if lod_seconds is not None:
        seconds["lod"] = lod_seconds
    return result, seconds, distributed


def _outputs(args, frame, result, seconds) -> dict:
    """Write --out, --save-scene, --save-tf; the JSON."""
    scene, regions = frame.scene, frame.regions
    if args.out:
        save_image(result, frame, args.out)
    if args.save_scene:
        scene.override(size=scene.image_size, method=scene.method or "zregion",
                       regions=(scene.regions if scene.regions is not None
                                or scene.spacing is not None or scene.bounds is not None
                                else len(regions))).save(args.save_scene)
    if args.save_tf:
        frame.tf.to_paraview(args.save_tf)
    sp = regions.spacing
    out = {
        "n_planes": result.n_planes,
        "n_triangles": result.n_triangles,
        "spacing": float(sp[0]) if regions.uniform else [float(x) for x in sp],
        "seconds": seconds,
        "frames_timed": n_frames(args) - (args.repeat is not None),
        "out": args.out,
    }
    if result.meta.get("streamed"):
        out["streamed"], out["windows"] = True, int(result.meta["windows"])
    if result.meta.get("store") is not None:
        info = result.meta["store"]
        out["store"] = {"bricks": info["bricks"], "bytes_read": int(info["bytes_read"]),
                        "tets_read": int(info["tets_read"])}
    out.update(bricks_json(result))
    return out


def save_image(result, frame, path) -> str:
    """Write ``result`` as the frame's PNG: with a colour legend on the right when
    ``frame.image.legend`` (``--legend``, scene ``[image] legend = true``)."""
    if frame.image.legend:
        result = result.with_meta(tf=result.meta.get("tf") or frame.tf,
                                  field=result.meta.get("field") or frame.field)
    return result.save(path, legend=frame.image.legend)


def _print(args, frame, out, seconds, distributed):
    w, h = frame.image.size
    ms = ", ".join(f"{k} {seconds[k] * 1e3:.1f}" for k in STAGES)
    print(f"{frame.mesh.source}: {out['n_planes']} planes, {out['n_triangles']:,} triangles, "
          f"{w}x{h} ({frame.execution.renderer}); ms: {ms} ({_timed(out)})")
    if out.get("streamed"):
        print(f"  streamed in {out['windows']} windows of planes (--memory-budget)")
    if distributed:
        print(f"  {out['slabs']} slabs on {out['workers']} worker(s); load "
              f"{seconds['load'] * 1e3:.1f} ms (first frame), composite "
              f"{seconds['composite'] * 1e3:.1f} ms; {out['bytes_moved']:,} bytes of "
              "partial images moved between workers")
    for path, what in ((args.out, "image"), (args.save_scene, "scene"),
                       (args.save_tf, "transfer function")):
        if path:
            print(f"  wrote {what} {path}")
    if not args.out and not getattr(args, "quiet", False):
        print("  (no --out given: nothing written)", file=sys.stderr)


def _timed(out):
    return f"median of {out['frames_timed']}" if out["frames_timed"] > 1 else "one frame"


def add_quality(p):
    """``--quality``, ``--quality-p95``, ``--max-planes``, ``--adaptive`` (slicer.planes.quality)."""
    g = p.add_argument_group("quality target (instead of --regions, --nyquist or --spacing)")
    g.add_argument("--quality", type=float, metavar="DE",
                   help="use the planes predicted to give a mean CIEDE2000 of at most DE "
                        "against the exact image (about 1 is just noticeable), from pilot "
                        "renders that the final image reuses")
    g.add_argument("--quality-p95", type=float, metavar="DE",
                   help="the same for the 95th percentile of CIEDE2000 (the worst pixels)")
    g.add_argument("--max-planes", type=int, metavar="N",
                   help="ceiling of a quality target (the memory budget is always one); "
                        "when it binds, a note says so")
    g.add_argument("--adaptive", action="store_true",
                   help="quality targets: space the planes adaptively (slicer.planes.adaptive)")


def check_quality_args(args):
    """One clear error for a bad or contradictory quality option."""
    from ..planes.quality import check_max_planes, check_target
    targets = [(v, o) for v, o in ((args.quality, "--quality"),
                                   (args.quality_p95, "--quality-p95")) if v is not None]
    for value, opt in targets:
        check_target(value, opt)
    check_max_planes(args.max_planes, "--max-planes")
    spacing = [o for v, o in ((args.regions, "--regions"), (args.nyquist or None, "--nyquist"),
                              (args.spacing, "--spacing")) if v is not None]
    if targets and spacing:
        raise SlicingError(f"{targets[0][1]} chooses the planes: give it or {spacing[0]}, "
                           "not both")


def _run_quality(args, frame):
    """``render`` with a quality target: the target's render (the frame drawn), or
    with ``--repeat`` that render as the warm-up and K timed frames of its stack."""
    import numpy as np

    from ..pipeline.frame import render_frame
    from ..renderers.protocol import drawer
    if args.lod is not None:
        raise SlicingError("--lod cannot be combined with a quality target (decimation "
                           "adds its own error)")
    scene = frame.scene
    res = render_frame(frame)
    q, stack = res.meta["quality"], res.meta["stack"]
    frames = [res]
    if args.repeat is not None:
        d = drawer(frame.execution.renderer, frame.image.size)
        frames = [d.draw_stack(stack, frame).with_slicing(res.seconds["slice"])
                  for _ in range(args.repeat)]
    seconds = {k: statistics.median(f.seconds[k] for f in frames) for k in STAGES}
    seconds["pilot"] = res.seconds["pilot"]
    if args.out:
        save_image(frames[-1], frame, args.out)
    if args.save_scene:
        scene.override(size=frame.image.size, method=scene.method or "zregion") \
            .save(args.save_scene)
    depths = stack.plane_depths
    spacing = ([float(x) for x in stack.plane_spacing] if q["adaptive"] else
               float(np.median(np.diff(depths))) if len(depths) > 1 else
               float(stack.plane_spacing[0]))
    out = {"n_planes": stack.n_planes, "n_triangles": frames[-1].n_triangles,
           "spacing": spacing, "seconds": seconds, "frames_timed": len(frames),
           "out": args.out, "quality": q["quality"], "quality_p95": q["quality_p95"],
           "predicted_delta_e": q["predicted_delta_e"],
           "predicted_delta_e_p95": q["predicted_delta_e_p95"],
           "pilot_planes": q["pilot_planes"], "quality_reached": q["reached"]}
    if q["message"]:
        print(f"slicer: note: {q['message']}", file=sys.stderr)
    if not args.json:
        w, h = frame.image.size
        target = " and ".join(f"{name} ΔE <= {t:g}" for name, t in
                              (("mean", q["quality"]), ("p95", q["quality_p95"])) if t)
        ms = ", ".join(f"{k} {seconds[k] * 1e3:.1f}" for k in STAGES + ("pilot",))
        print(f"{frame.mesh.source}: {out['n_planes']} planes for {target} (predicted mean "
              f"{q['predicted_delta_e']:.3g}, p95 {q['predicted_delta_e_p95']:.3g}; pilots "
              f"{', '.join(map(str, q['pilot_planes']))}), {out['n_triangles']:,} triangles, "
              f"{w}x{h} ({frame.execution.renderer}); ms: {ms} ({_timed(out)})")
        for path, what in ((args.out, "image"), (args.save_scene, "scene")):
            if path:
                print(f"  wrote {what} {path}")
    return out


def add_time(p):
    """``--time T`` | ``--time-index I``: the step of a time series."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--time", type=float, metavar="T",
                   help="a time series' step at time T (the last step at or before it)")
    g.add_argument("--time-index", type=int, metavar="I",
                   help="a time series' step I (0 is the first)")


def add_renderer(p):
    """``--renderer`` (gl | software) and ``--backend`` (the slicing kernel)."""
    p.add_argument("--renderer", choices=RENDERERS, default=None,
                   help="OpenGL (default) or the NumPy software compositor (small images)")
    p.add_argument("--backend", choices=BACKENDS + RENDERERS, default=None,
                   help="the slicing kernel: numpy (default) or jax (gl and software are "
                        "still accepted for --renderer)")


def renderer_backend(args):
    """(renderer, slicing backend) from ``--renderer`` and ``--backend``."""
    renderer, backend = getattr(args, "renderer", None), getattr(args, "backend", None)
    if backend in RENDERERS:  # the old meaning of --backend
        if renderer not in (None, backend):
            raise SlicerError(f"--backend {backend} contradicts --renderer {renderer}")
        renderer, backend = backend, None
    return renderer or CLI_RENDERER, backend or "numpy"


def _lod_stack(args, frame):
    """Slice once, decimate once (timed apart): ``(decimated stack, slice seconds,
    lod seconds)``; the frames drawn are then the decimated stack's."""
    import time

    from lod import apply_lod

    from ..slicing import slice_mesh
    from ..store.lazy import whole_mesh
    t0 = time.perf_counter()
    stack = slice_mesh(whole_mesh(frame.mesh), frame.view, frame.regions, field=frame.scene.field,
                       method=frame.scene.method or "zregion",
                       clip=frame.view.clip_range(frame.scene.clip))
    t1 = time.perf_counter()
    decimated = apply_lod(stack, _lod_level(args.lod) if args.lod is not None else frame.lod)
    t2 = time.perf_counter()
    return decimated, t1 - t0, t2 - t1


def _lod_level(text):
    try:
        return float(text)
    except ValueError:
        return text  # a named level; lod validates it


def frame_fn(renderer, mesh, view, regions, tf, scene, slicing="cpu", backend="numpy",
             memory_budget=None, bricks=None):
    """A function rendering one frame of the scene through :func:`slicer.render`."""
    from ..pipeline.front import render
    return lambda: render(mesh, view, tf, regions=regions, size=scene.image_size,
                          field=scene.field, clip=scene.clip, method=scene.method,
                          background=scene.image_background, opacity_model=scene.model,
                          renderer=renderer, slicing=slicing, backend=backend,
                          memory_budget=memory_budget, bricks=bricks)


def add_bricks(p):
    """``--bricks auto|0|N`` (two-level z-regions, :mod:`slicer.slicing.bricked`)."""
    p.add_argument("--bricks", metavar="auto|0|N", type=_bricks, default=None,
                   help="hierarchical z-regions: open only the bricks of N tets that a plane "
                        "meets (0: flat, the paper's single level; default auto); the same "
                        "image")


def _bricks(text):
    import argparse
    from ..slicing.bricked import check_bricks
    try:
        v = check_bricks(text)
    except SlicerError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return None if v == "auto" else v


def bricks_json(result) -> dict:
    """``"bricks"`` (count, touched, tets_per_brick) and ``"tets_examined"`` of a
    frame whose stack is known (empty otherwise)."""
    stack = result.meta.get("stack")
    info = getattr(stack, "meta", {}).get("bricks") if stack is not None else None
    if info is None:   # sliced on the GPU: its draw plan's record
        info = result.meta.get("bricks")
    if info is None:
        return {}
    return {"bricks": {k: info[k] for k in ("count", "touched", "tets_per_brick")},
            "tets_examined": info["tets_examined"]}


def _is_path(source):
    return os.sep in source or "." in os.path.basename(source) or os.path.exists(source)
