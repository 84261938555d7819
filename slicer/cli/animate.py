"""``slicer animate``: the steps of a time series (or an orbit) as MP4, GIF or PNGs.

A mesh whose points do not move is sliced once; every later step
re-interpolates the stack's scalars and uploads only them
(:class:`slicer.renderers.steps.StepRenderer`, ``docs/timeseries.md``).
"""

from __future__ import annotations

import math

from ..constants import COLOR_SPACES, OPACITY_MODELS, SLICING_METHODS
from ..errors import SceneError
from ._common import add_common, add_mesh, add_spacing, add_view

#: Frames of an orbit of a mesh without time steps, unless --frames says otherwise.
DEFAULT_ORBIT_FRAMES = 36


def register(sub):
    from .render import add_renderer
    p = sub.add_parser(
        "animate", help="animate a time series (or orbit a mesh) to MP4, GIF or PNG frames",
        description="Render the steps of a time series (.pvd, .series, .xdmf, .e, .foam, "
                    ".case, default-series) with one slice stack: a step re-interpolates "
                    "the stack's scalars and uploads only them; a step whose points move is "
                    "sliced again. MESH may be a .toml scene file. JSON keys: frames, "
                    "seconds (first: the first frame; per_step: the median of the others; "
                    "reslice: one frame of the last step sliced from scratch, for "
                    "comparison), out, deforming (a step's points moved), bytes_read (what "
                    "the steps read: a store's decoded chunks, only those holding the "
                    "stack's points after the first frame; else the values read).")
    add_mesh(p)
    p.add_argument("--out", required=True, metavar="movie.mp4|movie.gif|DIR/",
                   help="an .mp4 (ffmpeg through imageio-ffmpeg), a .gif, or a folder for "
                        "numbered PNGs (frame_00000.png, ...)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--time", dest="time_range", metavar="A:B[:STEP]",
                   help="the steps with times in [A, B] (either may be left out), every "
                        "STEP-th of them (default: all steps)")
    g.add_argument("--time-index", dest="index_range", metavar="I:J[:K]",
                   help="the steps range(I, J, K), as a Python slice (e.g. 0:50:2, -10:)")
    g.add_argument("--steps", dest="steps_range", metavar="START:STOP[:STEP]",
                   help="the steps range(START, STOP, STEP) of any series (START default 0, "
                        "STOP default the step count, STEP default 1); a step out of range "
                        "is an error")
    p.add_argument("--orbit", type=float, default=0.0, metavar="DEGREES",
                   help="turn the camera by DEGREES (azimuth) over the animation; every "
                        "frame is then sliced afresh")
    p.add_argument("--frames", type=int, metavar="N",
                   help=f"frames of an orbit of a mesh without time steps (default "
                        f"{DEFAULT_ORBIT_FRAMES})")
    p.add_argument("--fps", type=float, default=10.0, metavar="N",
                   help="frames per second (default 10)")
    add_spacing(p)
    add_view(p)
    p.add_argument("--size", metavar="WxH", help="image size (default 512x512)")
    p.add_argument("--preset", metavar="NAME", help="colour map preset (see slicer render)")
    p.add_argument("--color-space", choices=COLOR_SPACES, help="colour interpolation space")
    p.add_argument("--unit-distance", type=float, metavar="U",
                   help="world distance the opacity values refer to")
    p.add_argument("--tf-range", choices=("all", "step"), default=None, dest="tf_range",
                   help="transfer-function range: the field's over every step (all, the "
                        "default) or each step's own (step; scene: [transfer] range = "
                        "\"step\")")
    p.add_argument("--background", metavar="COLOR", help="background colour (default black)")
    p.add_argument("--clip", nargs=2, type=float, metavar=("NEAR", "FAR"),
                   help="slice only the planes with view depth in [NEAR, FAR]")
    p.add_argument("--method", choices=SLICING_METHODS, help="slicing method (default zregion)")
    p.add_argument("--opacity-model", choices=OPACITY_MODELS, help="slab opacity convention")
    add_renderer(p)
    p.add_argument("--lod", metavar="LEVEL",
                   help="decimate the stack once (a reduction in [0, 1) or a level name); "
                        "steps re-interpolate the decimated stack")
    g = p.add_argument_group("the steps on Dask workers (docs/timeseries.md)")
    g.add_argument("--scheduler", default=None, metavar="local|ADDRESS",
                   help="spread the steps over Dask workers that read the same source: "
                        "'local' (a LocalCluster of --workers processes) or a running "
                        "scheduler (tcp://host:8786). Frames are written as numbered PNGs "
                        "(beside a movie: MOVIE.frames/), then encoded in order; a rerun "
                        "skips the frames already there, a lost worker's run is redone. "
                        "JSON adds rendered, skipped, workers and seconds.wall")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (the default scheduler when "
                        "given), or the workers to wait for at an address")
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    from ..renderers.movie import check_movie_path
    from ..renderers.steps import StepRenderer, animate
    from .render import _lod_level, renderer_backend, resolve_args

    if not math.isfinite(args.fps) or args.fps <= 0:
        raise SceneError(f"--fps must be a positive number, got {args.fps}")
    if not math.isfinite(args.orbit):
        raise SceneError(f"--orbit must be a finite number of degrees, got {args.orbit}")
    if args.frames is not None and args.frames < 1:
        raise SceneError(f"--frames must be at least 1, got {args.frames}")
    check_movie_path(args.out)  # before the work, not after it
    renderer, backend = renderer_backend(args)
    frame = resolve_args(args, renderer=renderer, backend=backend)
    scene, series, mesh = frame.scene, frame.source.series, frame.source.series.mesh \
        if frame.source.series is not None else frame.mesh
    if series is None:
        from ..io import load_series
        series = load_series(scene.source, scene.field, data_dir=args.data_dir,
                             cell_to_point=args.cell_to_point)   # its error message
        mesh = series.mesh               # a store: the mesh read once, each step when drawn
    mode = args.tf_range or ("step" if scene.transfer_range == "step" else "all")
    tf = frame.tf
    if scene.transfer is None or scene.transfer.range is None:
        from dataclasses import replace
        tf = replace(tf, range=None)  # resolved by the renderer: over every step or per step
    view = frame.view
    if args.workers is not None and args.workers < 1:
        raise SceneError(f"--workers must be at least 1, got {args.workers}")
    if args.scheduler not in (None, "local"):
        from ..distributed.frame import check_address
        check_address(args.scheduler)
    steps = select_steps(series, args.time_range, args.index_range,
                         getattr(args, "steps_range", None))
    frames = orbit_frames(series, view, steps, args.orbit, args.frames)
    lod = None if args.lod is None else _lod_level(args.lod)
    if args.scheduler is not None or args.workers is not None:
        return _run_distributed(args, frame, tf, mode, lod, frames, series)
    sr = StepRenderer.from_frame(frame.replace(
        tf=tf, lod=None if args.lod is None else _lod_level(args.lod)), range=mode,
        series=series)
    mesh.tet_edges  # derived data once, outside the frame timings
    got = animate(sr, frames, args.out, fps=args.fps, progress=True)
    out = {"frames": got["frames"],
           "seconds": {k: got["seconds"][k] for k in ("first", "per_step", "reslice")},
           "out": args.out, "deforming": got["deforming"], "bytes_read": got["bytes_read"]}
    if not args.json:
        s = got["seconds"]
        per = "-" if s["per_step"] is None else f"{s['per_step'] * 1e3:.1f}"
        how = ", ".join(f"{n} {p}" for p, n in got["paths"].items() if n)
        print(f"{series.source}: {got['frames']} frames ({how}) of {series.n_steps} steps, "
              f"{scene.image_size[0]}x{scene.image_size[1]} ({renderer}); ms: first "
              f"{s['first'] * 1e3:.1f}, per step {per}, reslice {s['reslice'] * 1e3:.1f}; "
              f"{got['uploaded_bytes']:,} bytes uploaded per step, "
              f"{got['bytes_read']:,} bytes read"
              + ("; the points move: every step re-sliced" if got["deforming"] else ""))
        print(f"  wrote {args.out}")
    return out


def _run_distributed(args, frame, tf, mode, lod, frames, series):
    """The frames on Dask workers (:mod:`slicer.distributed.steps`)."""
    import hashlib
    import pickle

    from ..distributed.steps import animate_distributed
    scene, ex = frame.scene, frame.execution
    regions = scene.make_regions if not frame.planes.explicit else frame.regions
    kwargs = dict(field=frame.field, size=frame.image.size, renderer=ex.renderer, range=mode,
                  method=frame.method, clip=frame.clip, backend=ex.backend,
                  background=frame.image.background, opacity_model=frame.image.opacity_model,
                  corrected_lut=ex.corrected_lut, lod=lod)
    spec = {"source": scene.source, "field": frame.field, "data_dir": args.data_dir,
            "cell_to_point": args.cell_to_point, "view": frame.view, "tf": tf,
            "regions": regions, "kwargs": kwargs}
    spec["key"] = hashlib.sha1(pickle.dumps(
        [spec["source"], spec["field"], frame.view, tf, kwargs])).hexdigest()
    got = animate_distributed(spec, frames, args.out, scheduler=args.scheduler or "local",
                              workers=args.workers, fps=args.fps)
    out = {"frames": got["frames"], "seconds": {k: got["seconds"][k] for k in
                                                ("first", "per_step", "wall")},
           "out": args.out, "deforming": False, "bytes_read": got["bytes_read"],
           "rendered": got["rendered"], "skipped": got["skipped"], "workers": got["workers"]}
    if not args.json:
        s = got["seconds"]
        per = "-" if s["per_step"] is None else f"{s['per_step'] * 1e3:.1f}"
        print(f"{series.source}: {got['frames']} frames ({got['rendered']} rendered, "
              f"{got['skipped']} already there) on {got['workers']} worker(s); ms per step "
              f"{per}; {s['wall']:.1f} s in all; {got['bytes_read']:,} bytes read")
        print(f"  wrote {args.out}")
    return out


def select_steps(series, time_range=None, index_range=None, steps_range=None) -> list:
    """Step indices of ``--time A:B[:STEP]`` (times), ``--time-index I:J[:K]`` (a
    slice) or ``--steps START:STOP[:STEP]`` (a range that must lie in the series)."""
    n = series.n_steps
    if steps_range is not None:
        return parse_steps(steps_range, n)
    if index_range is not None:
        parts = _split(index_range, "--time-index", "I:J[:K]")
        try:
            vals = [int(p) if p.strip() else None for p in parts]
        except ValueError:
            raise SceneError(f"--time-index {index_range!r}: expected integers I:J[:K]") \
                from None
        if len(vals) == 1:
            return [series.index(vals[0] if vals[0] is None or vals[0] >= 0 else n + vals[0])]
        if len(vals) == 3 and vals[2] is not None and vals[2] <= 0:
            raise SceneError(f"--time-index {index_range!r}: the step K must be positive")
        steps = list(range(n))[slice(*vals)]
        if not steps:
            raise SceneError(f"--time-index {index_range!r} selects no step (the series has "
                             f"{n} steps, 0 to {n - 1})")
        return steps
    if time_range is None:
        return list(range(n))
    parts = _split(time_range, "--time", "A:B[:STEP]")
    try:
        a = float(parts[0]) if parts[0].strip() else -math.inf
        b = float(parts[1]) if len(parts) > 1 and parts[1].strip() else \
            (a if len(parts) == 1 else math.inf)
        stride = int(parts[2]) if len(parts) == 3 and parts[2].strip() else 1
    except ValueError:
        raise SceneError(f"--time {time_range!r}: expected numbers A:B and an integer STEP") \
            from None
    if math.isnan(a) or math.isnan(b) or a > b:
        raise SceneError(f"--time {time_range!r}: A must not exceed B")
    if stride < 1:
        raise SceneError(f"--time {time_range!r}: STEP must be a positive integer")
    if len(parts) == 1:
        return [series.index(time=a)]
    t = series.times
    tol = 1e-9 * max(float(t[-1] - t[0]), abs(float(t[-1])), 1e-300)
    steps = [k for k in range(n) if a - tol <= t[k] <= b + tol][::stride]
    if not steps:
        raise SceneError(f"--time {time_range!r} selects no step: the series' times are "
                         f"[{t[0]:g}, {t[-1]:g}]")
    return steps


def parse_steps(text, n) -> list:
    """``range(START, STOP, STEP)`` of ``--steps START:STOP[:STEP]`` over ``n`` steps.

    >>> parse_steps("0:800:100", 800)
    [0, 100, 200, 300, 400, 500, 600, 700]
    >>> parse_steps("5:", 8), parse_steps(":3", 8), parse_steps("2", 8)
    ([5, 6, 7], [0, 1, 2], [2])
    """
    parts = _split(text, "--steps", "START:STOP[:STEP]")
    try:
        vals = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise SceneError(f"--steps {text!r}: expected integers START:STOP[:STEP]") from None
    start = 0 if vals[0] is None else vals[0]
    if len(vals) == 1:
        stop, step = (n if vals[0] is None else start + 1), 1
    else:
        stop = n if vals[1] is None else vals[1]
        step = 1 if len(vals) < 3 or vals[2] is None else vals[2]
    if step < 1:
        raise SceneError(f"--steps {text!r}: STEP must be a positive integer")
    if start < 0 or stop > n or start >= n:
        raise SceneError(f"--steps {text!r}: steps out of range: the series has {n} steps "
                         f"(0 to {n - 1}; STOP at most {n})")
    if start >= stop:
        raise SceneError(f"--steps {text!r} selects no step (START must be below STOP)")
    return list(range(start, stop, step))


def orbit_frames(series, view, steps, orbit=0.0, frames=None) -> list:
    """``(step, view)`` of every frame; with ``orbit`` the camera turns by that
    many degrees over the animation (a mesh without steps: ``frames`` frames)."""
    if frames is not None and series.n_steps > 1:
        raise SceneError("--frames is for orbiting a mesh without time steps; choose the "
                         "steps of a series with --time or --time-index")
    if series.n_steps == 1 and orbit:
        steps = [steps[0]] * (frames or DEFAULT_ORBIT_FRAMES)
    if not orbit:
        return [(k, None) for k in steps]
    n = len(steps)
    return [(k, view.azimuth(orbit * i / n)) for i, k in enumerate(steps)]


def _split(text, option, form):
    parts = str(text).split(":")
    if not 1 <= len(parts) <= 3:
        raise SceneError(f"{option} {text!r}: expected {form}")
    return parts
