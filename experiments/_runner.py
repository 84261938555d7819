"""``--scheduler`` / ``--workers`` for the experiments' grids: the runner of
:mod:`slicer.sweep.runner` (``docs/sweeps.md``).

By default a grid runs in this process, one item after the other
(``--workers 0``): the studies report times, and times of renders that share
the cores with each other are not comparable. ``--workers N`` runs the grid on
a LocalCluster of N worker processes, ``--scheduler ADDRESS`` on a running
Dask scheduler (then ``--workers`` is how many workers to wait for).
"""

from __future__ import annotations

import contextlib

LOCAL = "local"


def add_arguments(p):
    """Add ``--scheduler`` and ``--workers`` to an argparse parser."""
    p.add_argument("--scheduler", default=LOCAL, metavar="local|ADDRESS",
                   help="where the grid runs: 'local' (default; a LocalCluster when "
                        "--workers > 0) or a running Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (default 0 with 'local': in this process, one "
                        "render after the other, so that the times are comparable)")


def options(args) -> dict:
    """``scheduler``, ``workers`` (and the :func:`session`'s ``client``) for
    :func:`slicer.sweep.runner.run_tasks`."""
    workers = args.workers
    if workers is None:
        workers = 0 if args.scheduler == LOCAL else None
    return {"scheduler": args.scheduler, "workers": workers,
            "client": getattr(args, "client", None)}


@contextlib.contextmanager
def session(args):
    """One cluster (or connection) for every grid of a run: sets ``args.client``."""
    opts = options(args)
    if opts["workers"] == 0 or opts["client"] is not None:
        yield None
        return
    from slicer.sweep.runner import connect
    with connect(opts["scheduler"], opts["workers"]) as client:
        args.client = client
        try:
            yield client
        finally:
            args.client = None


def in_process(args) -> bool:
    """True when the grid runs in this process (objects need not be sent anywhere)."""
    return options(args)["workers"] == 0
