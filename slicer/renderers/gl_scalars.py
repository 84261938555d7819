"""Scalars-only updates of an uploaded slice stack (a new time step on the same
mesh, ``docs/timeseries.md``): a mixin of :class:`slicer.renderers.gl.Renderer`.

:meth:`ScalarUpdates.upload_scalars` writes the normalised scalars ``t``
(float32, 4 bytes a slice vertex) into a buffer of their own; the next draw
uses a vertex array that reads positions and slab thickness from the stack's
interleaved buffer and ``t`` from that one. Positions, thicknesses and
indices stay on the GPU. Uses the renderer's context only (no moderngl import).
"""

from __future__ import annotations

import numpy as np

from ..errors import RenderError
from .optics import vertex_t


class ScalarUpdates:
    """What :class:`~slicer.renderers.gl.Renderer` adds for scalars-only updates.

    The renderer sets ``_tbo = _split = None``, ``_scalars_apart = False`` and
    ``_n_vertices`` (in ``upload``), and calls :meth:`_release_scalars` with its
    buffers.
    """

    #: The stack buffer's layout without ``t`` (keep in step with :meth:`upload`'s
    #: "2f 1f 1f": x, y, t, ds; "2f 1f 1f 1f" with the eye depth of a perspective
    #: upload), for the composite, corrected-LUT and perspective programs.
    _SPLIT_LAYOUT = {"composite": ("2f 4x 1f", ("in_xy", "in_ds")),
                     "corrected": ("2f 8x", ("in_xy",)),
                     "perspective": ("2f 4x 1f 1f", ("in_xy", "in_ds", "in_eye"))}

    def upload_scalars(self, scalars, tf) -> int:
        """Replace the uploaded stack's scalars and nothing else.

        Positions, slab thickness and indices stay on the GPU; ``t`` (the
        normalised scalar, float32) goes into a buffer of its own, which the
        next :meth:`draw` reads instead of the stack buffer's ``t``. The next
        :meth:`upload` goes back to the stack buffer.

        Parameters
        ----------
        scalars : (v,) float
            New scalars of the uploaded stack's vertices (e.g.
            :meth:`SliceStack.interpolate` of another time step).
        tf : TransferFunction
            With its range set.

        Returns
        -------
        int
            Bytes written to the GPU (the scalars, plus the LUT when ``tf``'s changed).
        """
        self._check()
        if self.vbo is None or not getattr(self, "_n_vertices", 0):
            raise RenderError("upload_scalars needs a stack uploaded first (upload)")
        s = np.asarray(scalars, np.float64)
        if s.shape != (self._n_vertices,):
            raise RenderError(f"upload_scalars got {s.shape[0] if s.ndim else 0} scalars for "
                              f"a stack of {self._n_vertices} vertices")
        with np.errstate(over="ignore"):
            t = vertex_t(_Scalars(s), tf).astype(np.float32)
        if not np.isfinite(t).all():
            raise RenderError(f"{int(np.count_nonzero(~np.isfinite(t)))} scalars are NaN or "
                              "infinite (or beyond float32)")
        nbytes = self._upload_lut(tf)
        if self._tbo is None or self._tbo.size < t.nbytes:
            self._release_scalars()
            self._tbo = self.ctx.buffer(reserve=max(t.nbytes * 5 // 4, 64))
        if t.nbytes:
            self._tbo.write(t.tobytes())
        self._scalars_apart = True
        return nbytes + t.nbytes

    def _split_vao(self, which, prog):
        """The vertex array reading ``t`` from the scalar buffer (made once per buffers)."""
        if self._split is None:
            self._split = {}
        vao = self._split.get(which)
        if vao is None:
            fmt, names = self._SPLIT_LAYOUT[which]
            vao = self._split[which] = self.ctx.vertex_array(
                prog, [(self.vbo, fmt, *names), (self._tbo, "1f", "in_t")],
                index_buffer=self.ibo, index_element_size=4)
        return vao

    def _release_scalars(self):
        for vao in (getattr(self, "_split", None) or {}).values():
            vao.release()
        self._split = None
        tbo = getattr(self, "_tbo", None)
        if tbo is not None:
            tbo.release()
        self._tbo = None
        self._scalars_apart = False


class _Scalars:
    """Scalars alone, as :func:`.optics.vertex_t` reads a stack's."""

    def __init__(self, scalars):
        self.scalars = scalars
