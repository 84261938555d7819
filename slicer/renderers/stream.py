"""Streamed rendering: a frame's slices made, composited and freed window by window.

A *window* is a run of consecutive planes ``[k0, k1)``. Windows are rendered
back to front (the farthest first; plane 0 is the nearest), and the GL
framebuffer, or the software compositor's image, carries the compositing
state from one window to the next: every pixel receives the same fragments,
with the same values, in the same order as from the whole stack, so the image
is the whole-stack image bit for bit. A window's tets are those whose
z-regions meet it (per-tet region ranges computed once per view: no sort),
sliced with their edges renumbered locally, so a window costs its own tets,
edges and slices. With bricks (:mod:`slicer.slicing.bricked`) there is no
per-tet pass at all: windows are sized from the bricks' depth ranges (an upper
bound of their cut pairs), and each window opens only the bricks whose
z-regions meet it, ranking the tets of those alone; the whole stack's
statistics are gathered as the windows open their bricks. Windows are sized from a memory budget
(:func:`memory_budget`) and split further where GL's limits need it; the
whole stack's statistics are reassembled exactly. See ``docs/performance.md``
("Streamed rendering").

For workers that render windows apart (a distributed sweep): :func:`window_image`
renders one window alone into a float32 premultiplied image and :func:`over`
composites such images, front over back (equal to the streamed image within
float32 rounding, not bit for bit).
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, replace

import numpy as np

from ..constants import MEMORY_FRACTION, PLANE_SNAP_RTOL, PROJECT_BLOCK, STREAM_AUTO_FLOOR, \
    STREAM_AUTO_FRACTION, STREAM_AUTO_MESH_FACTOR, STREAM_BRICK_SLACK, STREAM_BYTES_PER_PAIR, \
    STREAM_BYTES_PER_TET, STREAM_MAX_PAIRS
from ..model.edge_table import blocks, index_dtype
from ..errors import RenderError, SlicingError
from ..memory import available_bytes, format_bytes, parse_budget, release_free_memory
from ..model.mesh import signed_volumes
from ..progress import bar
from ..slicing import ProjectedMesh, snap_depths
from ..model.stack import SliceStats
from .result import RenderResult
from .stream_counts import _BrickPlan, _brick_plan, _per_tet, _Tally  # noqa: F401
from .targets import gl_parts, target  # noqa: F401  (gl_parts: this module's, once)

_POSITIVE = weakref.WeakKeyDictionary()
def memory_budget(spec, mesh) -> int:
    """The bytes one window may use: ``spec`` (:func:`parse_budget`), or for
    ``auto`` :data:`~slicer.constants.STREAM_AUTO_FRACTION` of the memory
    available, capped at :data:`~slicer.constants.STREAM_AUTO_MESH_FACTOR` x the
    mesh's arrays (at least :data:`~slicer.constants.STREAM_AUTO_FLOOR`)."""
    n = parse_budget(spec)
    if n is not None:
        return n
    cap = max(STREAM_AUTO_FLOOR, int(STREAM_AUTO_MESH_FACTOR * mesh.nbytes))
    return int(min(STREAM_AUTO_FRACTION * available_bytes(), cap))


@dataclass(frozen=True, eq=False)
class StreamPlan:
    """A frame's windows and what slicing them needs (:func:`plan_stream`).

    Attributes
    ----------
    windows : list of (int, int)
        ``(k0, k1)`` plane ranges in plane order (render them in reverse).
    k0, k1 : int
        The frame's planes (after clipping).
    budget : int
        Bytes a window may use.
    pairs : int
        Cut tet-plane pairs of the whole frame (its triangle count is about 1.5x);
        bricked (``bricks``), an upper bound: the tets of the bricks whose
        z-regions include each plane.
    streamed : bool
        More than one window, or asked for.
    bricks : _BrickPlan or None
        Bricked windows (:mod:`slicer.slicing.bricked`): planned from the bricks'
        depth ranges alone, and each window opens only the bricks whose
        z-regions meet it (no pass over every tet).
    """

    mesh: object
    view: object
    regions: object
    field: str | None
    method: str
    backend: str
    k0: int
    k1: int
    windows: list
    budget: int
    pairs: int
    streamed: bool
    pm: object = None           # ProjectedMesh of every point (no connectivity)
    tets: object = None         # _PerTet: the planes that cut every tet, the counts
    bricks: object = None       # _BrickPlan: bricked windows (then ``tets`` holds estimates)

    @property
    def n_windows(self) -> int:
        return len(self.windows)


def plan_stream(mesh, view, regions, *, field=None, clip=None, method="zregion",
                backend="numpy", budget=None, stream=None, window_planes=None) -> StreamPlan:
    """Decide whether (and how) to stream a frame.

    Parameters
    ----------
    mesh, view, regions : TetMesh, View, ZRegions
    clip : (near, far), optional
        As :func:`slicer.slicing.slice_mesh` takes it (after ``View.clip_range``).
    budget : int, str or None
        :func:`memory_budget` ``spec``.
    stream : bool, optional
        True: stream even if the stack would fit; False: never (the plan then
        has one window); None: when the stack would not fit the budget.
    window_planes : int, optional
        Planes per window instead of the budget's sizing (tests, workers).

    Raises
    ------
    SlicingError
        A frame too large to stream (more than
        :data:`~slicer.constants.STREAM_MAX_PAIRS`), or one plane's window
        larger than the memory available; the message names the estimate, the
        memory available and the ways out.
    """
    from ..slicing import plane_range
    k0, k1 = plane_range(regions, clip)
    nb = memory_budget(budget, mesh)
    m, nk = mesh.n_tets, k1 - k0
    common = dict(mesh=mesh, view=view, regions=regions, field=field, method=method,
                  backend=backend, k0=k0, k1=k1, budget=nb)
    if stream is False or (stream is None and window_planes is None
                           and m * (nk * STREAM_BYTES_PER_PAIR + STREAM_BYTES_PER_TET) <= nb):
        return StreamPlan(windows=[(k0, k1)], pairs=-1, streamed=False, **common)
    from ..slicing.bricked import mesh_bricks
    pm = _project(mesh, view, regions, field)
    br, _ = mesh_bricks(mesh)
    bp = None
    if br is not None:
        bp = _brick_plan(br, view, regions, pm)
        pt = bp.estimate(k0, k1)
        if stream is None and window_planes is None and _whole_cost(pt) <= STREAM_BRICK_SLACK * nb:
            bp = None      # near the budget: the exact plan decides whether to stream
    if bp is None:
        pt = _per_tet(mesh, pm, regions, k0, k1)
    total = int(pt.pairs.sum())
    _check_total(total, nb, mesh, nk)
    if window_planes is not None:
        w = max(int(window_planes), 1)
        windows = [(a, min(a + w, k1)) for a in range(k0, k1, w)]
    else:
        windows = _windows(pt, k0, k1, nb)
    streamed = stream is True or window_planes is not None or len(windows) > 1
    release_free_memory()
    return StreamPlan(windows=windows, pairs=total, streamed=streamed, pm=pm, tets=pt,
                      bricks=bp, **common)


def _project(mesh, view, regions, field):
    """The :class:`ProjectedMesh` of every point (the kernel's projection exactly,
    with the tets' orientation sign), without connectivity."""
    _, scalar = mesh.scalar(field)
    positive = mesh.positive if mesh.positive is not None else _POSITIVE.get(mesh)
    if positive is None:
        positive = _POSITIVE[mesh] = all(
            float(signed_volumes(mesh.points, mesh.tets[s:e]).min()) > 0
            for s, e in blocks(mesh.n_tets))
    tet_sign = int(np.sign(np.linalg.det(view.basis))) if positive else None
    # in blocks of whole projection blocks (the same products as one call): no
    # (n, 3) temporary; the depths snapped as ProjectedMesh.from_arrays does
    n = mesh.n_points
    x, y, z = np.empty(n), np.empty(n), np.empty(n)
    planes = regions.planes
    tol = PLANE_SNAP_RTOL * (regions.z_max - regions.z_min)
    step = 64 * PROJECT_BLOCK
    for s in range(0, n, step):
        v = view.project(mesh.points[s:s + step])
        x[s:s + step], y[s:s + step] = v[:, 0], v[:, 1]
        z[s:s + step] = snap_depths(v[:, 2], planes, tol)
    none = np.zeros(0, np.intp)
    return ProjectedMesh(x=x, y=y, z=z, scalar=np.asarray(scalar, np.float64),
                         tets=none.reshape(0, 4), tet_edges=none, ea=none, eb=none,
                         tet_sign=tet_sign)


def _window_cut(plan, k0, k1, tally=None):
    """(k,) int64: the tets planes ``k0 .. k1 - 1`` cut, in order: from the plan's
    per-tet planes, or (bricked) from the tets of the bricks the window opens
    (``tally``: the frame's :class:`_Tally`, else one for this window alone)."""
    if plan.bricks is None:
        return _cut_by(plan.tets, k0, k1)
    return (tally or _Tally(plan, count=False)).cut(k0, k1)


def _check_total(total, budget, mesh, nk):
    if total > STREAM_MAX_PAIRS:
        raise SlicingError(
            f"{nk:,} planes cut {total:,} tet-plane pairs: about "
            f"{format_bytes(total * 65)} of slices to stream, more than the "
            f"{STREAM_MAX_PAIRS:.0e} pairs a render streams (memory available: "
            f"{format_bytes(available_bytes())}); use fewer planes (--regions, --spacing), "
            "--clip, or --stride for a structured grid")


def _whole_cost(pt):
    """Bytes of one window of every plane (:func:`_windows`'s cost)."""
    return (STREAM_BYTES_PER_PAIR * int(pt.pairs.sum())
            + STREAM_BYTES_PER_TET * int(pt.starts.sum()))


def _windows(pt, k0, k1, budget):
    """Window bounds, back to front, each one's pairs and tets within ``budget``
    (at least one plane each); returned in plane order."""
    n = k1 - k0
    # cost(a, b) = c_p (P[b] - P[a]) + c_t #(tets cut by planes a .. b - 1) = g(b) - f(a):
    # a tet cut by planes first .. end - 1 is cut by some of them iff first < b and
    # end > a, so the count is #(first < b) - #(end <= a)
    P = np.zeros(n + 1, np.int64)
    np.cumsum(pt.pairs, out=P[1:])
    below = np.r_[0, np.cumsum(pt.starts)[:n]]       # #(first < b), b = 0 .. n
    done = np.cumsum(pt.stops)                       # #(end <= a), a = 0 .. n
    f = STREAM_BYTES_PER_PAIR * P + STREAM_BYTES_PER_TET * done
    g = STREAM_BYTES_PER_PAIR * P + STREAM_BYTES_PER_TET * below
    one_plane = g[1:] - f[:-1]
    worst = int(one_plane.max()) if n else 0
    avail = available_bytes()
    if worst > MEMORY_FRACTION * avail:
        raise SlicingError(
            f"one plane of this frame needs about {format_bytes(worst)} to slice and draw "
            f"but only {format_bytes(avail)} is available; use --stride for a structured "
            "grid, a smaller mesh, or --clip")
    out = []
    b = n
    while b > 0:
        a = int(np.searchsorted(f, g[b] - budget, side="left"))
        a = min(max(a, 0), b - 1)
        out.append((k0 + a, k0 + b))
        b = a
    return out[::-1]


# ------------------------------------------------------------------ slicing
def _cut_by(pt, k0, k1, block=1 << 20):
    """(k,) int64: the tets planes ``k0 .. k1 - 1`` cut, in order (in blocks: no
    mask of every tet)."""
    out = []
    for s, e in blocks(len(pt.first), block):
        f, en = pt.first[s:e], pt.end[s:e]
        hit = f < k1
        hit &= en > k0
        hit &= f < en       # (a tet between two planes of the window is cut by none)
        out.append(np.flatnonzero(hit) + s)
    return np.concatenate(out) if out else np.zeros(0, np.int64)


class _Localiser:
    """Global -> window-local ids of the points and edges a window uses, kept in
    increasing global order (so that the kernel's output order is the whole
    stack's): ``np.unique`` for a window small next to the id range, else a
    mark and a map array of the range (made on first use, then reused)."""

    #: ``np.unique`` for ids used by a window when ``ratio x`` their count is
    #: below the id range.
    ratio = 16

    def __init__(self, n_points, n_edges):
        self.size = {"p": int(n_points), "e": int(n_edges)}
        self.marks, self.maps, self.mapped = {}, {}, {}

    def __call__(self, kind, idx):
        """(global ids used, sorted; ``idx`` in local ids, intp)."""
        self.mapped[kind] = idx.size * self.ratio >= self.size[kind]
        if not self.mapped[kind]:
            ids, local = np.unique(idx, return_inverse=True)
            return ids, local.reshape(idx.shape).astype(np.intp)
        if kind not in self.marks:
            self.marks[kind] = np.zeros(self.size[kind], bool)
            self.maps[kind] = np.zeros(self.size[kind], index_dtype(self.size[kind]))
        mark, local = self.marks[kind], self.maps[kind]
        mark[idx] = True
        ids = np.flatnonzero(mark)
        mark[ids] = False
        local[ids] = np.arange(len(ids))
        return ids, local[idx].astype(np.intp)  # intp: the kernel's gathers are faster

    def local(self, kind, ids, values):
        """Local ids of ``values`` (global ids among ``ids``, the sorted ids of the
        last call for ``kind``)."""
        if self.mapped[kind]:
            return self.maps[kind][values].astype(np.intp)
        return np.searchsorted(ids, values).astype(np.intp)


def slice_window(plan, k0, k1, *, localiser=None, sel=None):
    """The slices of planes ``k0 .. k1 - 1`` of ``plan`` (a :class:`SliceStack`
    with the mesh's edge ids; its stats count the window's tets only).

    The window's tets are those its planes cut (or ``sel``, sorted ids of some
    of them: a part of one plane), in mesh order, with their points and edges
    renumbered in increasing order, so the kernel gives the planes exactly as in
    the whole stack (a part: the plane's triangles of those tets, in order) and
    costs only the window's tets, edges and points."""
    from ..slicing import _dispatch
    from ..slicing.zregion import DEFAULT_MAX_PAIRS
    mesh, table, pm = plan.mesh, plan.mesh.edge_table, plan.pm
    loc = localiser or _Localiser(mesh.n_points, table.n_edges)
    if sel is None:
        sel = _window_cut(plan, k0, k1)
    eids, te = loc("e", table.select(sel))
    pids, tets = loc("p", mesh.tets[sel])
    del sel
    lo, hi = table.ends(eids)
    ea, eb = loc.local("p", pids, lo), loc.local("p", pids, hi)
    del lo, hi
    w = ProjectedMesh(x=pm.x[pids], y=pm.y[pids], z=pm.z[pids], scalar=pm.scalar[pids],
                      tets=tets, tet_edges=te.reshape(-1), ea=ea, eb=eb, tet_sign=pm.tet_sign)
    del tets, te, ea, eb
    st = _dispatch(w, plan.regions, (k0, k1), plan.method, plan.backend, DEFAULT_MAX_PAIRS,
                   mesh.scalar(plan.field)[0])
    return replace(st, edge_ids=eids[st.edge_ids])


def triangle_areas(stack) -> np.ndarray:
    """(t,) float64: signed area of every triangle of a stack (as
    :meth:`SliceStack.plane_areas` computes them)."""
    from ..model.stack import signed_areas
    return signed_areas(stack.vertices[:, :2], stack.triangles)


def stack_stats(plan, cut, examined, tally=None) -> SliceStats:
    """The whole stack's :class:`SliceStats`: the plan's counts (bricked: the
    windows' ``tally``), the windows' cut pairs and (Yagel's sweep: the cells
    active at each plane, all in the windows) their examined pairs."""
    m, pt = plan.mesh.n_tets, plan.tets
    nk = plan.k1 - plan.k0
    if tally is not None:
        pt = replace(pt, examined=tally.examined, span_sum=tally.span, missed=tally.missed)
    examined = {"zregion": pt.examined, "brute": m * nk}.get(plan.method, examined)
    return SliceStats(n_tets=m, n_planes=nk, examined_pairs=int(examined),
                      cut_pairs=int(cut), avg_slices_per_tet=pt.span_sum / m if m else 0.0,
                      cut_planes_per_tet=int(cut) / m if m else 0.0,
                      missed_tets=int(pt.missed))


def windows(plan, tally=None):
    """Yield ``(k0, k1, part, stack)`` of every window, back to front (``part``:
    None for whole planes, else ``(i, n)``: the i-th of the n parts of one plane
    that alone exceeds the budget, by tet ids, the last part first: the GL and
    software renderers draw a plane's triangles last to first); the stacks are
    freed as the caller lets go of them. ``tally``: a bricked plan's
    :class:`_Tally`, counted as the windows open their bricks."""
    loc = _Localiser(plan.mesh.n_points, plan.mesh.edge_table.n_edges)
    per_pair = STREAM_BYTES_PER_PAIR + STREAM_BYTES_PER_TET  # one plane: a pair per tet
    if plan.bricks is not None and tally is None:
        tally = _Tally(plan, count=False)        # the bricks ranked once, for every window
    for k0, k1 in reversed(plan.windows):
        n_parts = 1
        if k1 - k0 == 1 and plan.tets is not None:
            n_parts = -(-int(plan.tets.pairs[k0 - plan.k0]) * per_pair // plan.budget)
        if n_parts <= 1:
            sel = _window_cut(plan, k0, k1, tally) if plan.bricks is not None else None
            yield k0, k1, None, slice_window(plan, k0, k1, localiser=loc, sel=sel)
            continue
        sel = _window_cut(plan, k0, k1, tally)
        bounds = np.linspace(0, len(sel), n_parts + 1).astype(np.int64)
        for i in range(n_parts - 1, -1, -1):
            yield k0, k1, (i, n_parts), slice_window(plan, k0, k1, localiser=loc,
                                                     sel=sel[bounds[i]:bounds[i + 1]])


# ---------------------------------------------------------------- rendering
def render_streamed(plan, renderer, tf, size=None, *, background=(0.0, 0.0, 0.0),
                    opacity_model="exponential", corrected_lut=False,
                    volume=False, stats=True, blending="composite",
                    lighting=None) -> RenderResult:
    """Render ``plan`` window by window (``renderer``: a drawer of
    :mod:`.protocol`, a GL :class:`~.gl.Renderer` or a renderer name).
    ``volume``: also sum the planes' areas into ``meta["volume_estimate"]``
    (off the hot path unless asked: nothing needs them to draw). ``stats``
    False: no whole-stack statistics (``meta["stats"]`` None; a bricked plan
    then opens nothing but its windows' bricks: a slab of a distributed frame).
    Another ``blending`` accumulates its order-independent state (:mod:`.blending`)
    over the windows and resolves it once (``meta["state"]``, (h, w, 2));
    ``lighting`` shades each window's triangles (:func:`.blending.triangle_shading`).

    Returns
    -------
    RenderResult
        ``meta``: ``streamed`` (True), ``windows`` (rendered: a plane too large for
        the budget counts its parts), ``stats`` (the whole stack's
        :class:`SliceStats`), ``volume_estimate`` (with ``volume``), ``memory_budget``; ``stack``
        is None (there is no whole stack).
    """
    from .protocol import draw_spec, drawer
    t_start = time.perf_counter()
    sec = {"slice": 0.0, "upload": 0.0, "draw": 0.0, "readback": 0.0}
    spacing = plan.regions.spacing[plan.k0:plan.k1]
    out = target(drawer(renderer, size), plan.view, tf, spacing,
                 draw_spec(background=background, opacity_model=opacity_model,
                           corrected_lut=corrected_lut, blending=blending, lighting=lighting))
    shade = None
    if lighting is not None:   # each window's triangles lit by their tets' gradients
        from functools import partial

        from .blending import triangle_shading
        shade = partial(triangle_shading, mesh=plan.mesh, view=plan.view, tf=tf,
                        lighting=lighting, field=plan.field)
    tally = _Tally(plan) if stats and plan.bricks is not None else None
    n_tri, n_windows, counts = _stream_into(plan, out, sec, volume, tally, shade)
    rgba = out.finish(sec)
    areas, cut, examined = counts
    if tally is not None:
        t0 = time.perf_counter()
        tally.finish()
        sec["slice"] += time.perf_counter() - t0
    sec["total"] = time.perf_counter() - t_start
    meta = {"renderer": out.name, "streamed": True, "windows": n_windows,
            "stats": stack_stats(plan, cut, examined, tally) if stats else None,
            "memory_budget": plan.budget, "stack": None}
    if blending != "composite":
        meta["blending"], meta["state"] = blending, out.state
    if volume:
        meta["volume_estimate"] = float(np.dot(areas, spacing))
    bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
    return RenderResult(rgba, bg, sec, plan.k1 - plan.k0, int(n_tri), meta)


def _stream_into(plan, into, sec, volume=False, tally=None, shade=None):
    """Slice ``plan``'s windows back to front into ``target`` (``shade(stack)``:
    a window's lighting factors); ``(triangles, windows, (plane areas, cut pairs,
    examined pairs))``."""
    areas = np.zeros(plan.k1 - plan.k0)
    cut = n_tri = examined = n_windows = 0
    plane_parts = []   # triangle areas of the parts of a plane split by tets (last first)
    gen = windows(plan, tally)
    with bar(plan.k1 - plan.k0, "streaming planes", "plane") as pb:
        while True:
            t0 = time.perf_counter()
            item = next(gen, None)
            sec["slice"] += time.perf_counter() - t0
            if item is None:
                break
            k0, k1, part, st = item
            n_windows += 1
            cut += st.stats.cut_pairs
            examined += st.stats.examined_pairs
            n_tri += st.n_triangles
            if not volume:
                pass
            elif part is None:
                areas[k0 - plan.k0:k1 - plan.k0] = st.plane_areas()
            else:  # the whole plane's sum, in its triangle order (as bincount adds them)
                plane_parts.append(triangle_areas(st))
                if part[0] == 0:
                    seq = np.concatenate(plane_parts[::-1])
                    areas[k0 - plan.k0] = np.cumsum(seq)[-1] if len(seq) else 0.0
                    plane_parts = []
            if shade is None:
                into.add(st, sec)
            else:
                into.add(st, sec, shading=shade(st))
            del st, item
            release_free_memory()
            if part is None or part[0] == 0:
                pb.update(k1 - k0)
    return n_tri, n_windows, (areas, cut, examined)


# ------------------------------------------------------------------ workers
def window_image(plan, k0, k1, renderer, tf, size=None, *, opacity_model="exponential",
                 corrected_lut=False) -> np.ndarray:
    """(h, w, 4) float32: planes ``k0 .. k1 - 1`` of ``plan`` alone, premultiplied,
    over transparent black (a worker's share of a frame; :func:`over` them).
    ``renderer``: a drawer of :mod:`.protocol`, a GL Renderer or a renderer name."""
    from .protocol import draw_spec, drawer
    st = slice_window(plan, k0, k1)
    d = drawer(renderer, size)
    frame = draw_spec(opacity_model=opacity_model, corrected_lut=corrected_lut)
    sec = {"upload": 0.0, "draw": 0.0, "readback": 0.0}
    into = target(d, plan.view, tf, plan.regions.spacing[plan.k0:plan.k1], frame)
    into.add(st, sec, finish=True)
    return np.asarray(into.finish(sec), np.float32)


def over(front, back) -> np.ndarray:
    """Premultiplied ``front`` over ``back`` ((h, w, 4) float32 each)."""
    front = np.asarray(front, np.float32)
    return front + (np.float32(1) - front[..., 3:4]) * np.asarray(back, np.float32)


# ------------------------------------------------------------ the renderer
class StreamedRenderer:
    """A frame sliced, drawn and freed window by window (:mod:`.stream`)."""

    name = "streamed"

    def __init__(self, d, plan):
        self.drawer, self.plan = d, plan

    def render(self, frame) -> RenderResult:
        res = render_streamed(self.plan, self.drawer, frame.tf, frame.image.size,
                              background=frame.image.background,
                              opacity_model=frame.image.opacity_model,
                              corrected_lut=frame.execution.corrected_lut,
                              blending=frame.image.blending, lighting=frame.image.lighting)
        return res.with_meta(tf=frame.tf, view=frame.view, regions=frame.regions,
                             scene=frame.scene)


def plan_for(frame):
    """The streaming plan of ``frame`` (:func:`.stream.plan_stream`)."""
    ex = frame.execution
    return plan_stream(frame.mesh, frame.view, frame.regions, field=frame.field,
                       clip=frame.view.clip_range(frame.clip), method=frame.method,
                       backend=ex.backend, budget=ex.memory_budget, stream=ex.stream)


