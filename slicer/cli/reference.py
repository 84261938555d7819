"""``slicer reference``: the exact reference image of a mesh or a scene file."""

from __future__ import annotations

import sys
import warnings

from ..constants import COLOR_SPACES
from ..errors import SlicerWarning
from ..files import atomic_write, check_output_path
from . import _blending
from ._common import add_clip, add_common, add_scene, background_arg, positive


def register(sub):
    from .render import add_pyvista_transfer
    p = sub.add_parser(
        "reference", help="render the exact reference image (ray casting, closed-form integral)",
        description="Cast one ray per pixel through the tetrahedra and integrate the "
                    "emission-absorption model exactly for the piecewise-linear transfer "
                    "function (slicer.renderers.reference). Same scene files and options as 'slicer "
                    "render' (slicing options are ignored: there are no planes). JSON keys: "
                    "out, size, seconds, segments, pieces, pairs, anomalies, range.")
    add_scene(p, planes=(), size=True)
    p.add_argument("--preset", metavar="NAME",
                   help="colour map preset; replaces the colours, keeps the opacity")
    add_pyvista_transfer(p)
    p.add_argument("--color-space", choices=COLOR_SPACES, help="colour interpolation space")
    p.add_argument("--unit-distance", type=positive("--unit-distance"), metavar="U",
                   help="world distance the opacity values refer to")
    p.add_argument("--background", metavar="COLOR", type=background_arg(),
                   help="background colour: '#rrggbb', a CSS name or 'r,g,b' in [0, 1]")
    add_clip(p, help="integrate only view depths in [NEAR, FAR]")
    _blending.add_blending(p)
    p.add_argument("--out", metavar="ref.png", help="write the image as an 8-bit PNG")
    p.add_argument("--save-npy", metavar="ref.npy",
                   help="also write the float64 premultiplied RGBA array (.npy)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_common(p)
    p.set_defaults(func=run, regions=None, nyquist=False, spacing=None, method=None,
                   opacity_model=None)


def run(args):
    import numpy as np

    from ..errors import RenderError
    from ..pipeline.frame import scene_of
    from ..renderers.reference import render_reference
    from .render import resolve_args, scene_overrides

    for path, opt, suffix in ((args.out, "--out", ".png"), (args.save_npy, "--save-npy", ".npy")):
        if path is not None:
            check_output_path(path, opt, suffix)  # before the work, not after it
    scene = scene_of(args.mesh, args.data_dir, True).override(**scene_overrides(args))
    _blending.options(scene)  # one line for --shade with a non-composite mode
    if scene.model not in (None, "exponential"):
        raise RenderError("the reference integrates the exponential (emission-absorption) "
                          f"model only, not {scene.model!r}")
    frame = resolve_args(args)
    from ..store.lazy import whole_mesh
    scene, mesh, view, tf = frame.scene, whole_mesh(frame.mesh), frame.view, frame.tf
    show = not (args.json or args.no_progress) and sys.stderr.isatty()
    result = render_reference(mesh, view, tf, scene.image_size, field=scene.field,
                              background=scene.image_background, clip=scene.clip,
                              progress=show, blending=frame.image.blending,
                              lighting=frame.image.lighting)
    if args.out:
        result.save(args.out)
    if args.save_npy:
        with atomic_write(args.save_npy, ".npy") as tmp:
            np.save(tmp, result.rgba)
    st = result.meta["stats"]
    if st["anomalies"]:
        warnings.warn(f"{st['anomalies']} pixel-tet pairs with inconsistent faces",
                      SlicerWarning)
    w, h = scene.image_size
    out = {"out": args.out, "size": [w, h], "seconds": result.seconds["total"],
           "segments": st["segments"], "pieces": st["pieces"], "pairs": st["pairs"],
           "anomalies": st["anomalies"], "range": result.meta["range"]}
    if not args.json:
        print(f"{mesh.source}: reference {w}x{h}, {st['segments']:,} ray segments, "
              f"{st['pieces']:,} pieces, {result.seconds['total']:.1f} s")
        if args.out:
            print(f"  wrote image {args.out}")
    return out
