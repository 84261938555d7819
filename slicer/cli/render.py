"""``slicer render``: slice a mesh (or a scene file) and composite it into a PNG."""

from __future__ import annotations

import os
import statistics
import sys

from ..constants import BACKENDS, COLOR_SPACES, OPACITY_MODELS, RENDERERS, SLICING_DEVICES, \
    SLICING_METHODS
from ..errors import SlicerError, SlicingError
from ..files import check_output_path
from . import _blending, _distributed
from ._common import add_clip, add_common, add_mesh, add_projection, add_repeat, add_size, \
    add_spacing, add_view, background_arg, lod_level, parse_background, positive, projection_of

STAGES = ("slice", "upload", "draw", "readback", "total")


def register(sub):
    p = sub.add_parser(
        "render", help="render a mesh or a scene file to a PNG",
        description="Slice a mesh with planes of constant view depth and composite the "
                    "slices back to front (OpenGL). MESH may be a .toml scene file; every "
                    "option overrides it. JSON keys: n_planes, n_triangles, spacing, "
                    "seconds (slice, upload, draw, readback, total: medians of --repeat "
                    "frames after one warm-up), out; streamed (true, when the stack was "
                    "rendered window by window within --memory-budget) and windows; with "
                    "--quality or --quality-p95 also "
                    "quality, quality_p95, predicted_delta_e, predicted_delta_e_p95, "
                    "pilot_planes, quality_reached and seconds.pilot; with --scheduler, "
                    "--workers or --slabs also workers, slabs, slab_planes, bytes_moved, "
                    "bytes_to_client, seconds.load and seconds.composite.")
    add_mesh(p)
    add_spacing(p)
    add_quality(p)
    add_view(p)
    add_projection(p)
    add_size(p)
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
    add_time(p)
    _distributed.add_distributed(p)
    p.add_argument("--memory-budget", metavar="BYTES", default=None,
                   help="memory a window of planes may use (e.g. 2GB, 800MiB; default auto: "
                        "a quarter of the memory available, at most 0.4x the mesh's arrays "
                        "but 512 MB); a stack larger than it is rendered streamed, window "
                        "by window back to front (the same image)")
    add_repeat(p, help="time K frames after one warm-up and report medians (default 3)")
    p.add_argument("--out", metavar="image.png", help="write the image as an 8-bit PNG")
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


def build_scene(args):
    """The scene of the command line: file (or mesh name) < dataset defaults < options.

    Returns
    -------
    scene : Scene
        Before the transfer-function options (those need the mesh).
    """
    from ..io.datasets import load_scene
    from ..scene import Scene, parse_size

    src = args.mesh
    if src.lower().endswith(".toml"):
        scene = Scene.load(src)
    else:
        scene = Scene(source=src)
    if not _is_path(scene.source):
        scene = scene.with_defaults(load_scene(scene.source))
    regions = "nyquist" if getattr(args, "nyquist", False) else getattr(args, "regions", None)
    projection, view_angle = projection_of(args)
    return scene.override(
        field=args.field, azimuth=args.azimuth, elevation=args.elevation,
        projection=projection, view_angle=view_angle,
        size=parse_size(args.size) if args.size is not None else None,
        background=parse_background(args.background), clip=tuple(args.clip) if args.clip else None,
        method=args.method, regions=regions, spacing=args.spacing,
        stride=getattr(args, "stride", None),
        opacity_model=args.opacity_model, quality=getattr(args, "quality", None),
        quality_p95=getattr(args, "quality_p95", None),
        max_planes=getattr(args, "max_planes", None),
        time_index=getattr(args, "time_index", None), time_value=getattr(args, "time", None),
        **_blending.overrides(args))


def transfer_for(scene, mesh, args, field_range=None):
    """The transfer function: scene/dataset's (or the default), then the options;
    an unset range becomes ``field_range`` when given (a series' range over every
    step), else the mesh's field range."""
    from dataclasses import replace

    from ..transfer import default_transfer, preset

    base = scene.transfer
    if getattr(args, "preset", None):
        p = preset(args.preset)
        if base is None:
            base = default_transfer(mesh, scene.field, name=p.name)
            base = replace(base, range=None)
        else:
            base = replace(base, colors=p.colors, color_space=p.color_space, name=p.name)
    if getattr(args, "color_space", None) or getattr(args, "unit_distance", None) is not None:
        base = base if base is not None else replace(default_transfer(mesh, scene.field),
                                                     range=None)
        if args.color_space:
            base = replace(base, color_space=args.color_space)
        if args.unit_distance is not None:
            base = replace(base, unit_distance=args.unit_distance)
    if base is None:  # written out by --save-scene, so other tools use the same TF
        base = replace(default_transfer(mesh, scene.field), range=None)
    base = _pyvista_transfer(base, args)
    scene = scene.override(transfer=base)
    return scene, scene.make_tf(mesh, field_range)


def _pyvista_transfer(base, args):
    """--tf, --cmap, --n-colors, --opacity, --clim on top of the transfer function."""
    from ..conventions import transfer_with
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
    return transfer_with(base, cmap=getattr(args, "cmap", None), opacity=opacity,
                         n_colors=getattr(args, "n_colors", None), clim=clim,
                         paraview=getattr(args, "tf", None))


def run(args):
    from ..series import scene_mesh

    if args.repeat < 1:
        raise SlicingError(f"--repeat must be at least 1, got {args.repeat}")
    for path, opt in ((args.out, "--out"), (args.save_scene, "--save-scene"),
                      (args.save_tf, "--save-tf")):
        if path is not None:
            check_output_path(path, opt, suffix=".json" if opt == "--save-tf" else ".png")
    renderer, backend = renderer_backend(args)
    check_quality_args(args)
    from ..render.stream import parse_budget
    parse_budget(args.memory_budget)  # a bad value fails now, not after loading
    scene = build_scene(args)
    _blending.options(scene)  # one line for --shade with a non-composite mode
    if _distributed.wanted(args):
        _distributed.check(args, scene)
    mesh, series_range, _ = scene_mesh(scene, data_dir=args.data_dir,
                                       cell_to_point=args.cell_to_point)
    scene, tf = transfer_for(scene, mesh, args, series_range)
    view = scene.make_view(mesh)
    if scene.quality is not None or scene.quality_p95 is not None:
        return _run_quality(args, scene, mesh, view, tf, renderer, backend)
    if args.adaptive or args.max_planes is not None:
        raise SlicingError(f"{'--adaptive' if args.adaptive else '--max-planes'} applies to "
                           "a quality target: give --quality or --quality-p95")
    regions = scene.make_regions(mesh, view)
    mesh.edge_table  # derived data once, outside the timing
    lod_seconds, distributed = None, {}
    if _distributed.wanted(args):
        result, seconds, distributed = _distributed.frames(args, mesh, view, regions, tf, scene,
                                                           renderer, backend, STAGES)
    else:
        if args.lod is not None or scene.lod is not None:
            frame, lod_seconds = _lod_frame_fn(args, mesh, view, regions, tf, scene, renderer)
        else:
            frame = frame_fn(renderer, mesh, view, regions, tf, scene, args.slicing, backend,
                             memory_budget=args.memory_budget)
        frames = [frame() for _ in range(1 + args.repeat)][1:]
        seconds = {k: statistics.median(f.seconds[k] for f in frames) for k in STAGES}
        result = frames[-1]
    if lod_seconds is not None:
        seconds["lod"] = lod_seconds
    if args.out:
        result.save(args.out)
    if args.save_scene:
        scene.override(size=scene.image_size, method=scene.method or "zregion",
                       regions=(scene.regions if scene.regions is not None
                                or scene.spacing is not None or scene.bounds is not None
                                else len(regions))).save(args.save_scene)
    if args.save_tf:
        tf.to_paraview(args.save_tf)
    sp = regions.spacing
    out = {
        "n_planes": result.n_planes,
        "n_triangles": result.n_triangles,
        "spacing": float(sp[0]) if regions.uniform else [float(x) for x in sp],
        "seconds": seconds,
        "out": args.out,
    }
    if result.meta.get("streamed"):
        out["streamed"], out["windows"] = True, int(result.meta["windows"])
    out.update(distributed)
    if not args.json:
        w, h = scene.image_size
        ms = ", ".join(f"{k} {seconds[k] * 1e3:.1f}" for k in STAGES)
        print(f"{mesh.source}: {out['n_planes']} planes, {out['n_triangles']:,} triangles, "
              f"{w}x{h} ({renderer}); ms: {ms} (median of {args.repeat})")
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
    return out


def add_quality(p):
    """``--quality``, ``--quality-p95``, ``--max-planes``, ``--adaptive`` (slicer.quality)."""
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
                   help="quality targets: space the planes adaptively (slicer.adaptive)")


def check_quality_args(args):
    """One clear error for a bad or contradictory quality option."""
    from ..quality import check_max_planes, check_target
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


def _run_quality(args, scene, mesh, view, tf, renderer, backend):
    """``render`` with a quality target: the target's render once (it is the warm-up),
    then ``--repeat`` timed frames of its stack."""
    import numpy as np

    from ..render import render
    if args.lod is not None:
        raise SlicingError("--lod cannot be combined with a quality target (decimation "
                           "adds its own error)")
    size, bg, model = scene.image_size, scene.image_background, scene.model
    res = render(mesh, view, tf, size=size, field=scene.field, clip=scene.clip,
                 method=scene.method, background=bg, opacity_model=model, renderer=renderer,
                 slicing=args.slicing, backend=backend, quality=scene.quality,
                 quality_p95=scene.quality_p95, max_planes=scene.max_planes,
                 adaptive=args.adaptive, **_blending.render_kw(scene))
    q, stack = res.meta["quality"], res.meta["stack"]
    frames = [render(stack, view, tf, size=size, renderer=renderer, background=bg,
                     opacity_model=model).with_slicing(res.seconds["slice"])
              for _ in range(args.repeat)]
    seconds = {k: statistics.median(f.seconds[k] for f in frames) for k in STAGES}
    seconds["pilot"] = res.seconds["pilot"]
    if args.out:
        frames[-1].save(args.out)
    if args.save_scene:
        scene.override(size=size, method=scene.method or "zregion").save(args.save_scene)
    depths = stack.plane_depths
    spacing = ([float(x) for x in stack.plane_spacing] if q["adaptive"] else
               float(np.median(np.diff(depths))) if len(depths) > 1 else
               float(stack.plane_spacing[0]))
    out = {"n_planes": stack.n_planes, "n_triangles": frames[-1].n_triangles,
           "spacing": spacing, "seconds": seconds, "out": args.out,
           "quality": q["quality"], "quality_p95": q["quality_p95"],
           "predicted_delta_e": q["predicted_delta_e"],
           "predicted_delta_e_p95": q["predicted_delta_e_p95"],
           "pilot_planes": q["pilot_planes"], "quality_reached": q["reached"]}
    if q["message"]:
        print(f"slicer: note: {q['message']}", file=sys.stderr)
    if not args.json:
        w, h = size
        target = " and ".join(f"{name} ΔE <= {t:g}" for name, t in
                              (("mean", q["quality"]), ("p95", q["quality_p95"])) if t)
        ms = ", ".join(f"{k} {seconds[k] * 1e3:.1f}" for k in STAGES + ("pilot",))
        print(f"{mesh.source}: {out['n_planes']} planes for {target} (predicted mean "
              f"{q['predicted_delta_e']:.3g}, p95 {q['predicted_delta_e_p95']:.3g}; pilots "
              f"{', '.join(map(str, q['pilot_planes']))}), {out['n_triangles']:,} triangles, "
              f"{w}x{h} ({renderer}); ms: {ms} (median of {args.repeat})")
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
    return renderer or "gl", backend or "numpy"


def _lod_frame_fn(args, mesh, view, regions, tf, scene, renderer):
    """Slice once, decimate once (timed apart), then time frames of the decimated stack:
    ``slice`` is the slicing time, the other stages are the frame's."""
    import time

    from lod import apply_lod

    from ..render import render
    from ..slicing import slice_mesh
    t0 = time.perf_counter()
    stack = slice_mesh(mesh, view, regions, field=scene.field,
                       method=scene.method or "zregion", clip=view.clip_range(scene.clip))
    t1 = time.perf_counter()
    decimated = apply_lod(stack, _lod_level(args.lod) if args.lod is not None else scene.lod)
    t2 = time.perf_counter()

    def frame():
        r = render(decimated, view, tf, size=scene.image_size, renderer=renderer,
                   background=scene.image_background, opacity_model=scene.model,
                   **_blending.render_kw(scene))
        return r.with_slicing(t1 - t0)
    return frame, t2 - t1


def _lod_level(text):
    try:
        return float(text)
    except ValueError:
        return text  # a named level; lod validates it


def frame_fn(renderer, mesh, view, regions, tf, scene, slicing="cpu", backend="numpy",
             memory_budget=None):
    """A function rendering one frame of the scene through :func:`slicer.render`."""
    from ..render import render
    return lambda: render(mesh, view, tf, regions=regions, size=scene.image_size,
                          field=scene.field, clip=scene.clip, method=scene.method,
                          background=scene.image_background, opacity_model=scene.model,
                          renderer=renderer, slicing=slicing, backend=backend,
                          memory_budget=memory_budget, **_blending.render_kw(scene))


def _is_path(source):
    return os.sep in source or "." in os.path.basename(source) or os.path.exists(source)
