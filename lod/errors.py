"""The error type of the lod package."""

from slicer.errors import SlicerError


class LodError(SlicerError, ValueError):
    """Bad LoD parameters (reduction, level name, budget, weight) or inputs."""
