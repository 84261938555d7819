import pytest


@pytest.fixture(autouse=True)
def _docs_on_a_loaded_machine(monkeypatch):
    """The suite runs on a busy machine: the experiments' --update-docs would refuse to
    write there (experiments._util.MAX_LOAD); their tests write into temporary copies."""
    monkeypatch.setenv("SLICER_ALLOW_LOADED", "1")
