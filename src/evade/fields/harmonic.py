"""The harmonic baseline of the paper's eq. 2 (docs/model.md §5) on the same cut cells, in
2-D and 3-D."""

from __future__ import annotations

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..discretization.assembly import MIN_RADIUS_CELLS, Discs
from ..discretization.dims import field_dimension
from ..geometry import World
from .base import CutCellField, pursuer_array
from .solution import FieldSolution

__all__ = ["HarmonicField"]


class HarmonicField(CutCellField):
    """The paper's eq. 2 baseline: ∇²V = 0, V = 1 on walls and pursuer circles, 0 at a target.

    Dirichlet values are imposed as the stiff Robin limit ``∂V/∂n + Q V = Q·value`` with
    ``Q = penalty / h``. The target is a small disc (a ball in 3-D) of radius
    ``target_radius`` (default ``1.5 h``). The evader descends ∇V. ``cells`` defaults to 128
    in 2-D and 48 in 3-D.

    Examples
    --------
    >>> from evade import HarmonicField, World
    >>> hf = HarmonicField(World(), cells=32)
    >>> sol = hf.solve(pursuers=[(2.0, 8.0)], radius=0.5, target=(8.0, 2.0))
    >>> bool(sol.value([[7.0, 3.0]])[0] < sol.value([[3.0, 7.0]])[0])
    True

    The same calls in a 3-D world:

    >>> from evade import Box
    >>> hf = HarmonicField(World(boundary=Box((0, 0, 0), (4, 4, 4))), cells=16)
    >>> sol = hf.solve(pursuers=[(1.0, 1.0, 1.0)], radius=0.5, target=(3.0, 3.0, 3.0))
    >>> bool(sol.value([[2.8, 2.8, 2.8]])[0] < sol.value([[1.5, 1.5, 1.5]])[0])
    True
    """

    def __init__(self, world: World, cells: int | None = None, penalty: float = 1e8):
        if cells is None and isinstance(world, World):
            cells = field_dimension(world.dim).HARMONIC_CELLS
        super().__init__(world, cells)
        self.Q = validate.number(penalty, "penalty", positive=True) / self.h

    def solve(
        self,
        pursuers=(),
        radius: float | None = None,
        target=None,
        *,
        target_radius: float | None = None,
        x0=None,
        tol: float = 1e-8,
        method: str = "direct",
    ) -> FieldSolution:
        """Solve with the pursuers' circles (balls) at V = 1 and the target at V = 0."""
        d = self.dim
        if target is None:
            raise EvadeError(f"target: the harmonic field needs a target ({d} coordinates)")
        T = np.asarray(target, dtype=float)
        if T.size != d or not np.all(np.isfinite(T)):
            raise EvadeError(f"target: expected {d} finite coordinates, got {target!r}")
        tr = MIN_RADIUS_CELLS * self.h if target_radius is None else target_radius
        tgt = Discs(T.reshape(1, d), self._check_radius(tr, "target_radius"), "target", dim=d)
        P = pursuer_array(pursuers, d)
        discs = None
        if len(P):
            r = self._check_radius(radius, "pursuers.radius")
            discs = Discs(P, r, "pursuers", dim=d)
        st, b, measure, phi_c = self._dim.harmonic(self, discs, tgt, self.Q)
        V, res, its = self._solve_linear(st, b, method, tol, x0)
        groups = [g for g in (discs, tgt) if g is not None]
        return FieldSolution(self, V.reshape(self.shape), measure, phi_c, groups, res, its, method)
