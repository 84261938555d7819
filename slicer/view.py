"""Orthographic views: camera basis, view-space coordinates, pixel grid.

Conventions (shared by the slicer, the renderer and the reference):

* ``direction`` is the direction of projection, camera -> focal point
  (VTK's ``GetDirectionOfProjection``).
* View space: ``x = (p - f) . right``, ``y = (p - f) . up``,
  ``depth = (p - f) . direction``, with ``right = direction x up``. Larger depth
  is farther from the camera; slicing planes are planes of constant depth.
* Images are ``(height, width, channels)`` arrays, row 0 at the top, as in a
  PNG. Pixel ``(row j, column i)`` has its centre at
  ``x = (i + 0.5) / W * 2 w - w``, ``y = h - (j + 0.5) / H * 2 h`` with
  ``h = parallel_scale`` and ``w = h * W / H``.

Perspective is left for later: the slicer consumes only :meth:`View.project`,
so a perspective view would subclass this and redefine depth.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .constants import PROJECT_BLOCK
from .errors import ViewError


def _unit(v, what):
    v = np.asarray(v, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ViewError(f"{what} must be 3 finite numbers, got {v.tolist()}")
    n = np.linalg.norm(v)
    if n == 0:
        raise ViewError(f"{what} must not be the zero vector")
    return v / n


def _blocked(points, origin, matrix):
    """``(points - origin) @ matrix`` in blocks of rows (see ``PROJECT_BLOCK``)."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    out = np.empty((len(pts), matrix.shape[1]))
    for i in range(0, len(pts), PROJECT_BLOCK):
        np.matmul(pts[i:i + PROJECT_BLOCK] - origin, matrix, out=out[i:i + PROJECT_BLOCK])
    return out


def _rotate(v, axis, degrees):
    """Rodrigues rotation of ``v`` about unit ``axis`` by ``degrees`` (right-handed)."""
    t = np.radians(degrees)
    k = axis / np.linalg.norm(axis)
    return v * np.cos(t) + np.cross(k, v) * np.sin(t) + k * np.dot(k, v) * (1 - np.cos(t))


@dataclass(frozen=True)
class View:
    """An orthographic camera.

    Attributes
    ----------
    direction : (3,) float64
        Unit direction of projection (camera -> focal point).
    view_up : (3,) float64
        Unit view-up vector, orthogonal to ``direction``.
    focal_point : (3,) float64
        Centre of the image; view-space origin.
    parallel_scale : float
        Half the image height in world units.
    """

    direction: np.ndarray
    view_up: np.ndarray
    focal_point: np.ndarray
    parallel_scale: float

    @classmethod
    def create(cls, direction=(0.0, 0.0, -1.0), view_up=(0.0, 1.0, 0.0), *,
               focal_point=(0.0, 0.0, 0.0), parallel_scale=1.0,
               azimuth=0.0, elevation=0.0):
        """Build a view; ``azimuth`` then ``elevation`` are applied as VTK's camera does."""
        d = _unit(direction, "view direction")
        u = _unit(view_up, "view_up")
        u = u - np.dot(u, d) * d
        if np.linalg.norm(u) < 1e-9:
            raise ViewError("view_up is parallel to the view direction")
        ps = float(parallel_scale)
        if not np.isfinite(ps) or ps <= 0:
            raise ViewError(f"parallel_scale must be positive, got {parallel_scale}")
        v = cls(d, u / np.linalg.norm(u), np.asarray(focal_point, np.float64).reshape(3), ps)
        if azimuth:
            v = v.azimuth(azimuth)
        if elevation:
            v = v.elevation(elevation)
        return v

    @classmethod
    def fit(cls, bounds, direction=(0.0, 0.0, -1.0), view_up=(0.0, 1.0, 0.0), *,
            azimuth=0.0, elevation=0.0, parallel_scale=None):
        """A view of ``bounds`` ((3, 2) array): focal point at the centre and, by
        default, parallel scale half the diagonal, as VTK's ``ResetCamera``."""
        b = np.asarray(bounds, np.float64).reshape(3, 2)
        centre = b.mean(axis=1)
        if parallel_scale in (None, "auto"):
            parallel_scale = 0.5 * float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0
        return cls.create(direction, view_up, focal_point=centre,
                          parallel_scale=parallel_scale, azimuth=azimuth, elevation=elevation)

    @classmethod
    def default(cls, mesh, **kwargs):
        """The default view of a mesh: looking down -z, +y up, fitted to its bounds."""
        return cls.fit(mesh.bounds, **kwargs)

    # ---------------------------------------------------------------- basis
    @property
    def right(self) -> np.ndarray:
        """(3,) float64: unit ``direction x view_up``, the image's +x axis."""
        return np.cross(self.direction, self.view_up)

    @property
    def basis(self) -> np.ndarray:
        """(3, 3) float64: rows ``right, view_up, direction``."""
        return np.stack([self.right, self.view_up, self.direction])

    def project(self, points) -> np.ndarray:
        """View-space coordinates of points.

        Parameters
        ----------
        points : (n, 3) float

        Returns
        -------
        (n, 3) float64
            Columns x (right), y (up), depth (away from the camera).
        """
        return _blocked(points, self.focal_point, np.ascontiguousarray(self.basis.T))

    def depth(self, points) -> np.ndarray:
        """(n,) float64: view depth of points (larger is farther)."""
        return _blocked(points, self.focal_point, self.direction.reshape(3, 1))[:, 0]

    # --------------------------------------------------------- VTK motions
    def azimuth(self, degrees) -> "View":
        """Rotate the camera about the view-up vector through the focal point
        (VTK ``Camera.Azimuth``)."""
        d = _rotate(self.direction, self.view_up, degrees)
        return replace(self, direction=d / np.linalg.norm(d))

    def elevation(self, degrees) -> "View":
        """Rotate the camera about ``-direction x view_up`` through the focal
        point (VTK ``Camera.Elevation``), then orthogonalise the view-up vector
        (VTK ``OrthogonalizeViewUp``)."""
        axis = np.cross(-self.direction, self.view_up)
        d = _rotate(self.direction, axis, degrees)
        u = _rotate(self.view_up, axis, degrees)
        d = d / np.linalg.norm(d)
        u = u - np.dot(u, d) * d
        return replace(self, direction=d, view_up=u / np.linalg.norm(u))

    def camera_position(self, distance=None) -> np.ndarray:
        """(3,) float64: a camera position on the view axis (for VTK peers)."""
        if distance is None:
            distance = 4.0 * self.parallel_scale
        return self.focal_point - distance * self.direction

    # --------------------------------------------------------------- image
    def half_extent(self, width, height) -> tuple[float, float]:
        """(half width, half height) of the image in view-space units."""
        return self.parallel_scale * width / height, self.parallel_scale

    def pixel_centers(self, width, height) -> np.ndarray:
        """(height, width, 2) float64: view-space (x, y) of every pixel centre,
        row 0 at the top."""
        hw, hh = self.half_extent(width, height)
        xs = (np.arange(width) + 0.5) / width * 2 * hw - hw
        ys = hh - (np.arange(height) + 0.5) / height * 2 * hh
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)

    def to_dict(self) -> dict:
        return {"direction": self.direction.tolist(), "view_up": self.view_up.tolist(),
                "focal_point": self.focal_point.tolist(),
                "parallel_scale": self.parallel_scale}
