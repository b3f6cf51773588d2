"""The configuration of a field: its boundary-value problem and its grid."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Accuracy", "FieldConfig"]


@dataclass(frozen=True)
class FieldConfig:
    """The evasion field's BVP (docs/model.md §2) and its grid.

    ``cells`` is the number of cells along the room's longer side. ``pursuer_q`` and
    ``pursuer_g`` override ``q`` and ``g`` on the pursuer circles (``None``: same as walls).
    :func:`~evade.validate_scenario` bounds them (docs/bounds.md): the grid's estimated memory
    within the memory bound, ``q · world.size >= 1e-7 · cells²`` and
    ``g / q <= 1e5 · C · world.size²``.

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


@dataclass(frozen=True)
class Accuracy:
    """The accuracy rule for stopping a warm-started solve (docs/model.md §4).

    A control loop needs the direction of ∇V at the evader and the equilibrium N, not a
    residual of 1e-8. With this rule the multigrid-CG stops at the first iteration whose
    estimated error is below ``angle`` degrees in the direction of ∇V at every probe point
    and ``equilibrium`` cells in N. The error is estimated from the change since the
    previous iterate, ``Δ·ρ/(1 − ρ)``, with ``ρ`` the iteration's residual reduction
    (clamped to [0.1, 0.5]); an iteration where N's grid cell changed never stops.

    Examples
    --------
    >>> Accuracy().angle, Accuracy(angle=0.1).equilibrium
    (0.05, 0.05)
    >>> Accuracy(angle=-1)
    Traceback (most recent call last):
    ...
    evade.core.errors.EvadeError: accuracy.angle: must be positive, got -1
    """

    angle: float = 0.05  # degrees
    equilibrium: float = 0.05  # cells

    def __post_init__(self):
        from ..core import validate

        validate.number(self.angle, "accuracy.angle", positive=True)
        validate.number(self.equilibrium, "accuracy.equilibrium", positive=True)
