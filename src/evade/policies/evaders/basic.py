"""Baseline evaders: random walk, flee (an artificial potential), straight line."""

from __future__ import annotations

import math

import numpy as np

from ...core import validate
from ...core.errors import EvadeError
from ...core.numeric import TINY, unit
from ..base import PolicyBase, PolicyContext, State
from ..common import flee_nearest

__all__ = ["FleeEvader", "RandomWalkEvader", "StraightEvader"]


class RandomWalkEvader(PolicyBase):
    r"""Random walk (paper Fig. 12): independent uniform increments in x and y (and z in a
    3-D world) each step.

    .. math:: \dot x = (u_1, \dots, u_d), \qquad u_k \sim U(-a, a)\ \text{i.i.d.},
              \qquad a = v_e/\sqrt d,

    so each step moves by :math:`\dot x\,dt` and :math:`|\dot x| \le v_e`: the speed cap is
    never hit and the increments stay exactly uniform. The draws use ``ctx.rng`` only, so a
    run is fixed by the scenario's seed.

    Parameters
    ----------
    ctx : PolicyContext
    """

    def __init__(self, ctx: PolicyContext):
        self.ctx = ctx
        self.dim = ctx.world.dim
        self.amplitude = ctx.speed / math.sqrt(float(self.dim))

    def act(self, state: State) -> np.ndarray:
        a = self.amplitude
        return self.ctx.rng.uniform(-a, a, size=self.dim)


class FleeEvader(PolicyBase):
    r"""Khatib-style artificial potential field: run from every pursuer and from the walls.

    .. math:: F = \sum_i \frac{x - x_{p_i}}{|x - x_{p_i}|^3}
              \;-\; w\,\Big(\frac1d - \frac1{d_0}\Big)\frac{n(x)}{d^2}\,[d < d_0],
              \qquad \dot x = v_e\,F/|F|,

    the first sum being unit vectors away from each pursuer weighted by :math:`1/D_i^2`, and
    the second Khatib's FIRAS obstacle term with :math:`d = -\phi(x)` the distance to the
    nearest wall or obstacle (``world.signed_distance``), :math:`n` the unit normal pointing
    out of the free space (``world.normal``) and :math:`d_0` the influence distance. It has
    local minima in clutter (docs/model.md §7): where :math:`F = 0` the evader stands still.

    Parameters
    ----------
    ctx : PolicyContext
    influence : float, default 1.0
        :math:`d_0`, the distance within which walls and obstacles repel (0 switches it off).
    wall_gain : float, default 1.0
        :math:`w`, the weight of the wall term relative to the pursuers'.
    """

    def __init__(self, ctx: PolicyContext, *, influence: float = 1.0, wall_gain: float = 1.0):
        self.ctx = ctx
        self.influence = validate.number(influence, "evader.influence", nonnegative=True)
        self.wall_gain = validate.number(wall_gain, "evader.wall_gain", nonnegative=True)

    def act(self, state: State) -> np.ndarray:
        ctx = self.ctx
        d = ctx.world.dim
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, d)
        F = np.zeros(d)
        if len(P):
            r = x - P
            d = np.linalg.norm(r, axis=1)
            ok = d > TINY
            F += np.sum(r[ok] / d[ok, None] ** 3, axis=0)
        d0 = self.influence
        if d0 > 0 and self.wall_gain > 0:
            d = max(-float(ctx.world.signed_distance(x)[0]), 1e-9 * ctx.world.size)
            if d < d0:
                n = ctx.world.normal(x)[0]
                F -= self.wall_gain * (1.0 / d - 1.0 / d0) / d**2 * n
        if np.linalg.norm(F) <= TINY:
            return np.zeros(d) if len(P) == 0 else flee_nearest(x, P, ctx.speed)
        return ctx.speed * unit(F)


class StraightEvader(PolicyBase):
    r"""Constant velocity :math:`v_e(\cos\psi, \sin\psi)` at the heading ψ; in a 3-D
    world :math:`v_e(\cos\psi\cos\epsilon, \sin\psi\cos\epsilon, \sin\epsilon)` with the
    elevation ε.

    Useful to test pursuit against the closed form of docs/model.md §8. At a wall the simulator
    makes it slide along it.

    Parameters
    ----------
    ctx : PolicyContext
    heading : float, default 0.0
        ψ in degrees, counter-clockwise from the +x axis (in the xy-plane).
    elevation : float, default 0.0
        ε in degrees above the xy-plane (3-D worlds only).
    """

    def __init__(self, ctx: PolicyContext, *, heading: float = 0.0, elevation: float = 0.0):
        self.ctx = ctx
        self.heading = validate.number(heading, "evader.heading")
        self.elevation = validate.number(elevation, "evader.elevation")
        psi = math.radians(self.heading)
        if ctx.world.dim == 3:
            eps = math.radians(self.elevation)
            u = [math.cos(psi) * math.cos(eps), math.sin(psi) * math.cos(eps), math.sin(eps)]
        else:
            if self.elevation != 0.0:
                raise EvadeError("evader.elevation: only a 3-D world has an elevation")
            u = [math.cos(psi), math.sin(psi)]
        self.velocity = ctx.speed * np.array(u)

    def act(self, state: State) -> np.ndarray:
        return self.velocity.copy()
