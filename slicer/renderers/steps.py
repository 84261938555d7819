"""Rendering the steps of a time series: slice once, re-interpolate per step.

A welded slice stack keeps, for every slice vertex, the mesh edge it lies on
and its position along it (``edge_ids``, ``weights``), so on a mesh whose
points do not move a new time step is one gather and one lerp over the slice
vertices (:meth:`SliceStack.interpolate`), and the GL renderer uploads only
the new scalars (:meth:`slicer.renderers.gl.Renderer.upload_scalars`). A step
whose points move is sliced afresh. :class:`StepRenderer` does this for one
view; :func:`animate` writes a movie with it. ``docs/timeseries.md``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from ..constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, DEFAULT_OPACITY_MODEL
from ..errors import RenderError, SceneError

#: Transfer-function range modes: the field's range over every step (colours
#: mean the same in every frame), or each step's own range.
RANGE_MODES = ("all", "step")


class StepRenderer:
    """Renders step ``k`` of a series with one slice stack: :meth:`render`.

    Parameters
    ----------
    series : TimeSeries
    view : View
    tf : TransferFunction
        An unset range is resolved by ``range``.
    regions : int, "nyquist", ZRegions or callable, optional
        Default 32. An int or "nyquist" is fitted to each sliced step's points
        (a deforming step's own), a callable ``regions(mesh, view)`` is called
        for them, ZRegions are used as they are.
    field : str, optional
        Default: the series' first field.
    size : (int, int), optional
    renderer : {"auto", "gl", "software"} or Renderer
        ``auto``/``gl``: the process's shared GL renderer (another upload in
        between is noticed and the stack uploaded again).
    range : {"all", "step"}
        How an unset TF range is resolved: over every step, or per step.
    method, clip, backend, background, opacity_model, corrected_lut, blending
        As for :func:`slicer.render` (``shade`` is not taken: each step would
        need its own gradients).
    lod : float or str, optional
        Decimate the stack once (:func:`lod.apply_lod`); the decimated stack
        re-interpolates the same way (its vertices keep their edges and weights).
    bricks : "auto", 0 or int, optional
        Every step's slicing (:func:`slicer.slicing.slice_mesh`'s ``bricks``; None:
        the setting in force when it is made). Steps that share the points and
        tets share the bricks (built once).
    """

    def __init__(self, series, view, tf, regions=None, *, field=None, size=None,
                 renderer="auto", range="all", method="zregion", clip=None, backend="numpy",
                 background=DEFAULT_BACKGROUND, opacity_model=DEFAULT_OPACITY_MODEL,
                 corrected_lut=False, lod=None, bricks=None, blending="composite"):
        if range not in RANGE_MODES:
            raise SceneError(f"transfer.range must be 'auto', [lo, hi] or 'step', got "
                             f"{range!r}")
        self.series, self.view = series, view
        self.field = series.mesh.field_name(field) if series.mesh.fields else None
        self.regions = 32 if regions is None else regions
        self.size = tuple(size) if size is not None else DEFAULT_IMAGE_SIZE
        self.range_mode = range
        self.tf = tf
        from ..slicing.bricked import check_bricks, current_bricks
        # the bricks setting of its making: steps are sliced later, outside render()
        self.slice_kw = {"method": method or "zregion", "clip": clip, "backend": backend,
                         "bricks": check_bricks(current_bricks() if bricks is None
                                                else bricks)}
        from .blending import check_blending
        self.draw_kw = {"background": background, "opacity_model": opacity_model or
                        DEFAULT_OPACITY_MODEL, "blending": check_blending(blending)}
        self.corrected_lut = corrected_lut
        self.lod = lod
        from .protocol import drawer
        self.drawer = drawer(renderer, self.size)
        self._base = None     # (stack, a, b, w, 1 - w, part) of the step-0 geometry
        self.deforming = False
        #: Bytes the steps' reads took (a store's decoded chunks, else the values read).
        self.bytes_read = 0

    # ----------------------------------------------------------- frames
    def tf_for(self, k, values=None):
        """The transfer function of step ``k``, its range resolved."""
        if self.range_mode == "step":
            v = self.series.values(k, self.field) if values is None else values
            v = v[self.series.mesh.used_points]
            return self.tf.with_range(float(v.min()), float(v.max()))
        if self.tf.range is not None:
            return self.tf
        if self.field is None:
            return self.tf.with_range(0.0, 1.0)
        return self.tf.with_range(*self.series.field_range(self.field))

    def render(self, k, view=None):
        """Render step ``k``: re-interpolate the stack (a static step) or slice
        afresh (the first step, a deforming step, a new ``view``).

        Parameters
        ----------
        k : int
            Step index (validated: out of range is a MeshError naming the series).
        view : View, optional
            Render from this view from now on (the stack is sliced again).

        Returns
        -------
        RenderResult
            ``seconds``: ``read``, ``slice``, ``interpolate``, ``upload``,
            ``draw``, ``readback``, ``total``; ``meta``: ``step``, ``time``,
            ``path`` (``"slice"`` or ``"reinterpolate"``), ``moves`` (the step
            deforms), ``uploaded_bytes``, ``stack``, ``tf``, ``view``.
        """
        t0 = time.perf_counter()
        if view is not None and view is not self.view:
            self.view, self._base = view, None
        k = self.series.index(k)
        moves = self.series.moves(k)
        b0 = self._bytes()
        # a store's step is read at the stack's points only (the chunks holding them)
        part = self._base is not None and not moves and self.field is not None \
            and self._base[5] is not None and self.range_mode != "step"
        if part:
            need, ia, ib = self._base[5]
            values = self.series.values_at(k, self.field, need)
        else:
            values = self.series.values(k, self.field) if self.field else None
        self._count(b0, values)
        tf = self.tf_for(k, values)
        t_read = time.perf_counter() - t0
        if moves:
            self.deforming = True
            return self._fresh(k, tf, t_read, t0)
        if self._base is None:
            return self._fresh(k, tf, t_read, t0)
        t1 = time.perf_counter()
        stack, a, b, w, omw, _ = self._base
        if part:
            a, b = ia, ib
        scalars = omw * values[a] + w * values[b] if values is not None \
            else np.zeros(stack.n_vertices)
        t2 = time.perf_counter()
        res, nbytes, up = self.drawer.redraw(stack, scalars, self.field, self._frame(tf))
        sec = dict(res.seconds, read=t_read, slice=0.0, interpolate=t2 - t1, upload=up)
        sec["total"] = time.perf_counter() - t0
        return _with(res, sec, step=k, time=float(self.series.times[k]), path="reinterpolate",
                     moves=False, uploaded_bytes=nbytes, stack=stack, tf=tf, view=self.view)

    def _bytes(self):
        store = getattr(self.series, "store", None)
        return None if store is None else store.bytes_read

    def _count(self, before, values):
        """Add the bytes a step's read took: a store's decoded chunks, else the values."""
        if before is not None:
            self.bytes_read += self.series.store.bytes_read - before
        elif values is not None:
            self.bytes_read += int(np.asarray(values).nbytes)

    def _frame(self, tf):
        """What the drawer reads: this view, ``tf``, the image and the LUT choice."""
        from .protocol import draw_spec
        return draw_spec(self.view, tf, corrected_lut=self.corrected_lut, **self.draw_kw)

    @classmethod
    def from_frame(cls, frame, *, range="all", series=None) -> "StepRenderer":
        """The step renderer of a resolved :class:`~slicer.pipeline.frame.Frame` of a
        series (its view, TF, planes, image and execution); ``series``: the
        series to step through (default the frame's)."""
        series = frame.source.series if series is None else series
        mesh = frame.source.mesh
        if series is None and getattr(mesh, "lazy_store", False) and mesh.store.n_steps > 1:
            series = mesh.store.load_series(frame.field)   # a store's steps
        if series is None:
            raise SceneError(f"{frame.scene.source} is not a time series")
        regions = frame.scene.make_regions if not frame.planes.explicit else frame.regions
        ex = frame.execution
        if frame.image.lighting is not None:
            from ..errors import RenderError
            raise RenderError("shade=True is not taken by a series' step renderer (each step "
                              "has its own gradients): render each step")
        return cls(series, frame.view, frame.tf, regions, field=frame.field,
                   size=frame.image.size, renderer=ex.renderer, range=range,
                   method=frame.method, clip=frame.clip, backend=ex.backend,
                   background=frame.image.background,
                   opacity_model=frame.image.opacity_model, corrected_lut=ex.corrected_lut,
                   lod=frame.lod, bricks=getattr(frame.scene, "bricks", None),
                   blending=frame.image.blending)

    def reslice(self, k):
        """Render step ``k`` from scratch (slice, full upload), for comparison;
        the stack kept for re-interpolation is not replaced."""
        t0 = time.perf_counter()
        k = self.series.index(k)
        tf = self.tf_for(k)
        return self._fresh(k, tf, time.perf_counter() - t0, t0, keep=False)

    def _fresh(self, k, tf, t_read, t0, keep=True):
        from ..slicing import slice_mesh
        from ..planes.spacing import make_regions
        moves = self.series.moves(k)
        mesh = self.series.mesh_at(k)
        if not moves:
            _share_kernel_mesh(self.series.mesh, mesh)
        t1 = time.perf_counter()
        regions = self.regions
        if callable(regions):  # e.g. a scene's make_regions
            regions = regions(mesh, self.view)
        elif not hasattr(regions, "spacing"):  # an int or "nyquist": fitted to these points
            regions = make_regions(mesh, self.view, regions=regions)
        stack = slice_mesh(mesh, self.view, regions, field=self.field, **self.slice_kw)
        if self.lod is not None:
            from lod import apply_lod
            stack = apply_lod(stack, self.lod)
        t2 = time.perf_counter()
        res = self.drawer.draw_stack(stack, self._frame(tf))
        nbytes = 0 if self.drawer.name == "software" else \
            16 * stack.n_vertices + 12 * stack.n_triangles
        if self.drawer.name == "gl":
            self.drawer.keep(keep and not moves)
        if keep and not moves:
            e = self.series.mesh.edges[stack.edge_ids]
            w = np.asarray(stack.weights, np.float64)
            part = None
            if hasattr(self.series, "values_at"):   # the points the stack's edges end at
                need, inv = np.unique(e.reshape(-1), return_inverse=True)
                inv = inv.reshape(-1, 2)
                part = (need, inv[:, 0], inv[:, 1])
            self._base = (stack, e[:, 0], e[:, 1], w, 1.0 - w, part)
        sec = dict(res.seconds, read=t_read, slice=t2 - t1, interpolate=0.0)
        sec["total"] = time.perf_counter() - t0
        return _with(res, sec, step=k, time=float(self.series.times[k]), path="slice",
                     moves=moves, uploaded_bytes=nbytes, stack=stack, tf=tf, view=self.view)


def _share_kernel_mesh(src, dst):
    from ..slicing import share_kernel_mesh
    share_kernel_mesh(src, dst)


def _with(res, seconds, **meta):
    return res.with_meta(seconds, **meta)


# ------------------------------------------------------------------ movies
def animate(renderer, frames, out, *, fps=10.0, progress=True, reslice=True):
    """Render frames with a :class:`StepRenderer` and write them as a movie
    (:class:`~slicer.renderers.movie.MovieWriter`).

    Parameters
    ----------
    renderer : StepRenderer
    frames : list of (int, View or None)
        The step of each frame and its view (None: the renderer's; a new view,
        as in an orbit, slices afresh).
    out : str
        ``.mp4``, ``.gif`` or a folder for numbered PNGs.
    fps : float
    progress : bool
        A tqdm progress bar on stderr (when it is a terminal).
    reslice : bool
        Time one more frame of the last step from scratch (``seconds["reslice"]``).

    Returns
    -------
    dict
        ``frames``, ``seconds`` (``first``: the first frame; ``per_step``: the
        median frame of the others; ``reslice``; ``encode``: writing the
        movie), ``out``, ``deforming`` (a step moved: every such frame was
        sliced afresh), ``paths`` (how many frames were re-interpolated and
        sliced), ``uploaded_bytes`` (median per frame after the first) and
        ``bytes_read`` (what the frames' steps read: :attr:`StepRenderer.bytes_read`).
    """
    from .movie import MovieWriter
    if not frames:
        raise RenderError("no frames to animate")
    times, uploads, paths, encode = [], [], {"reinterpolate": 0, "slice": 0}, 0.0
    bytes0 = renderer.bytes_read
    it = frames
    if progress:
        from tqdm import tqdm
        it = tqdm(frames, desc="animate", unit="frame", leave=False, disable=None)
    with MovieWriter(out, fps) as writer:
        for k, view in it:
            res = renderer.render(k, view)
            times.append(res.seconds["total"])
            uploads.append(res.meta["uploaded_bytes"])
            paths[res.meta["path"]] += 1
            t = time.perf_counter()
            writer.add(res.image)
            encode += time.perf_counter() - t
        t = time.perf_counter()
    encode += time.perf_counter() - t
    bytes_read = renderer.bytes_read - bytes0
    t_reslice = renderer.reslice(frames[-1][0]).seconds["total"] if reslice else None
    rest = times[1:]
    return {"frames": len(times),
            "seconds": {"first": times[0],
                        "per_step": statistics.median(rest) if rest else None,
                        "reslice": t_reslice, "encode": encode},
            "out": str(out), "deforming": renderer.deforming, "paths": paths,
            "uploaded_bytes": int(statistics.median(uploads[1:] or uploads)),
            "bytes_read": int(bytes_read)}


# ------------------------------------------------------------------ scenes
def scene_mesh(scene, *, data_dir=None, cell_to_point=False):
    """``(mesh, field_range, series)`` of a scene.

    For a time series (:func:`slicer.io.is_series`): the step ``[time]`` names
    (default the first), the field's range over every step (None with
    ``transfer.range = "step"``: then the step's own range applies) and the
    series. For any other source: ``(load_mesh(...), None, None)``; a
    ``[time]`` table is then an error.
    """
    from ..io import is_series, load_mesh, load_series
    if not is_series(scene.source):
        if scene.time_index is not None or scene.time_value is not None:
            what = "--time-index / [time] index" if scene.time_index is not None \
                else "--time / [time] value"
            raise SceneError(f"{what}: {scene.source} is not a time series (it has no steps)")
        return load_mesh(scene.source, field=scene.field, data_dir=data_dir,
                         cell_to_point=cell_to_point,
                         stride=getattr(scene, "stride", None) or 1), None, None
    if (getattr(scene, "stride", None) or 1) > 1:
        raise SceneError(f"--stride / [mesh] stride: {scene.source} is a time series; a stride "
                         "applies to one structured grid")
    series = load_series(scene.source, scene.field, data_dir=data_dir,
                         cell_to_point=cell_to_point)
    mesh = series.mesh_at(series.index(scene.time_index, time=scene.time_value))
    rng = None
    if scene.transfer_range != "step" and mesh.fields:
        rng = series.field_range(scene.field)
    return mesh, rng, series
