"""The harmonic baseline of the paper's eq. 2 (docs/model.md §5) on the same cut cells."""

from __future__ import annotations

from ..core import validate
from ..core.errors import EvadeError
from ..discretization.assembly import MIN_RADIUS_CELLS, Discs
from ..geometry import World
from .base import CutCellField, pursuer_array
from .solution import FieldSolution

__all__ = ["HarmonicField"]


class HarmonicField(CutCellField):
    """The paper's eq. 2 baseline: ∇²V = 0, V = 1 on walls and pursuer circles, 0 at a target.

    Dirichlet values are imposed as the stiff Robin limit ``∂V/∂n + Q V = Q·value`` with
    ``Q = penalty / h``. The target is a small disc of radius ``target_radius`` (default
    ``1.5 h``). The evader descends ∇V.

    Examples
    --------
    >>> from evade import HarmonicField, World
    >>> hf = HarmonicField(World(), cells=32)
    >>> sol = hf.solve(pursuers=[(2.0, 8.0)], radius=0.5, target=(8.0, 2.0))
    >>> bool(sol.value([[7.0, 3.0]])[0] < sol.value([[3.0, 7.0]])[0])
    True
    """

    def __new__(cls, world=None, *args, **kwargs):
        # a 3-D world gets the 3-D field (same calls, a FieldSolution3D)
        if cls is HarmonicField and isinstance(world, World) and world.dim == 3:
            from .harmonic3d import HarmonicField3D

            return HarmonicField3D(world, *args, **kwargs)
        return super().__new__(cls)

    def __init__(self, world: World, cells: int = 128, penalty: float = 1e8):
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
        """Solve with the pursuers' circles at V = 1 and the target disc at V = 0."""
        if target is None:
            raise EvadeError("target: the harmonic field needs a target [x, y]")
        T = pursuer_array([target])
        tr = MIN_RADIUS_CELLS * self.h if target_radius is None else target_radius
        groups = [Discs(T, self._check_radius(tr, "target_radius"), "target")]
        P = pursuer_array(pursuers)
        if len(P):
            groups.insert(0, Discs(P, self._check_radius(radius, "pursuers.radius"), "p"))
        geo, _, shares = self.geometry(groups)
        phi_c = self._centre_phi(groups)
        ell = self._robin_lengths(geo.ell, self.Q, phi_c)
        ell_t = self._robin_lengths(shares["target"], self.Q, phi_c)
        st, b = self._assemble(geo, self.Q * ell, self.Q * (ell - ell_t))
        V, res, its = self._solve_linear(st, b, method, tol, x0)
        return FieldSolution(
            self, V.reshape(self.shape), geo.area, phi_c, groups, res, its, method
        )
