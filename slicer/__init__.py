"""Volume rendering of unstructured tetrahedral meshes by incremental slicing.

The front door:

>>> import slicer
>>> result = slicer.render("default", regions="nyquist")   # a dataset, file, mesh or scene
>>> result.save("default.png")                              # or show it in Jupyter
'default.png'
>>> frame = slicer.resolve("default", regions="nyquist")    # what it draws: a Frame

The data flow, one subpackage a step (``docs/design.md``, "Layers"):
:mod:`slicer.io` (meshes in) -> :mod:`slicer.model` (mesh, view, bricks) ->
:mod:`slicer.planes` (z-regions and their spacing) -> :mod:`slicer.slicing`
(one 2D mesh per plane) -> :mod:`lod` -> :mod:`slicer.renderers` (images out,
colour from :mod:`slicer.colour`), orchestrated by :mod:`slicer.pipeline`.
"""


from .errors import (DatasetError, FieldError, ImageError, LodError, MeshError, RenderError,
                     SceneError, SlicerError, SlicingError, TransferFunctionError, ViewError)
from .io import TimeSeries, load_mesh, load_series
from . import datasets
from .pipeline.frame import Frame, resolve
from .model.mesh import TetMesh
from .colour.metrics import compare
from .renderers import RenderResult
from .pipeline.front import render
from .pipeline.scene import load_scene
from .pipeline.scene import Scene
from .renderers.steps import StepRenderer
from .slicing import slice_mesh
from .planes.spacing import make_regions, nyquist_count, nyquist_spacing
from .model.stack import SliceMesh, SliceStack, SliceStats
from .colour.transfer import TransferFunction, preset
from .model.view import View
from .viewer import show
from .planes.regions import ZRegionIndex, ZRegions

from .constants import VERSION as __version__  # noqa: E402

__all__ = [
    "render", "resolve", "Frame", "RenderResult", "load_mesh", "load_series", "TimeSeries", "StepRenderer",
    "datasets", "TetMesh", "View", "TransferFunction",
    "preset", "Scene", "load_scene", "compare", "slice_mesh", "make_regions", "nyquist_count",
    "nyquist_spacing", "SliceMesh", "SliceStack", "SliceStats", "ZRegionIndex", "ZRegions", "show",
    "SlicerError", "DatasetError", "FieldError", "ImageError", "LodError", "MeshError",
    "RenderError", "SceneError", "SlicingError", "TransferFunctionError", "ViewError",
]
