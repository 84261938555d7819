"""One Dask cluster for the distributed-frame tests."""

import pytest


@pytest.fixture(scope="session")
def frame_cluster(gl_available):
    """(LocalCluster, Client): 2 worker processes, one thread each; a task may lose
    its worker once (``allowed-failures`` 1) and is then run again elsewhere."""
    dask = pytest.importorskip("dask")
    distributed = pytest.importorskip("distributed")
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None, silence_logs=40,
                                      scheduler_kwargs={"dashboard_address": ":0"})
    client = distributed.Client(cl)
    yield cl, client
    client.close()
    cl.close()
