"""Exception types. Every error a user can cause is one of these."""


class SlicerError(Exception):
    """Base class of the toolkit's errors; the CLI prints these as one line."""


class MeshError(SlicerError, ValueError):
    """A mesh is unusable: bad file, bad indices, NaN values, no cells.

    Parameters
    ----------
    message : str
        What is wrong, in words.
    cells : array_like of int, optional
        Offending cell ids (the first few are quoted in the message).
    path : str, optional
        The file the mesh came from.
    """

    def __init__(self, message, cells=None, path=None):
        self.cells = None if cells is None else [int(c) for c in cells]
        self.path = None if path is None else str(path)
        text = message
        if self.cells:
            shown = ", ".join(str(c) for c in self.cells[:10])
            more = f" (and {len(self.cells) - 10} more)" if len(self.cells) > 10 else ""
            text = f"{text}; cells {shown}{more}"
        if self.path:
            text = f"{self.path}: {text}"
        super().__init__(text)


class FieldError(MeshError, KeyError):
    """A named point field does not exist, or is cell data."""

    def __str__(self):  # KeyError would quote the message
        return Exception.__str__(self)


class ViewError(SlicerError, ValueError):
    """An unusable view: zero or parallel direction / view-up vectors."""


class SlicingError(SlicerError, ValueError):
    """Bad slicing parameters (region count, spacing, plane positions)."""


class DatasetError(SlicerError, FileNotFoundError):
    """A named dataset could not be found or fetched."""


class RenderError(SlicerError, RuntimeError):
    """No OpenGL context, or the GPU refused a request."""


class TransferFunctionError(SlicerError, ValueError):
    """An invalid transfer function: bad control points, colours or colour space."""


class SceneError(SlicerError, ValueError):
    """An unreadable or inconsistent scene file."""


class ImageError(SlicerError, ValueError):
    """An image of the wrong shape, type or value range."""


class LodError(SlicerError, ValueError):
    """Bad LoD parameters (reduction, level name, budget, weight) or inputs."""


class SweepError(SlicerError, ValueError):
    """A bad sweep specification (unknown key, empty range, wrong type) or an
    unreachable scheduler."""


class OptionError(SlicerError):
    """A command-line option, argument or parameter with a bad value (not a
    ``ValueError``, so that argparse passes it through instead of rewording it)."""


class StrictError(SlicerError):
    """A warning turned into an error (``--strict``)."""


class SlicerWarning(UserWarning):
    """A warning of the toolkit (the CLI prints it as one ``slicer: warning:`` line)."""


class ViewerError(SlicerError, ValueError):
    """A bad viewer option or control value (budget, triangle cap, host, port), or
    a viewer that cannot start (port in use)."""


class MissingExtraError(SlicerError, ImportError):
    """A feature's optional package is not installed; the message names the extra
    that brings it (:func:`slicer.extras.require`)."""
