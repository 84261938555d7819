"""Root test configuration: the doctests of slicer/ and lod/ run in a temporary
folder (they may write files, e.g. ``result.save("default.png")``)."""

import pytest

#: Doctests that take more than about 5 s (a Nyquist render, a decimation run).
SLOW_DOCTESTS = {"slicer", "lod", "lod.levels"}


def pytest_collection_modifyitems(items):
    for item in items:
        if isinstance(item, pytest.DoctestItem) and item.name in SLOW_DOCTESTS:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(autouse=True)
def _doctests_in_a_temporary_folder(request, monkeypatch):
    if isinstance(request.node, pytest.DoctestItem):
        monkeypatch.chdir(request.getfixturevalue("tmp_path"))
