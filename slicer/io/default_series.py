"""The ``default-series`` dataset: the embedded mesh with an analytic
travelling field, generated on first use (nothing is downloaded or written).

A warm pulse travels along the 270-degree sector from one end to the other
while a spiral pattern turns about the axis; a thin layer on the inner wall
stays put. Values lie in [0, 1] at every step (the bound is analytic), so one
transfer function fits the whole series. Each step is computed when it is
asked for, in a few milliseconds. See ``docs/timeseries.md``.
"""

from __future__ import annotations

import numpy as np

#: Steps of the registered series and the time between them.
DEFAULT_SERIES_STEPS = 50
DEFAULT_SERIES_DT = 0.1


def travelling_field(points, t, duration):
    """``(n,)`` float64 in [0, 1]: the field at time ``t`` of a series lasting ``duration``.

    Parameters
    ----------
    points : (n, 3) float
    t, duration : float
    """
    x, y, z = np.asarray(points, np.float64).T
    r = np.hypot(x, y)
    theta = np.mod(np.arctan2(y, x), 2.0 * np.pi)   # 0 .. 1.5 pi on the sector
    phase = t / duration if duration > 0 else 0.0
    centre = (0.1 + 1.3 * phase) * np.pi            # the pulse: from one end to the other
    pulse = np.exp(-((theta - centre) / 0.45) ** 2 - ((r - 0.75) / 0.18) ** 2 - (z / 0.3) ** 2)
    spiral = 0.5 + 0.5 * np.sin(4.0 * theta + 10.0 * (r - 0.5) - 2.0 * np.pi * 2.0 * phase)
    layer = np.exp(-(r - 0.5) / 0.03)
    return (pulse + 0.6 * spiral * np.exp(-6.0 * z ** 2) + 0.25 * layer) / 1.85


def default_series(n_steps=DEFAULT_SERIES_STEPS, dt=DEFAULT_SERIES_DT):
    """The ``default-series`` :class:`~slicer.io.timeseries.TimeSeries`.

    Parameters
    ----------
    n_steps : int
        Steps (default 50), at times ``0, dt, 2 dt, ...``.
    dt : float
    """
    from ..errors import DatasetError
    from .default_mesh import default_mesh
    from .timeseries import TimeSeries
    if isinstance(n_steps, bool) or not float(n_steps).is_integer() or n_steps < 1:
        raise DatasetError(f"default-series: n_steps must be a positive integer, got "
                           f"{n_steps!r}")
    if not np.isfinite(dt) or dt <= 0:
        raise DatasetError(f"default-series: dt must be positive, got {dt!r}")
    mesh = default_mesh()
    times = np.arange(int(n_steps)) * float(dt)
    duration = float(times[-1])
    pts = mesh.points
    return TimeSeries.from_function(
        mesh, times, lambda k: {"scalar": travelling_field(pts, times[k], duration)},
        source="default-series")
