"""One Dask cluster for the distributed-frame tests."""

import pytest

from _cluster import local_cluster


@pytest.fixture(scope="session")
def frame_cluster(gl_available):
    """(LocalCluster, Client) of :func:`_cluster.local_cluster` (its own: a
    test kills a worker)."""
    with local_cluster() as both:
        yield both
