"""The interactive viewer: orbit a mesh in the browser or Jupyter, coarse while
moving, refined when still (``docs/viewer.md``).

>>> import slicer
>>> v = slicer.show("default")            # doctest: +SKIP
>>> v.scene, v.image()                    # doctest: +SKIP
>>> v.close()                             # doctest: +SKIP

``slicer view MESH`` is the same from the command line. Parts: trame with
trame-vuetify for the page, trame-rca for streaming frames and input
(:mod:`.page`, :mod:`.http`), a GL thread that slices and draws
(:mod:`.frames`, :mod:`.ladder`), and the progressive-refinement planner
driven by measured costs (:mod:`.scheduler`, :mod:`.costs`).
"""

from __future__ import annotations

import os
import sys
import warnings
from typing import TYPE_CHECKING, Any

from ..errors import SlicerWarning
from .session import DEFAULT_BUDGET_MS, DEFAULT_MAX_TRIANGLES, ViewerOptions

if TYPE_CHECKING:
    from ..model.mesh import TetMesh
    from ..pipeline.scene import Scene
    from .app import Viewer

#: Keyword arguments of :func:`show` that are viewer options, not scene entries.
_OPTION_KEYS = ("host", "port", "budget_ms", "max_triangles", "idle_ms", "token", "slicing")

#: Scene overrides :func:`show` takes (those of ``slicer render``).
_SCENE_KEYS = ("field", "azimuth", "elevation", "regions", "nyquist", "spacing", "size",
               "preset", "color_space", "unit_distance", "background", "clip",
               "opacity_model", "cell_to_point", "data_dir", "projection", "view_angle",
               "time_index", "time", "blending")

_CURRENT: list[Viewer] = []   # the viewer show() opened last (one trame server per process)


def open_viewer(source, *, options=None, **overrides):
    """A :class:`Viewer` of ``source`` (not started): a dataset name, mesh file,
    ``.toml`` scene, :class:`~slicer.Scene` or :class:`~slicer.TetMesh`, with
    scene overrides as in ``slicer render`` (``field``, ``azimuth``,
    ``regions``, ``size``, ``preset``, ``clip``, ``projection``,
    ``time_index`` ...).

    The mesh is loaded here, so a mesh that cannot be read fails before any
    server starts. A time series (:func:`slicer.io.is_series`) shows the
    step the scene names (default the first) with a time slider; the
    transfer function's range is then the field's over every step.
    """
    from ..extras import require_extra
    require_extra("viewer", "the viewer")  # before the mesh loads
    from ..model.mesh import TetMesh
    from ..pipeline.scene import Scene
    from .app import Viewer
    frame = viewer_frame(source, **overrides)
    explicit = overrides.get("regions") is not None or bool(overrides.get("nyquist")) \
        or overrides.get("spacing") is not None
    if isinstance(source, Scene):
        explicit = explicit or _sets_planes(source)
    elif not isinstance(source, TetMesh):
        path = os.fspath(source)
        if path.lower().endswith(".toml") and os.path.isfile(path):
            explicit = explicit or _sets_planes(Scene.load(path))
    scene, mesh, series = frame.scene, frame.mesh, frame.source.series
    if getattr(mesh, "lazy_store", False):      # a store: the viewer holds the whole mesh
        if mesh.store.n_steps > 1:
            series = mesh.store.load_series()
            mesh = series.mesh_at(mesh.step)
        else:
            mesh = mesh.whole()
    if scene.field is None and mesh.fields:
        scene = scene.override(field=next(iter(mesh.fields)))
    quality, delta_e = "nyquist", {}
    if explicit:
        quality = len(frame.regions) if scene.regions != "nyquist" else "nyquist"
    elif scene.quality is not None:       # a ΔE target: the viewer's delta_e quality
        quality, delta_e = "delta_e", {"delta_e": float(scene.quality)}
    extra = {}
    if series is not None:
        extra = dict(series=series, step=series.index(scene.time_index, time=scene.time_value),
                     moving=[series.moves(k) for k in range(series.n_steps)])
    # frames fill the page unless a size was asked for
    return Viewer(mesh, scene, frame.tf, quality=quality, options=options or ViewerOptions(),
                  fill=overrides.get("size") is None, **extra, **delta_e)


def viewer_frame(source, **overrides):
    """The :class:`~slicer.pipeline.frame.Frame` the viewer shows first: :func:`slicer.resolve`
    of ``source`` with the scene ``overrides`` (those of ``slicer render``)."""
    from ..pipeline.frame import resolve
    from ..model.mesh import TetMesh
    from ..pipeline.scene import Scene
    unknown = set(overrides) - set(_SCENE_KEYS)
    if unknown:
        from ..errors import ViewerError
        raise ViewerError(f"unknown option(s): {', '.join(sorted(unknown))}; scene options "
                          f"are {', '.join(_SCENE_KEYS)}, viewer options "
                          f"{', '.join(_OPTION_KEYS)}")
    o = {k: overrides.get(k) for k in _SCENE_KEYS}
    mesh = source if isinstance(source, TetMesh) else None
    scene_entries = _scene_overrides(o)
    from_scene = isinstance(source, Scene) or (
        mesh is None and os.fspath(source).lower().endswith(".toml"))
    if not from_scene:
        from ..constants import ISOMETRIC_DIRECTION, ISOMETRIC_VIEW_UP
        from ..pipeline.frame import scene_of
        base = scene_of(mesh if mesh is not None else source, o["data_dir"], True)
        if base.direction is None and base.view_up is None and base.camera_position is None:
            # a mesh without a registered view: pyvista's isometric camera, not -z
            # (recorded in scene.toml, so slicer render of it still reproduces it)
            scene_entries.update(direction=ISOMETRIC_DIRECTION, view_up=ISOMETRIC_VIEW_UP)
    return resolve(Scene(source=mesh.source) if mesh is not None else source,
                   complete_scene=True, scene=scene_entries, mesh=mesh,
                   data_dir=o["data_dir"], cell_to_point=bool(o["cell_to_point"]),
                   preset=o["preset"], color_space=o["color_space"],
                   unit_distance=o["unit_distance"])


def _sets_planes(scene) -> bool:
    return any(getattr(scene, k) is not None for k in ("regions", "spacing", "bounds"))


def _scene_overrides(o) -> dict:
    """The viewer's scene options as scene entries (sizes and colours parsed)."""
    from ..pipeline.scene import parse_size
    from ..colour.transfer import parse_color
    size, bg = o["size"], o["background"]
    if isinstance(size, str):
        size = parse_size(size)
    if isinstance(bg, str) and "," in bg:
        bg = [float(c) for c in bg.split(",")]
    if bg is not None:
        bg = parse_color(bg)
    return dict(field=o["field"], azimuth=o["azimuth"], elevation=o["elevation"],
                size=tuple(int(x) for x in size) if size is not None else None,
                background=bg,
                clip=tuple(o["clip"]) if o["clip"] else None,
                regions="nyquist" if o["nyquist"] else o["regions"], spacing=o["spacing"],
                opacity_model=o["opacity_model"],
                projection=o["projection"] or ("perspective" if o["view_angle"] else None),
                view_angle=o["view_angle"], time_index=o["time_index"], time_value=o["time"],
                blending=o["blending"])


def show(mesh_or_scene: TetMesh | Scene | str | os.PathLike[str], **overrides: Any) -> Viewer:
    """Show the interactive viewer (inline in Jupyter) and return its handle.

    Parameters
    ----------
    mesh_or_scene : TetMesh, Scene, str or path
        A mesh, a scene, a dataset name, a mesh file or a ``.toml`` scene.
    **overrides
        Scene entries as in ``slicer render`` (``field``, ``azimuth``,
        ``elevation``, ``regions``, ``nyquist``, ``spacing``, ``size``,
        ``preset``, ``color_space``, ``unit_distance``, ``background``,
        ``clip``, ``opacity_model``, ``data_dir``, ``projection``,
        ``view_angle``, ``time_index``, ``time``) and viewer options
        (``budget_ms``, ``max_triangles``, ``host``, ``port``, ``token``:
        None for a random one, ``""`` for none, loopback only).

    Returns
    -------
    Viewer
        ``.scene`` (the current :class:`~slicer.Scene`), ``.image()`` (the
        current still image, (h, w, 3) uint8), ``.url`` (with ``?token=``),
        ``.token``, ``.endpoint(name)``, ``.iframe_src``, ``.close()``. One
        viewer runs per process: showing another closes this one.
    """
    opts = {k: overrides.pop(k) for k in list(overrides) if k in _OPTION_KEYS}
    options = ViewerOptions(**opts)
    if options.host not in ("127.0.0.1", "localhost", "::1"):
        warnings.warn(f"the viewer listens on {options.host}: anyone who can reach port "
                      f"{options.port or '(chosen)'} there can drive it",
                      SlicerWarning, stacklevel=2)
    if options.token == "":
        warnings.warn("token='': no token; any program on this machine can drive the viewer",
                      SlicerWarning, stacklevel=2)
    viewer = open_viewer(mesh_or_scene, options=options, **overrides)
    while _CURRENT:
        _CURRENT.pop().close()
    viewer.start()
    _CURRENT.append(viewer)
    if _in_ipython():
        from IPython.display import display
        display(viewer)
    return viewer


def _in_ipython():
    ip = sys.modules.get("IPython")
    if ip is None:
        return False
    try:
        shell = ip.get_ipython()
    except AttributeError:  # pragma: no cover
        return False
    return shell is not None and type(shell).__name__ != "TerminalInteractiveShell"


def __getattr__(name):  # Viewer without importing trame at ``import slicer``
    if name == "Viewer":
        from .app import Viewer
        return Viewer
    raise AttributeError(name)


__all__ = ["show", "open_viewer", "viewer_frame", "Viewer", "ViewerOptions", "DEFAULT_BUDGET_MS",
           "DEFAULT_MAX_TRIANGLES"]
