"""Optional features and the extras that bring them (``pip install 'slicer[viewer]'``).

The core (``pip install slicer``) loads meshes VTK reads, slices, decimates and
renders. The other features import their packages lazily, through
:func:`require`, so that a missing package is one line naming the extra (the
CLI prints ``slicer: error: the viewer needs the 'viewer' extra ...``), not a
traceback. The extras are ``pyproject.toml``'s; :data:`EXTRAS` lists the
modules each brings.

>>> require("numpy", "formats", "this example").__name__
'numpy'
>>> sorted(EXTRAS)
['animation', 'dask', 'formats', 'viewer']
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import MissingExtraError

__all__ = ["EXTRAS", "require", "require_extra"]

#: Extra -> the top-level modules it installs (the names ``import`` uses).
EXTRAS: dict[str, tuple[str, ...]] = {
    "viewer": ("trame", "trame_vuetify", "trame_rca"),
    "dask": ("dask", "distributed"),
    "formats": ("meshio", "h5py", "zarr", "fsspec"),
    "animation": ("imageio", "imageio_ffmpeg"),
}


def require(module: str, extra: str, feature: str) -> ModuleType:
    """Import ``module`` (dotted) or raise one line naming ``extra``.

    Parameters
    ----------
    module : str
        The module to import, e.g. ``"trame.app"``.
    extra : str
        The extra of ``pyproject.toml`` that installs it (a key of :data:`EXTRAS`).
    feature : str
        What needs it, in words: the message's subject (``"the viewer"``).

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    MissingExtraError
        ``module`` (or a package it needs) cannot be imported.
    """
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}; the extras are {', '.join(sorted(EXTRAS))}")
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        missing = (exc.name or module).split(".")[0]  # the package, not a submodule
        raise MissingExtraError(
            f"{feature} needs the '{extra}' extra ({missing} is not installed): "
            f"pip install 'slicer[{extra}]'", name=missing) from None


def require_extra(extra: str, feature: str) -> None:
    """Check, before any work, that every module of ``extra`` imports (see :func:`require`)."""
    for module in EXTRAS[extra]:
        require(module, extra, feature)
