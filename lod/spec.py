"""What a level is asked for as: a reduction, a name, or a level with an outline bound."""

from __future__ import annotations

from dataclasses import dataclass

from slicer.constants import LOD_NAMED_LEVELS
from slicer.errors import LodError

from .decimate import check_reduction
from .outline import resolve_outline


def resolve_level(level) -> float:
    """A reduction from a float or a level name (``LOD_NAMED_LEVELS``)."""
    if isinstance(level, str):
        key = level.strip().lower()
        if key in LOD_NAMED_LEVELS:
            return float(LOD_NAMED_LEVELS[key])
        try:
            value = float(key)
        except ValueError:
            names = ", ".join(LOD_NAMED_LEVELS)
            raise LodError(f"unknown LoD level {level!r}; give a reduction in [0, 1) or one "
                           f"of {names}") from None
        return check_reduction(value)
    if isinstance(level, bool):
        raise LodError(f"LoD level must be a reduction or a name, got {level!r}")
    return check_reduction(level)



@dataclass(frozen=True)
class LevelSpec:
    """A level as the front door takes it: ``slicer.render(..., lod=LevelSpec(0.95, 0.5))``.

    Attributes
    ----------
    level : float or str
        A reduction in [0, 1) or a level name.
    outline : None, float, tuple or OutlineBound
        The outline's Hausdorff bound (None: pinned; a number: a fraction of
        the plane spacing).
    """

    level: object = "medium"
    outline: object = None

    @classmethod
    def of(cls, lod):
        """A spec from a level, a ``{"level": ..., "outline": ...}`` dict or a spec."""
        if isinstance(lod, LevelSpec):
            spec = lod
        elif isinstance(lod, dict):
            unknown = set(lod) - {"level", "outline"}
            if unknown:
                raise LodError(f"unknown LoD keys {sorted(unknown)}; use level, outline")
            spec = cls(lod.get("level", "medium"), lod.get("outline"))
        else:
            spec = cls(lod)
        return cls(resolve_level(spec.level), resolve_outline(spec.outline))
