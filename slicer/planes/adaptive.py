"""Adaptive slicing (the paper's section 5): plane spacing that varies with depth.

The spacing minimises an error model of slicing under a total plane budget
``K``, each region's width kept in ``[Δs_o, Δs_max]`` (the Nyquist and the
relaxed spacing): a midpoint-rule error ``∫ (κ Δs² / 24 + β Δs / 4) dz`` with
``κ`` the kinks of the TF-mapped integrand along depth (tet faces, TF nodes)
and ``β`` the jumps at the mesh boundary, both weighted by projected area and
computed from the mesh and the TF's LUT without ray casting. The optimum has
``κ Δs³ / 12 + β Δs² / 4 = λ`` at every depth, ``λ`` found by bisection. The
result is :meth:`ZRegions.from_bounds`. Derivation and study:
``docs/quality.md`` (Adaptive slicing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import ADAPTIVE_BINS_PER_NYQUIST, ADAPTIVE_MIN_BINS, DEFAULT_REGIONS, LUT_SIZE
from ..errors import SlicingError
from .spacing import depth_range, nyquist_count
from .regions import ZRegions

__all__ = ["adaptive_regions", "importance_profile", "ImportanceProfile"]


@dataclass(frozen=True)
class ImportanceProfile:
    """The error model's weights over depth bins.

    Attributes
    ----------
    edges : (g + 1,) float64
        Bin edges in view depth, ``z_min .. z_max``.
    kappa : (g,) float64
        Kink strength per unit depth (interior error weight).
    beta : (g,) float64
        Boundary jump per unit depth (boundary error weight).
    """

    edges: np.ndarray
    kappa: np.ndarray
    beta: np.ndarray

    @property
    def widths(self) -> np.ndarray:
        return np.diff(self.edges)

    def spacing(self, lam) -> np.ndarray:
        """(g,) float64: the unclipped optimal spacing for multiplier ``lam``:
        the root of ``kappa x³ / 12 + beta x² / 4 = lam``."""
        k, b = self.kappa / 12.0, self.beta / 4.0
        lam = float(lam)
        # bracket: the root is below both single-term roots
        with np.errstate(divide="ignore", invalid="ignore"):
            hi = np.fmin(np.cbrt(lam / k), np.sqrt(lam / b))
        hi = np.where(np.isfinite(hi), hi, np.inf)
        lo = np.zeros_like(hi)
        fin = np.isfinite(hi)
        hi = np.where(fin, hi, 0.0)
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            f = (k * mid + b) * mid * mid - lam
            up = f > 0
            hi = np.where(fin & up, mid, hi)
            lo = np.where(fin & ~up, mid, lo)
        return np.where(fin, 0.5 * (lo + hi), np.inf)

    def error(self, spacing) -> float:
        """Modelled error ``∫ (kappa Δs² / 24 + beta Δs / 4) dz`` for per-bin spacing."""
        s = np.asarray(spacing, np.float64)
        return float(np.sum((self.kappa * s * s / 24.0 + self.beta * s / 4.0) * self.widths))


def _spread(edges, zmin, zmax, mass):
    """Distribute each item's ``mass`` uniformly over ``[zmin, zmax]``; return the
    mass in each bin of ``edges`` (an item of zero extent lands in one bin)."""
    g = len(edges) - 1
    out = np.zeros(g)
    d = zmax - zmin
    flat = d <= 0
    if flat.any():
        idx = np.clip(np.searchsorted(edges, zmin[flat], side="right") - 1, 0, g - 1)
        np.add.at(out, idx, mass[flat])
    ok = ~flat
    if ok.any():
        lo, hi, m = zmin[ok], zmax[ok], mass[ok]
        slope = m / (hi - lo)
        # F(e) = sum slope * (clip(e, lo, hi) - lo): ramps starting at lo, stopping at hi
        F = _ramps(edges, lo, slope) - _ramps(edges, hi, slope)
        part = np.diff(F)
        # F is a difference of large cumulative sums: below its rounding, a bin is empty
        # (never negative, which would read as "needs the finest spacing")
        noise = 64 * np.finfo(np.float64).eps * float(np.abs(F).max(initial=0.0))
        part[part <= noise] = 0.0
        out += part
    return out


def _ramps(edges, start, slope):
    """``sum_i slope_i * max(0, e - start_i)`` at every edge ``e``."""
    o = np.argsort(start)
    s, k = start[o], slope[o]
    cs_k = np.concatenate([[0.0], np.cumsum(k)])
    cs_ks = np.concatenate([[0.0], np.cumsum(k * s)])
    n = np.searchsorted(s, edges, side="right")    # starts <= e
    return edges * cs_k[n] - cs_ks[n]


def _faces(tets):
    """Unique faces of a tet mesh and the tets on either side.

    Returns
    -------
    faces : (f, 3) int64
    t0, t1 : (f,) int64
        The two tets of each face; ``t1 == -1`` on the boundary.
    """
    faces = np.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 2, 3]], tets[:, [0, 1, 3]],
                            tets[:, [0, 1, 2]]])
    owner = np.tile(np.arange(len(tets)), 4)
    key = np.sort(faces, axis=1)
    order = np.lexsort(key.T[::-1])
    key, owner = key[order], owner[order]
    first = np.r_[True, np.any(key[1:] != key[:-1], axis=1)]
    start = np.flatnonzero(first)
    count = np.diff(np.r_[start, len(key)])
    t0 = owner[start]
    t1 = np.where(count >= 2, owner[np.minimum(start + 1, len(key) - 1)], -1)
    return key[start], t0, t1


def _integrand_table(tf, lut_size):
    """(n, 4) float64: the integrand ``(tau, tau r, tau g, tau b)`` at the LUT nodes."""
    lut = np.asarray(tf.lut(lut_size), np.float64)
    tau = lut[:, 3] / tf.unit_distance
    return np.column_stack([tau, tau[:, None] * lut[:, :3]])


def _tet_gradients(q, ts):
    """(m, 3) float64: gradient of the linear field in each tet (view space)."""
    m3 = q[:, 1:] - q[:, :1]
    rhs = ts[:, 1:] - ts[:, :1]
    det = np.linalg.det(m3)
    good = np.abs(det) > 0
    grad = np.zeros((len(ts), 3))
    grad[good] = np.linalg.solve(m3[good], rhs[good][..., None])[..., 0]
    return grad


def _projected_area(fq):
    a = fq[:, 1, :2] - fq[:, 0, :2]
    b = fq[:, 2, :2] - fq[:, 0, :2]
    return 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])


def importance_profile(mesh, view, *, tf=None, field=None, bins=None,
                       lut_size=LUT_SIZE) -> ImportanceProfile:
    """The error model's ``kappa`` and ``beta`` over depth bins (see the module doc).

    Parameters
    ----------
    mesh : TetMesh
    view : View
    tf : TransferFunction, optional
        With it, the kinks of the integrand along depth (at tet faces and at TF
        nodes) and its jumps at the mesh boundary; without it, geometry only.
    field : str, optional
    bins : int, optional
        Depth bins (default: ``ADAPTIVE_BINS_PER_NYQUIST`` per Nyquist region,
        at least ``ADAPTIVE_MIN_BINS``).
    """
    z0, z1 = depth_range(mesh, view)
    if bins is None:
        bins = max(ADAPTIVE_MIN_BINS, ADAPTIVE_BINS_PER_NYQUIST * nyquist_count(mesh, view))
    edges = np.linspace(z0, z1, int(bins) + 1)
    widths = np.diff(edges)
    vs = view.project(mesh.points)
    q = vs[mesh.tets]                                   # (m, 4, 3)
    tz = q[..., 2]
    zmin, zmax = tz.min(1), tz.max(1)
    d = np.maximum(zmax - zmin, 1e-300)
    vol = mesh.volumes
    if tf is None:
        kappa_mass = vol / d / d                        # (V/d) * (1/d) per unit depth, * d
        kappa = _spread(edges, zmin, zmax, kappa_mass) / widths
        return ImportanceProfile(edges, kappa, np.zeros_like(kappa))

    name = mesh.field_name(field) if mesh.fields else None
    s = np.asarray(mesh.fields[name] if name else np.zeros(mesh.n_points), np.float64)
    if tf.range is None:
        tf = tf.with_range(float(s.min()), float(s.max()))
    table = _integrand_table(tf, lut_size)              # (n, 4) integrand at LUT nodes
    n = len(table)
    scale, offset = tf.scale_offset()
    dq = np.diff(table, axis=0) * ((n - 1) * scale)     # (n - 1, 4) d(integrand)/ds
    ts = s[mesh.tets]
    grad_z = _tet_gradients(q, ts)[:, 2]
    # slope of the integrand along depth in each tet (0 where the TF is clamped)
    u = (ts.mean(1) * scale + offset) * (n - 1)
    i = np.clip(np.floor(u).astype(np.int64), 0, n - 2)
    inside = (u >= 0) & (u <= n - 1)
    slope = dq[i] * (grad_z * inside)[:, None]          # (m, 4)
    faces, t0, t1 = _faces(mesh.tets)
    fq = vs[faces]
    area = _projected_area(fq)
    fz = fq[..., 2]
    interior = t1 >= 0
    # kinks at faces: the slope jumps between the two tets, on every ray through the face
    jump = np.abs(slope[t0[interior]] - slope[t1[interior]]).sum(1)
    kappa = _spread(edges, fz[interior].min(1), fz[interior].max(1),
                    area[interior] * jump)
    # kinks inside tets, where the scalar crosses a TF node: |change of slope| * |ds/dz|,
    # on the rays through the tet (its mean cross-section V / d)
    node_kink = np.abs(np.diff(dq, axis=0)).sum(1)      # (n - 2,) at nodes 1 .. n - 2
    cum = np.concatenate([[0.0], np.cumsum(node_kink), [node_kink.sum()]])  # at nodes 0..n-1
    nodes = np.arange(n, dtype=np.float64)
    umin = np.clip((ts.min(1) * scale + offset) * (n - 1), 0, n - 1)
    umax = np.clip((ts.max(1) * scale + offset) * (n - 1), 0, n - 1)
    crossed = np.interp(umax, nodes, cum) - np.interp(umin, nodes, cum)
    kappa += _spread(edges, zmin, zmax, vol / d * crossed * np.abs(grad_z))
    # jumps at the boundary: from nothing to the integrand there
    bnd = ~interior
    sf = s[faces[bnd]].mean(1)
    uf = np.clip((sf * scale + offset) * (n - 1), 0, n - 1)
    qf = np.array([np.interp(uf, nodes, table[:, c]) for c in range(4)]).sum(0)
    beta = _spread(edges, fz[bnd].min(1), fz[bnd].max(1), area[bnd] * qf)
    return ImportanceProfile(edges, kappa / widths, beta / widths)


def adaptive_regions(mesh, view, budget, *, tf=None, field=None, relaxed=DEFAULT_REGIONS,
                     bins=None, lut_size=LUT_SIZE, profile=None, min_spacing=None) -> ZRegions:
    """Non-uniform z-regions minimising the slicing error model under a plane budget.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    budget : int
        Total number of regions (planes), between ``relaxed`` and the Nyquist count.
        At or above the Nyquist count every region can be at the Nyquist spacing:
        uniform regions are returned.
    tf : TransferFunction, optional
        The transfer function the image will use (recommended); None: geometry only.
    field : str, optional
    relaxed : int
        Region count of the coarsest allowed spacing ``Δs_max = extent / relaxed``
        (the paper's user-given numRegions); lowered to ``budget`` if larger.
    bins : int, optional
        Depth bins of the importance profile.
    profile : ImportanceProfile, optional
        Reuse a profile computed by :func:`importance_profile`.
    min_spacing : float, optional
        The finest spacing allowed; default the Nyquist spacing ``Δs_o`` (the
        paper's floor). A smaller value lets important depths go finer than
        Nyquist (budgets up to ``extent / min_spacing`` are then meaningful).

    Returns
    -------
    ZRegions
        ``budget`` regions over the mesh's depth range, each ``Δs_o <= width <= Δs_max``.
        When the budget is more than the model can use (every depth that matters
        at ``Δs_o``, the rest at ``Δs_max``), the spare planes tighten the
        relaxed spacing where nothing matters.
    """
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 1:
        raise SlicingError(f"the plane budget must be a positive integer, got {budget!r}")
    budget = int(budget)
    if isinstance(relaxed, bool) or not isinstance(relaxed, (int, np.integer)) or relaxed < 1:
        raise SlicingError(f"relaxed must be a positive integer (regions), got {relaxed!r}")
    z0, z1 = depth_range(mesh, view)
    extent = z1 - z0
    n_nyq = nyquist_count(mesh, view)
    ds_o = extent / n_nyq
    if min_spacing is not None:
        ds_o = float(min_spacing)
        if not np.isfinite(ds_o) or ds_o <= 0:
            raise SlicingError(f"min_spacing must be a positive number, got {min_spacing!r}")
        n_nyq = max(1, int(np.floor(extent / ds_o)))
    if budget >= n_nyq:
        return ZRegions.uniform_regions(z0, z1, budget)
    relaxed = min(int(relaxed), budget)
    if relaxed == budget:
        return ZRegions.uniform_regions(z0, z1, budget)
    ds_max = extent / relaxed
    prof = profile if profile is not None else importance_profile(
        mesh, view, tf=tf, field=field, bins=bins, lut_size=lut_size)
    w = prof.widths

    def count(lam, cap=ds_max):
        x = np.clip(prof.spacing(lam), ds_o, cap)
        return float(np.sum(w / x)), x

    if not np.any((prof.kappa > 0) | (prof.beta > 0)):
        return ZRegions.uniform_regions(z0, z1, budget)
    lam_min = np.exp(-200.0)
    most, _ = count(lam_min)
    if most < budget:
        # every depth that matters is at the Nyquist spacing and the rest at the
        # relaxed one, with planes to spare: tighten the relaxed spacing instead
        lo, hi = ds_o, ds_max
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if count(lam_min, mid)[0] > budget:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-15 * ds_max:
                break
        _, x = count(lam_min, hi)
    else:
        # bracket lambda in log space: small lambda -> fine everywhere (n_nyq planes)
        lo, hi = -200.0, 200.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if count(np.exp(mid))[0] > budget:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-12:
                break
        _, x = count(np.exp(hi))
    rho = w / x
    cum = np.concatenate([[0.0], np.cumsum(rho)])
    cum *= budget / cum[-1]                              # exactly `budget` planes
    bounds = np.interp(np.arange(budget + 1, dtype=np.float64), cum, prof.edges)
    bounds[0], bounds[-1] = z0, z1
    return ZRegions.from_bounds(bounds)
