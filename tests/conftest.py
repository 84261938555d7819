"""Test configuration: the data directory defaults to ../shared/data."""

import os
from pathlib import Path

import pytest

# the toolkit's own fixtures for users' suites (gl_context, gl_renderer, dataset,
# dataset_mesh): the one GL fixture of this suite; pytester tests them
pytest_plugins = ["slicer.testing", "pytester"]

_SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
if "SLICER_DATA" not in os.environ and _SHARED.is_dir():
    os.environ["SLICER_DATA"] = str(_SHARED)
# generated datasets' stores (docs/store.md "The cache"): a folder of this run, never
# the user's cache
if "SLICER_CACHE" not in os.environ:
    import atexit
    import shutil
    import tempfile
    os.environ["SLICER_CACHE"] = tempfile.mkdtemp(prefix="slicer-cache-")
    atexit.register(shutil.rmtree, os.environ["SLICER_CACHE"], True)


@pytest.fixture(scope="session")
def default_mesh():
    from slicer.io.default_mesh import default_mesh as make
    return make()


def pytest_collection_modifyitems(items):
    """Mark every test that uses the GL fixtures ``gl`` (``-m gl`` / ``-m 'not gl'``)."""
    for item in items:
        if {"gl_context", "gl_renderer", "gl_available"} & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.gl)
