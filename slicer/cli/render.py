"""``slicer render``: slice a mesh (or a scene file) and composite it into a PNG."""

from __future__ import annotations

import os
import statistics
import sys

from ._common import add_common, add_mesh, add_spacing, add_view

STAGES = ("slice", "upload", "draw", "readback", "total")


def register(sub):
    p = sub.add_parser(
        "render", help="render a mesh or a scene file to a PNG",
        description="Slice a mesh with planes of constant view depth and composite the "
                    "slices back to front (OpenGL). MESH may be a .toml scene file; every "
                    "option overrides it. JSON keys: n_planes, n_triangles, spacing, "
                    "seconds (slice, upload, draw, readback, total: medians of --repeat "
                    "frames after one warm-up), out.")
    add_mesh(p)
    add_spacing(p)
    add_view(p)
    p.add_argument("--size", metavar="WxH", help="image size (default 512x512)")
    p.add_argument("--preset", metavar="NAME",
                   help="colour map preset (viridis, cividis, coolwarm, rainbow, grayscale); "
                        "replaces the colours, keeps the opacity of the scene or dataset")
    p.add_argument("--color-space", choices=["srgb", "oklab", "cielab", "cam16ucs"],
                   help="colour interpolation space")
    p.add_argument("--unit-distance", type=float, metavar="U",
                   help="world distance the opacity values refer to")
    p.add_argument("--background", metavar="COLOR",
                   help="background colour: '#rrggbb', a CSS name or 'r,g,b' in [0, 1] "
                        "(default black)")
    p.add_argument("--clip", nargs=2, type=float, metavar=("NEAR", "FAR"),
                   help="slice only the planes with view depth in [NEAR, FAR]")
    p.add_argument("--method", choices=["zregion", "yagel", "brute"],
                   help="slicing method (default zregion)")
    p.add_argument("--opacity-model", choices=["exponential", "vtk-image"],
                   help="slab opacity: 1-exp(-a ds/u) (VTK unstructured mappers, default) or "
                        "1-(1-a)^(ds/u) (VTK's image-data GPU ray caster)")
    p.add_argument("--backend", choices=["gl", "software"], default="gl",
                   help="OpenGL (default) or the NumPy software compositor (small images)")
    p.add_argument("--lod", metavar="LEVEL",
                   help="decimate the slices first (lod.apply_lod): a reduction in [0, 1) "
                        "or full|high|medium|low|lowest; the decimation is done once, "
                        "outside the frame timings, and reported as seconds.lod")
    p.add_argument("--slicing", choices=["cpu", "gpu"], default="cpu",
                   help="slice on the CPU (default) or in a geometry shader (GL only)")
    p.add_argument("--repeat", type=int, default=3, metavar="K",
                   help="time K frames after one warm-up and report medians (default 3)")
    p.add_argument("--out", metavar="image.png", help="write the image as an 8-bit PNG")
    p.add_argument("--save-scene", metavar="FILE", help="write the scene used as TOML")
    add_common(p)
    p.set_defaults(func=run)


def build_scene(args):
    """The scene of the command line: file (or mesh name) < dataset defaults < options.

    Returns
    -------
    scene : Scene
        Before the transfer-function options (those need the mesh).
    """
    from ..scene import Scene, dataset_defaults, parse_size

    src = args.mesh
    if src.lower().endswith(".toml"):
        if not os.path.isfile(src):
            raise FileNotFoundError(f"no such scene file: {src}")
        scene = Scene.load(src)
    else:
        scene = Scene(source=src)
    if not _is_path(scene.source):
        scene = scene.with_defaults(dataset_defaults(scene.source))
    regions = "nyquist" if getattr(args, "nyquist", False) else getattr(args, "regions", None)
    return scene.override(
        field=args.field, azimuth=args.azimuth, elevation=args.elevation,
        size=parse_size(args.size) if args.size is not None else None,
        background=_background(args.background), clip=tuple(args.clip) if args.clip else None,
        method=args.method, regions=regions, spacing=args.spacing,
        opacity_model=args.opacity_model)


def transfer_for(scene, mesh, args):
    """The transfer function: scene/dataset's (or the default), then the options."""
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
    if getattr(args, "color_space", None) or getattr(args, "unit_distance", None):
        base = base if base is not None else replace(default_transfer(mesh, scene.field),
                                                     range=None)
        if args.color_space:
            base = replace(base, color_space=args.color_space)
        if args.unit_distance is not None:
            base = replace(base, unit_distance=args.unit_distance)
    if base is None:  # written out by --save-scene, so other tools use the same TF
        base = replace(default_transfer(mesh, scene.field), range=None)
    scene = scene.override(transfer=base)
    return scene, scene.make_tf(mesh)


def run(args):
    from ..errors import SlicingError
    from ..io import load_mesh

    if args.repeat < 1:
        raise SlicingError(f"--repeat must be at least 1, got {args.repeat}")
    for path, opt in ((args.out, "--out"), (args.save_scene, "--save-scene")):
        if path is not None:
            check_output_path(path, opt)  # before the work, not after it
    scene = build_scene(args)
    mesh = load_mesh(scene.source, field=scene.field, data_dir=args.data_dir,
                     cell_to_point=args.cell_to_point)
    scene, tf = transfer_for(scene, mesh, args)
    view = scene.make_view(mesh)
    regions = scene.make_regions(mesh, view)
    mesh.tet_edges  # derived data once, outside the timing
    lod_seconds = None
    if args.lod is not None:
        frame, lod_seconds = _lod_frame_fn(args, mesh, view, regions, tf, scene)
    else:
        frame = _frame_fn(args.backend, mesh, view, regions, tf, scene, args.slicing)
    frames = [frame() for _ in range(1 + args.repeat)][1:]
    seconds = {k: statistics.median(f.seconds[k] for f in frames) for k in STAGES}
    if lod_seconds is not None:
        seconds["lod"] = lod_seconds
    result = frames[-1]
    if args.out:
        result.save(args.out)
    if args.save_scene:
        scene.override(size=scene.image_size, method=scene.method or "zregion",
                       regions=(scene.regions if scene.regions is not None
                                or scene.spacing is not None or scene.bounds is not None
                                else len(regions))).save(args.save_scene)
    sp = regions.spacing
    out = {
        "n_planes": result.n_planes,
        "n_triangles": result.n_triangles,
        "spacing": float(sp[0]) if regions.uniform else [float(x) for x in sp],
        "seconds": seconds,
        "out": args.out,
    }
    if not args.json:
        w, h = scene.image_size
        ms = ", ".join(f"{k} {seconds[k] * 1e3:.1f}" for k in STAGES)
        print(f"{mesh.source}: {out['n_planes']} planes, {out['n_triangles']:,} triangles, "
              f"{w}x{h} ({args.backend}); ms: {ms} (median of {args.repeat})")
        for path, what in ((args.out, "image"), (args.save_scene, "scene")):
            if path:
                print(f"  wrote {what} {path}")
        if not args.out:
            print("  (no --out given: nothing written)", file=sys.stderr)
    return out


def _lod_frame_fn(args, mesh, view, regions, tf, scene):
    """Slice once, decimate once (timed apart), then time frames of the decimated stack:
    ``slice`` is the slicing time, the other stages are the frame's."""
    import time

    from lod import apply_lod

    from ..slicing import slice_mesh
    w, h = scene.image_size
    kw = dict(background=scene.image_background, opacity_model=scene.model)
    t0 = time.perf_counter()
    stack = slice_mesh(mesh, view, regions, field=scene.field,
                       method=scene.method or "zregion", clip=scene.clip)
    t1 = time.perf_counter()
    decimated = apply_lod(stack, _lod_level(args.lod))
    t2 = time.perf_counter()
    if args.backend == "gl":
        from ..render import shared_renderer
        renderer = shared_renderer((w, h))
        render_once = lambda: renderer.render_stack(decimated, tf, view, **kw)  # noqa: E731
    else:
        from ..composite import composite_stack
        render_once = lambda: composite_stack(decimated, tf, view, (w, h), **kw)  # noqa: E731

    def frame():
        from ..composite import RenderResult
        r = render_once()
        sec = dict(r.seconds, slice=t1 - t0, total=r.seconds["total"] + t1 - t0)
        return RenderResult(r.rgba, r.background, sec, r.n_planes, r.n_triangles, r.meta)
    return frame, t2 - t1


def _lod_level(text):
    try:
        return float(text)
    except ValueError:
        return text  # a named level; lod validates it


def _frame_fn(backend, mesh, view, regions, tf, scene, slicing="cpu"):
    w, h = scene.image_size
    kw = dict(background=scene.image_background, opacity_model=scene.model)
    method = scene.method or "zregion"
    if backend == "gl":
        from ..render import shared_renderer
        renderer = shared_renderer((w, h))
        return lambda: renderer.render(mesh, view, regions, tf, field=scene.field,
                                       clip=scene.clip, method=method, slicing=slicing, **kw)
    if slicing != "cpu":
        from ..errors import RenderError
        raise RenderError("--slicing gpu needs the OpenGL backend")

    import time

    from ..composite import RenderResult, composite_stack
    from ..slicing import slice_mesh

    def frame():
        t0 = time.perf_counter()
        stack = slice_mesh(mesh, view, regions, field=scene.field, method=method,
                           clip=scene.clip)
        t1 = time.perf_counter()
        r = composite_stack(stack, tf, view, (w, h), **kw)
        sec = dict(r.seconds, slice=t1 - t0, total=r.seconds["total"] + t1 - t0)
        return RenderResult(r.rgba, r.background, sec, r.n_planes, r.n_triangles, r.meta)
    return frame


def _background(text):
    if text is None:
        return None
    from ..transfer import parse_color
    s = text.strip()
    if "," in s:
        return parse_color([float(x) for x in s.split(",")])
    return parse_color(s)


def check_output_path(path, option="--out"):
    """Fail early when ``path`` cannot be written: it is a directory, a file
    stands where a parent directory must be, or the nearest existing parent is
    not writable. (Files are written to a temporary name beside ``path`` and
    renamed, so a failure later leaves no partial file either.)

    Raises
    ------
    OSError
        ``IsADirectoryError``, ``NotADirectoryError`` or ``PermissionError``,
        with the option and path in the message.
    """
    p = os.path.abspath(os.fspath(path))
    if os.path.isdir(p):
        raise IsADirectoryError(f"{option} {path}: is a directory")
    parent = os.path.dirname(p)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise NotADirectoryError(f"{option} {path}: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"{option} {path}: cannot write in {parent}")
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):  # pragma: no cover - not POSIX
        return
    tmp = f"{os.path.basename(p)}.tmp{os.getpid()}.png"  # the temporary name beside it
    if len(tmp.encode()) > name_max:
        raise OSError(f"{option} {path}: file name too long ({name_max} bytes at most, "
                      "with the temporary suffix)")


def _is_path(source):
    return os.sep in source or "." in os.path.basename(source) or os.path.exists(source)
