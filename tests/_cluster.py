"""The Dask cluster the sweep and distributed-frame tests run on (each suite its own)."""

import contextlib

import pytest


@contextlib.contextmanager
def local_cluster():
    """(LocalCluster, Client): 2 worker processes, one thread each; a task may lose
    its worker once (``allowed-failures`` 1) and is then run again elsewhere, or
    recorded as failed after that."""
    dask = pytest.importorskip("dask")
    distributed = pytest.importorskip("distributed")
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None, silence_logs=40,
                                      scheduler_kwargs={"dashboard_address": ":0"})
    client = distributed.Client(cl)
    try:
        yield cl, client
    finally:
        client.close()
        cl.close()
