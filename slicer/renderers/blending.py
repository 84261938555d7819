"""Blending modes besides ``composite`` and Phong shading with a headlight: the
per-pixel accumulators and lighting factors every renderer path shares.

A non-composite mode keeps a per-pixel *state* ``(n, 2)`` float (column 0 a
value, column 1 a weight), which fragments (or exact ray segments) update
order-independently and which partial images combine by :func:`combine`
(maximum for ``maximum`` / ``minimum``, a sum for ``average`` / ``additive``);
:func:`resolve` turns a state into premultiplied RGBA. The modes, VTK's blend
modes with per-unit-distance weights (``docs/optics.md`` section 8):

* ``maximum``: state ``(max clamp(t), covered)``; colour and opacity of the TF
  at the maximum, ``(c · a, a)`` with ``a`` clamped to [0, 1].
* ``minimum``: state ``(max (1 - clamp(t)), covered)``, then as ``maximum``.
* ``average``: state ``(∫ a(t) t dz, ∫ dz)``; grey ``v = clamp(ratio)``, opacity 1.
* ``additive``: state ``(∫ a(t) t dz, ∫ dz)``; grey ``v = clamp(∫ a t dz / u)``, opacity 1.

Shading (``docs/optics.md`` section 9): the gradient of a linear tet is constant,
computed once per mesh (:func:`tet_gradients`); every slice triangle lies in one
tet (:func:`triangle_tets`) and carries its exact gradient; the lit colour is
``c · (ka + kd |n·l|) + ks |n·l|^p`` with the light at the eye.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from ..constants import BLEND_MODES, SHADE_AMBIENT, SHADE_DIFFUSE, SHADE_MAX_SPECULAR_POWER, \
    SHADE_SPECULAR, SHADE_SPECULAR_POWER
from ..errors import RenderError
from ..validate import suggest

__all__ = ["BLEND_MODES", "check_blending", "fragment_state", "accumulate", "combine",
           "resolve", "resolve_image", "empty_state", "Lighting", "check_lighting", "tet_gradients",
           "triangle_tets", "lighting_factors", "triangle_shading", "segment_shading"]


def check_blending(mode) -> str:
    """``mode`` if it is one of :data:`BLEND_MODES`, else one line (with a did-you-mean)."""
    if isinstance(mode, str) and mode in BLEND_MODES:
        return mode
    hint = suggest(mode, BLEND_MODES) if isinstance(mode, str) else ""
    raise RenderError(f"blending must be one of {', '.join(BLEND_MODES)}, got {mode!r}"
                      + (f";{hint}" if hint else ""))


def empty_state(n: int) -> np.ndarray:
    """(n, 2) float64 zeros: the state of pixels no fragment reached."""
    return np.zeros((int(n), 2), np.float64)


def _lookup(lut, t):
    from .optics import lut_lookup
    return lut_lookup(lut, t)


def fragment_state(mode: str, t, lut, ds) -> np.ndarray:
    """(f, 2) float64: what each fragment adds to its pixel's state.

    Parameters
    ----------
    mode : str
        A non-composite mode.
    t : (f,) float
        Interpolated normalised scalar (clamped here).
    lut : (n, 4) float
        The transfer function's table (opacity per unit distance in column 3).
    ds : (f,) float
        Path length of the fragment's slab along its ray.
    """
    tc = np.clip(np.asarray(t, np.float64), 0.0, 1.0)
    if mode == "maximum":
        return np.column_stack([tc, np.ones_like(tc)])
    if mode == "minimum":
        return np.column_stack([1.0 - tc, np.ones_like(tc)])
    ds = np.asarray(ds, np.float64)
    a = _lookup(lut, tc)[:, 3]
    return np.column_stack([a * tc * ds, ds])


def accumulate(mode: str, state, pixel, values) -> None:
    """Update ``state`` (n, 2) in place with fragments' ``values`` at ``pixel``."""
    if mode in ("maximum", "minimum"):
        np.maximum.at(state, pixel, values)
    else:
        np.add.at(state, pixel, values)


def combine(mode: str, a, b) -> np.ndarray:
    """The state of two partial images (any order: the operators commute)."""
    return np.maximum(a, b) if mode in ("maximum", "minimum") else np.asarray(a) + b


def resolve(mode: str, state, lut, unit_distance: float) -> np.ndarray:
    """(n, 4) float64 premultiplied RGBA of a state (see the module docstring)."""
    state = np.asarray(state, np.float64).reshape(-1, 2)
    covered = state[:, 1] > 0
    out = np.zeros((len(state), 4))
    if mode in ("maximum", "minimum"):
        t = state[:, 0] if mode == "maximum" else 1.0 - state[:, 0]
        c = _lookup(lut, t)
        a = np.clip(c[:, 3], 0.0, 1.0)
        out[:, :3] = c[:, :3] * a[:, None]
        out[:, 3] = a
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            v = state[:, 0] / (state[:, 1] if mode == "average" else float(unit_distance))
        v = np.clip(np.where(covered, v, 0.0), 0.0, 1.0)
        out[:, :3] = v[:, None]
        out[:, 3] = 1.0
    out[~covered] = 0.0
    return out


def resolve_image(mode: str, state, tf, size) -> np.ndarray:
    """(h, w, 4) float64: :func:`resolve` of an image's state (an (h, w, 4) image
    of transparent black, a reduction of no slab, resolves to itself)."""
    from ..constants import LUT_SIZE
    w, h = size
    state = np.asarray(state)
    if state.shape[-1] == 4:
        return np.zeros((h, w, 4))
    return resolve(mode, state, tf.lut(LUT_SIZE), tf.unit_distance).reshape(h, w, 4)


# ------------------------------------------------------------------ shading
@dataclass(frozen=True)
class Lighting:
    """Phong coefficients of ``shade=True`` (pyvista's names and defaults).

    ``gradient_opacity``: VTK's gradient opacity as one number ``G`` (normalised
    scalar per world unit): the opacity is scaled by ``min(1, |grad t| / G)``;
    None leaves it unchanged.
    """

    ambient: float = SHADE_AMBIENT
    diffuse: float = SHADE_DIFFUSE
    specular: float = SHADE_SPECULAR
    specular_power: float = SHADE_SPECULAR_POWER
    gradient_opacity: float | None = None


def check_lighting(ambient=None, diffuse=None, specular=None, specular_power=None,
                   gradient_opacity=None, *, blending="composite", prefix="") -> Lighting:
    """A :class:`Lighting` from optional values (None: pyvista's default); one line
    for a value out of range or for shading a non-composite mode.

    ``prefix`` is put before the names in messages (``"--"`` for the CLI).
    """
    if blending != "composite":
        raise RenderError(f"{prefix}shade applies to blending 'composite' only (a "
                          f"{blending!r} projection has no surface to light)")
    vals = {}
    for name, v, default, hi in (("ambient", ambient, SHADE_AMBIENT, 1.0),
                                 ("diffuse", diffuse, SHADE_DIFFUSE, 1.0),
                                 ("specular", specular, SHADE_SPECULAR, 1.0),
                                 ("specular_power", specular_power, SHADE_SPECULAR_POWER,
                                  SHADE_MAX_SPECULAR_POWER)):
        v = default if v is None else v
        shown = prefix + (name.replace("_", "-") if prefix else name)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not np.isfinite(v) or not 0.0 <= float(v) <= hi:
            raise RenderError(f"{shown} must be a number in [0, {hi:g}], got {v!r}")
        vals[name] = float(v)
    if gradient_opacity is not None:
        g = gradient_opacity
        if isinstance(g, bool) or not isinstance(g, (int, float, np.floating, np.integer)) \
                or not np.isfinite(g) or not float(g) > 0:
            shown = prefix + ("gradient-opacity" if prefix else "gradient_opacity")
            raise RenderError(f"{shown} must be a positive number, got {g!r}")
        gradient_opacity = float(g)
    return Lighting(**vals, gradient_opacity=gradient_opacity)


_GRADIENTS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def tet_gradients(mesh, field=None) -> np.ndarray:
    """(n_tets, 3) float64: the world-space gradient of the field in every tet,
    exact for the linear interpolant (constant per tet); computed once per mesh
    and field. Degenerate (zero-volume) tets get a zero gradient."""
    name, values = mesh.scalar(field)
    per_mesh = _GRADIENTS.setdefault(mesh, {})
    g = per_mesh.get(name)
    if g is None:
        p = np.asarray(mesh.points, np.float64)
        tets = np.asarray(mesh.tets, np.int64)
        s = np.asarray(values, np.float64)
        d = p[tets[:, 1:]] - p[tets[:, :1]]                   # (n, 3, 3): edge rows
        ds = s[tets[:, 1:]] - s[tets[:, :1]]                  # (n, 3)
        det = np.linalg.det(d)
        ok = np.abs(det) > 0
        g = np.zeros((len(tets), 3))
        if ok.any():
            g[ok] = np.linalg.solve(d[ok], ds[ok][:, :, None])[:, :, 0]
        per_mesh[name] = g
    return g


def triangle_tets(stack, mesh) -> np.ndarray:
    """(t,) int64: the tet each slice triangle is a section of, -1 where it is
    not determined (a triangle lying in a mesh face, all corners welded).

    A corner on mesh edge ``(a, b)`` names both ends (one, when it is welded to
    a vertex); a section of tet ``T`` names exactly ``T``'s four vertices. The
    set is found without sorting: a sum of random 64-bit codes over its
    distinct vertices is looked up among the tets' sums (sorted once per mesh),
    and every hit is checked exactly (each named vertex is one of the tet's).
    """
    tris = np.asarray(stack.triangles).reshape(-1, 3)
    if len(tris) == 0:
        return np.zeros(0, np.int64)
    edges = np.asarray(mesh.edges)
    eid = np.take(np.asarray(stack.edge_ids), tris)                   # (t, 3)
    w = np.take(np.asarray(stack.weights), tris)
    ends = []                                                         # a0, b0, a1, b1, a2, b2
    for c in range(3):
        e = np.take(edges, eid[:, c], axis=0)
        a, b = e[:, 0], e[:, 1]
        on_b, on_a = w[:, c] == 1.0, w[:, c] == 0.0                   # welded to a vertex
        if on_b.any():
            a = np.where(on_b, b, a)
        if on_a.any():
            b = np.where(on_a, a, b)
        ends += [a, b]
    codes = _tet_codes(mesh)
    total = np.zeros(len(tris), np.uint64)
    count = np.zeros(len(tris), np.int8)
    with np.errstate(over="ignore"):
        for i, v in enumerate(ends):     # each vertex once: not equal to an earlier end
            new = np.ones(len(tris), bool)
            for u in ends[:i]:
                new &= v != u
            total += np.where(new, np.take(codes.code, v), np.uint64(0))
            count += new
    cand = codes.find(total)
    ok = (count == 4) & (cand >= 0)
    tv = np.take(codes.tets, np.maximum(cand, 0), axis=0).T.copy()     # (4, t)
    for v in ends:                       # exactly: every named vertex is one of the tet's
        ok &= (tv[0] == v) | (tv[1] == v) | (tv[2] == v) | (tv[3] == v)
    out = np.where(ok, cand, -1).astype(np.int64)
    retry = np.flatnonzero(~ok & (count == 4))   # a code collision (or none): exactly
    if len(retry):
        out[retry] = _match_exact(mesh, np.stack([v[retry] for v in ends], axis=1))
    return out


_TET_CODES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


class _TetCodes:
    """Per mesh, once: a random 64-bit code per point and an open-addressing
    hash table (linear probing, at most half full) from every tet's sum of its
    vertices' codes to the tet, so that a set of four vertices finds its tet in
    a few gathers (:meth:`find`)."""

    def __init__(self, mesh):
        self.code = np.random.default_rng(0x5EC7).integers(1, 2 ** 63, mesh.n_points,
                                                           dtype=np.uint64)
        self.tets = np.asarray(mesh.tets)
        c = self.code
        with np.errstate(over="ignore"):
            self.sums = (c[self.tets[:, 0]] + c[self.tets[:, 1]] + c[self.tets[:, 2]]
                         + c[self.tets[:, 3]])
        self.bits = max(1, int(np.ceil(np.log2(2 * len(self.tets)))))
        size = 1 << self.bits
        table = np.full(size, -1, np.int64)
        slot = self._slot(self.sums)
        pending = np.arange(len(self.tets))
        self.probes = 0
        while len(pending):                  # each round places one tet per free slot
            s = slot[pending]
            free = np.take(table, s) < 0
            uniq, first = np.unique(s[free], return_index=True)
            placed = pending[free][first]
            table[uniq] = placed
            left = np.ones(len(pending), bool)
            left[np.flatnonzero(free)[first]] = False
            pending = pending[left]
            slot[pending] = (slot[pending] + 1) & (size - 1)
            self.probes += 1
        self.table = table
        self.table_sums = np.where(table >= 0, self.sums[np.maximum(table, 0)], np.uint64(0))

    def _slot(self, keys):
        return (keys >> np.uint64(64 - self.bits)).astype(np.int64)

    def find(self, keys) -> np.ndarray:
        """(k,) int64: a tet whose code sum is each of ``keys``, -1 where none is."""
        out = np.full(len(keys), -1, np.int64)
        size = len(self.table)
        slot = self._slot(keys)
        active = np.arange(len(keys))
        for _ in range(self.probes):
            s = slot[active]
            t = np.take(self.table, s)
            hit = (t >= 0) & (np.take(self.table_sums, s) == keys[active])
            out[active[hit]] = t[hit]
            more = (t >= 0) & ~hit          # an empty slot ends the probe: not there
            active = active[more]
            if not len(active):
                break
            slot[active] = (slot[active] + 1) & (size - 1)
        return out


def _tet_codes(mesh) -> _TetCodes:
    cached = _TET_CODES.get(mesh)
    if cached is None:
        cached = _TET_CODES[mesh] = _TetCodes(mesh)
    return cached


def _match_exact(mesh, named) -> np.ndarray:
    """(r,) int64: the tet whose four vertices are exactly the distinct ids of
    each row of ``named`` ((r, 6) int), -1 where none is (rare: a code collision)."""
    tkeys = np.sort(np.asarray(mesh.tets, np.int64), axis=1)
    out = np.full(len(named), -1, np.int64)
    for i, row in enumerate(np.asarray(named, np.int64)):
        want = np.unique(row)
        if len(want) != 4:
            continue
        hit = np.flatnonzero((tkeys == want).all(axis=1))
        out[i] = hit[0] if len(hit) else -1
    return out


def lighting_factors(grad_view, lighting: Lighting, scale: float = 1.0) -> np.ndarray:
    """(m, 3) float64 ``(f, g, k)``: lit colour ``c f + g`` and opacity factor ``k``.

    Parameters
    ----------
    grad_view : (m, 3) float
        Gradient of the scalar in view space (x right, y up, z away from the eye).
    lighting : Lighting
    scale : float
        d t / d s of the transfer function (for the gradient opacity).

    Notes
    -----
    Headlight: the light and the eye lie along ``-z`` (directional, as VTK's
    headlight for a parallel view), so the half vector is the light vector and
    ``n·h = n·l = |g_z| / |g|`` (two-sided lighting, VTK's default); a zero
    gradient has no normal and gets the ambient term only, as in VTK.
    """
    g = np.asarray(grad_view, np.float64).reshape(-1, 3)
    mag = np.linalg.norm(g, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nl = np.where(mag > 0, np.abs(g[:, 2]) / mag, 0.0)
    nl = np.clip(nl, 0.0, 1.0)
    f = lighting.ambient + lighting.diffuse * nl
    spec = np.where(nl > 0, nl ** lighting.specular_power, 0.0) if lighting.specular_power > 0 \
        else (nl > 0).astype(np.float64)
    gterm = lighting.specular * spec
    k = np.ones_like(f)
    if lighting.gradient_opacity is not None:
        k = np.minimum(1.0, mag * abs(scale) / lighting.gradient_opacity)
    return np.column_stack([f, gterm, k])


def _view_gradients(mesh, field, view):
    return tet_gradients(mesh, field) @ np.asarray(view.basis, np.float64).T


def triangle_shading(stack, mesh, view, tf, lighting: Lighting, field=None) -> np.ndarray:
    """(t, 3) float64: :func:`lighting_factors` of every slice triangle, from the
    exact gradient of the tet it lies in (a triangle whose tet is not
    determined, see :func:`triangle_tets`, gets the ambient term only)."""
    tet = triangle_tets(stack, mesh)
    g = _view_gradients(mesh, field, view)
    gt = np.zeros((len(tet), 3))
    gt[tet >= 0] = g[tet[tet >= 0]]
    return lighting_factors(gt, lighting, tf.scale_offset()[0])


def segment_shading(mesh, view, tf, lighting: Lighting, field=None) -> np.ndarray:
    """(n_tets, 3) float64: :func:`lighting_factors` of every tet (the reference's)."""
    return lighting_factors(_view_gradients(mesh, field, view), lighting,
                            tf.scale_offset()[0])
