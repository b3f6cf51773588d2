"""The harmonic-field evader (paper eq. 2): descends toward a fixed target."""

from __future__ import annotations

import numpy as np

from ...core.errors import EvadeError
from ...core.numeric import TINY, unit
from ...fields import HarmonicField
from ..base import PolicyBase, PolicyContext, State
from ..common import flee_nearest, line_search_step, point_option

__all__ = ["HarmonicEvader"]


class HarmonicEvader(PolicyBase):
    r"""Descend the harmonic field of paper eq. 2 toward a fixed target.

    .. math:: \nabla^2 V = 0,\quad V = 1 \ \text{on walls, obstacles and pursuer circles},
              \quad V = 0 \ \text{at the target};\qquad \dot x = -v_e\,\nabla V/|\nabla V|.

    The field is re-solved each step for the current pursuers. The step is shortened near
    the target (the same secant line search as ``poisson``) and the evader stops on it. Inside a
    pursuer's disc it flees straight away from the nearest pursuer.

    Parameters
    ----------
    ctx : PolicyContext
    target : tuple of float (x, y), or (x, y, z) in a 3-D world
        Where to go (required).
    """

    def __init__(self, ctx: PolicyContext, *, target: tuple[float, float] | None = None):
        if target is None:
            raise EvadeError("evader.target: the harmonic evader needs a target [x, y]")
        self.ctx = ctx
        self.target = point_option(target, "evader.target", dim=ctx.world.dim)
        if not bool(ctx.world.contains(self.target)[0]):
            raise EvadeError(
                f"evader.target: {tuple(self.target.tolist())} is not in the free space"
            )
        self.field = HarmonicField(ctx.world, cells=ctx.field.cells)
        self.solution = None

    @classmethod
    def example_options(cls, world) -> dict:
        """A ``target`` in ``world``: the free point of a coarse lattice farthest from every
        wall and obstacle."""
        d = world.dim
        b = world.bounds
        axes = [np.linspace(b[a], b[d + a], 41 if d == 2 else 17) for a in range(d)]
        P = np.column_stack([A.ravel() for A in np.meshgrid(*axes)])  # x, y (, z) columns
        k = int(np.argmin(world.signed_distance(P)))
        return {"target": tuple(float(v) for v in P[k])}

    def info(self) -> dict:
        """``target`` and the last ``solution``."""
        return {"target": self.target, "solution": self.solution}

    def act(self, state: State) -> np.ndarray:
        ctx = self.ctx
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, x.size)
        s = ctx.speed * ctx.dt
        to_target = self.target - x
        dist = float(np.linalg.norm(to_target))
        if dist <= max(s, 2.0 * self.field.h):
            # on the target disc the field is flat: step onto the target
            return to_target / max(ctx.dt, dist / ctx.speed) if dist > 0 else np.zeros(x.size)
        if x.size == 3:  # in 3-D the multigrid, warm-started (a direct solve per step is slow)
            sol = self.field.solve(pursuers=P, radius=ctx.pursuer_radius, target=self.target,
                                   method="multigrid", x0=self.solution)  # fmt: skip
        else:
            sol = self.field.solve(pursuers=P, radius=ctx.pursuer_radius, target=self.target)
        self.solution = sol
        if not bool(sol.inside(x)[0]):
            return flee_nearest(x, P, ctx.speed)
        g = sol.gradient(x)[0]
        if np.linalg.norm(g) <= TINY:
            return np.zeros(x.size)
        d = -unit(g)
        s = line_search_step(sol, x, d, s, sign=-1.0)
        return (s / ctx.dt) * d
