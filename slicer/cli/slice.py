"""``slicer slice``: slice a mesh into a plane stack and report its figures."""

from __future__ import annotations

from ..constants import SLICING_METHODS
from ..files import check_output_path
from ._common import add_clip, add_common, add_repeat, add_scene, load, regions_for, timed, \
    view_for


def register(sub):
    p = sub.add_parser("slice", help="slice a mesh into one triangle mesh per plane",
                       description="Slice a mesh with planes of constant view depth. JSON keys: "
                                   "n_planes, spacing, n_triangles, n_vertices, "
                                   "avg_slices_per_tet, cut_planes_per_tet, missed_tets, "
                                   "volume_estimate, seconds.")
    add_scene(p, projection=False)
    p.add_argument("--method", default="zregion", choices=SLICING_METHODS,
                   help="which tet-plane pairs to examine (default: zregion)")
    add_clip(p, help="keep only planes with view depth in [NEAR, FAR]")
    add_repeat(p, help="time K runs after one warm-up and report the median (default 3)")
    p.add_argument("--out", metavar="stack.npz", help="write the slice stack as .npz")
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    from ..errors import SlicingError
    from ..slicing import slice_mesh

    if args.repeat < 1:
        raise SlicingError(f"--repeat must be at least 1, got {args.repeat}")
    if args.out is not None:
        check_output_path(args.out, "--out", ".npz")  # before the work, not after it
    mesh = load(args)
    view = view_for(mesh, args)
    regions = regions_for(mesh, view, args)
    mesh.tet_edges  # derived data is computed once, outside the timing
    seconds, stack = timed(lambda: slice_mesh(mesh, view, regions, field=args.field,
                                              method=args.method, clip=args.clip),
                           repeat=args.repeat)
    if args.out:
        stack.save(args.out)
    sp = regions.spacing
    st = stack.stats
    result = {
        "n_planes": stack.n_planes,
        "spacing": float(sp[0]) if regions.uniform else sp.tolist(),
        "n_triangles": stack.n_triangles,
        "n_vertices": stack.n_vertices,
        "avg_slices_per_tet": st.avg_slices_per_tet,
        "cut_planes_per_tet": st.cut_planes_per_tet,
        "missed_tets": st.missed_tets,
        "volume_estimate": stack.volume_estimate,
        "volume": mesh.volume,
        "method": args.method,
        "seconds": seconds,
        "out": args.out,
    }
    if not args.json:
        print(f"{mesh.source}: {result['n_planes']} planes, {result['n_triangles']:,} triangles, "
              f"{result['n_vertices']:,} vertices in {seconds * 1e3:.1f} ms ({args.method})")
        print(f"  avg slices/tet {st.avg_slices_per_tet:.3f}, cut planes/tet "
              f"{st.cut_planes_per_tet:.3f}, missed tets {st.missed_tets}")
        print(f"  volume estimate {result['volume_estimate']:.6g} (mesh volume "
              f"{mesh.volume:.6g})")
        if args.out:
            print(f"  wrote {args.out}")
    return result
