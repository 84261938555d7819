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
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

from .session import DEFAULT_BUDGET_MS, DEFAULT_MAX_TRIANGLES, ViewerOptions

if TYPE_CHECKING:
    from ..mesh import TetMesh
    from ..scene import Scene
    from .app import Viewer

#: Keyword arguments of :func:`show` that are viewer options, not scene entries.
_OPTION_KEYS = ("host", "port", "budget_ms", "max_triangles", "idle_ms")

#: Scene overrides :func:`show` takes (those of ``slicer render``).
_SCENE_KEYS = ("field", "azimuth", "elevation", "regions", "nyquist", "spacing", "size",
               "preset", "color_space", "unit_distance", "background", "clip",
               "opacity_model", "cell_to_point", "data_dir", "projection", "view_angle",
               "time_index", "time")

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
    from ..cli.render import build_scene, transfer_for
    from ..mesh import TetMesh
    from ..series import scene_mesh
    from ..scene import Scene
    from .app import Viewer
    unknown = set(overrides) - set(_SCENE_KEYS)
    if unknown:
        from ..errors import ViewerError
        raise ViewerError(f"unknown option(s): {', '.join(sorted(unknown))}; scene options "
                          f"are {', '.join(_SCENE_KEYS)}, viewer options "
                          f"{', '.join(_OPTION_KEYS)}")
    args = SimpleNamespace(**{k: overrides.get(k) for k in _SCENE_KEYS})
    args.nyquist = bool(overrides.get("nyquist"))
    args.cell_to_point = bool(overrides.get("cell_to_point"))
    args.method = None
    if isinstance(args.size, (tuple, list)):
        args.size = f"{int(args.size[0])}x{int(args.size[1])}"
    if isinstance(args.background, (tuple, list)):
        args.background = ",".join(str(float(c)) for c in args.background)
    explicit = args.regions is not None or args.nyquist or args.spacing is not None
    if isinstance(source, TetMesh):
        mesh = source
        args.mesh = "arrays"
        scene = _override(Scene(source=mesh.source), args)
    elif isinstance(source, Scene):
        explicit = explicit or any(getattr(source, k) is not None
                                   for k in ("regions", "spacing", "bounds"))
        scene = _override(source, args)
        mesh = None
    else:
        args.mesh = os.fspath(source)
        if args.mesh.lower().endswith(".toml") and os.path.isfile(args.mesh):
            s = Scene.load(args.mesh)
            explicit = explicit or any(getattr(s, k) is not None
                                       for k in ("regions", "spacing", "bounds"))
        scene = build_scene(args)
        mesh = None
    series = series_range = None
    if mesh is None:
        mesh, series_range, series = scene_mesh(scene, data_dir=args.data_dir,
                                                cell_to_point=args.cell_to_point)
    if scene.field is None and mesh.fields:
        scene = scene.override(field=next(iter(mesh.fields)))
    scene, tf = transfer_for(scene, mesh, args, series_range)
    quality = "nyquist"
    if explicit:
        view = scene.make_view(mesh)
        quality = len(scene.make_regions(mesh, view)) if scene.regions != "nyquist" \
            else "nyquist"
    extra = {}
    if series is not None:
        extra = dict(series=series, step=series.index(scene.time_index, time=scene.time_value),
                     moving=[series.moves(k) for k in range(series.n_steps)])
    return Viewer(mesh, scene, tf, quality=quality, options=options or ViewerOptions(),
                  **extra)


def _override(scene, args):
    from ..cli._common import parse_background
    from ..scene import parse_size
    regions = "nyquist" if args.nyquist else args.regions
    return scene.override(field=args.field, azimuth=args.azimuth, elevation=args.elevation,
                          size=parse_size(args.size) if args.size is not None else None,
                          background=parse_background(args.background),
                          clip=tuple(args.clip) if args.clip else None, regions=regions,
                          spacing=args.spacing, opacity_model=args.opacity_model,
                          projection=args.projection or ("perspective" if args.view_angle
                                                         else None),
                          view_angle=args.view_angle, time_index=args.time_index,
                          time_value=args.time)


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
        (``budget_ms``, ``max_triangles``, ``host``, ``port``).

    Returns
    -------
    Viewer
        ``.scene`` (the current :class:`~slicer.Scene`), ``.image()`` (the
        current still image, (h, w, 3) uint8), ``.url``, ``.close()``. One
        viewer runs per process: showing another closes this one.
    """
    opts = {k: overrides.pop(k) for k in list(overrides) if k in _OPTION_KEYS}
    options = ViewerOptions(**opts)
    if options.host not in ("127.0.0.1", "localhost", "::1"):
        warnings.warn(f"the viewer listens on {options.host}: anyone who can reach port "
                      f"{options.port or '(chosen)'} there can drive it", stacklevel=2)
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


__all__ = ["show", "open_viewer", "Viewer", "ViewerOptions", "DEFAULT_BUDGET_MS",
           "DEFAULT_MAX_TRIANGLES"]
