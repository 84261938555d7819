"""One Dask cluster for the sweep tests that need a running one."""

import pytest

from _cluster import local_cluster


@pytest.fixture(scope="session")
def cluster(gl_available):
    """(LocalCluster, Client) of :func:`_cluster.local_cluster`."""
    with local_cluster() as both:
        yield both
