"""What a sweep's workers run: one render, one exact reference.

Functions of this module are sent to Dask workers by reference (they import
it), with plain arguments: a scene layout dict, never a mesh; the mesh is
loaded on the worker by dataset name or path, with the data directory of the
task (``--data-dir``) or of the worker's own ``$SLICER_DATA``. The OpenGL
renderer is made lazily in the thread that runs the task, once, and reused by
the later tasks of that thread (a context is current in one thread only;
``docs/sweeps.md``). Errors are caught and returned: a task never raises.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from ..distributed.workers import release_renderer, renderer_info, thread_renderer, \
    worker_name
from ..errors import RenderError

__all__ = ["render_task", "reference_task", "task_frame", "thread_renderer",
           "release_renderer", "renderer_info"]


def _scene(scene_dict):
    from ..pipeline.scene import Scene
    return Scene.from_dict(scene_dict)


def task_frame(spec, renderer=None):
    """The :class:`~slicer.pipeline.frame.Frame` of a task's ``spec`` (its scene layout;
    ``renderer``: what draws it, default the spec's name)."""
    from ..pipeline.frame import resolve
    return resolve(_scene(spec["scene"]), renderer=renderer or spec.get("renderer"),
                   data_dir=spec.get("data_dir"))


def render_task(spec, reference=None) -> dict:
    """Render one combination through :func:`slicer.render`.

    Parameters
    ----------
    spec : dict
        ``key``, ``scene`` (the full layout), ``renderer`` (gl | software),
        ``data_dir`` (None: this worker's ``$SLICER_DATA``).
    reference : dict, optional
        A :func:`reference_task` result: the metrics against it are added.

    Returns
    -------
    dict
        ``key``, ``status`` (``ok`` | ``failed``), ``error``, ``png`` (bytes),
        ``render`` (n_planes, n_triangles, spacing, seconds, renderer),
        ``metrics``, ``worker``, ``seconds_task``.
    """
    from ..pipeline.frame import render_frame
    from ..images import png_bytes
    t0 = time.perf_counter()
    out = {"key": spec["key"], "status": "failed", "error": None, "png": None,
           "render": None, "metrics": None, "worker": worker_name()}
    try:
        scene = _scene(spec["scene"])
        rend = "software"
        if spec["renderer"] == "gl":
            rend = thread_renderer(scene.image_size)
        with warnings.catch_warnings():  # a dataset's loading notes: not the task's
            warnings.simplefilter("ignore")
            r = render_frame(task_frame(spec, rend))
        sp = r.meta["regions"].spacing
        out["render"] = {
            "n_planes": int(r.n_planes), "n_triangles": int(r.n_triangles),
            "spacing": float(sp[0]) if r.meta["regions"].uniform else [float(x) for x in sp],
            "seconds": {k: float(v) for k, v in r.seconds.items()},
            "renderer": r.meta.get("renderer")}
        out["png"] = png_bytes(r.image)
        if reference is not None:
            if reference.get("error"):
                raise RenderError(f"the exact reference failed: {reference['error']}")
            out["metrics"] = metrics(reference["rgba"], r.rgba, scene.image_background)
        out["status"] = "ok"
    except Exception as exc:  # recorded in the table; the sweep goes on
        from .runner import describe_error
        out["error"] = describe_error(exc)
    out["seconds_task"] = time.perf_counter() - t0
    return out


def metrics(reference_rgba, rgba, background) -> dict:
    """CIEDE2000 (mean, 95th percentile), PSNR and SSIM over the pixels either
    image covers."""
    from ..colour.metrics import compare
    c = compare(reference_rgba, rgba, background=background, mask="foreground")
    return {"delta_e_mean": c.delta_e_mean, "delta_e_p95": c.delta_e_p95,
            "psnr": c.psnr, "ssim": c.ssim}


def reference_task(spec) -> dict:
    """The exact reference (:func:`slicer.renderers.reference.render_reference`) of a
    scene's reference layout (:func:`~slicer.sweep.spec.reference_scene`).

    Returns
    -------
    dict
        ``key``, ``rgba`` ((h, w, 4) float64) or ``error``, ``png``, ``seconds``,
        ``worker``.
    """
    from ..images import png_bytes
    from ..renderers.reference import render_reference
    from ..renderers.result import RenderResult
    t0 = time.perf_counter()
    out = {"key": spec["key"], "rgba": None, "error": None, "png": None,
           "worker": worker_name()}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            f = task_frame(spec, "software")
        r = render_reference(f.mesh, f.view, f.tf, f.image.size, field=f.field,
                             background=f.image.background, clip=f.clip)
        out["rgba"] = np.asarray(r.rgba, np.float64)
        out["png"] = png_bytes(RenderResult(r.rgba, f.image.background).image)
    except Exception as exc:  # recorded with every row that needs it
        from .runner import describe_error
        out["error"] = describe_error(exc)
    out["seconds"] = time.perf_counter() - t0
    return out
