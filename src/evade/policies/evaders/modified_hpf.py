"""The modified-harmonic-field evader (paper eqs. 4–6): follows G to the emergent N."""

from __future__ import annotations

import numpy as np

from ...core.numeric import TINY
from ...fields import ModifiedHarmonicField
from ..base import PolicyBase, PolicyContext, State
from ..common import flee_nearest, line_search_step, planar_only

__all__ = ["ModifiedHPFEvader"]


class ModifiedHPFEvader(PolicyBase):
    r"""Follow the unit field G of the modified harmonic field to its emergent sink N.

    .. math:: \nabla^2 V = 0,\quad V = 1 \ \text{on walls, obstacles and pursuer circles},
              \quad V(N) = 0,\qquad \dot x = v_e\,G = -v_e\,\nabla V/|\nabla V|,

    with N the harmonic centre of the free space (see
    :class:`~evade.ModifiedHarmonicField`). The field and N are re-solved each step for
    the current pursuers. The evader moves at full speed, shortens the step where V stops
    falling along G (the secant line search of ``harmonic``), steps onto N when it is
    within a step and stays there. Inside a pursuer's disc it flees straight away from the
    nearest pursuer. 2-D worlds only.

    Parameters
    ----------
    ctx : PolicyContext

    Examples
    --------
    >>> import numpy as np
    >>> from evade import FieldConfig, PolicyContext, State, World, make_evader
    >>> ctx = PolicyContext(world=World(), speed=1.0, dt=0.05, rng=np.random.default_rng(0),
    ...                     field=FieldConfig(cells=32), pursuer_radius=0.5, capture_radius=0.15,
    ...                     evader_speed=1.0, pursuer_speed=1.0, team_size=1)
    >>> ev = make_evader("modified-hpf", ctx)
    >>> s = State(t=0.0, step=0, evader=np.array([2.0, 5.0]), evader_velocity=np.zeros(2),
    ...           pursuers=np.array([[1.0, 1.0]]), pursuer_velocities=np.zeros((1, 2)))
    >>> v = ev.act(s)
    >>> round(float(np.linalg.norm(v)), 6), bool(v[0] > 0)  # full speed, off the wall
    (1.0, True)
    """

    def __init__(self, ctx: PolicyContext):
        planar_only(ctx, "evader.policy", "modified-hpf")
        self.ctx = ctx
        self.field = ModifiedHarmonicField(ctx.world, cells=ctx.field.cells)
        self.solution = None

    def info(self) -> dict:
        """The last ``solution`` and its ``equilibrium`` N (None before the first step)."""
        N = None if self.solution is None else self.solution.equilibrium()
        return {"solution": self.solution, "equilibrium": N}

    def look(self, state: State) -> dict:
        """What :meth:`info` would report after acting on ``state``, without acting (each
        step's field is solved afresh, so this is the very solution ``act`` would get)."""
        sol = self._solve(state)  # the field keeps no state between solves
        return {"solution": sol, "equilibrium": sol.equilibrium()}

    def _solve(self, state: State):
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        return self.field.solve(pursuers=P, radius=self.ctx.pursuer_radius)

    def act(self, state: State) -> np.ndarray:
        ctx = self.ctx
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        sol = self._solve(state)
        self.solution = sol
        if not bool(sol.inside(x)[0]):
            return flee_nearest(x, P, ctx.speed)
        s = ctx.speed * ctx.dt
        to_n = sol.equilibrium() - x
        dist = float(np.linalg.norm(to_n))
        if dist <= max(s, 2.0 * self.field.h):
            # at the sink the field turns: step onto N and stop there
            return to_n / max(ctx.dt, dist / ctx.speed) if dist > 0 else np.zeros(2)
        d = sol.direction(x)[0]
        if np.linalg.norm(d) <= TINY:
            return np.zeros(2)
        s = line_search_step(sol, x, d, s, sign=-1.0)
        return (s / ctx.dt) * d
