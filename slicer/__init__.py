"""Volume rendering of unstructured tetrahedral meshes by incremental slicing.

The pure computation (mesh, view, z-regions, slicing, spacing) is NumPy;
rendering lives in :mod:`slicer.render`, the only module importing moderngl.

>>> import slicer
>>> mesh = slicer.load_mesh("default")
>>> view = slicer.View.default(mesh)
>>> stack = slicer.slice_mesh(mesh, view, regions=32)
"""

from .errors import (DatasetError, FieldError, MeshError, RenderError, SlicerError,
                     SlicingError, ViewError)
from .io import load_mesh
from .mesh import TetMesh
from .slicing import slice_mesh
from .spacing import make_regions, nyquist_regions, nyquist_spacing
from .stack import SliceMesh, SliceStack, SliceStats
from .view import View
from .zregion import ZRegionIndex, ZRegions

__version__ = "0.1.0"

__all__ = [
    "DatasetError", "FieldError", "MeshError", "RenderError", "SlicerError", "SlicingError",
    "ViewError", "load_mesh", "TetMesh", "slice_mesh", "make_regions", "nyquist_regions",
    "nyquist_spacing", "SliceMesh", "SliceStack", "SliceStats", "View", "ZRegionIndex",
    "ZRegions",
]
