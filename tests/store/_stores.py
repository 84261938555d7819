"""Small stores for the store tests."""

import numpy as np

from slicer.store import write_store


def write_mesh_store(path, mesh, *, b=8, chunk=None, steps=None, times=None, **kw):
    """``mesh`` written to ``path`` with ``b`` tets a brick and one brick a chunk."""
    return write_store(path, mesh.points, mesh.tets, fields=steps or dict(mesh.fields),
                       times=times, tets_per_brick=b, chunk_tets=chunk or b,
                       mesh_info={"positive": mesh.positive, "source": mesh.source}, **kw)


def vector_steps(points, n_steps):
    """A scalar and a 3-vector per step, analytic in the points and the step."""
    def fields(k):
        x, y, z = points.T
        return {"p": np.sin(x + 0.3 * k) * y + z,
                "v": np.stack([x * (k + 1), y - k, np.cos(z + k)], axis=1)}
    return fields


def dying_slab(location, *args, **kwargs):
    """:func:`slicer.distributed.store.store_slab`, but the first slab to run kills
    its worker process (a marker file next to the store says it happened)."""
    import os
    from pathlib import Path
    from slicer.distributed.store import store_slab
    marker = Path(str(location) + ".killed")
    if not marker.exists():
        marker.write_text("killed")
        os._exit(1)
    return store_slab(location, *args, **kwargs)


def dying_steps(spec, run, folder):
    """:func:`slicer.distributed.steps.steps_task`, but the first run to start after
    one frame kills its worker process (a marker file in ``folder`` says it happened)."""
    import os
    from pathlib import Path
    from slicer.distributed.steps import steps_task
    marker = Path(folder) / "killed.marker"
    if len(run) > 1:
        os.makedirs(folder, exist_ok=True)
        try:                                       # one run only, even when two start at once
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return steps_task(spec, run, folder)
        steps_task(spec, run[:1], folder)          # one frame finished, then the worker dies
        os._exit(1)
    return steps_task(spec, run, folder)
