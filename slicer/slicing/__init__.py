"""Slicing a tetrahedral mesh into a stack of welded 2D triangle meshes.

For every plane, each tetrahedron it cuts gives a triangle (one vertex on one
side) or a quad split into two triangles (two and two). Methods differ only
in which tet-plane pairs they examine, and all give the same stack:

* ``zregion``: the planes of the regions between the tet's min- and
  max-depth regions (the paper's z-region paradigm, :mod:`.zregion`);
* ``yagel``: Yagel et al.'s sweep with sorted edges and active lists
  (:mod:`.yagel`), the baseline;
* ``brute``: every tet against every plane (:mod:`.brute`, the test oracle).

This module only dispatches; conventions are in ``docs/design.md``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np

from ..constants import BACKENDS, SLICING_METHODS
from ..errors import SlicingError
from ..planes.spacing import make_regions
from ..model.stack import SliceStack
from ..planes.regions import ZRegions
from ._cases import (CASE_COUNT, CASE_ORIENTATION, CASE_TRIANGLES, oriented_case_table,
                     plane_range, snap_depths)
from ._mesh import KernelMesh, ProjectedMesh, compact_index, kernel_mesh, project, \
    share_kernel_mesh
from .bricked import bricks_setting, mesh_bricks, slice_bricked
from .plan import BrickPlan, DrawPlan, brick_draw_plan, draw_plan
from .zregion import DEFAULT_MAX_PAIRS

if TYPE_CHECKING:
    from ..model.mesh import TetMesh
    from ..types import Backend, Method
    from ..model.view import View

__all__ = ["slice_mesh", "slice_projected", "draw_plan", "DrawPlan", "brick_draw_plan", "BrickPlan", "ProjectedMesh",
           "KernelMesh", "kernel_mesh", "share_kernel_mesh", "snap_depths", "CASE_TRIANGLES",
           "CASE_COUNT", "CASE_ORIENTATION", "oriented_case_table", "DEFAULT_MAX_PAIRS",
           "bricks_setting"]


def slice_mesh(mesh: TetMesh, view: View,
               regions: ZRegions | int | Literal["nyquist"] | None = None, *,
               field: str | None = None, method: Method = "zregion",
               clip: tuple[float, float] | None = None, max_pairs: int = DEFAULT_MAX_PAIRS,
               backend: Backend = "numpy", bricks: int | str | None = None) -> SliceStack:
    """Slice ``mesh`` with the planes of ``regions`` as seen from ``view``.

    Parameters
    ----------
    mesh : TetMesh
    view : View
    regions : ZRegions or int or "nyquist", optional
        The z-regions (one plane each); an int is a uniform count over the
        mesh's depth range; None means 32.
    field : str, optional
        Scalar field carried by the slices (default: the mesh's first field;
        a mesh without fields carries zeros).
    method : {"zregion", "yagel", "brute"}
    clip : (near, far), optional
        Keep only the planes whose depth is in ``[near, far]``.
    max_pairs : int
        Candidate pairs per chunk of planes (memory bound; z-region and brute).
    backend : {"numpy", "jax"}
        The z-region kernel's implementation; both give identical stacks.
        NumPy is the default: it is the faster on CPUs (``docs/performance.md``).
    bricks : "auto", 0 or int, optional
        Two-level z-regions (:mod:`.bricked`, z-region method): 0 slices flat
        (the paper's single level), N opens only the bricks of N tets that meet
        a plane, ``"auto"`` (default, see :func:`.bricked.bricks_setting`) the
        default bricks where they pay. The stack is the same bit for bit;
        ``stack.meta["bricks"]`` says what was opened.

    Returns
    -------
    SliceStack
    """
    _check(method, backend)
    if not isinstance(regions, ZRegions):
        regions = make_regions(mesh, view, regions=regions)
    k = plane_range(regions, clip)
    info = None
    if method == "zregion":
        br, auto = mesh_bricks(mesh, bricks)
        if br is not None:
            def dispatch(pm, kk, name):
                return _dispatch(pm, regions, kk, method, backend, max_pairs, name)
            stack, opened = slice_bricked(mesh, view, regions, k, br, dispatch, field, auto)
            if stack is not None:
                return stack
            info = dict(opened.info(br), tets_examined=mesh.n_tets)
    # the Yagel baseline keeps its own compact (int32) connectivity
    index = compact_index(mesh) if method == "yagel" else np.int64
    name, pm = project(mesh, view, regions, field, index=index)
    stack = _dispatch(pm, regions, k, method, backend, max_pairs, name)
    stack.meta["bricks"] = info or {"count": 0, "touched": 0, "tets_per_brick": 0,
                                    "tets_examined": mesh.n_tets}
    return stack


def slice_projected(vs, scalar, tets, tet_edges, edges, regions, *, method="zregion",
                    plane_range=None, max_pairs=DEFAULT_MAX_PAIRS, field=None,
                    tet_sign=None, backend="numpy") -> SliceStack:
    """Array-level slicing (what :func:`slice_mesh` calls, for arrays a caller has).

    Parameters
    ----------
    vs : (n, 3) float64
        View-space x, y, depth of every mesh point.
    scalar : (n,) float64
    tets : (m, 4) int
    tet_edges : (m, 6) int or (m * 6,) int
    edges : (e, 2) int, or a pair of (e,) int arrays (its two columns)
    regions : ZRegions
    method : {"zregion", "yagel", "brute"}
    plane_range : (k0, k1), optional
        Produce planes ``k0 .. k1 - 1`` only.
    tet_sign : {+1, -1}, optional
        Orientation of every tet in (x, y, depth) coordinates, when known:
        triangles are then oriented from the case table. None: from the sign
        of their area.
    backend : {"numpy", "jax"}
    """
    _check(method, backend)
    pm = ProjectedMesh.from_arrays(vs, scalar, tets, tet_edges, edges, regions,
                                   tet_sign=tet_sign)
    k = plane_range if plane_range is not None else (0, regions.num_regions)
    return _dispatch(pm, regions, k, method, backend, max_pairs, field)


def _check(method, backend):
    if method not in SLICING_METHODS:
        raise SlicingError(f"unknown method {method!r}; choose from "
                           f"{', '.join(SLICING_METHODS)}")
    if backend not in BACKENDS:
        raise SlicingError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")


def _dispatch(pm, regions, k, method, backend, max_pairs, field):
    if method == "yagel":
        from .yagel import slice_yagel
        return slice_yagel(pm, regions, k, field=field)
    if method == "brute":
        from .brute import slice_brute
        return slice_brute(pm, regions, k, max_pairs, field)
    if backend == "jax":
        from .zregion_jax import slice_zregion_jax
        return slice_zregion_jax(pm, regions, k, max_pairs, field)
    from .zregion import slice_zregion
    return slice_zregion(pm, regions, k, max_pairs, field)
