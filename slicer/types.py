"""Type aliases of the public API: the choices as ``Literal`` types, and the
array-like and path inputs. Each ``Literal`` spells the tuple of
:mod:`slicer.constants` the code checks values against (a test holds them equal).

>>> import typing
>>> from slicer import constants
>>> typing.get_args(Method) == constants.SLICING_METHODS
True
"""

from __future__ import annotations

import os
from typing import Literal, TypeAlias, Union

from numpy.typing import ArrayLike

__all__ = ["ArrayLike", "Backend", "ColorSpace", "Method", "OpacityModel", "PathLike",
           "Projection", "Renderer", "RGB", "SlicingDevice"]

#: Slicing methods (:data:`~slicer.constants.SLICING_METHODS`).
Method: TypeAlias = Literal["zregion", "yagel", "brute"]
#: The z-region kernel's implementations (:data:`~slicer.constants.BACKENDS`).
Backend: TypeAlias = Literal["numpy", "jax"]
#: Image makers (:data:`~slicer.constants.RENDERERS`).
Renderer: TypeAlias = Literal["gl", "software"]
#: Where slices are computed (:data:`~slicer.constants.SLICING_DEVICES`).
SlicingDevice: TypeAlias = Literal["cpu", "gpu"]
#: Colour spaces of colour interpolation (:data:`~slicer.constants.COLOR_SPACES`).
ColorSpace: TypeAlias = Literal["srgb", "oklab", "cielab", "cam16ucs"]
#: Camera projections (:data:`~slicer.constants.PROJECTIONS`).
Projection: TypeAlias = Literal["parallel", "perspective"]
#: Slab opacity conventions (:data:`~slicer.constants.OPACITY_MODELS`).
OpacityModel: TypeAlias = Literal["exponential", "vtk-image"]
#: A file name.
PathLike: TypeAlias = Union[str, "os.PathLike[str]"]
#: A colour: three floats in [0, 1].
RGB: TypeAlias = tuple[float, float, float]
