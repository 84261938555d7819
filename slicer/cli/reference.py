"""``slicer reference``: the exact reference image of a mesh or a scene file."""

from __future__ import annotations

import sys

from ..constants import COLOR_SPACES
from ._common import add_common, add_mesh, add_projection, add_view


def register(sub):
    p = sub.add_parser(
        "reference", help="render the exact reference image (ray casting, closed-form integral)",
        description="Cast one ray per pixel through the tetrahedra and integrate the "
                    "emission-absorption model exactly for the piecewise-linear transfer "
                    "function (slicer.render.reference). Same scene files and options as 'slicer "
                    "render' (slicing options are ignored: there are no planes). JSON keys: "
                    "out, size, seconds, segments, pieces, pairs, anomalies, range.")
    add_mesh(p)
    add_view(p)
    add_projection(p)
    p.add_argument("--size", metavar="WxH", help="image size (default 512x512)")
    p.add_argument("--preset", metavar="NAME",
                   help="colour map preset; replaces the colours, keeps the opacity")
    p.add_argument("--color-space", choices=COLOR_SPACES, help="colour interpolation space")
    p.add_argument("--unit-distance", type=float, metavar="U",
                   help="world distance the opacity values refer to")
    p.add_argument("--background", metavar="COLOR",
                   help="background colour: '#rrggbb', a CSS name or 'r,g,b' in [0, 1]")
    p.add_argument("--clip", nargs=2, type=float, metavar=("NEAR", "FAR"),
                   help="integrate only view depths in [NEAR, FAR]")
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
    from ..io import load_mesh
    from ..render.reference import render_reference
    from .render import build_scene, transfer_for

    scene = build_scene(args)
    if scene.model not in (None, "exponential"):
        raise RenderError("the reference integrates the exponential (emission-absorption) "
                          f"model only, not {scene.model!r}")
    mesh = load_mesh(scene.source, field=scene.field, data_dir=args.data_dir,
                     stride=scene.stride or 1,
                     cell_to_point=args.cell_to_point)
    scene, tf = transfer_for(scene, mesh, args)
    view = scene.make_view(mesh)
    show = not (args.json or args.no_progress) and sys.stderr.isatty()
    result = render_reference(mesh, view, tf, scene.image_size, field=scene.field,
                              background=scene.image_background, clip=scene.clip,
                              progress=show)
    if args.out:
        result.save(args.out)
    if args.save_npy:
        np.save(args.save_npy, result.rgba)
    st = result.meta["stats"]
    w, h = scene.image_size
    out = {"out": args.out, "size": [w, h], "seconds": result.seconds["total"],
           "segments": st["segments"], "pieces": st["pieces"], "pairs": st["pairs"],
           "anomalies": st["anomalies"], "range": result.meta["range"]}
    if not args.json:
        print(f"{mesh.source}: reference {w}x{h}, {st['segments']:,} ray segments, "
              f"{st['pieces']:,} pieces, {result.seconds['total']:.1f} s")
        if st["anomalies"]:
            print(f"  warning: {st['anomalies']} pixel-tet pairs with inconsistent faces",
                  file=sys.stderr)
        if args.out:
            print(f"  wrote image {args.out}")
    return out
