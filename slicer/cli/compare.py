"""``slicer compare``: perceptual difference of an image against a reference."""

from __future__ import annotations

from ._common import add_common, background_arg


def register(sub):
    p = sub.add_parser(
        "compare", help="CIEDE2000, PSNR and SSIM of an image against a reference",
        description="Compare TEST.png against REFERENCE.png: mean and 95th-percentile "
                    "CIEDE2000 Delta E (sRGB -> CIELAB through colour-science), PSNR (dB; "
                    "Infinity for identical images) and SSIM (Wang et al. 2004). JSON keys: "
                    "delta_e_mean, delta_e_p95, psnr, ssim, delta_e_max, n_pixels, heatmap.")
    p.add_argument("reference", metavar="REFERENCE.png")
    p.add_argument("test", metavar="TEST.png")
    p.add_argument("--heatmap", metavar="out.png", help="write a Delta E heat map with a colour bar")
    p.add_argument("--foreground", action="store_true",
                   help="compare only pixels where either image differs from the background "
                        "(the default)")
    p.add_argument("--all-pixels", action="store_true",
                   help="average over every pixel, background included")
    p.add_argument("--background", metavar="COLOR", default=None, type=background_arg(),
                   help="background colour for --foreground and RGBA input (default black)")
    add_common(p)
    p.set_defaults(func=run)


def run(args):
    from ..constants import DEFAULT_BACKGROUND
    from ..files import atomic_write, check_output_path
    from ..errors import OptionError
    from ..colour.metrics import compare, write_heatmap
    from ._common import load_image_arg, parse_background

    if args.heatmap is not None:
        check_output_path(args.heatmap, "--heatmap")  # before the work, not after it
    bg = parse_background(args.background) or DEFAULT_BACKGROUND
    ref = load_image_arg(args.reference, "REFERENCE")
    img = load_image_arg(args.test, "TEST")
    if args.foreground and args.all_pixels:
        raise OptionError("--foreground and --all-pixels exclude each other")
    everything = args.all_pixels
    r = compare(ref, img, background=bg, mask="all" if everything else "foreground")
    if args.heatmap:
        with atomic_write(args.heatmap, ".png") as tmp:
            write_heatmap(tmp, r.delta_e, mask=None if everything else r.mask)
    out = dict(r.to_dict(), heatmap=args.heatmap)
    if not args.json:
        print(f"Delta E 2000: mean {r.delta_e_mean:.4f}, p95 {r.delta_e_p95:.4f}, max "
              f"{r.delta_e_max:.3f}; PSNR {r.psnr:.2f} dB; SSIM {r.ssim:.5f} "
              f"({r.n_pixels:,} pixels)")
        if args.heatmap:
            print(f"  wrote heat map {args.heatmap}")
    return out
