"""The scene sweep: every combination of a :class:`~slicer.sweep.spec.SweepSpec`
rendered once, resumable, with its table and contact sheet (``docs/sweeps.md``)."""

from __future__ import annotations

import os
import time

from .outputs import Outputs
from .runner import LOCAL, Dep, Task, run_tasks
from .spec import reference_scene, scene_hash
from .tasks import reference_task, render_task

__all__ = ["run_sweep"]


def run_sweep(spec, out, *, scheduler=LOCAL, workers=None, reference=False, data_dir=None,
              progress=True, client=None) -> dict:
    """Render every combination of ``spec`` not already complete under ``out``.

    Parameters
    ----------
    spec : SweepSpec
        From :func:`~slicer.sweep.spec.build_sweep` (checked: nothing runs
        for a bad one).
    out : str or path
        The output folder (made if needed; reused by a rerun).
    scheduler, workers, progress, client
        As :func:`~slicer.sweep.runner.run_tasks` (``workers=0``: in this process).
    reference : bool
        Also the exact reference of each distinct reference scene (cached in
        ``out/references``) and the CIEDE2000 / PSNR / SSIM of every image against it.
    data_dir : str, optional
        Passed to the tasks; None: each worker's ``$SLICER_DATA``.

    Returns
    -------
    dict
        ``tasks``, ``done``, ``skipped``, ``failed``, ``out``, ``table`` (the
        ``slicer sweep --json`` object), ``rows`` (results.json's) and
        ``seconds`` (``check``: the outputs already there, ``tasks``: running
        them, connecting included, ``table``, ``contact_sheet``).
    """
    t0 = time.perf_counter()
    outputs = Outputs(out)
    rows, todo = {}, []
    for c in spec.combinations:
        record = outputs.complete(c.key, need_metrics=reference)
        if record is not None:
            rows[c.key] = outputs.row(c, "skipped", record)
        else:
            todo.append(c)
    tasks, ref_of = [], {}
    if reference and todo:
        for c in todo:
            ref = reference_scene(c.scene)
            rkey = scene_hash(ref, "reference")
            ref_of[c.key] = rkey
            if f"reference-{rkey}" in {t.key for t in tasks}:
                continue
            cached = outputs.reference(rkey)
            if cached is not None:
                tasks.append(Task(f"reference-{rkey}", None, (cached,)))
            else:
                tasks.append(Task(f"reference-{rkey}", reference_task,
                                  ({"key": rkey, "scene": ref, "data_dir": data_dir},)))
    by_task = {}
    for c in todo:
        task_spec = {"key": c.key, "scene": c.scene, "renderer": spec.renderer,
                     "data_dir": data_dir}
        kw = {"reference": Dep(f"reference-{ref_of[c.key]}")} if reference else {}
        tasks.append(Task(f"render-{c.key}", render_task, (task_spec,), kw))
        by_task[f"render-{c.key}"] = c

    def on_done(o):
        if o.key.startswith("reference-"):
            if o.ok and o.value.get("rgba") is not None and not o.value.get("cached"):
                outputs.write_reference(o.value)
            return
        c = by_task[o.key]
        if not o.ok:            # the worker died every time, or the task was cancelled
            rows[c.key] = outputs.row(c, "failed", error=o.error)
        elif o.value["status"] != "ok":
            rows[c.key] = outputs.row(c, "failed", error=o.value["error"])
        else:
            record = outputs.write_render(c, o.value, ref_of.get(c.key))
            rows[c.key] = outputs.row(c, "done", record)

    t1 = time.perf_counter()
    run_tasks(tasks, scheduler=scheduler, workers=workers, on_done=on_done,
              progress=progress, desc="sweep", client=client)
    t2 = time.perf_counter()
    table = [rows[c.key] for c in spec.combinations]
    keys = list(spec.keys)
    csv_path = outputs.write_table(table, keys)
    t3 = time.perf_counter()
    outputs.contact_sheet(table, keys)
    seconds = {"check": t1 - t0, "tasks": t2 - t1, "table": t3 - t2,
               "contact_sheet": time.perf_counter() - t3}
    count = {s: sum(r["status"] == s for r in table) for s in ("done", "skipped", "failed")}
    summary = {"tasks": len(table), **count, "out": os.fspath(out), "table": os.fspath(csv_path)}
    outputs.write_summary({**summary, "scene": spec.source, "renderer": spec.renderer,
                           "reference": bool(reference),
                           "vary": {k: list(v) for k, v in spec.vary},
                           "scheduler": "in-process" if workers == 0 else scheduler,
                           "seconds": seconds})
    return {**summary, "rows": table, "seconds": seconds}
