"""What a distributed frame's workers run: one slab, one ``over``.

Functions of this module are sent to Dask workers by reference. A slab task
loads the mesh itself, by its source (a scene layout: dataset name or file
path, field, stride, time step), once per worker process (kept for the next
frames), or takes a mesh scattered to the workers (a mesh of arrays only).
It plans the frame as :func:`slicer.renderers.stream.plan_stream` does, renders
its planes alone (window by window within the memory budget) into a float32
premultiplied image over transparent black, and returns it with its timings;
:func:`combine` composites two such results, front over back, where they are.
``docs/distributed.md``.
"""

from __future__ import annotations

import threading
import time
import warnings
from dataclasses import replace

import numpy as np

from ..errors import RenderError

__all__ = ["slab_task", "combine", "load_source", "fingerprint", "empty_image"]

_CACHE = {"key": None, "mesh": None}
_LOCK = threading.Lock()


def fingerprint(mesh) -> tuple:
    """A cheap identity of a mesh's arrays (counts and sums, fields included)."""
    fields = tuple((k, float(np.sum(v))) for k, v in sorted((mesh.fields or {}).items()))
    return (int(mesh.n_points), int(mesh.n_tets), float(np.sum(mesh.points)),
            int(np.sum(mesh.tets[::97], dtype=np.int64))) + fields


def same_fingerprint(a, b) -> bool:
    """Equal counts and names, sums equal to rounding (another machine's NumPy
    may add in another order)."""
    if len(a) != len(b):
        return False
    return all(x == y if not isinstance(x, float) else
               abs(x - y) <= 1e-9 * max(abs(x), abs(y), 1.0) for x, y in
               zip([v for f in a for v in (f if isinstance(f, tuple) else (f,))],
                   [v for f in b for v in (f if isinstance(f, tuple) else (f,))]))


def load_source(source) -> tuple:
    """``(mesh, seconds)`` of a slab's ``source``: ``{"scene": layout dict,
    "data_dir", "cell_to_point", "fingerprint"}`` loaded (or found in this
    process's cache, 0 seconds), or a :class:`~slicer.model.mesh.TetMesh` as it is.

    Raises
    ------
    RenderError
        The mesh loaded here differs from the client's (``fingerprint``).
    """
    from ..model.mesh import TetMesh
    if isinstance(source, TetMesh):
        return source, 0.0
    key = repr((source["scene"], source.get("data_dir"), source.get("cell_to_point")))
    with _LOCK:
        if _CACHE["key"] == key:
            return _CACHE["mesh"], 0.0
        t0 = time.perf_counter()
        from ..pipeline.scene import Scene
        from ..renderers.steps import scene_mesh
        with warnings.catch_warnings():  # a dataset's loading notes: the client's to show
            warnings.simplefilter("ignore")
            mesh, _, _ = scene_mesh(Scene.from_dict(source["scene"]),
                                    data_dir=source.get("data_dir"),
                                    cell_to_point=bool(source.get("cell_to_point")))
        want = source.get("fingerprint")
        if want is not None and not same_fingerprint(want, fingerprint(mesh)):
            raise RenderError(
                f"the mesh a worker loaded from {mesh.source!r} is not the one rendered here "
                "(points, cells or fields differ): give the renderer its dataset name, file "
                "or scene, or a mesh of arrays")
        _CACHE.update(key=None, mesh=None)   # the old mesh freed before the next is kept
        _CACHE.update(key=key, mesh=mesh)
        return mesh, time.perf_counter() - t0


def empty_image(size, blending="composite") -> np.ndarray:
    """Transparent black, or (another ``blending``) the empty (h, w, 2) state."""
    w, h = size
    if blending != "composite":
        return np.zeros((h, w, 2), np.float64)
    return np.zeros((h, w, 4), np.float32)


def _worker():
    from .workers import worker_name
    return worker_name()


def slab_task(spec, source, renderer=None) -> dict:
    """Render the planes ``spec["slab"]`` of a frame alone.

    Parameters
    ----------
    spec : dict
        ``slab`` (a, b), ``index``, ``view``, ``tf``, ``regions``, ``field``,
        ``clip`` (after ``View.clip_range``), ``method``, ``backend``,
        ``budget``, ``renderer`` (gl | software | auto), ``size``,
        ``opacity_model``, ``corrected_lut``, ``bricks`` (the setting of
        :func:`slicer.slicing.bricks_setting`; absent: ``auto``).
    source : dict or TetMesh
        :func:`load_source`'s.
    renderer : drawer, optional
        A drawer (:func:`slicer.renderers.protocol.drawer`) to use (in-process
        frames); default this worker thread's (:func:`_renderer`).

    Returns
    -------
    dict
        ``rgba`` ((h, w, 4) float32, premultiplied), ``worker``, ``slabs``
        (one dict: index, planes, worker, renderer, n_triangles, load, slice,
        draw, upload, readback, start, end), ``bytes_moved`` (0),
        ``composite`` (0.0), ``renderer``.
    """
    from ..slicing.bricked import bricks_setting
    start = time.time()
    t0 = time.perf_counter()
    mesh, load_s = load_source(source)
    with bricks_setting(spec.get("bricks")):
        return _slab(spec, mesh, renderer, start, t0, load_s)


def _slab(spec, mesh, renderer, start, t0, load_s):
    """:func:`slab_task` once the mesh is here: planned as a streamed frame (bricked:
    from the bricks' depth ranges), and only the windows of the slab sliced (bricked:
    only the bricks whose z-regions meet them are opened)."""
    from ..renderers.stream import plan_stream, render_streamed
    a, b = spec["slab"]
    t1 = time.perf_counter()
    plan = plan_stream(mesh, spec["view"], spec["regions"], field=spec["field"],
                       clip=spec["clip"], method=spec["method"], backend=spec["backend"],
                       budget=spec["budget"], stream=True)
    plan_s = time.perf_counter() - t1
    windows = [(max(k0, a), min(k1, b)) for k0, k1 in plan.windows if k0 < b and k1 > a]
    pairs = int(plan.tets.pairs[a - plan.k0:b - plan.k0].sum()) if plan.tets is not None else 0
    info = {"index": spec["index"], "planes": [a, b], "worker": _worker(), "n_triangles": 0,
            "load": load_s, "slice": plan_s, "draw": 0.0, "upload": 0.0, "readback": 0.0,
            "renderer": None}
    blending = spec.get("blending", "composite")
    if pairs == 0 or not windows:      # no cell in the slab: it contributes nothing
        rgba = empty_image(spec["size"], blending)
    else:
        gl = renderer if renderer is not None else _renderer(spec["renderer"], spec["size"])
        res = render_streamed(replace(plan, windows=windows), gl, spec["tf"], spec["size"],
                              opacity_model=spec["opacity_model"],
                              corrected_lut=spec["corrected_lut"], blending=blending,
                              lighting=spec.get("lighting"), stats=False)
        # another blending mode: the slab's state (slicer.renderers.blending), float64
        rgba = np.asarray(res.rgba, np.float32) if blending == "composite" else \
            res.meta["state"]
        info["renderer"] = res.meta["renderer"]
        info["n_triangles"] = int(res.n_triangles)
        info["slice"] += res.seconds["slice"]
        for k in ("draw", "upload", "readback"):
            info[k] = float(res.seconds.get(k, 0.0))
    info["seconds"] = time.perf_counter() - t0
    info["start"], info["end"] = start, time.time()
    return {"rgba": rgba, "worker": info["worker"], "slabs": [info], "bytes_moved": 0,
            "composite": 0.0, "composite_end": info["end"], "blending": blending}


def _renderer(name, size):
    """This worker thread's drawer: its own GL renderer (``gl``; ``auto`` when a
    context can be made) or the software compositor."""
    from ..renderers.protocol import drawer
    from .workers import thread_renderer
    return drawer(name, tuple(size), gl_factory=thread_renderer)


def combine(front, back) -> dict:
    """``front`` over ``back`` (two :func:`slab_task` or :func:`combine`
    results, adjacent in depth), on this worker; counts the image bytes that
    came from another worker."""
    from ..renderers.stream import over
    me = _worker()
    moved = sum(int(x["rgba"].nbytes) for x in (front, back) if x["worker"] != me)
    t0 = time.perf_counter()
    blending = front.get("blending", "composite")
    if blending == "composite":
        rgba = over(front["rgba"], back["rgba"])
    else:   # maximum / minimum: the larger state; average / additive: the sum
        from ..renderers.blending import combine as combine_states
        rgba = combine_states(blending, front["rgba"], back["rgba"])
    dt = time.perf_counter() - t0
    return {"rgba": rgba, "worker": me, "slabs": front["slabs"] + back["slabs"],
            "bytes_moved": front["bytes_moved"] + back["bytes_moved"] + moved,
            "composite": front["composite"] + back["composite"] + dt,
            "composite_end": time.time(), "blending": blending}
