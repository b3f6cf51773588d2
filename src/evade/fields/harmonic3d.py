"""The harmonic baseline of the paper's eq. 2 in a 3-D workspace, on the 3-D cut cells.

``HarmonicField(world, cells=n)`` on a 3-D world builds a :class:`HarmonicField3D`: ∇²V = 0
with V = 1 on the walls, the obstacles and the pursuer balls and V = 0 on a small ball
around the target, each imposed as the stiff Robin limit ``∂V/∂n + Q V = Q·value`` with
``Q = penalty / h`` (as in 2-D). Its solution is a
:class:`~evade.fields.poisson3d.FieldSolution3D`.
"""

from __future__ import annotations

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..discretization.cutcell3d import assemble_3d
from ..discretization.grid import MIN_RADIUS_CELLS, Grid, check_resolved
from ..geometry import World, as_points
from ..solver import direct_solve, multilevel_solver
from .poisson3d import Balls, FieldSolution3D, PoissonField3D, pursuer_balls

__all__ = ["HarmonicField3D"]


class HarmonicField3D:
    """The paper's eq. 2 baseline on a 3-D world (see :mod:`.harmonic3d`).

    Examples
    --------
    >>> from evade import Box, HarmonicField, World
    >>> hf = HarmonicField(World(boundary=Box((0, 0, 0), (4, 4, 4))), cells=16)
    >>> sol = hf.solve(pursuers=[(1.0, 1.0, 1.0)], radius=0.5, target=(3.0, 3.0, 3.0))
    >>> bool(sol.value([[2.8, 2.8, 2.8]])[0] < sol.value([[1.5, 1.5, 1.5]])[0])
    True
    """

    dim = 3

    def __init__(self, world: World, cells: int = 48, penalty: float = 1e8):
        if not isinstance(world, World) or world.dim != 3:
            raise EvadeError("world: HarmonicField3D needs a 3-D evade.World")
        # the grid and the walls' level sets (those of the 3-D Poisson field)
        self._grid = g = Grid(world, cells)
        self.world, self.cells, self.h, self.shape = world, g.cells, g.h, g.shape
        self.nx, self.ny, self.nz, self.origin = g.nx, g.ny, g.nz, g.origin
        self.xc, self.yc, self.zc = g.xc, g.yc, g.zc
        self.phi_nodes = g.sample(world.signed_distance, "nodes")
        self.phi_centres = g.sample(world.signed_distance, "centres")
        self.use_numba = PoissonField3D.use_numba
        self.Q = validate.number(penalty, "penalty", positive=True) / self.h

    def _ball(self, centres, radius, what: str) -> Balls:
        r = validate.number(radius, what, positive=True)
        return Balls(centres, check_resolved(r, self.world.size, self.cells, what))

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
    ) -> FieldSolution3D:
        """Solve with the pursuers' balls at V = 1 and the target ball at V = 0."""
        if target is None:
            raise EvadeError("target: the harmonic field needs a target [x, y, z]")
        T = as_points([target], 3)
        if not np.all(np.isfinite(T)):
            raise EvadeError("target: must be finite")
        tr = MIN_RADIUS_CELLS * self.h if target_radius is None else target_radius
        tball = self._ball(T, tr, "target_radius")
        g = self._grid
        balls = pursuer_balls(pursuers, radius, self.world.size, self.cells)
        walls = self.phi_nodes
        parts = [(walls, self.Q, self.Q)]
        phin, phic = walls, self.phi_centres
        for b, value in ((balls, 1.0), (tball, 0.0)):
            if b is None:
                continue
            bn = g.sample(b.phi, "nodes")
            phin = np.maximum(phin, bn)
            phic = np.maximum(phic, g.sample(b.phi, "centres"))
            parts.append((bn, self.Q, self.Q * value))
        st, rhs, geo = assemble_3d(phin, phic, self.h, 0.0, self.Q, self.Q, parts=parts)
        tol = float(tol)
        if method == "direct":
            out = direct_solve(st, rhs, tol=tol)
        elif method == "multigrid":
            start = None
            if isinstance(x0, FieldSolution3D) and x0.field is self:
                start = np.where(st.active > 0, x0.extended_values(), 0.0)
            out = multilevel_solver(st, use_numba=self.use_numba).solve(rhs, start, tol=tol)
        else:
            raise EvadeError(f"method: unknown solver {method!r} (known: multigrid, direct)")
        active = geo.volume > 0.0
        free = active & (phic < 0.0)
        return FieldSolution3D(self, out.x, active, free, balls, out.residuals,
                               out.iterations, method, None)  # fmt: skip
