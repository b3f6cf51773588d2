"""The evasion field in a 3-D workspace: the names it had before the planar and the spatial
field became one class.

``PoissonField(world, cells=n)`` on a 3-D world is a :class:`~evade.PoissonField` like any
other: the Kuhn-tetrahedra cut cells of :mod:`evade.discretization.cutcell3d`, the blocks
round the pursuer balls re-assembled per solve (:mod:`evade.discretization.spatial`), the
same multigrid-CG, warm start and accuracy rule (docs/model.md §4). :data:`PoissonField3D`
and :data:`FieldSolution3D` are aliases of :class:`~evade.PoissonField` and
:class:`~evade.FieldSolution`.

Examples
--------
>>> from evade import PoissonField, Sphere, World
>>> from evade.fields.poisson3d import PoissonField3D
>>> isinstance(PoissonField(World(boundary=Sphere((0, 0, 0), 1.0)), cells=8), PoissonField3D)
True
"""

from __future__ import annotations

from ..discretization.discs import Balls
from ..discretization.grid import check_resolved, sample_grid
from .base import pursuer_array
from .poisson import PoissonField
from .solution import FieldSolution

__all__ = ["Balls", "FieldSolution3D", "PoissonField3D", "pursuer_balls", "sample_grid"]

#: the 3-D field is the one field (an alias)
PoissonField3D = PoissonField
#: the 3-D solution is the one solution (an alias)
FieldSolution3D = FieldSolution


def pursuer_balls(pursuers, radius, size: float, cells: int) -> Balls | None:
    """The pursuers' balls checked at the boundary: positions ``(L, 3)`` (or one point),
    finite; ``radius`` positive and resolved by a grid of ``cells`` over ``size``. None when
    there are no pursuers."""
    from ..core import validate

    P = pursuer_array(pursuers, 3)
    if len(P) == 0:
        return None
    r = validate.number(radius, "pursuers.radius", positive=True)
    return Balls(P, check_resolved(r, size, cells, "pursuers.radius"))
