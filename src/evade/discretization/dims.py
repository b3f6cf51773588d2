"""The per-dimension discretizations, chosen once per field by the world's dimension.

Each entry is a module with ``static(grid) → Workspace``, ``rebuild(grid, groups)`` and
``update(grid, ws, static, groups)``: :mod:`.planar` restores and recomputes boxes round
the discs, :mod:`.spatial` re-assembles the blocks round the balls, old and new.
"""

from __future__ import annotations

from types import ModuleType

from ..core.errors import EvadeError
from . import planar as PLANAR
from . import spatial as SPATIAL

__all__ = ["DIMENSIONS", "PLANAR", "SPATIAL", "field_dimension"]

#: the discretization of each dimension
DIMENSIONS: dict[int, ModuleType] = {2: PLANAR, 3: SPATIAL}


def field_dimension(d: int) -> ModuleType:
    """The discretization for a ``d``-dimensional world (an :class:`EvadeError` otherwise)."""
    try:
        return DIMENSIONS[d]
    except (KeyError, TypeError):
        known = ", ".join(str(k) for k in sorted(DIMENSIONS))
        raise EvadeError(f"world.dim: expected one of {known}, got {d!r}") from None
