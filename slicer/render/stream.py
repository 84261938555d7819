"""Streamed rendering: a frame's slices made, composited and freed window by window.

A *window* is a run of consecutive planes ``[k0, k1)``. Windows are rendered
back to front (the farthest first; plane 0 is the nearest), and the GL
framebuffer, or the software compositor's image, carries the compositing
state from one window to the next: every pixel receives the same fragments,
with the same values, in the same order as from the whole stack, so the image
is the whole-stack image bit for bit. A window's tets are those whose
z-regions meet it (per-tet region ranges computed once per view: no sort),
sliced with their edges renumbered locally, so a window costs its own tets,
edges and slices. Windows are sized from a memory budget
(:func:`memory_budget`) and split further where GL's limits need it; the
whole stack's statistics are reassembled exactly. See ``docs/performance.md``
("Streamed rendering").

For workers that render windows apart (a distributed sweep): :func:`window_image`
renders one window alone into a float32 premultiplied image and :func:`over`
composites such images, front over back (equal to the streamed image within
float32 rounding, not bit for bit).
"""

from __future__ import annotations

import re
import time
import weakref
from dataclasses import dataclass, replace

import numpy as np

from ..constants import MEMORY_FRACTION, PLANE_SNAP_RTOL, STREAM_AUTO_FLOOR, \
    STREAM_AUTO_FRACTION, STREAM_AUTO_MESH_FACTOR, STREAM_BYTES_PER_PAIR, \
    STREAM_BYTES_PER_TET, STREAM_MAX_PAIRS
from ..edge_table import blocks
from ..errors import RenderError, SlicingError
from ..memory import available_bytes, format_bytes
from ..mesh import signed_volumes
from ..progress import bar
from ..stack import SliceStats
from .result import RenderResult

_POSITIVE = weakref.WeakKeyDictionary()
_UNITS = {"": 1, "b": 1, "k": 10 ** 3, "kb": 10 ** 3, "m": 10 ** 6, "mb": 10 ** 6,
          "g": 10 ** 9, "gb": 10 ** 9, "t": 10 ** 12, "tb": 10 ** 12, "kib": 2 ** 10,
          "mib": 2 ** 20, "gib": 2 ** 30, "tib": 2 ** 40}


def parse_budget(spec):
    """Bytes of a ``--memory-budget`` value: an int, ``"auto"`` / None (None is
    returned: :func:`memory_budget` decides), or a size such as ``"1.5GB"``,
    ``"800MiB"``, ``"2e9"``."""
    if spec is None or (isinstance(spec, str) and spec.strip().lower() == "auto"):
        return None
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool) and spec > 0:
        return int(spec)
    m = re.fullmatch(r"\s*([0-9.]+(?:e[0-9]+)?)\s*([a-z]*)\s*", str(spec).lower())
    if m and m.group(2) in _UNITS:
        try:
            n = float(m.group(1)) * _UNITS[m.group(2)]
        except ValueError:
            n = 0
        if n >= 1:
            return int(n)
    raise SlicingError(f"memory budget must be a positive number of bytes (e.g. 2GB, 800MiB) "
                       f"or auto, got {spec!r}")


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
        Cut tet-plane pairs of the whole frame (its triangle count is about 1.5x).
    streamed : bool
        More than one window, or asked for.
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
    r0: np.ndarray = None       # (m,) first and last region of every tet
    r1: np.ndarray = None
    span_sum: int = 0
    missed: int = 0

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
    from ..slicing._cases import plane_range
    k0, k1 = plane_range(regions, clip)
    nb = memory_budget(budget, mesh)
    m, nk = mesh.n_tets, k1 - k0
    common = dict(mesh=mesh, view=view, regions=regions, field=field, method=method,
                  backend=backend, k0=k0, k1=k1, budget=nb)
    if stream is False or (stream is None and window_planes is None
                           and m * (nk * STREAM_BYTES_PER_PAIR + STREAM_BYTES_PER_TET) <= nb):
        return StreamPlan(windows=[(k0, k1)], pairs=-1, streamed=False, **common)
    pm = _project(mesh, view, regions, field)
    r0, r1, pairs, span_sum, missed = _per_tet(mesh, pm, regions, k0, k1)
    total = int(pairs.sum())
    _check_total(total, nb, mesh, nk)
    if window_planes is not None:
        w = max(int(window_planes), 1)
        windows = [(a, min(a + w, k1)) for a in range(k0, k1, w)]
    else:
        windows = _windows(pairs, r0, r1, k0, k1, nb, regions.num_regions)
    streamed = stream is True or window_planes is not None or len(windows) > 1
    return StreamPlan(windows=windows, pairs=total, streamed=streamed, pm=pm, r0=r0, r1=r1,
                      span_sum=span_sum, missed=missed, **common)


def _project(mesh, view, regions, field):
    """The :class:`ProjectedMesh` of every point (the kernel's projection exactly,
    with the tets' orientation sign), without connectivity."""
    from ..slicing._mesh import ProjectedMesh
    _, scalar = mesh.scalar(field)
    positive = _POSITIVE.get(mesh)
    if positive is None:
        positive = _POSITIVE[mesh] = all(
            float(signed_volumes(mesh.points, mesh.tets[s:e]).min()) > 0
            for s, e in blocks(mesh.n_tets, 1 << 20))
    tet_sign = int(np.sign(np.linalg.det(view.basis))) if positive else None
    none = np.zeros((0, 4), np.int64)
    pm = ProjectedMesh.from_arrays(view.project(mesh.points), scalar, none, none.reshape(-1),
                                   (none[:0, 0], none[:0, 0]), regions, tet_sign=tet_sign)
    return pm


def _small(n):
    return np.uint8 if n < 2 ** 8 else np.uint16 if n < 2 ** 16 else np.int32


def _per_tet(mesh, pm, regions, k0, k1):
    """Per tet (in blocks): its regions ``r0 .. r1``; per plane of ``k0 .. k1 - 1``
    the cut pairs; the span sum; the tets no plane cuts with a non-zero area."""
    planes = regions.planes
    nk = len(planes)
    z = pm.z
    rank = np.searchsorted(planes, z, side="right").astype(_small(nk + 1))
    region = regions.region_of(z).astype(_small(nk))
    m = mesh.n_tets
    r0 = np.empty(m, region.dtype)
    r1 = np.empty(m, region.dtype)
    diff = np.zeros(nk + 2, np.int64)
    span_sum = missed = 0
    with bar(m, "planning windows", "tet") as pb:
        for s, e in blocks(m):
            t = mesh.tets[s:e]
            rk, rg = rank[t], region[t]
            first, end = rk.min(axis=1).astype(np.int64), rk.max(axis=1).astype(np.int64)
            r0[s:e] = rg.min(axis=1)
            r1[s:e] = rg.max(axis=1)
            span_sum += int((r1[s:e].astype(np.int64) - r0[s:e]).sum()) + (e - s)
            a = np.clip(first, k0, k1)
            b = np.clip(end, k0, k1)
            np.add.at(diff, a, 1)
            np.add.at(diff, b, -1)
            # missed: no plane, or only the top one through a vertex, edge (not a face)
            zt = z[t]
            zmax = zt.max(axis=1)
            n = b - a
            top = np.take(planes, np.minimum(a, nk - 1)) == zmax
            face = (zt == zmax[:, None]).sum(axis=1) == 3
            missed += int(np.count_nonzero((n <= 0) | (top & ~face)))
            pb.update(e - s)
    pairs = np.cumsum(diff)[k0:k1]
    return r0, r1, pairs, span_sum, missed


def _check_total(total, budget, mesh, nk):
    if total > STREAM_MAX_PAIRS:
        raise SlicingError(
            f"{nk:,} planes cut {total:,} tet-plane pairs: about "
            f"{format_bytes(total * 65)} of slices to stream, more than the "
            f"{STREAM_MAX_PAIRS:.0e} pairs a render streams (memory available: "
            f"{format_bytes(available_bytes())}); use fewer planes (--regions, --spacing), "
            "--clip, or --stride for a structured grid")


def _windows(pairs, r0, r1, k0, k1, budget, nk):
    """Window bounds, back to front sized so that each one's pairs and tets fit
    ``budget`` (at least one plane each); returned in plane order."""
    n = k1 - k0
    # cost(a, b) = c_p (P[b] - P[a]) + c_t #(tets meeting planes a .. b - 1) = g(b) - f(a):
    # a tet meets them iff r0 < b and r1 >= a, so the count is C0[b] - C1[a] with
    # C0[x] = #(r0 < x), C1[x] = #(r1 < x) (r0 <= r1)
    P = np.zeros(n + 1, np.int64)
    np.cumsum(pairs, out=P[1:])
    c0 = np.cumsum(np.r_[0, np.bincount(r0, minlength=nk)])[k0:k1 + 1]
    c1 = np.cumsum(np.r_[0, np.bincount(r1, minlength=nk)])[k0:k1 + 1]
    f = STREAM_BYTES_PER_PAIR * P + STREAM_BYTES_PER_TET * c1
    g = STREAM_BYTES_PER_PAIR * P + STREAM_BYTES_PER_TET * c0
    f = np.maximum.accumulate(f)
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
class _Localiser:
    """Global -> window-local edge ids, reusing two arrays of the edge count."""

    def __init__(self, n_edges, dtype):
        self.used = np.zeros(n_edges, bool)
        self.local = np.zeros(n_edges, dtype)

    def __call__(self, te):
        self.used[te] = True
        ids = np.flatnonzero(self.used)
        self.used[ids] = False
        self.local[ids] = np.arange(len(ids), dtype=self.local.dtype)
        return ids, self.local[te]


def slice_window(plan, k0, k1, *, localiser=None):
    """The slices of planes ``k0 .. k1 - 1`` of ``plan`` (a :class:`SliceStack`
    with the mesh's edge ids; its stats count the window's tets only).

    The window's tets are those whose regions meet ``k0 .. k1 - 1`` (in mesh
    order, so its triangles come in the whole stack's order)."""
    from ..slicing import _dispatch
    mesh, table = plan.mesh, plan.mesh.edge_table
    sel = np.flatnonzero((plan.r0 < k1) & (plan.r1 >= k0))
    tets = mesh.tets[sel].astype(np.int64)
    te = table.select(sel)
    localiser = localiser or _Localiser(table.n_edges, np.int64)
    ids, te_local = localiser(te)
    del te
    pm = replace(plan.pm, tets=tets, tet_edges=te_local.reshape(-1),
                 ea=mesh.edges[ids, 0].astype(np.int64), eb=mesh.edges[ids, 1].astype(np.int64))
    name = mesh.scalar(plan.field)[0]
    from ..slicing.zregion import DEFAULT_MAX_PAIRS
    st = _dispatch(pm, plan.regions, (k0, k1), plan.method, plan.backend, DEFAULT_MAX_PAIRS,
                   name)
    return replace(st, edge_ids=ids[st.edge_ids])


def stack_stats(plan, examined, cut) -> SliceStats:
    """The whole stack's :class:`SliceStats` from the windows' sums."""
    m = plan.mesh.n_tets
    return SliceStats(n_tets=m, n_planes=plan.k1 - plan.k0, examined_pairs=int(examined),
                      cut_pairs=int(cut), avg_slices_per_tet=plan.span_sum / m if m else 0.0,
                      cut_planes_per_tet=int(cut) / m if m else 0.0,
                      missed_tets=int(plan.missed))


def windows(plan):
    """Yield ``(k0, k1, stack)`` of every window, back to front; the stacks are
    freed as the caller lets go of them."""
    loc = _Localiser(plan.mesh.edge_table.n_edges, np.int64)
    for k0, k1 in reversed(plan.windows):
        yield k0, k1, slice_window(plan, k0, k1, localiser=loc)


# ---------------------------------------------------------------- rendering
def render_streamed(plan, renderer, tf, size=None, *, background=(0.0, 0.0, 0.0),
                    opacity_model="exponential", corrected_lut=False) -> RenderResult:
    """Render ``plan`` window by window (``renderer``: a GL :class:`~.gl.Renderer`,
    or None for the software compositor).

    Returns
    -------
    RenderResult
        ``meta``: ``streamed`` (True), ``windows``, ``stats`` (the whole stack's
        :class:`SliceStats`), ``volume_estimate``, ``memory_budget``; ``stack``
        is None (there is no whole stack).
    """
    from ..constants import DEFAULT_IMAGE_SIZE
    from .image import check_size
    t_start = time.perf_counter()
    sec = {"slice": 0.0, "upload": 0.0, "draw": 0.0, "readback": 0.0}
    spacing = plan.regions.spacing[plan.k0:plan.k1]
    areas = np.zeros(plan.k1 - plan.k0)
    examined = cut = n_tri = 0
    if renderer is None:
        from .software import composite_stack
        w, h = check_size(size or DEFAULT_IMAGE_SIZE)
        out = np.zeros((h * w, 4))
    first = True
    gen = windows(plan)
    with bar(plan.n_windows, "streaming windows", "window") as pb:
        while True:
            t0 = time.perf_counter()
            item = next(gen, None)
            sec["slice"] += time.perf_counter() - t0
            if item is None:
                break
            k0, k1, st = item
            examined += st.stats.examined_pairs
            cut += st.stats.cut_pairs
            n_tri += st.n_triangles
            areas[k0 - plan.k0:k1 - plan.k0] = st.plane_areas()
            if renderer is None:
                r = composite_stack(st, plan.view, tf, (w, h), background=background,
                                    opacity_model=opacity_model, into=out)
                sec["draw"] += r.seconds["draw"]
            else:
                for part in gl_parts(st, renderer.limits["max_element_index"] + 1):
                    t1 = time.perf_counter()
                    renderer.upload(part, tf, plan.view, spacing=spacing)
                    t2 = time.perf_counter()
                    renderer.draw(plan.view, opacity_model=opacity_model, finish=False,
                                  corrected_lut=corrected_lut, clear=first)
                    sec["upload"] += t2 - t1
                    sec["draw"] += time.perf_counter() - t2
                    first = False
            del st, item
            pb.update(1)
    if renderer is None:
        rgba, name = out.reshape(h, w, 4), "software"
    else:
        if first:  # no window at all: a cleared frame
            renderer.draw(plan.view, opacity_model=opacity_model, clear=True)
        t1 = time.perf_counter()
        renderer.ctx.finish()
        sec["draw"] += time.perf_counter() - t1
        t1 = time.perf_counter()
        rgba, name = renderer.readback(), "gl"
        sec["readback"] = time.perf_counter() - t1
    sec["total"] = time.perf_counter() - t_start
    stats = stack_stats(plan, examined, cut)
    meta = {"renderer": name, "streamed": True, "windows": plan.n_windows, "stats": stats,
            "volume_estimate": float(np.dot(areas, spacing)), "memory_budget": plan.budget,
            "stack": None}
    bg = tuple(float(x) for x in np.asarray(background, np.float64).reshape(3))
    return RenderResult(rgba, bg, sec, plan.k1 - plan.k0, int(n_tri), meta)


@dataclass(frozen=True, eq=False)
class _Part:
    """Consecutive planes of a stack, re-based: what :meth:`Renderer.upload` takes."""

    vertices: np.ndarray
    scalars: np.ndarray
    triangles: np.ndarray
    vertex_offsets: np.ndarray
    triangle_offsets: np.ndarray
    plane_spacing: np.ndarray
    plane_depths: np.ndarray


def gl_parts(stack, max_vertices):
    """The stack in parts of consecutive planes of at most ``max_vertices``
    vertices each (the GL index limit), far part first; the stack itself when
    it fits."""
    if stack.n_vertices <= max_vertices:
        return [stack]
    vo = np.asarray(stack.vertex_offsets)
    if int(np.diff(vo).max()) > max_vertices:
        raise RenderError(f"one plane has {int(np.diff(vo).max()):,} slice vertices, more "
                          f"than this GL context can index ({max_vertices:,})")
    parts, b = [], stack.n_planes
    while b > 0:
        a = int(np.searchsorted(vo, vo[b] - max_vertices, side="left"))
        a = min(a, b - 1)
        parts.append(_part(stack, a, b))
        b = a
    return parts


def _part(st, a, b):
    v0, v1 = int(st.vertex_offsets[a]), int(st.vertex_offsets[b])
    t0, t1 = int(st.triangle_offsets[a]), int(st.triangle_offsets[b])
    return _Part(vertices=st.vertices[v0:v1], scalars=st.scalars[v0:v1],
                 triangles=st.triangles[t0:t1] - v0,
                 vertex_offsets=st.vertex_offsets[a:b + 1] - v0,
                 triangle_offsets=st.triangle_offsets[a:b + 1] - t0,
                 plane_spacing=st.plane_spacing[a:b], plane_depths=st.plane_depths[a:b])


# ------------------------------------------------------------------ workers
def window_image(plan, k0, k1, renderer, tf, size=None, *, opacity_model="exponential",
                 corrected_lut=False) -> np.ndarray:
    """(h, w, 4) float32: planes ``k0 .. k1 - 1`` of ``plan`` alone, premultiplied,
    over transparent black (a worker's share of a frame; :func:`over` them)."""
    st = slice_window(plan, k0, k1)
    if renderer is None:
        from .software import composite_stack
        return composite_stack(st, plan.view, tf, size, opacity_model=opacity_model).rgba \
            .astype(np.float32)
    spacing = plan.regions.spacing[plan.k0:plan.k1]
    first = True
    for part in gl_parts(st, renderer.limits["max_element_index"] + 1):
        renderer.upload(part, tf, plan.view, spacing=spacing)
        renderer.draw(plan.view, opacity_model=opacity_model, corrected_lut=corrected_lut,
                      clear=first)
        first = False
    if first:
        renderer.draw(plan.view, opacity_model=opacity_model)
    return renderer.readback()


def over(front, back) -> np.ndarray:
    """Premultiplied ``front`` over ``back`` ((h, w, 4) float32 each)."""
    front = np.asarray(front, np.float32)
    return front + (np.float32(1) - front[..., 3:4]) * np.asarray(back, np.float32)
