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
    target : tuple of float (x, y)
        Where to go (required).
    """

    def __init__(self, ctx: PolicyContext, *, target: tuple[float, float] | None = None):
        if target is None:
            raise EvadeError("evader.target: the harmonic evader needs a target [x, y]")
        self.ctx = ctx
        self.target = point_option(target, "evader.target")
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
        x0, y0, x1, y1 = world.bounds
        X, Y = np.meshgrid(np.linspace(x0, x1, 41), np.linspace(y0, y1, 41))
        P = np.column_stack([X.ravel(), Y.ravel()])
        k = int(np.argmin(world.signed_distance(P)))
        return {"target": (float(P[k, 0]), float(P[k, 1]))}

    def info(self) -> dict:
        """``target`` and the last ``solution``."""
        return {"target": self.target, "solution": self.solution}

    def act(self, state: State) -> np.ndarray:
        ctx = self.ctx
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        s = ctx.speed * ctx.dt
        to_target = self.target - x
        dist = float(np.linalg.norm(to_target))
        if dist <= max(s, 2.0 * self.field.h):
            # on the target disc the field is flat: step onto the target
            return to_target / max(ctx.dt, dist / ctx.speed) if dist > 0 else np.zeros(2)
        sol = self.field.solve(pursuers=P, radius=ctx.pursuer_radius, target=self.target)
        self.solution = sol
        if not bool(sol.inside(x)[0]):
            return flee_nearest(x, P, ctx.speed)
        g = sol.gradient(x)[0]
        if np.linalg.norm(g) <= TINY:
            return np.zeros(2)
        d = -unit(g)
        s = line_search_step(sol, x, d, s, sign=-1.0)
        return (s / ctx.dt) * d
