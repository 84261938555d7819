"""What every renderer returns: :class:`RenderResult`."""

from __future__ import annotations

from dataclasses import dataclass, field as dc_field

import numpy as np

from ..constants import DEFAULT_BACKGROUND
from ..images import over_background, png_bytes, save_png


@dataclass(frozen=True)
class RenderResult:
    """A rendered image; shows itself in Jupyter (``_repr_png_``).

    Attributes
    ----------
    rgba : (h, w, 4) float
        Premultiplied colour and accumulated opacity, composited over a
        transparent black background; row 0 is the top of the image.
    background : (3,) float
        sRGB-encoded background colour the :attr:`image` is composited over.
    seconds : dict
        Stage timings: ``slice``, ``upload``, ``draw``, ``readback``, ``total``.
    n_planes, n_triangles : int
    meta : dict
        ``renderer`` (``gl``, ``software`` or ``reference``) and what the
        renderer adds (the ``stack``, ``tf`` and ``view`` used, ...).
    """

    rgba: np.ndarray
    background: tuple = DEFAULT_BACKGROUND
    seconds: dict = dc_field(default_factory=dict)
    n_planes: int = 0
    n_triangles: int = 0
    meta: dict = dc_field(default_factory=dict, compare=False)

    @property
    def alpha(self) -> np.ndarray:
        """(h, w) float: accumulated opacity."""
        return self.rgba[..., 3]

    @property
    def image(self) -> np.ndarray:
        """(h, w, 3) float: colour over the background, sRGB-encoded values."""
        return over_background(self.rgba, self.background)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)."""
        return self.rgba.shape[1], self.rgba.shape[0]

    def save(self, path, *, legend: bool | None = None) -> str:
        """Write :attr:`image` as an 8-bit RGB PNG (atomically); returns the path.

        ``legend`` appends a colour legend on the right (:meth:`with_legend`);
        None: when the frame asked for one (scene ``[image] legend = true``,
        ``meta["legend"]``). The image's own pixels are the same either way.
        """
        if legend is None:
            legend = bool(self.meta.get("legend"))
        return save_png(path, self.with_legend() if legend else self.image)

    def _repr_png_(self) -> bytes:
        return png_bytes(self.image)

    def with_legend(self, *, field=None, units=None) -> np.ndarray:
        """(h, w + legend, 3) float: :attr:`image` with a colour legend on the right
        (field name and units, range and ticks, the opacity curve; needs ``meta["tf"]``;
        ``units`` default ``meta["units"]``: the scene's ``[mesh] units`` or the file's)."""
        from ..errors import RenderError
        from .legend import with_legend
        tf = self.meta.get("tf")
        if tf is None or tf.range is None:
            raise RenderError("a legend needs the transfer function the image was rendered with")
        return with_legend(self.image, tf, field=field or self._field(),
                           units=units or self.meta.get("units"), background=self.background)

    def save_with_legend(self, path, *, field=None, units=None) -> str:
        """Write :meth:`with_legend` as an 8-bit RGB PNG (atomically); returns the path."""
        return save_png(path, self.with_legend(field=field, units=units))

    def figure(self, legend=True, title=None, *, units=None):
        """A matplotlib Figure for a paper: the image, a colour bar (``legend``) and the
        planes, ΔE (when known) and time in the title (or ``title``)."""
        from .legend import figure
        return figure(self, legend=legend, title=title, units=units)

    def plot(self, legend=True, title=None, *, units=None):
        """Show :meth:`figure` (inline in Jupyter, a window elsewhere); returns it."""
        import matplotlib.pyplot as plt
        from .legend import figure
        fig = figure(self, legend=legend, title=title, units=units, pyplot=True)
        plt.show()
        return fig

    def _field(self):
        if self.meta.get("field") is not None:
            return self.meta["field"]
        stack = self.meta.get("stack")
        return getattr(stack, "field", None)

    def to_pyvista_texture(self):
        """:attr:`image` as a ``pyvista.Texture`` (8-bit), for :meth:`image_plane`."""
        from ..io.interop import texture
        return texture(self.image)

    def image_plane(self, view=None):
        """A ``pyvista.PolyData`` rectangle on the focal plane of ``view`` (default
        the view it was rendered with, ``meta["view"]``) that the image covers,
        with texture coordinates: ``pl.add_mesh(r.image_plane(),
        texture=r.to_pyvista_texture())`` puts the image into a pyvista scene
        where the volume is (exactly so for a parallel view seen by the same camera)."""
        from ..io.interop import image_plane
        view = self.meta.get("view") if view is None else view
        if view is None:
            from ..errors import RenderError
            raise RenderError("image_plane needs the view the image was rendered with")
        return image_plane(view, self.size)

    def with_meta(self, seconds=None, **meta) -> "RenderResult":
        """This result with ``meta`` entries merged (and ``seconds`` replaced when
        given): how every renderer adds what it knows to a result."""
        return RenderResult(self.rgba, self.background,
                            self.seconds if seconds is None else seconds, self.n_planes,
                            self.n_triangles, dict(self.meta, **meta))

    def with_slicing(self, seconds, **meta) -> "RenderResult":
        """This result with ``seconds`` of slicing added (``slice`` and ``total``)
        and ``meta`` entries merged."""
        sec = dict(self.seconds, slice=seconds, total=self.seconds.get("total", 0.0) + seconds)
        return self.with_meta(sec, **meta)
