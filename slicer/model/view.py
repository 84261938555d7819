"""Views: camera basis, view-space coordinates, projection, pixel grid.

Conventions (shared by the slicer, the renderers and the reference):

* ``direction`` is the direction of projection, camera -> focal point
  (VTK's ``GetDirectionOfProjection``).
* View space: ``x = (p - f) . right``, ``y = (p - f) . up``,
  ``depth = (p - f) . direction``, with ``right = direction x up``. Larger depth
  is farther from the camera; slicing planes are planes of constant depth,
  under either projection.
* ``projection = "parallel"`` (orthographic, the default) or ``"perspective"``:
  the eye sits ``distance`` in front of the focal point on the view axis and
  ``view_angle`` is the vertical opening angle (VTK's ``Camera.ViewAngle``).
  A view-space point ``(x, y, depth)`` appears on the focal plane at
  ``(x, y) * distance / (distance + depth)`` (:meth:`View.image_xy`).
* Images are ``(height, width, channels)`` arrays, row 0 at the top, as in a
  PNG. Pixel ``(row j, column i)`` has its centre at
  ``x = (i + 0.5) / W * 2 w - w``, ``y = h - (j + 0.5) / H * 2 h`` on the focal
  plane, with ``h = parallel_scale`` (perspective: ``distance * tan(view_angle / 2)``)
  and ``w = h * W / H``; a perspective ray runs from the eye through it.

The projection, the near plane and the per-pixel ray angle: ``docs/optics.md``
(Perspective).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np

from ..constants import DEFAULT_VIEW_ANGLE, PERSPECTIVE_NEAR_RTOL, PROJECT_BLOCK, PROJECTIONS
from ..errors import ViewError
from ..types import ArrayLike, Projection

if TYPE_CHECKING:
    from .mesh import TetMesh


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


def _projection(projection, view_angle, distance):
    """Validated ``(projection, view_angle, distance)``; ``distance`` may stay None."""
    if projection not in PROJECTIONS:
        raise ViewError(f"projection must be one of {', '.join(PROJECTIONS)}, "
                        f"got {projection!r}")
    try:
        va = float(view_angle)
    except (TypeError, ValueError):
        raise ViewError(f"view_angle must be a number of degrees, got {view_angle!r}") from None
    if not 0.0 < va < 180.0:
        raise ViewError(f"view_angle must be in (0, 180) degrees, got {view_angle}")
    if distance is not None:
        try:
            distance = float(distance)
        except (TypeError, ValueError):
            raise ViewError(f"distance must be a number, got {distance!r}") from None
        if not np.isfinite(distance) or distance <= 0:
            raise ViewError(f"distance must be positive, got {distance}")
    return projection, va, distance


@dataclass(frozen=True)
class View:
    """A camera: orthographic (the default) or perspective.

    Attributes
    ----------
    direction : (3,) float64
        Unit direction of projection (camera -> focal point).
    view_up : (3,) float64
        Unit view-up vector, orthogonal to ``direction``.
    focal_point : (3,) float64
        Centre of the image; view-space origin.
    parallel_scale : float
        Half the image height in world units (parallel projection).
    projection : {"parallel", "perspective"}
    view_angle : float
        Vertical opening angle in degrees (perspective; VTK's ``Camera.ViewAngle``).
    distance : float or None
        Eye to focal point (perspective; a parallel view may leave it None).
    """

    direction: np.ndarray
    view_up: np.ndarray
    focal_point: np.ndarray
    parallel_scale: float
    projection: str = "parallel"
    view_angle: float = DEFAULT_VIEW_ANGLE
    distance: float | None = None

    @classmethod
    def create(cls, direction: ArrayLike = (0.0, 0.0, -1.0),
               view_up: ArrayLike = (0.0, 1.0, 0.0), *,
               focal_point: ArrayLike = (0.0, 0.0, 0.0), parallel_scale: float = 1.0,
               azimuth: float = 0.0, elevation: float = 0.0,
               projection: Projection = "parallel", view_angle: float = DEFAULT_VIEW_ANGLE,
               distance: float | None = None) -> View:
        """Build a view; ``azimuth`` then ``elevation`` are applied as VTK's camera does.

        A perspective view without a ``distance`` gets the one at which its
        focal plane shows ``parallel_scale`` as half the image height,
        ``parallel_scale / tan(view_angle / 2)``.
        """
        d = _unit(direction, "view direction")
        u = _unit(view_up, "view_up")
        u = u - np.dot(u, d) * d
        if np.linalg.norm(u) < 1e-9:
            raise ViewError("view_up is parallel to the view direction")
        ps = float(parallel_scale)
        if not np.isfinite(ps) or ps <= 0:
            raise ViewError(f"parallel_scale must be positive, got {parallel_scale}")
        projection, va, distance = _projection(projection, view_angle, distance)
        if projection == "perspective" and distance is None:
            distance = float(ps / np.tan(np.radians(va) / 2))
        v = cls(d, u / np.linalg.norm(u), np.asarray(focal_point, np.float64).reshape(3), ps,
                projection, va, distance)
        if azimuth:
            v = v.azimuth(azimuth)
        if elevation:
            v = v.elevation(elevation)
        return v

    @classmethod
    def fit(cls, bounds: ArrayLike, direction: ArrayLike = (0.0, 0.0, -1.0),
            view_up: ArrayLike = (0.0, 1.0, 0.0), *, azimuth: float = 0.0,
            elevation: float = 0.0, parallel_scale: float | Literal["auto"] | None = None,
            projection: Projection = "parallel", view_angle: float = DEFAULT_VIEW_ANGLE,
            distance: float | Literal["auto"] | None = None) -> View:
        """A view of ``bounds`` ((3, 2) array) as VTK's ``ResetCamera`` makes it:
        focal point at the centre, parallel scale half the diagonal (the radius
        ``r`` of the bounding sphere) and, for a perspective view, the eye at
        ``distance = r / sin(view_angle / 2)`` ("auto" or None), where the
        sphere just fits the vertical opening angle."""
        b = np.asarray(bounds, np.float64).reshape(3, 2)
        centre = b.mean(axis=1)
        radius = 0.5 * float(np.linalg.norm(b[:, 1] - b[:, 0])) or 1.0
        scale = radius if parallel_scale is None or parallel_scale == "auto" else parallel_scale
        if projection == "perspective" and (distance is None or distance == "auto"):
            distance = reset_camera_distance(radius, view_angle)
        return cls.create(direction, view_up, focal_point=centre,
                          parallel_scale=scale, azimuth=azimuth, elevation=elevation,
                          projection=projection, view_angle=view_angle,
                          distance=None if distance == "auto" else distance)

    @classmethod
    def from_camera(cls, position: ArrayLike, focal_point: ArrayLike,
                    view_up: ArrayLike = (0.0, 1.0, 0.0), *,
                    projection: Projection = "perspective",
                    view_angle: float = DEFAULT_VIEW_ANGLE,
                    parallel_scale: float | None = None) -> View:
        """The view of a camera given by its position, as VTK's ``vtkCamera``
        (``SetPosition``, ``SetFocalPoint``, ``SetViewUp``, ``SetViewAngle``,
        ``SetParallelScale``; view-up orthogonalised as ``OrthogonalizeViewUp``).

        ``parallel_scale`` defaults to the focal plane's half height in the
        perspective image, ``distance * tan(view_angle / 2)``.
        """
        f = np.asarray(focal_point, np.float64).reshape(-1)
        p = np.asarray(position, np.float64).reshape(-1)
        if f.shape != (3,) or p.shape != (3,) or not np.isfinite(np.r_[f, p]).all():
            raise ViewError("camera position and focal point must be 3 finite numbers each")
        distance = float(np.linalg.norm(f - p))
        if distance == 0:
            raise ViewError("camera position and focal point coincide")
        projection, va, _ = _projection(projection, view_angle, distance)
        if parallel_scale is None:
            parallel_scale = float(distance * np.tan(np.radians(va) / 2))
        return cls.create(f - p, view_up, focal_point=f, parallel_scale=parallel_scale,
                          projection=projection, view_angle=va, distance=distance)

    @classmethod
    def default(cls, mesh: TetMesh, **kwargs: Any) -> View:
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

    def project(self, points: ArrayLike) -> np.ndarray:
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

    def depth(self, points: ArrayLike) -> np.ndarray:
        """(n,) float64: view depth of points (larger is farther)."""
        return _blocked(points, self.focal_point, self.direction.reshape(3, 1))[:, 0]

    # --------------------------------------------------------- VTK motions
    def azimuth(self, degrees: float) -> View:
        """Rotate the camera about the view-up vector through the focal point
        (VTK ``Camera.Azimuth``)."""
        d = _rotate(self.direction, self.view_up, degrees)
        return replace(self, direction=d / np.linalg.norm(d))

    def elevation(self, degrees: float) -> View:
        """Rotate the camera about ``-direction x view_up`` through the focal
        point (VTK ``Camera.Elevation``), then orthogonalise the view-up vector
        (VTK ``OrthogonalizeViewUp``)."""
        axis = np.cross(-self.direction, self.view_up)
        d = _rotate(self.direction, axis, degrees)
        u = _rotate(self.view_up, axis, degrees)
        d = d / np.linalg.norm(d)
        u = u - np.dot(u, d) * d
        return replace(self, direction=d, view_up=u / np.linalg.norm(u))

    def camera_position(self, distance: float | None = None) -> np.ndarray:
        """(3,) float64: the camera position on the view axis: the eye of a
        perspective view; for a parallel one ``distance`` (default the view's,
        else four parallel scales) in front of the focal point (for VTK peers)."""
        if distance is None:
            distance = self.distance if self.distance is not None else 4.0 * self.parallel_scale
        return self.focal_point - distance * self.direction

    # ---------------------------------------------------------- projection
    @property
    def perspective(self) -> bool:
        """True for a perspective view."""
        return self.projection == "perspective"

    def with_projection(self, projection: Projection, *, view_angle: float | None = None,
                        distance: float | None = None) -> View:
        """The same camera with another projection (VTK's ``ParallelProjectionOn/Off``:
        the other fields are kept, so switching back gives this view again).

        A perspective view made from a parallel one without a distance gets
        ``parallel_scale / tan(view_angle / 2)``: the focal plane keeps its framing.
        """
        va = self.view_angle if view_angle is None else view_angle
        d = self.distance if distance is None else distance
        projection, va, d = _projection(projection, va, d)
        if projection == "perspective" and d is None:
            d = float(self.parallel_scale / np.tan(np.radians(va) / 2))
        return replace(self, projection=projection, view_angle=va, distance=d)

    @property
    def _eye(self) -> float:
        """``distance``, for the perspective paths (where it is always set)."""
        return cast(float, self.distance)

    @property
    def near_distance(self) -> float:
        """Eye to near plane (perspective: ``PERSPECTIVE_NEAR_RTOL * distance``; parallel: 0)."""
        return PERSPECTIVE_NEAR_RTOL * self._eye if self.perspective else 0.0

    def clip_range(self, clip: tuple[float, float] | None = None) -> tuple[float, float] | None:
        """The view-depth range renderers may draw: ``clip`` (near, far), or None
        for all, cut at the near plane of a perspective view (depth
        ``near_distance - distance``). A parallel view returns ``clip`` as given."""
        if not self.perspective:
            return clip
        near = self.near_distance - self._eye
        if clip is None:
            return (near, np.inf)
        return (max(float(clip[0]), near), float(clip[1]))

    def eye_depth(self, depth: ArrayLike) -> np.ndarray:
        """View depth measured from the eye (perspective: ``depth + distance``)."""
        return np.asarray(depth, np.float64) + self._eye

    def image_xy(self, xy: ArrayLike, depth: ArrayLike) -> np.ndarray:
        """(n, 2) float64: where view-space points ``xy`` (n, 2) at view depths
        ``depth`` (n,) appear on the focal plane; parallel: ``xy`` itself."""
        xy = np.asarray(xy, np.float64)
        if not self.perspective:
            return xy
        return xy * (self.distance / self.eye_depth(depth))[:, None]

    def ray_secant(self, xy: ArrayLike) -> np.ndarray:
        """(...,) float64: ``1 / cos(theta)`` of the rays through focal-plane points
        ``xy`` (..., 2), theta the angle to the view direction: the length of a ray
        between two planes of constant depth ``ds`` apart is ``ds / cos(theta)``.
        Parallel: 1."""
        xy = np.asarray(xy, np.float64)
        if not self.perspective:
            return np.ones(xy.shape[:-1])
        return np.sqrt(1.0 + (xy[..., 0] ** 2 + xy[..., 1] ** 2) / self._eye ** 2)

    # --------------------------------------------------------------- image
    def half_extent(self, width: int, height: int) -> tuple[float, float]:
        """(half width, half height) of the image in view-space units (on the
        focal plane: perspective ``distance * tan(view_angle / 2)`` high)."""
        h = (self._eye * float(np.tan(np.radians(self.view_angle) / 2))
             if self.perspective else self.parallel_scale)
        return h * width / height, h

    def pixel_centers(self, width: int, height: int) -> np.ndarray:
        """(height, width, 2) float64: view-space (x, y) of every pixel centre,
        row 0 at the top (perspective: on the focal plane)."""
        hw, hh = self.half_extent(width, height)
        xs = (np.arange(width) + 0.5) / width * 2 * hw - hw
        ys = hh - (np.arange(height) + 0.5) / height * 2 * hh
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)

    def to_dict(self) -> dict:
        out = {"direction": self.direction.tolist(), "view_up": self.view_up.tolist(),
               "focal_point": self.focal_point.tolist(),
               "parallel_scale": self.parallel_scale}
        if self.perspective:
            out.update(projection=self.projection, view_angle=self.view_angle,
                       distance=self.distance)
        return out


def reset_camera_distance(radius, view_angle=DEFAULT_VIEW_ANGLE) -> float:
    """VTK's ``ResetCamera`` distance: the eye at which a sphere of ``radius`` is
    tangent to the vertical opening angle, ``radius / sin(view_angle / 2)``
    (for images at least as wide as high, as VTK)."""
    _, va, _ = _projection("perspective", view_angle, None)
    return float(radius) / float(np.sin(np.radians(va) / 2))
