"""The configuration of a field: its boundary-value problem and its grid."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FieldConfig"]


@dataclass(frozen=True)
class FieldConfig:
    """The evasion field's BVP (docs/model.md §2) and its grid.

    ``cells`` is the number of cells along the room's longer side. ``pursuer_q`` and
    ``pursuer_g`` override ``q`` and ``g`` on the pursuer circles (``None``: same as walls).

    Examples
    --------
    >>> from evade import FieldConfig, Scenario
    >>> s = Scenario(field=FieldConfig(cells=40, q=2.0))
    >>> s.field.cells, s.grid_spacing, s.field.pursuer_q
    (40, 0.25, None)
    """

    cells: int = 128
    C: float = 1.0
    q: float = 1.0
    g: float = 1.0
    pursuer_q: float | None = None
    pursuer_g: float | None = None
