"""The ``quake`` dataset: the paper's motivating scenario, generated.

The paper opens with "an earthquake simulation dataset (11,800,639 vertices,
69,448,288 tetrahedra), with associated vector attributes for 800 time-steps per
node". ``quake`` has those counts (within 1%) and such a field:

* **The mesh** is a crust volume of 100 km x 100 km x 30 km, meshed the way layered
  seismic meshes are: an unstructured, graded triangulation of the surface (scipy's
  Delaunay of jittered points whose density rises towards a fault trace), extruded
  through layers that thin towards the surface, every interior point jittered in
  depth, and each prism split into three tets by its vertices' global order (so
  shared faces split the same way: a conforming mesh). Not a structured grid.
* **The field** is a deterministic vector field (ground velocity, km/s scaled to
  cm/s) on every point at 800 steps over 40 s: a P front (radial) and an S front
  (transverse, along the fault's slip) from a hypocentre on the fault, Ricker
  pulses with geometric spreading and anelastic attenuation, amplified in a soft
  sedimentary basin near the surface.

``quake-small`` is the same at 1/64 of the counts, for the tests. Everything is
pure NumPy and deterministic for a seed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.edge_table import blocks, index_dtype

#: The paper's counts.
PAPER_POINTS = 11_800_639
PAPER_TETS = 69_448_288

#: Domain (km): x, y extent and depth.
EXTENT = (100.0, 100.0, 30.0)


@dataclass(frozen=True)
class QuakeSpec:
    """The shape of a quake mesh and its time series.

    Attributes
    ----------
    surface_points : int
        Target points of the surface triangulation (before thinning noise).
    layers : int
        Layers of prisms (3 tets each) under each surface triangle.
    steps : int
        Time steps of the field.
    duration : float
        Seconds the steps span.
    seed : int
    """

    surface_points: int
    layers: int
    steps: int = 800
    duration: float = 40.0
    seed: int = 1

    @property
    def times(self) -> np.ndarray:
        """(steps,) float64: the step times, from 0 to ``duration``."""
        return np.linspace(0.0, self.duration, self.steps)


#: ``quake``: about 227k surface points x 52 levels = 11.82M points (paper +0.2%) and
#: 3 x 453k triangles x 51 layers = 69.17M tets (paper -0.4%).
QUAKE = QuakeSpec(surface_points=224_498, layers=51)
#: ``quake-small``: 1/64 of the paper's tets (within 1%; points +5%, its surface being
#: coarser), 800 steps.
QUAKE_SMALL = QuakeSpec(surface_points=3_380, layers=51)

#: Hypocentre (km), on the fault, 12 km deep.
HYPOCENTRE = (38.0, 50.0 + 0.2 * (38.0 - 50.0), 12.0)
#: P and S speeds (km/s), dominant frequency (Hz), quality factor.
VP, VS, F0, Q = 6.0, 3.5, 0.5, 200.0
#: The basin: centre (km), semi-axes (km), depth (km), amplification at its centre.
BASIN = ((68.0, 62.0), (16.0, 10.0), 3.0, 2.5)


def fault_distance(x, y):
    """Horizontal distance (km) to the fault trace ``y = 50 + 0.2 (x - 50)``."""
    return np.abs(y - 50.0 - 0.2 * (x - 50.0)) / np.hypot(1.0, 0.2)


def _surface_points(spec: QuakeSpec, rng) -> np.ndarray:
    """(k, 2) float64: jittered surface points, three times as dense near the fault."""
    lx, ly, _ = EXTENT
    # the local density relative to the far field: 3x within 5 km of the fault, 1x past 25 km
    def density(x, y):
        d = fault_distance(x, y)
        return 1.0 + 2.0 * np.clip((25.0 - d) / 20.0, 0.0, 1.0)
    # a fine jittered grid at the densest spacing, thinned with probability density / 3
    xs = np.linspace(0, lx, 201)
    mean_density = float(np.mean(density(*np.meshgrid(xs, xs))))
    n_fine = spec.surface_points * 3.0 / mean_density
    h = np.sqrt(lx * ly / n_fine)
    nx, ny = int(np.ceil(lx / h)) + 1, int(np.ceil(ly / h)) + 1
    gx, gy = np.meshgrid(np.linspace(0, lx, nx), np.linspace(0, ly, ny), indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    inner = (gx > 0) & (gx < lx) & (gy > 0) & (gy < ly)
    jit = 0.3 * h
    gx = np.where(inner, gx + rng.uniform(-jit, jit, gx.shape), gx)
    gy = np.where(inner, gy + rng.uniform(-jit, jit, gy.shape), gy)
    boundary = ~inner
    keep = boundary | (rng.random(gx.shape) < density(gx, gy) / 3.0)
    return np.stack([gx[keep], gy[keep]], axis=1)


def _layer_depths(layers: int) -> np.ndarray:
    """(layers + 1,) float64: depths (km, positive down) of the levels, thinner near the surface."""
    s = np.linspace(0.0, 1.0, layers + 1)
    return EXTENT[2] * s ** 1.6


def quake_mesh(spec: QuakeSpec = QUAKE_SMALL, *, progress=None):
    """Points and tets of a quake mesh.

    Parameters
    ----------
    spec : QuakeSpec
    progress : callable, optional
        Called with the number of layers done.

    Returns
    -------
    points : (n, 3) float64
        x, y (km) and z = -depth (km): the surface is z = 0.
    tets : (m, 4) int32 or int64
        Positively oriented.
    """
    from scipy.spatial import Delaunay
    rng = np.random.default_rng(spec.seed)
    xy = _surface_points(spec, rng)
    tri = Delaunay(xy).simplices.astype(np.int64)
    k, levels = len(xy), spec.layers + 1
    depth = _layer_depths(spec.layers)
    n = k * levels
    points = np.empty((n, 3))
    thick = np.diff(depth)
    for lv in range(levels):
        z = np.full(k, depth[lv])
        if 0 < lv < spec.layers:                          # jitter interior levels in depth
            z += rng.uniform(-0.25, 0.25, k) * min(thick[lv - 1], thick[lv])
        points[lv * k:(lv + 1) * k, 0:2] = xy
        points[lv * k:(lv + 1) * k, 2] = -z
    tets = _split_prisms(xy, tri, k, spec.layers, index_dtype(n), progress)
    return points, tets


def _split_prisms(xy, tri, k, layers, dtype, progress):
    """Three tets a prism, split by global vertex order: the prism over triangle
    (a, b, c) with a < b < c (a', b', c' its top, one level up) is (a, b, c, c'),
    (a, b, b', c') and (a, a', b', c'). Two prisms sharing a quad face split it
    along the same diagonal (from the face's lowest vertex id), so the mesh conforms.
    Tops lie straight above their bottoms, so each tet's orientation is the sign of
    the triangle (a, b, c) seen from above: + for the first and third, - for the
    second; negative ones get two vertices swapped."""
    srt = np.sort(tri, axis=1)
    a, b, c = srt[:, 0], srt[:, 1], srt[:, 2]
    pa, pb, pc = xy[a], xy[b], xy[c]
    ccw = ((pb[:, 0] - pa[:, 0]) * (pc[:, 1] - pa[:, 1])
           - (pb[:, 1] - pa[:, 1]) * (pc[:, 0] - pa[:, 0])) > 0
    nt = len(tri)
    tets = np.empty((3 * nt * layers, 4), dtype)
    for lv in range(layers):
        up, lo = lv * k, (lv + 1) * k                    # level lv lies above level lv + 1
        A, B, C, A1, B1, C1 = a + lo, b + lo, c + lo, a + up, b + up, c + up
        t1 = np.stack([A, B, C, C1], 1)
        t2 = np.stack([A, B, B1, C1], 1)
        t3 = np.stack([A, A1, B1, C1], 1)
        for t, positive in ((t1, ccw), (t2, ~ccw), (t3, ccw)):
            t[~positive] = t[~positive][:, [1, 0, 2, 3]]
        tets[3 * nt * lv:3 * nt * (lv + 1)] = np.stack([t1, t2, t3], axis=1).reshape(-1, 4)
        if progress is not None:
            progress(1)
    return tets


def ricker(t, f0=F0):
    """The Ricker wavelet of dominant frequency ``f0`` (Hz), peak at ``t = 0``."""
    a = (np.pi * f0 * t) ** 2
    return (1.0 - 2.0 * a) * np.exp(-a)


def basin_amplification(points) -> np.ndarray:
    """(n,) float: 1 outside the basin, up to ``BASIN[3]`` at its centre near the surface."""
    (cx, cy), (ax, ay), d, amp = BASIN
    r2 = ((points[:, 0] - cx) / ax) ** 2 + ((points[:, 1] - cy) / ay) ** 2
    depth = -points[:, 2]
    inside = np.clip(1.0 - r2, 0.0, 1.0) * np.clip(1.0 - depth / d, 0.0, 1.0)
    return 1.0 + (amp - 1.0) * inside


class QuakeField:
    """The velocity field of a quake mesh: ``field(t)`` is (n, 3) float32 at time ``t`` (s).

    Precomputes each point's distance, directions and amplitude once (O(n)); a step
    is then a few passes over the points.
    """

    #: The slip direction of the fault (along strike, horizontal).
    SLIP = np.array([1.0, 0.2, 0.0]) / np.hypot(1.0, 0.2)

    def __init__(self, points):
        p = np.asarray(points, np.float64)
        d = p - np.array([HYPOCENTRE[0], HYPOCENTRE[1], -HYPOCENTRE[2]])
        r = np.maximum(np.linalg.norm(d, axis=1), 0.5)
        self.r = r.astype(np.float32)
        rhat = d / r[:, None]
        # S motion: the slip direction with its radial part removed
        s = self.SLIP[None, :] - (rhat @ self.SLIP)[:, None] * rhat
        s /= np.maximum(np.linalg.norm(s, axis=1), 1e-9)[:, None]
        self.rhat = rhat.astype(np.float32)
        self.shat = s.astype(np.float32)
        amp = basin_amplification(p) / r                   # geometric spreading
        self.amp_p = (0.6 * amp * np.exp(-np.pi * F0 * r / (Q * VP))).astype(np.float32)
        self.amp_s = (1.0 * amp * np.exp(-np.pi * F0 * r / (Q * VS))).astype(np.float32)

    def __call__(self, t: float, out=None) -> np.ndarray:
        """(n, 3) float32: the velocity (cm/s) at time ``t`` (s); the source fires at 2 s."""
        t0 = float(t) - 2.0
        out = np.empty((len(self.r), 3), np.float32) if out is None else out
        for s, e in blocks(len(self.r), 1 << 20):
            r = self.r[s:e]
            wp = self.amp_p[s:e] * ricker(t0 - r / VP).astype(np.float32)
            ws = self.amp_s[s:e] * ricker(t0 - r / VS).astype(np.float32)
            out[s:e] = 100.0 * (wp[:, None] * self.rhat[s:e] + ws[:, None] * self.shat[s:e])
        return out

    def magnitude_bound(self) -> float:
        """An upper bound of the speed over all times (|ricker| <= 1)."""
        return float(100.0 * np.max(self.amp_p + self.amp_s))


# ------------------------------------------------------------------ the store
#: The generated datasets and their specs.
SPECS = {"quake": QUAKE, "quake-small": QUAKE_SMALL}
#: The steps' dtype in the store: float16 (11-bit significand, relative error at
#: most 2^-11 of a value; the field never exceeds 65504 cm/s), Blosc zstd with
#: byte shuffle. ``docs/datasets.md`` gives the error against float32.
STEPS_DTYPE = np.float16
#: Generate fewer steps than the spec's (spanning the same duration), for trials and
#: tests; the cached store's name then says so (``quake-small-s6.zarr``).
STEPS_ENV = "SLICER_QUAKE_STEPS"
#: Compressed bytes of a step value against its float16 bytes, measured on
#: ``quake-small`` (800 steps); the disk estimate takes 1.5 times it.
STEP_RATIO = 0.25
#: What changes the store a spec gives (bump when the generator changes; 2: a step's
#: chunks of about 512 kB).
GENERATOR_VERSION = 2


def steps_for(name=None, steps=None) -> int:
    """The number of steps a quake store is built with: ``steps``, else
    ``$SLICER_QUAKE_STEPS``, else the spec's 800."""
    from ..errors import DatasetError
    if steps is None:
        env = os.environ.get(STEPS_ENV, "").strip()
        if not env:
            return SPECS.get(name, QUAKE_SMALL).steps
        steps = env
    try:
        n = int(steps)
    except (TypeError, ValueError):
        n = 0
    if n < 1:
        raise DatasetError(f"{STEPS_ENV} / steps must be a positive integer, got {steps!r}")
    return n


def store_name(name, steps=None) -> str:
    """The cache name of a quake store: ``quake-small``, or ``quake-small-s6`` with
    fewer (or more) steps than the spec's."""
    n = steps_for(name, steps)
    return name if n == SPECS[name].steps else f"{name}-s{n}"


def estimate_bytes(spec: QuakeSpec, steps=None) -> dict:
    """An estimate of a quake store's size on disk: ``mesh`` (its arrays
    uncompressed: an upper bound), ``steps`` (:data:`STEP_RATIO` x 1.5 of the
    float16 values) and ``total``."""
    steps = spec.steps if steps is None else int(steps)
    k = _surface_count(spec)
    n = k * (spec.layers + 1)
    m = 3 * 2 * k * spec.layers                      # about 2 triangles a surface point
    mesh = n * (24 + 8) + m * (16 + 8)
    vals = int(n * 3 * np.dtype(STEPS_DTYPE).itemsize * steps * STEP_RATIO * 1.5)
    return {"mesh": int(mesh), "steps": vals, "total": int(mesh + vals)}


def _surface_count(spec):
    """About the surface points a spec gives (its target)."""
    return int(spec.surface_points * 1.03)


def check_disk(location, need, what="the store"):
    """Refuse (one :class:`~slicer.store.StoreError` line, with the estimate) when the
    file system of ``location`` has less than ``need`` bytes free."""
    import shutil

    from ..memory import format_bytes
    from ..store.format import StoreError, local_path
    local = local_path(location)
    if local is None:
        return
    p = Path(local).resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    free = shutil.disk_usage(p).free
    if free < need:
        raise StoreError(f"not enough disk for {what}: it needs about {format_bytes(need)} "
                         f"(estimate), {format_bytes(free)} are free on {p}",
                         path=os.fspath(location))


def _fingerprint(spec, steps, tets_per_brick):
    import hashlib
    key = [GENERATOR_VERSION, spec.surface_points, spec.layers, int(steps), spec.duration,
           spec.seed, str(np.dtype(STEPS_DTYPE)), int(tets_per_brick)]
    return hashlib.sha1(repr(key).encode()).hexdigest()


def e_min(points, tets) -> float:
    """The shortest edge length of ``tets`` (blocks of tets, no edge table)."""
    best = np.inf
    pairs = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
    for s, e in blocks(len(tets), 1 << 20):
        t = tets[s:e]
        for i, j in pairs:
            d = points[t[:, i]] - points[t[:, j]]
            best = min(best, float(np.sqrt(np.einsum("ij,ij->i", d, d).min())))
    return best


def write_quake_store(location, name="quake-small", *, steps=None, tets_per_brick=None,
                      overwrite=False) -> dict:
    """Generate the ``quake`` or ``quake-small`` dataset into a store at ``location``.

    The mesh, then every step's ``velocity`` ((n, 3), :data:`STEPS_DTYPE`), with
    progress bars; a rerun of a finished build returns at once, an interrupted
    one resumes at its last finished step. The free disk is checked first.

    Parameters
    ----------
    location : str or path
    name : {"quake", "quake-small"}
    steps : int, optional
        Default :func:`steps_for` (800, or ``$SLICER_QUAKE_STEPS``).
    tets_per_brick : int, optional

    Returns
    -------
    dict
        :func:`slicer.store.write_store`'s summary.

    Raises
    ------
    StoreError
        Too little disk (with the estimate), or another store is there.
    """
    import time as _time

    from ..constants import BRICK_TETS
    from ..progress import bar
    from ..store.write import (STEP_CHUNK_BYTES, _complete_fingerprint, _summary, store_bytes,
                               write_store)
    from ..store.format import PARTIAL_SUFFIX, local_path
    t0 = _time.perf_counter()
    spec = SPECS[name]
    n_steps = steps_for(name, steps)
    spec = QuakeSpec(spec.surface_points, spec.layers, n_steps, spec.duration, spec.seed)
    b = int(tets_per_brick or BRICK_TETS)
    fp = _fingerprint(spec, n_steps, b)
    if _complete_fingerprint(location) == fp:
        return dict(_summary(location, t0), resumed=True, up_to_date=True)
    est = estimate_bytes(spec)
    local = local_path(location)
    have = 0
    if local is not None and os.path.isdir(local + PARTIAL_SUFFIX):
        have = store_bytes(local + PARTIAL_SUFFIX)
    check_disk(location, max(est["total"] - have, 0), f"the {name} store")
    with bar(spec.layers, f"{name}: mesh", "layer") as pb:
        points, tets = quake_mesh(spec, progress=pb.update)
    field = QuakeField(points)
    times = spec.times
    info = {"n_degenerate": 0, "positive": True, "grid": None, "source": name,
            "e_min": e_min(points, tets)}
    prov = {"source": name, "generator": "slicer.io.quake.write_quake_store",
            "spec": {"surface_points": spec.surface_points, "layers": spec.layers,
                     "steps": n_steps, "duration": spec.duration, "seed": spec.seed},
            "n_steps": n_steps}
    res = write_store(location, points, tets, fields=lambda k: {"velocity": field(times[k])},
                      times=times, tets_per_brick=b, dtype=STEPS_DTYPE, provenance=prov,
                      fingerprint=fp, overwrite=overwrite, mesh_info=info,
                      step_chunk_bytes=STEP_CHUNK_BYTES)
    res["seconds"] = _time.perf_counter() - t0
    res["estimate"] = est
    return res
