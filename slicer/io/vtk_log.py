"""VTK's messages as the toolkit's: errors caught for a :class:`MeshError`,
warnings as one ``warnings.warn`` each (the CLI prints ``slicer: warning:``
lines, once per text), noise silenced, and VTK's own logger (its coloured
``file.cxx:123 WARN|`` lines on stderr) off while VTK reads.

VTK reports through two channels: ``vtkOutputWindow`` (pyvista's
``VtkErrorCatcher`` swaps it for a string window) and ``vtkLogger`` (loguru),
which writes to stderr whatever the output window is; both are taken here.
"""

from __future__ import annotations

import contextlib
import re
import warnings

from ..errors import MeshError, SlicerWarning

#: VTK warnings that say nothing a user can act on (silenced): the XML readers'
#: notes on field-data time arrays (``GLOBAL_TEMPORAL_VARIABLE``) and information keys.
NOISE = re.compile(r"GLOBAL_TEMPORAL_VARIABLE|vtkInformation|information key|"
                   r"Could not (?:create|find) .*key", re.I)


@contextlib.contextmanager
def vtk_messages(path=None):
    """Within the block VTK prints nothing; yields pyvista's catcher (its
    ``error_events`` for the caller to raise); on leaving, each VTK warning
    that is not :data:`NOISE` becomes one :func:`warnings.warn` naming ``path``."""
    import pyvista as pv
    import vtk
    logger = vtk.vtkLogger
    old = logger.GetCurrentVerbosityCutoff()
    logger.SetStderrVerbosity(logger.VERBOSITY_OFF)
    try:
        with pv.VtkErrorCatcher(raise_errors=False, send_to_logging=False) as caught:
            yield caught
    finally:
        logger.SetStderrVerbosity(old)
    where = f"{path}: " if path else ""
    seen = set()
    for event in caught.warning_events:
        text = " ".join(str(getattr(event, "alert", event)).split())
        if text and not NOISE.search(text) and text not in seen:
            seen.add(text)
            warnings.warn(f"{where}VTK: {text[:300]}", SlicerWarning, stacklevel=3)


def errors_text(caught, limit=300) -> str:
    """VTK's error messages of a catcher, joined, at most ``limit`` characters."""
    return "; ".join(str(getattr(e, "alert", e)).strip() for e in caught.error_events)[:limit]


def raise_errors(caught, what, path):
    """A :class:`MeshError` ``"<what>: <VTK's errors>"`` naming ``path``, if the
    catcher caught any."""
    if caught.error_events:
        raise MeshError(f"{what}: {errors_text(caught)}", path=path)
