"""``make_renderer``: slice once in NumPy, then render images as a JAX function
of the point field and the transfer function's values (``docs/differentiable.md``)."""

from __future__ import annotations

import time
from functools import partial
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

from ..constants import DEFAULT_BACKGROUND, DEFAULT_IMAGE_SIZE, LUT_SIZE
from ..images import check_size
from ..renderers.optics import check_opacity_model
from .checks import DiffError, check_field
from .composite import composite, spread_padding, vertex_t
from .raster import Fragments, fragments
from .tf import TFMode, TFModel, tf_params

if TYPE_CHECKING:
    from numpy.typing import DTypeLike

    from ..model.mesh import TetMesh
    from ..pipeline.scene import Scene
    from ..model.stack import SliceStack
    from ..colour.transfer import TransferFunction
    from ..types import ArrayLike, Method, OpacityModel, PathLike
    from ..model.view import View
    from ..planes.regions import ZRegions

#: Layers composited per checkpointed block (a gradient keeps one image per block).
DEFAULT_BLOCK = 8


class DiffRenderer:
    """``render(field_values, tf_params) -> (h, w, 4)`` premultiplied RGBA.

    Made by :func:`make_renderer`; a callable that ``jax.jit``, ``jax.grad``,
    ``jax.vjp``, ``jax.jvp`` and ``jax.vmap`` take. The geometry (the stack, the
    pixel coverage) is fixed; ``field_values`` (n_points,) and the pytree
    ``tf_params`` are the inputs.

    Attributes
    ----------
    mesh, view, stack, tf : the scene it was made for
    size : (int, int)
        (width, height).
    field_values : (n_points,) float64
        The mesh's field that was sliced (a starting point).
    params : dict
        ``tf_params(tf)``.
    fragments : Fragments
    seconds : dict
        ``slice`` and ``raster`` (the NumPy precomputation).
    """

    def __init__(self, mesh: TetMesh, view: View, stack: SliceStack, tf_model: TFModel,
                 frags: Fragments, field_values: ArrayLike, size: tuple[int, int], *,
                 opacity_model: OpacityModel, block: int, seconds: dict[str, float]) -> None:
        self.mesh, self.view, self.stack = mesh, view, stack
        self.tf_model, self.tf = tf_model, tf_model.tf
        self.fragments = frags
        self.field_values = np.asarray(field_values, np.float64)
        self.size, self.opacity_model, self.block = size, opacity_model, block
        self.seconds = seconds
        edges = mesh.edges[stack.edge_ids]
        blocked = frags.blocks(block)
        nb = blocked.n_layers // block
        shape = lambda a: a.reshape((nb, block) + a.shape[1:])  # noqa: E731
        self._host = {"edge_a": edges[:, 0].astype(np.int32),
                      "edge_b": edges[:, 1].astype(np.int32),
                      "weight": np.asarray(stack.weights, np.float64),
                      "pixel": shape(spread_padding(blocked.pixel, blocked.n_pixels)),
                      "corners": shape(blocked.corners), "bary": shape(blocked.bary),
                      "ds": shape(blocked.ds)}
        self._device: dict[Any, dict[str, jax.Array]] = {}
        self._fn = jax.jit(partial(_render, tf_model=tf_model, size=size,
                                   opacity_model=opacity_model))

    @property
    def params(self) -> dict:
        return tf_params(self.tf)

    @property
    def n_points(self) -> int:
        return int(self.mesh.n_points)

    def arrays(self, dtype: DTypeLike | None = None) -> dict[str, jax.Array]:
        """The fixed arrays on the device, floats as ``dtype`` (default: JAX's
        default float type, float64 under ``jax_enable_x64``)."""
        dtype = jnp.dtype(dtype or jnp.result_type(float))
        if dtype not in self._device:
            with jax.ensure_compile_time_eval():  # concrete even when called under a trace
                self._device[dtype] = {
                    k: jnp.asarray(v, dtype if v.dtype.kind == "f" else v.dtype)
                    for k, v in self._host.items()}
        return self._device[dtype]

    def __call__(self, field_values: ArrayLike, tf_params: dict[str, Any]) -> jax.Array:
        check_field(field_values, self.n_points)
        self.tf_model.check(tf_params)
        return self._fn(self.arrays(), field_values, tf_params)

    def image(self, rgba: jax.Array, background: ArrayLike = DEFAULT_BACKGROUND) -> jax.Array:
        """(h, w, 3): ``rgb + (1 - A) * background`` of a rendered ``rgba``."""
        bg = jnp.asarray(background, rgba.dtype).reshape(3)
        return rgba[..., :3] + (1.0 - rgba[..., 3:]) * bg


def _render(arrays, field_values, params, *, tf_model, size, opacity_model):
    width, height = size
    dtype = arrays["weight"].dtype
    f = jnp.asarray(field_values, dtype)
    vt = vertex_t(f, arrays["edge_a"], arrays["edge_b"], arrays["weight"],
                  tf_model.scale, tf_model.offset)
    params = {k: jnp.asarray(v, dtype) for k, v in params.items()}
    rgba = composite(vt, arrays, tf_model, params, n_pixels=width * height,
                     opacity_model=opacity_model)
    return rgba.reshape(height, width, 4)


def make_renderer(mesh: TetMesh | Scene | PathLike, view: View | None = None, *,
                  regions: int | str | ZRegions | None = None,
                  size: tuple[int, int] | None = None,
                  tf: TransferFunction | str | None = None, field: str | None = None,
                  clip: tuple[float, float] | None = None,
                  opacity_model: OpacityModel = "exponential", mode: TFMode = "lut",
                  lut_size: int = LUT_SIZE, smoothing: float | None = None,
                  block: int = DEFAULT_BLOCK,
                  method: Method = "zregion",
                  data_dir: PathLike | None = None) -> DiffRenderer:
    """A differentiable renderer of ``mesh`` for one view and plane set.

    Parameters
    ----------
    mesh : TetMesh, str or Scene
        What :func:`slicer.render` takes (a dataset name, a file, a scene).
    view : View, optional
        Default: the scene's or dataset's.
    regions : int, "nyquist" or ZRegions, optional
        The z-regions (one plane each); default the scene's, else 32.
    size : (int, int), optional
        (width, height); default the scene's, else 512 x 512.
    tf : TransferFunction or str, optional
        Fixes the control points' positions, the scalar range (an unset range
        becomes the mesh field's), the colour space (srgb) and the
        :func:`tf_params` structure ``render`` takes.
    field : str, optional
        The point field whose slicing fixes nothing but ``field_values``' default.
    clip : (near, far), optional
    opacity_model : {"exponential", "vtk-image"}
    mode : {"lut", "linear", "smooth"}
        TF classification (:mod:`slicer.diff.tf`): ``"lut"`` (default) is the
        renderers' own, ``"linear"`` interpolates the control points directly,
        ``"smooth"`` is ``"linear"`` convolved with a Gaussian (continuous
        derivatives).
    lut_size : int
    smoothing : float, optional
        ``"smooth"`` mode only: the Gaussian's standard deviation as a fraction
        of the TF range (default ``slicer.diff.tf.DEFAULT_SMOOTHING``, 0.02).
    block : int
        Layers per checkpointed block.

    Returns
    -------
    DiffRenderer
    """
    from ..pipeline.front import resolve_parts as resolve
    from ..slicing import slice_mesh
    check_opacity_model(opacity_model)
    if int(block) < 1:
        raise DiffError(f"block must be a positive number of layers, got {block}")
    scene, tet, cam, transfer, planes = resolve(mesh, view, tf, regions=regions, field=field,
                                                data_dir=data_dir)
    wh = check_size(tuple(size) if size is not None else
                    (scene.image_size if scene is not None and scene.image_size
                     else DEFAULT_IMAGE_SIZE))
    name = field if field is not None else scene.field
    tf_model = TFModel(transfer, mode, lut_size, smoothing)
    t0 = time.perf_counter()
    stack = slice_mesh(tet, cam, planes, field=name, method=method, clip=cam.clip_range(clip))
    t1 = time.perf_counter()
    frags = fragments(stack, cam, *wh)
    t2 = time.perf_counter()
    values = tet.field(name) if tet.fields else np.zeros(tet.n_points)
    return DiffRenderer(tet, cam, stack, tf_model, frags, values, wh,
                        opacity_model=opacity_model, block=int(block),
                        seconds={"slice": t1 - t0, "raster": t2 - t1})
