"""A store's mesh as :func:`slicer.pipeline.frame.resolve` sees it, opened lazily.

:class:`StoreMesh` stands in for a :class:`~slicer.model.mesh.TetMesh` of one step of
a store: the bounds, the field names and ranges, ``e_min`` and the view's
depth range come from the metadata and the brick table (the depth range from
the few bricks that can hold its ends), so resolving a frame of ``X.zarr``
reads no mesh array. :class:`slicer.renderers.store.StoreRenderer` draws such a
frame reading only the bricks its planes meet; a frame that needs
the whole mesh (a quality target, ``lod``, GPU slicing, an optical model other
than compositing) reads it then
(:meth:`StoreMesh.whole`), as does any other attribute of a ``TetMesh``.
"""

from __future__ import annotations


import numpy as np

from ..errors import FieldError, SceneError

__all__ = ["StoreMesh", "store_scene_mesh", "whole_mesh", "is_lazy"]


class StoreMesh:
    """One step of a store, as a mesh whose arrays are read only when asked for.

    Attributes
    ----------
    store : slicer.store.Store
    step : int
    """

    lazy_store = True

    def __init__(self, store, step=0):
        self.store, self.step = store, int(step)
        self._whole = None

    # -------------------------------------------------- from the metadata
    @property
    def source(self) -> str:
        return self.store.location

    n_points = property(lambda self: self.store.n_points)
    n_tets = property(lambda self: self.store.n_tets)
    e_min = property(lambda self: self.store.e_min)
    positive = property(lambda self: self.store.meta.get("positive"))

    @property
    def bounds(self) -> np.ndarray:
        """(3, 2): the used points' box, from the metadata."""
        return self.store.bounds

    @property
    def center(self) -> np.ndarray:
        return self.bounds.mean(axis=1)

    @property
    def diagonal(self) -> float:
        b = self.bounds
        return float(np.linalg.norm(b[:, 1] - b[:, 0]))

    @property
    def field_names(self) -> list:
        """The names :func:`slicer.load_mesh` gives the store's fields (a vector:
        ``<name>_magnitude``)."""
        return [n if c == 1 else f"{n}_magnitude" for n, c in self.store.fields.items()]

    @property
    def fields(self):
        """The fields by name; their values are read (the whole mesh) when asked for."""
        return _LazyFields(self)

    def field_name(self, name=None) -> str:
        names = self.field_names
        if not names:
            raise FieldError("mesh has no point fields", path=self.source)
        if name is None:
            return names[0]
        # a stored scalar, a vector by magnitude, or a component (``v:y``): one line
        # naming what there is otherwise
        return self.store.field_spec(name)[2]

    def _range_key(self, name):
        base, comp, _ = self.store.field_spec(self.field_name(name))
        return base if comp is None else f"{base}:{comp}"

    def field_range(self, name=None) -> tuple[float, float]:
        """(min, max) of a field at this step, from the metadata."""
        return self.store.field_range(self._range_key(name), self.step)

    def scalar_range(self, field=None) -> tuple[float, float]:
        if not self.field_names:
            return 0.0, 1.0
        return self.field_range(field)

    def series_range(self, field=None) -> tuple[float, float]:
        """(min, max) of a field over every step, from the metadata."""
        return self.store.field_range(self._range_key(field))

    def view_depth_range(self, view) -> tuple[float, float]:
        """The used points' depth range, exact, reading the bricks that can hold its ends."""
        from .depth import store_depth_range
        return store_depth_range(self.store, view)

    # -------------------------------------------------------- the arrays
    def whole(self, field=None):
        """The whole :class:`~slicer.model.mesh.TetMesh` of this step (read once; with
        ``field``, a component such as ``v:y`` is added to it)."""
        if self._whole is None or (field is not None and field not in self._whole.fields):
            self._whole = self.store.load_mesh(self.step, field=field)
        return self._whole

    def __getattr__(self, name):
        if name.startswith("__") or name in ("store", "step", "_whole"):
            raise AttributeError(name)
        return getattr(self.whole(), name)

    def __repr__(self):
        return f"StoreMesh({self.store!r}, step={self.step})"


class _LazyFields(dict):
    """``{name: values}`` whose values read the whole mesh on first access."""

    def __init__(self, mesh):
        super().__init__((n, None) for n in mesh.field_names)
        self._mesh = mesh

    def __getitem__(self, name):
        if name not in self:
            self._mesh.field_name(name)      # a component of a stored vector (``v:y``)
            return self._mesh.whole(name).fields[name]
        return self._mesh.whole().fields[name]

    def values(self):
        return [self[n] for n in self]

    def items(self):
        return [(n, self[n]) for n in self]

    def get(self, name, default=None):
        return self[name] if name in self else default


def is_lazy(mesh) -> bool:
    """Whether ``mesh`` is a :class:`StoreMesh`."""
    return isinstance(mesh, StoreMesh)


def whole_mesh(mesh):
    """``mesh`` itself, or the whole mesh of a :class:`StoreMesh`."""
    return mesh.whole() if isinstance(mesh, StoreMesh) else mesh


def store_scene_mesh(scene, location=None, *, memory_budget=None):
    """``(StoreMesh, field_range)`` of a scene whose source is a store: the step the
    scene names (``[time]``), and for a store of several steps the field's range over
    every step (None with ``transfer.range = "step"``), from the metadata."""
    from .read import _step_index, open_store
    store = open_store(scene.source if location is None else location,
                       memory_budget=memory_budget)
    if (getattr(scene, "stride", None) or 1) > 1:
        raise SceneError(f"--stride / [mesh] stride: {scene.source} is a store; a stride "
                         "applies to one structured grid")
    step = _step_index(store, scene.time_index, scene.time_value)
    mesh = StoreMesh(store, step)
    if scene.field is not None:
        mesh.field_name(scene.field)
    rng = None
    if store.n_steps > 1 and scene.transfer_range != "step" and mesh.field_names:
        rng = mesh.series_range(scene.field)
    return mesh, rng
