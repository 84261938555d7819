"""``slicer view``: the interactive viewer in a browser (``docs/viewer.md``)."""

from __future__ import annotations

import json
import os
import signal
import sys
import threading

from ..constants import BLEND_MODES, COLOR_SPACES, OPACITY_MODELS
from ._common import add_common, add_scene, add_size, number, positive


def register(sub):
    p = sub.add_parser(
        "view", help="orbit a mesh in the browser: coarse while moving, refined when still",
        description="Serve the interactive viewer of a mesh, dataset or .toml scene. When "
                    "the server is ready it prints one JSON line on stdout, "
                    '{"url": "http://127.0.0.1:PORT/", "port": PORT}, opens a browser '
                    "(unless --no-browser) and serves until interrupted (SIGINT/SIGTERM: "
                    "exit 0). GET /scene.toml?token=T is the scene shown (slicer render of it "
                    "reproduces the still image); GET /image.png?token=T the still image.")
    add_scene(p)
    from .render import add_time
    add_time(p)
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to listen on (default 127.0.0.1: this machine only; "
                        "any other lets whoever reaches the port drive the viewer)")
    p.add_argument("--port", type=number("--port", integer=True, lo=0, hi=65535), default=0, help="port (default 0: a free one)")
    p.add_argument("--token", metavar="TEXT", default=None,
                   help="the token pages and requests must present (default: a random one "
                        "per launch, printed in the JSON line and in the URL); '' turns the "
                        "check off, on loopback only")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--slicing", choices=("cpu", "auto"), default="cpu",
                   help="where views are sliced: cpu (default), or auto: on the GPU when "
                        "its measured costs fit more planes in the budget (experimental)")
    p.add_argument("--budget-ms", type=positive("--budget-ms"), default=None, metavar="MS",
                   help="frame budget while input arrives (default 100)")
    p.add_argument("--max-triangles", type=positive("--max-triangles", integer=True),
                   default=None, metavar="N",
                   help="ceiling on the still image's triangles (default 2000000)")
    add_size(p)
    p.add_argument("--preset", metavar="NAME", help="colour map preset")
    p.add_argument("--color-space", choices=COLOR_SPACES, help="colour interpolation space")
    p.add_argument("--unit-distance", type=positive("--unit-distance"), metavar="U",
                   help="world distance the opacity values refer to")
    p.add_argument("--background", metavar="COLOR", help="background colour")
    p.add_argument("--clip", nargs=2, type=number("--clip"), metavar=("NEAR", "FAR"),
                   help="show only the planes with view depth in [NEAR, FAR]")
    p.add_argument("--opacity-model", choices=OPACITY_MODELS, help="slab opacity model")
    p.add_argument("--blending", choices=BLEND_MODES,
                   help="the first blending mode (the drawer's control; default composite)")
    add_common(p, json_flag=False)
    p.set_defaults(func=run, method=None, fuzz="parse")  # serves until interrupted


def run(args):
    from ..viewer import open_viewer
    from ..viewer.session import DEFAULT_BUDGET_MS, DEFAULT_MAX_TRIANGLES, ViewerOptions

    options = ViewerOptions(
        host=args.host, port=args.port, token=args.token, slicing=args.slicing,
        budget_ms=DEFAULT_BUDGET_MS if args.budget_ms is None else args.budget_ms,
        max_triangles=(DEFAULT_MAX_TRIANGLES if args.max_triangles is None
                       else args.max_triangles))
    if not options.local_only:
        print(f"slicer: warning: listening on {options.host}: anyone who can reach port "
              f"{options.port or '(chosen at start)'} there can drive this viewer and read "
              "its images", file=sys.stderr)
    if options.token == "":
        print("slicer: warning: --token '': no token; any program on this machine can drive "
              "this viewer and read its images (pages elsewhere are still refused by the "
              "Origin check)", file=sys.stderr)
    keys = ("field", "azimuth", "elevation", "regions", "nyquist", "spacing", "size", "preset",
            "color_space", "unit_distance", "background", "clip", "opacity_model",
            "cell_to_point", "data_dir", "projection", "view_angle", "time_index", "time",
            "blending")
    viewer = open_viewer(args.mesh, options=options, **{k: getattr(args, k) for k in keys})
    # nothing but our one JSON line may reach stdout (trame, wslink and
    # trame-rca print there): point fd 1 at stderr while serving
    sys.stdout.flush()
    saved = os.dup(sys.stdout.fileno())
    out = os.fdopen(os.dup(saved), "w")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        url = viewer.start()
        out.write(json.dumps({"url": url, "port": viewer.port,
                              "token": viewer.token or None}) + "\n")
        out.flush()
        if not args.no_browser:
            import webbrowser
            threading.Thread(target=webbrowser.open, args=(url,), daemon=True).start()
        while not stop.is_set() and not viewer.wait(0.2):
            pass
    finally:
        viewer.close()
        for s, h in old.items():
            signal.signal(s, h)
        out.close()
        sys.stdout.flush()
        os.dup2(saved, sys.stdout.fileno())
        os.close(saved)
    return 0
