"""The viewer: a trame server on its own event-loop thread, a GL thread, a planner.

:class:`Viewer` ties the parts together: the page (:mod:`.page`) with its
trame-rca area, whose interaction events move the :class:`~.camera.Camera`;
the controls, whose changes make a new :class:`~.session.Request`; the
:class:`~.scheduler.Planner`, asked for the next job whenever something
changes or a timer expires; the :class:`~.glthread.GLThread` that runs it; and
the push of each encoded frame to every connected page. ``docs/viewer.md``
tells the whole story.
"""

from __future__ import annotations

import asyncio
import logging
import os
import secrets
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

from ..errors import SlicerError
from ..planes.spacing import depth_range
from .camera import BadEvent, Camera, check_event
from .controls import CAMERA_KEYS, LOOK_KEYS, TIME_KEYS, VIEW_KEYS, make_request
from .costs import LinearCost
from .frames import Cancelled, FrameMaker
from .glthread import GLThread
from .overlay import PLAY_KEYS, PageState
from .page import AREA, build
from .rca import RcaScheduler, Source, checked_adapter, encode, no_argv
from .scheduler import Planner, Result
from .session import DEFAULT_DELTA_E, DEFAULT_PLAY_RATE, LOD_CHOICES, MAX_FRAME_PIXELS, \
    QUALITIES, ViewerError, ViewerOptions, clip_fractions, frame_size, hex_color, scene_for

log = logging.getLogger("slicer.viewer")


class Viewer(PageState):
    """An interactive viewer of one mesh.

    Parameters
    ----------
    mesh : TetMesh
    scene : Scene
        The starting scene (view, transfer function, image size, clip ...),
        resolved against ``mesh``.
    tf : TransferFunction
        The starting transfer function (range set).
    quality : "nyquist", "adaptive", "delta_e" or int
        The still target.
    delta_e : float, optional
        The mean CIEDE2000 target of the ``delta_e`` quality.
    options : ViewerOptions
    extra_controls : sequence of callables, optional
        Added to the controls drawer (see :func:`.page.build`).
    series : TimeSeries, optional
        The series ``mesh`` is a step of: the page gets a time slider.
    step : int, optional
        The step ``mesh`` is (default 0).
    moving : sequence of bool, optional
        Which steps deform (``series.moves(k)``; default: read here).
    fill : bool, optional
        Frames fill the page's view area and follow its resizes (its size
        times devicePixelRatio, capped at :data:`~.session.MAX_FRAME_PIXELS`);
        False (the default here): they keep the scene's image size.
    """

    def __init__(self, mesh, scene, tf, *, quality="nyquist", options=None,
                 extra_controls=(), series=None, step=None, moving=None, fill=False,
                 delta_e=DEFAULT_DELTA_E):
        from ..colour.transfer import PRESETS
        self.mesh = mesh
        self.options = options or ViewerOptions()
        #: The launch's token ("" when off): pages and requests must present it.
        self.token = self.options.token if self.options.token is not None \
            else secrets.token_urlsafe(32)
        self.base_scene = scene
        self.base_tf = tf
        self.size = tuple(scene.image_size)
        self.fill = bool(fill)
        home = scene.make_view(mesh)
        self.camera = Camera(home, self.size)
        self.planner = Planner(self.options.budget_ms / 1000.0, pixels=self.size[0] * self.size[1],
                               idle=self.options.idle_ms / 1000.0,
                               slicing=self.options.slicing)
        self.series = series
        self.n_steps = series.n_steps if series is not None else None
        step = (step or 0) if series is not None else None
        # the frame's scene's [slicing] bricks, as render_frame slices with them
        self.maker = FrameMaker(mesh, series=series, step=step,
                                bricks=getattr(scene, "bricks", None))
        if series is not None:
            self.moving = tuple(bool(m) for m in moving) if moving is not None else \
                tuple(series.moves(k) for k in range(series.n_steps))
            self.maker.stack_moves = self.moving[step]
        self.extra_controls = tuple(extra_controls)
        self.fields = list(mesh.fields) or ["(none)"]
        self.presets = ["scene"] + list(PRESETS)
        field = scene.field if scene.field is not None else (list(mesh.fields)[0]
                                                             if mesh.fields else None)
        self.tfs = {}                   # field -> base TF for it
        self.tfs[field] = tf
        z0, z1 = depth_range(mesh, home)
        quality_mode = quality if quality in ("nyquist", "adaptive", "delta_e") else "regions"
        self.controls = {
            "field": field or "(none)", "preset": "scene",
            "range_lo": float(tf.range[0]), "range_hi": float(tf.range[1]),
            "opacity_log": 0.0, "unit_distance": float(tf.unit_distance),
            "quality": quality_mode,
            "regions": int(quality) if quality_mode == "regions" else 64,
            "max_planes": 0, "delta_e": float(delta_e), "lod": "auto",
            "clip": list(clip_fractions(scene.clip, z0, z1)),
            "background": hex_color(scene.image_background),
            "projection": home.projection,
            "blending": scene.blending or "composite",
        }
        if series is not None:
            self.controls["time"] = step
        self.control_keys = VIEW_KEYS + LOOK_KEYS + CAMERA_KEYS + \
            (TIME_KEYS if series is not None else ())
        self.request = self._make_request(self.controls)
        self.loop = None
        self.server = None
        self.layout = None
        self.url = None
        self.port = None
        self.gl = None
        self.cpu = None             # a daemon thread for decimation (not joined at exit)
        self.encoder = ThreadPoolExecutor(1, thread_name_prefix="slicer-encode")
        self._thread = None
        self._ready = threading.Event()
        self._start_error = None
        self._closed = threading.Event()
        self._wake = None
        self._push = None
        self._tasks = []
        self._shown = None          # (job, frame, request) of the last frame pushed
        self._still = None          # (png bytes, scene, image) of the last still frame
        self._still_event = None
        self._stats = {"frames": 0, "dropped_events": 0}
        self._status_numbers = "planes=0 triangles=0 ms=0.0"
        self._displayed = False
        self.play = {"playing": False, "loop": True, "rate": DEFAULT_PLAY_RATE}
        self._play_wake = None
        self._legend_key = None
        self._axes = None

    # ----------------------------------------------------------------- life
    def start(self, timeout=60.0) -> str:
        """Start serving (in background threads); returns the URL.

        Raises
        ------
        ViewerError
            The port is in use, or the server did not start.
        """
        if self._thread is not None:
            return self.url
        self.gl = GLThread()
        self.cpu = GLThread("slicer-lod")
        self._thread = threading.Thread(target=self._serve, name="slicer-viewer", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            self.close()
            raise ViewerError(f"the viewer did not start within {timeout:g} s")
        if self._start_error is not None:
            err = self._start_error
            self.close()
            raise err
        return self.url

    def wait(self, timeout=None) -> bool:
        """Block until the viewer is closed (True) or ``timeout`` passes (False)."""
        return self._closed.wait(timeout)

    def close(self):
        """Stop the server, release every GL object, end the threads (idempotent)."""
        if self._closed.is_set():
            return
        loop = self.loop
        if loop is not None and self.server is not None and self._start_error is None \
                and loop.is_running():
            fut = asyncio.run_coroutine_threadsafe(self._stop(), loop)
            try:
                fut.result(30)
            except Exception as exc:  # still end the rest
                log.warning("slicer view: stopping the server: %s", exc)
        if self._thread is not None:
            self._thread.join(30)
        if self.gl is not None:
            self.gl.stop(self.maker.release)
        if self.cpu is not None:          # a decimation may be running: do not wait
            self.cpu.stop(timeout=0.5)
        self.encoder.shutdown(wait=True, cancel_futures=True)
        self._closed.set()

    async def _stop(self):
        for t in self._tasks:
            t.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        await self.server.stop()

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------ results
    @property
    def scene(self):
        """The current :class:`~slicer.pipeline.scene.Scene` (that of the frame shown;
        ``slicer render`` of it reproduces the still image)."""
        shown = self._shown
        if shown is None:
            return scene_for(self.base_scene, self.request, None)
        job, frame, request = shown
        return scene_for(self.base_scene, request, frame.ladder, bounds=frame.bounds)

    def image(self, timeout=60.0):
        """(h, w, 3) uint8: the current still image (waits for it up to ``timeout`` s)."""
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            still = self._still
            if still is not None and self.planner.state(time.monotonic()) == "still":
                return still[2]
            if self._closed.is_set():
                break
            time.sleep(0.02)
        if self._still is not None:
            return self._still[2]
        raise ViewerError(f"no still image within {timeout:g} s")

    def stats(self) -> dict:
        """Counters: frames pushed, malformed events and size reports dropped."""
        return dict(self._stats)

    def endpoint(self, name) -> str:
        """The URL of ``name`` (``"scene.toml"``, ``"image.png"``), token included."""
        from .http import endpoint
        return endpoint(self.url, name)

    @property
    def iframe_src(self):
        """The ``src`` of the inline iframe (None before the server is ready)."""
        if self.layout is None or self.port is None:
            return None
        self.layout.iframe_base_url = f"http://{self._url_host()}"
        return self.layout.iframe_builder(self.layout)["src"]

    def _with_token(self, base, layout):
        """trame's iframe builder ``base``, with the token in ``src``: as the
        query (the cookie), as wslink's secret, and, for the default builder
        (the page on this server's own port), in the websocket's URL."""
        from trame_client.ui.core import iframe_url_builder_default

        from .http import page_path, token_query
        attrs = dict(base(layout))
        if self.token:
            src = attrs["src"]
            extra = token_query(self.token)
            if base is iframe_url_builder_default:
                extra += "&" + page_path(f"{self._url_host()}:{self.port}",
                                         self.token).split("?", 1)[1]
            else:
                extra += "&secret=" + token_query(self.token).split("=", 1)[1]
            attrs["src"] = src + ("&" if "?" in src else "?") + extra
        return attrs

    def _ipython_display_(self):
        """The page inline (trame's iframe builders, so Jupyter server proxies
        work: ``TRAME_IFRAME_BUILDER``; the token is in the iframe's ``src``),
        once; later displays are a link."""
        if self.layout is not None and not self._displayed:
            self._displayed = True
            self.layout.iframe_base_url = f"http://{self._url_host()}"
            self.layout._ipython_display_()
        else:
            from IPython.display import display_html
            display_html(f'<a href="{self.url}" target="_blank">slicer viewer: {self.url}</a>',
                         raw=True)

    def _repr_html_(self):  # outside IPython's rich display
        from html import escape
        return (f'<iframe src="{escape(self.url)}" '
                'style="border:none;width:100%;height:640px"></iframe>')

    # ------------------------------------------------------------ serving
    def _url_host(self):
        h = self.options.host
        if h in ("0.0.0.0", "::", ""):
            return "127.0.0.1"
        return f"[{h}]" if ":" in h and not h.startswith("[") else h

    def _serve(self):
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self.loop = loop
        try:
            self.server = self._build()
            coro = self.server.start(exec_mode="coroutine", thread=True,
                                     host=self.options.host, port=self.options.port,
                                     open_browser=False, show_connection_info=False,
                                     disable_logging=True, timeout=0)
            loop.run_until_complete(coro)
        except OSError as exc:
            in_use = exc.errno in (98, 48, 10048) or "in use" in str(exc)
            self._start_error = ViewerError(
                f"cannot listen on {self.options.host}:{self.options.port}: "
                + ("the port is in use; choose another with --port, or --port 0 for a free one"
                   if in_use else str(exc.strerror or exc)))
        except SlicerError as exc:
            self._start_error = exc
        except Exception as exc:  # noqa: BLE001 - reported to the starting thread
            log.exception("slicer view: the server failed")
            self._start_error = ViewerError(f"the viewer's server failed: {exc}")
        finally:
            self._ready.set()
            try:
                pending = [t for t in asyncio.all_tasks(loop) if not t.done()]
                for t in pending:
                    t.cancel()
                loop.run_until_complete(asyncio.gather(*pending, return_exceptions=True))
            finally:
                loop.close()
                self._closed.set() if self._start_error is not None else None

    def _build(self):
        from ..extras import require
        get_server = require("trame.app", "viewer", "the viewer").get_server
        RcaViewAdapter = require("trame_rca.utils", "viewer", "the viewer").RcaViewAdapter
        os.environ.setdefault("WSLINK_READY_MSG", "")      # nothing on our stdout
        os.environ.setdefault("WSLINK_MAX_MSG_SIZE", str(MAX_MESSAGE_BYTES))
        server = get_server(f"slicer_viewer_{id(self):x}", client_type="vue3")
        no_argv(server, [f"--authKey={self.token}"] if self.token else [])
        state, ctrl = server.state, server.controller
        state.update(dict(self.controls, fields=self.fields, presets=self.presets,
                          qualities=list(QUALITIES), lods=list(LOD_CHOICES),
                          times=[] if self.series is None else
                          [float(t) for t in self.series.times],
                          status="state=interactive " + self._status_numbers, error="",
                          legend=None, field_ranges=self._field_ranges(),
                          axes=self._axes_of(self.camera.view), **self.play))
        title = f"slicer view: {os.path.basename(str(self.base_scene.source))}"
        times = None if self.series is None else [float(t) for t in self.series.times]
        self.layout, area = build(server, title=title, size=self.size, fields=self.fields,
                                  presets=self.presets, extra_controls=self.extra_controls,
                                  times=times, fill=self.fill)
        base = self.layout.iframe_builder
        self.layout.iframe_builder = lambda layout: self._with_token(base, layout)
        self._source = Source(self)
        self._rca_scheduler = RcaScheduler(self._source)
        adapter = checked_adapter(RcaViewAdapter)(self, self._source, AREA,
                                                   scheduler=self._rca_scheduler,
                                                   do_schedule_render_on_interaction=False)
        if self.fill:       # trame-rca caps the reported size (aspect kept)
            adapter.max_pixel_count = MAX_FRAME_PIXELS
        area.add_view_handler(adapter)

        @state.change(*self.control_keys)
        def _controls(**changed):
            self._on_controls(state, changed)

        if self.series is not None:
            @state.change(*PLAY_KEYS)
            def _play(**changed):
                self._on_play(state, changed)

            ctrl.trigger("slicer_play")(self._toggle_play)

        ctrl.add("slicer_reset")(self._on_reset)
        ctrl.trigger("slicer_reset")(self._on_reset)
        ctrl.on_server_bind.add(self._bind)
        ctrl.on_server_ready.add(self._on_ready)
        return server

    def _bind(self, ws):
        from . import http
        http.install(ws.app, self)
        http.guard_messages(ws, MAX_MESSAGE_BYTES)

    def _on_ready(self, **_):
        self.port = int(self.server.port)
        from .http import token_query
        q = token_query(self.token)
        self.url = f"http://{self._url_host()}:{self.port}/" + (f"?{q}" if q else "")
        self._wake = asyncio.Event()
        self._push = asyncio.Queue()
        self._still_event = asyncio.Event()
        self._play_wake = asyncio.Event()
        self._tasks = [asyncio.ensure_future(self._run()), asyncio.ensure_future(self._pusher())]
        if self.series is not None:
            self._tasks.append(asyncio.ensure_future(self._player()))
        self._refresh_legend()
        self._ready.set()

    # ------------------------------------------------------------- inputs
    def dropped(self, what, exc):
        """Count and log (the first ten, then every thousandth) a refused input."""
        self._stats["dropped_events"] += 1
        n = self._stats["dropped_events"]
        if n <= 10 or n % 1000 == 0:     # a flood of them must not flood the log
            log.warning("slicer view: dropped a malformed %s (%s)%s", what, exc,
                        f"; {n} so far" if n > 10 else "")

    def on_event(self, event):
        """An interaction event from a page (on the loop thread)."""
        try:
            check_event(event)
        except BadEvent as exc:
            self.dropped("interaction event", exc)
            return
        if self.camera.handle(event):
            self.request = replace(self.request, view=self.camera.view)
            self.planner.camera_changed(time.monotonic())
            self._wake.set()

    def on_resize(self, width, height):
        """A page's view area in device pixels (capped by trame-rca), on the
        loop thread: with :attr:`fill`, frames take that size from now on (a
        new view: coarse first, then refined; ``scene.toml`` records it)."""
        size = frame_size(width, height)
        if self.fill and size != self.size:
            self.size = size
            self.camera.size = size
            self.planner.pixels = size[0] * size[1]
            self.request = replace(self.request, size=size)
            self.planner.camera_changed(time.monotonic())
        if self._wake is not None:
            self._wake.set()

    def _on_reset(self, *_, **__):
        self.camera.reset()
        self.request = replace(self.request, view=self.camera.view)
        self.planner.camera_changed(time.monotonic())
        self._wake.set()

    def _on_controls(self, state, changed):
        new = dict(self.controls)
        for k in self.control_keys:
            if k in changed:
                new[k] = changed[k]
        try:
            request = self._make_request(new)
        except (SlicerError, TypeError, ValueError) as exc:
            log.warning("slicer view: refused a control value (%s)", exc)
            state.error = str(exc)
            for k in changed:           # back to the last good values
                if k in self.controls:
                    state[k] = self.controls[k]
            return
        state.error = ""
        old = self.request
        if request.field != old.field:
            # a new field: its own range (the colours and opacity stay)
            new["range_lo"], new["range_hi"] = self._field_range(request.field)
            request = self._make_request(new)
            state.range_lo, state.range_hi = new["range_lo"], new["range_hi"]
        moved = new["projection"] != self.controls["projection"]
        if moved:                       # the camera itself: same framing, other projection
            self.camera.set_projection(new["projection"])
            request = replace(request, view=self.camera.view)
        self.controls = new
        self.request = request
        now = time.monotonic()
        # a step of a fixed mesh re-interpolates the slices (an edit); a step whose
        # points move, or after one that moved, is sliced afresh (a new view)
        reslice_step = request.step != old.step and (self.moving[request.step]
                                                     or self.moving[old.step])
        if moved or reslice_step or request.field != old.field or \
                request.quality != old.quality or request.max_planes != old.max_planes or \
                (request.quality == "delta_e" and request.delta_e != old.delta_e):
            self.planner.camera_changed(now)
        elif request.lod != old.lod:
            self.planner.lod = request.lod if request.lod in ("auto", "off") else "off"
            self.planner.camera_changed(now)
        else:
            self.planner.look_changed(now)
        if self._wake is not None:
            self._wake.set()
        self._refresh_legend()

    def _make_request(self, c):
        """A :class:`Request` from control values (:class:`ViewerError` if one is bad)."""
        return make_request(c, mesh=self.mesh, base_tf=self.base_tf, tfs=self.tfs,
                            view=self.camera.view, max_triangles=self.options.max_triangles,
                            opacity_model=self.base_scene.model, size=self.size,
                            n_steps=self.n_steps)

    def _field_range(self, field):
        """A field's range: over every step of a series (colours mean the same
        at every step), else the mesh's."""
        if self.series is not None and field is not None:
            with self.maker.series_lock:
                return tuple(float(x) for x in self.series.field_range(field))
        return tuple(float(x) for x in self.mesh.scalar_range(field))

    # ---------------------------------------------------------- the loop
    def _set_state(self, label):
        """The status line: the state of the frame on screen, with its numbers
        (so ``state=interactive planes=N`` is an interactive frame's N)."""
        if self.server is None:
            return
        text = f"state={label} {self._status_numbers}"
        if self.server.state.status != text:
            with self.server.state:
                self.server.state.status = text

    async def _run(self):
        """Ask the planner, run its job on the GL thread, queue the frame for the pusher."""
        loop = asyncio.get_running_loop()
        planner = self.planner
        while True:
            now = time.monotonic()
            bg = planner.background_job(now)
            if bg is not None:
                self._start_background(bg)
            job, wake = planner.next_job(now)
            if job is None:
                timeout = None if wake is None else max(wake - now, 0.0)
                try:
                    await asyncio.wait_for(self._wake.wait(), timeout)
                except asyncio.TimeoutError:
                    pass
                self._wake.clear()
                continue
            request = replace(self.request, triangles_per_plane=planner.costs.triangles_per_plane)
            made_from = self.camera.last_input      # the event this camera came from
            fut = self.gl.submit(self.maker.run, job, request, planner.is_current)
            try:
                frame = await asyncio.wrap_future(fut)
            except Cancelled:
                planner.done(job, Result(ok=False))
                continue
            except Exception as exc:  # noqa: BLE001 - one bad frame must not end the viewer
                log.exception("slicer view: a frame failed")
                planner.done(job, Result(ok=False))
                self._error(f"a frame failed: {exc}")
                await asyncio.sleep(0.5)
                continue
            planner.done(job, frame.result)
            if job.kind == "probe":         # measured, never shown
                continue
            if frame.result.replanned:      # a new target: this frame is not the still
                job = replace(job, state="refining", encoder="jpeg")
            encoded = loop.run_in_executor(self.encoder, encode, frame.image, job.encoder)
            self._push.put_nowait((job, frame, request, encoded, made_from))

    def _start_background(self, job):
        fn = self.maker.decimate if job.kind == "decimate" else self.maker.calibrate
        args = (job, job.triangles) if job.kind == "decimate" else (job,)
        fut = asyncio.wrap_future(self.cpu.submit(fn, *args))

        def finished(f):
            try:
                result = f.result()
            except Cancelled:
                result = Result(ok=False)
            except Exception as exc:  # noqa: BLE001
                log.warning("slicer view: decimation failed: %s", exc)
                result = Result(ok=False)
            self.planner.done(job, result)
            self._wake.set()
        fut.add_done_callback(finished)

    async def _pusher(self):
        """Push encoded frames in job order, dropping what the planner refuses."""
        while True:
            job, frame, request, encoded, last_input = await self._push.get()
            try:
                data, meta, seconds = await encoded
            except Exception as exc:  # noqa: BLE001
                log.warning("slicer view: encoding failed: %s", exc)
                continue
            self.planner.costs.encode.setdefault(job.encoder, LinearCost()) \
                .add(self.size[0] * self.size[1], seconds)
            if not self.planner.accept(job):
                continue
            r = frame.result
            ms = 1000.0 * (sum(r.seconds.get(k, 0.0) for k in ("slice", "draw", "decimate"))
                           + seconds)
            meta.update(seq=job.seq, state=job.state, planes=r.planes, triangles=r.triangles,
                        ms=round(ms, 2), view=job.view_v, look=job.look_v,
                        input=list(last_input) if job.kind == "view" and last_input else None)
            self._shown = (job, frame, request)
            lod = "full" if r.lod is None else f"{r.lod:.2f}"
            target = frame.ladder.n if frame.ladder is not None else 0
            self._status_numbers = (f"planes={r.planes} triangles={r.triangles} ms={ms:.1f} "
                                    f"lod={lod} target={target}")
            de = self.maker.de_still() if request.quality == "delta_e" else None
            if de is not None:
                self._status_numbers += f" de={de:.2f}"
            axes = self._axes_of(request.view)
            if axes != self._axes:
                self._axes = axes
                with self.server.state:
                    self.server.state.axes = axes
            self._stats["frames"] += 1
            if job.state == "still":
                self._still = (data, scene_for(self.base_scene, request, frame.ladder,
                                               bounds=frame.bounds), frame.image)
                self._still_event.set()
            self._set_state(job.state)
            self._rca_scheduler.push(data, meta)

    def _error(self, text):
        if self.server is not None:
            with self.server.state:
                self.server.state.error = text

    async def still_png(self, timeout=30.0):
        """The PNG of the current still image (waits for it); None if none came."""
        t_end = time.monotonic() + timeout
        while True:
            if self._still is not None and self.planner.state(time.monotonic()) == "still":
                return self._still[0]
            left = t_end - time.monotonic()
            if left <= 0:
                return self._still[0] if self._still is not None else None
            self._still_event.clear()
            try:
                await asyncio.wait_for(self._still_event.wait(), min(left, 0.25))
            except asyncio.TimeoutError:
                pass


#: Largest websocket message the server accepts (a page sends small events;
#: bigger ones are refused by the websocket layer and logged).
MAX_MESSAGE_BYTES = 1 << 20


__all__ = ["Viewer", "MAX_MESSAGE_BYTES"]
