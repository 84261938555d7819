"""File checks shared by the readers."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import MeshError


def stat_file(path):
    """``os.stat`` of a regular file, or a :class:`MeshError` saying what it is instead."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise MeshError("no such file", path=path) from None
    except OSError as exc:
        raise MeshError(f"cannot read: {exc.strerror}", path=path) from None
    if not Path(path).is_file():
        raise MeshError("not a regular file", path=path)
    return st
