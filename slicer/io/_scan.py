"""The byte scanner under the structural checks of :mod:`.gmsh_check` and
:mod:`.vtk_check`: a file read whole, and its errors naming it."""

from __future__ import annotations

from pathlib import Path

from ..errors import MeshError


class ByteScanner:
    """A file's bytes (``data``) and :meth:`error`, a :class:`MeshError` naming it;
    a subclass walks ``data`` and says what it found."""

    def __init__(self, path):
        self.path = Path(path)
        try:
            self.data = self.path.read_bytes()
        except OSError as exc:
            raise MeshError(f"cannot read: {exc.strerror}", path=self.path) from None

    def error(self, where, msg):
        """Raise the :class:`MeshError` ``"<where>msg"`` naming the file."""
        raise MeshError(f"{where}{msg}", path=self.path)
