"""The viewer's view frames without a browser: what its GL thread spends on a new view.

For each dataset, :class:`slicer.viewer.frames.FrameMaker` runs view jobs of an
orbit (azimuth steps of 5 degrees) at each plane cap, as the viewer's planner asks
for them while the mouse moves, with the triangles per plane known (as the viewer
passes them after its first frame): the wall time of a job, its slicing and drawing,
and the planes drawn (a ladder level, or uniform planes off the ladder). No
encoding, no websocket, no browser: ``experiments.viewer_bench`` measures those.

    python -m experiments.viewer_frames                     # big, 796 x 696, caps 1 4 16
    python -m experiments.viewer_frames --datasets bluntfin,big --caps 1 4 16 32
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from experiments._util import json_default, machine_info, machine_line

OUT = Path(__file__).resolve().parents[1] / "experiments" / "results"


def measure(name, size, caps, frames=6, warmup=2):
    """Rows ``{dataset, cap, planes, wall_ms, slice_ms, draw_ms}`` (medians)."""
    from slicer.viewer import open_viewer
    from slicer.viewer.frames import FrameMaker
    from slicer.viewer.scheduler import Job
    v = open_viewer(name, size=size)
    maker = FrameMaker(v.mesh, bricks=getattr(v.base_scene, "bricks", None))
    base = replace(v.request, size=size)
    rows, seq, tpp = [], 0, None
    try:
        for cap in caps:
            walls, secs, planes = [], [], []
            for i in range(warmup + frames):
                seq += 1
                req = replace(base, view=base.view.azimuth(5.0 * seq), triangles_per_plane=tpp)
                t = time.perf_counter()
                f = maker.run(Job(seq, "view", seq, 0, "interactive", max_planes=cap), req,
                              lambda j: True)
                wall = time.perf_counter() - t
                tpp = f.result.triangles_per_plane or tpp
                if i >= warmup:
                    walls.append(wall)
                    secs.append(f.result.seconds)
                    planes.append(f.result.planes)
            rows.append({"dataset": name, "size": f"{size[0]}x{size[1]}", "cap": cap,
                         "planes": float(np.median(planes)),
                         "wall_ms": 1e3 * float(np.median(walls)),
                         "slice_ms": 1e3 * float(np.median([s.get("slice", 0) for s in secs])),
                         "draw_ms": 1e3 * float(np.median([s.get("draw", 0) for s in secs]))})
            print(json.dumps(rows[-1]), flush=True)
    finally:
        maker.release()
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.viewer_frames",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--datasets", default="big")
    p.add_argument("--size", default="796x696", help="WxH (default: a 1280x800 page's frame)")
    p.add_argument("--caps", type=int, nargs="+", default=[1, 4, 16],
                   help="the planner's plane caps (max_planes of the view jobs)")
    p.add_argument("--frames", type=int, default=6, help="timed frames per cap (after 2)")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    w, h = (int(x) for x in args.size.lower().split("x"))
    m = machine_info()
    load0 = os.getloadavg()[0]
    rows = []
    for name in args.datasets.split(","):
        rows += measure(name, (w, h), args.caps, args.frames)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "viewer_frames.json").write_text(json.dumps(
        {"machine": m, "rows": rows, "line": machine_line(m, load0, os.getloadavg()[0])},
        indent=1, default=json_default))
    print(f"wrote {args.out / 'viewer_frames.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
