"""The registered datasets: their names, files, scenes, and fetching them.

The public face of :mod:`slicer.io.datasets` (where the registry lives, at
the I/O edge) and of :func:`slicer.pipeline.scene.load_scene`: ``slicer.datasets.names()``, ``get_info(name)``,
``load_scene(name)``, ``load_dataset(name)``, ``is_present(name)``,
``fetch(name)``. ``docs/datasets.md`` lists them.
"""

from __future__ import annotations

from .io import datasets as _registry
from .io.datasets import *  # noqa: F401,F403  (the registry's public names)
from .io.datasets import __all__ as _names
from .pipeline.scene import load_scene  # noqa: F401  (a dataset's registered scene)

__all__ = [*_names, "load_scene"]


def __getattr__(name: str):
    # everything else the registry defines (constants, helpers) by delegation
    return getattr(_registry, name)
