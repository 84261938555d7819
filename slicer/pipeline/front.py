"""The front door: :func:`render`, the one obvious call, and :func:`resolve_parts`.

Both resolve a :class:`~slicer.pipeline.frame.Frame` through
:func:`slicer.pipeline.frame.resolve`; :func:`render` draws it with
:func:`slicer.pipeline.frame.render_frame`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

from ..renderers.result import RenderResult

if TYPE_CHECKING:
    from ..colour.transfer import TransferFunction
    from ..model.view import View

__all__ = ["render", "resolve_parts"]


def render(source: Any, view: View | None = None, tf: TransferFunction | None = None, *,
           regions: int | str | Any = None,
           size: tuple[int, int] | None = None, field: str | None = None,
           clip: tuple[float, float] | None = None,
           method: Literal["zregion", "yagel", "brute"] | None = None,
           background: tuple | str | None = None,
           opacity_model: Literal["exponential", "vtk-image"] | None = None,
           renderer: Literal["auto", "gl", "software"] | Any = "auto",
           slicing: Literal["cpu", "gpu"] = "cpu", backend: Literal["numpy", "jax"] = "numpy",
           corrected_lut: bool = False, lod: float | str | dict | Any = None,
           data_dir: str | None = None, quality: float | None = None,
           quality_p95: float | None = None, max_planes: int | None = None,
           adaptive: bool = False, memory_budget: int | str | None = None,
           stream: bool | None = None, scheduler: str | Any = None, workers: int | None = None,
           slabs: int | list | None = None, bricks: int | str | None = None,
           blending: Literal["composite", "maximum", "minimum", "average", "additive"]
           | None = None, shade: bool | None = None, ambient: float | None = None,
           diffuse: float | None = None, specular: float | None = None,
           specular_power: float | None = None, gradient_opacity: float | None = None,
           **pyvista: Any) -> RenderResult:
    """Render a mesh, a dataset, a scene or a slice stack: the one obvious call.

    Parameters
    ----------
    source : TetMesh, str, path, Scene, SliceStack or pyvista dataset
        A mesh; a dataset name (``"default"``, ``"spx"``, ...) or a mesh file
        (anything :func:`slicer.load_mesh` reads); a scene (a :class:`Scene`
        or a ``.toml`` file); or a stack already sliced (then ``view`` is the
        view it was sliced with).
    view : View, optional
        Default: the scene's or the dataset's registered view, else
        :meth:`View.default`.
    tf : TransferFunction or str, optional
        A transfer function or a preset name (``"viridis"``, ``"coolwarm"``, ...);
        default: the scene's or dataset's, else viridis. An unset range becomes
        the field's range.
    regions : int, "nyquist" or ZRegions, optional
        The z-regions (one plane each). Default: the scene's, else 32.
    size : (int, int), optional
        (width, height); default the scene's, else 512 x 512.
    field : str, optional
        Point field to render (default: the scene's, else the mesh's first).
    clip : (near, far), optional
        Slice only the planes with view depth in ``[near, far]`` (a perspective
        view also stops at its near plane, :meth:`View.clip_range`).
    method : {"zregion", "yagel", "brute"}; opacity_model : {"exponential", "vtk-image"}
    background : (3,) float or str, optional
        sRGB-encoded values, ``"#rrggbb"`` or a CSS name (default black).
    renderer : {"auto", "gl", "software"} or Renderer
        ``auto``: OpenGL when a context can be made, else the software
        compositor (keep images small then). A :class:`~.gl.Renderer` is used
        as it is (resized to ``size``).
    slicing : {"cpu", "gpu"}; backend : {"numpy", "jax"}
        Where slices are computed (``gpu``: a geometry shader; OpenGL only);
        the CPU slicing kernel.
    corrected_lut : bool
        Fold the opacity correction into the LUT when the spacing is uniform
        (GL, CPU slicing): faster draws, within 2e-5 of the exact classification.
    lod : float, str, dict or lod.LevelSpec, optional
        Decimate the slices first (a reduction in [0, 1), a level name, or
        ``{"level": ..., "outline": bound}``); its time is ``seconds["lod"]``.
        The decimation of a mesh's whole stack is kept for renders that keep
        the view (another ``tf`` or ``clip``: the clip picks its planes), see
        ``meta["lod"]`` and :mod:`lod.reuse`.
    data_dir : str, optional
        Where dataset names are looked up (default ``$SLICER_DATA``).
    **options
        What :func:`slicer.resolve` also takes (scene entries such as
        ``azimuth``, the spellings ``nyquist=True``, ``budget``, ``time``):
        the :class:`~slicer.pipeline.frame.Frame` is resolved there and drawn by
        :func:`slicer.pipeline.frame.renderer_for`'s renderer.
    quality, quality_p95 : float, optional
        Instead of ``regions``: the plane count predicted to give a mean (95th
        percentile) CIEDE2000 of at most this against the exact image, from
        pilot renders that the final image reuses (:mod:`slicer.planes.quality`;
        default: the scene's ``[slicing] quality``). ``seconds["pilot"]`` is
        their time, ``meta["quality"]`` the prediction.
    max_planes : int, optional
        Ceiling of a quality target (the memory budget is always one); when it
        binds, ``meta["quality"]["message"]`` says so.
    adaptive : bool
        Quality targets only: adaptive plane spacing (:mod:`slicer.planes.adaptive`).
    blending : {"composite", "maximum", "minimum", "average", "additive"}, optional
        pyvista's ``blending`` (default: the scene's ``[transfer] blending``, else
        composite); ``docs/optics.md`` section 8 says what each mode produces.
    shade, ambient, diffuse, specular, specular_power : optional
        pyvista's Phong shading (defaults False, 0.0, 0.7, 0.2, 10; the scene's
        ``[light]``), with the exact gradient of each tet and a headlight;
        ``gradient_opacity`` scales the opacity by ``min(1, |grad t| / G)``
        (:mod:`.blending`, ``docs/optics.md`` section 9).
    **pyvista
        ``pyvista.Plotter.add_volume``'s arguments with pyvista's meaning:
        ``scalars`` (= ``field``), ``clim``, ``cmap``, ``n_colors``, ``opacity``,
        ``opacity_unit_distance`` (= the TF's ``unit_distance``), ``window_size``
        (= ``size``), and the plotter's ``camera_position`` and
        ``parallel_projection`` (:mod:`slicer.pipeline.conventions`, ``docs/pyvista.md``).
    memory_budget : int, str or None
        Bytes a window of a streamed frame may use (``"2GB"``; None or
        ``"auto"``: :func:`.stream.memory_budget`). CPU slicing streams
        (:mod:`.stream`: windows of planes sliced, composited and freed back to
        front, the same image bit for bit) when the whole stack would not fit
        it; ``meta["streamed"]`` and ``meta["windows"]`` say so.
    stream : bool, optional
        Force streaming on (True) or off (False).
    scheduler, workers, slabs : optional
        Render the frame on Dask workers (:mod:`slicer.distributed`): slabs of
        planes apart, composited with ``over`` on the workers. ``scheduler``:
        ``"local"`` (a LocalCluster of ``workers`` processes), an address or a
        ``distributed.Client``; ``workers=0``: the slabs in this process;
        ``slabs``: how many (default the workers) or their plane ranges.
        ``meta["distributed"]``, ``workers``, ``slabs``, ``bytes_moved``;
        ``seconds`` adds ``load`` and ``composite``.
    bricks : "auto", 0 or int, optional
        Two-level z-regions (:mod:`slicer.slicing.bricked`): 0 slices flat, N
        opens only the bricks of N tets that a plane meets; the same image.

    Returns
    -------
    RenderResult
        ``image``, ``rgba``, ``seconds`` (``slice``, ``upload``, ``draw``,
        ``readback``, ``total``), ``save(path)``; ``meta`` holds the ``stack``,
        ``tf``, ``view``, ``regions`` and ``scene`` used. It shows itself in Jupyter.
    """
    from .frame import resolve as resolve_frame
    from .frame import render_frame
    frame = resolve_frame(source, view, tf, regions=regions, size=size, field=field, clip=clip,
                          method=method, background=background, opacity_model=opacity_model,
                          renderer=renderer, slicing=slicing, backend=backend,
                          corrected_lut=corrected_lut, lod=lod, data_dir=data_dir,
                          quality=quality, quality_p95=quality_p95, max_planes=max_planes,
                          adaptive=adaptive, memory_budget=memory_budget, stream=stream,
                          scheduler=scheduler, workers=workers, slabs=slabs, bricks=bricks,
                          blending=blending, shade=shade, ambient=ambient, diffuse=diffuse,
                          specular=specular, specular_power=specular_power,
                          gradient_opacity=gradient_opacity, **pyvista)
    return render_frame(frame)


def resolve_parts(source, view=None, tf=None, *, regions=None, field=None, data_dir=None,
            pyvista=None):
    """What :func:`render` renders: ``(scene, mesh, view, tf, regions)`` of
    :func:`slicer.pipeline.frame.resolve`'s :class:`~slicer.pipeline.frame.Frame`.

    ``source`` is resolved to a scene (a dataset name to its registered scene,
    a ``.toml`` path to the file's, a mesh or path to a bare one) and the mesh
    is loaded; the explicit arguments win over the scene's entries, and
    ``pyvista`` (a dict of pyvista's arguments, or
    :func:`slicer.pipeline.conventions.pyvista_arguments`' result) over both. A time
    series gives the step of the scene's ``[time]`` table and, unless
    ``transfer.range = "step"``, a TF range over every step.
    """
    from .frame import resolve as resolve_frame
    pv = pyvista
    if pv is not None and not isinstance(pv, dict):   # a PyvistaArgs
        from dataclasses import asdict
        pv = {k: v for k, v in asdict(pv).items() if v is not None}
    f = resolve_frame(source, view, tf, regions=regions, field=field, data_dir=data_dir,
                      **(pv or {}))
    regions = f.regions if f.regions is not None else f.scene.make_regions(f.mesh, f.view)
    return f.scene, f.mesh, f.view, f.tf, regions

