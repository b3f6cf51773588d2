"""Helpers the built-in policies share: fleeing the nearest pursuer, option checks, a line
search along a heading."""

from __future__ import annotations

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..core.numeric import unit

__all__ = ["flee_nearest", "line_search_step", "planar_only", "point_option"]


def flee_nearest(x: np.ndarray, pursuers: np.ndarray, speed: float) -> np.ndarray:
    """Full speed straight away from the nearest pursuer (zero when there is none)."""
    if len(pursuers) == 0:
        return np.zeros(np.shape(x)[-1])
    r = x - pursuers
    k = int(np.argmin(np.einsum("ij,ij->i", r, r)))
    return speed * unit(r[k])


def planar_only(ctx, where: str, name: str) -> None:
    """Refuse a 3-D world, with one line naming the policy, for a policy that is 2-D so far."""
    if ctx.world.dim != 2:
        raise EvadeError(
            f"{where}: {name!r} works in 2-D worlds only so far (this world is {ctx.world.dim}-D)"
        )


def point_option(value, where: str, dim: int = 2) -> np.ndarray:
    """A point option (``dim`` finite coordinates) as an array; see :func:`validate.point`."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return np.array(validate.point(value, where, dim=dim), dtype=float)


def line_search_step(sol, x: np.ndarray, d: np.ndarray, s: float, sign: float) -> float:
    """Step length along the unit heading ``d`` that stops at the extremum of ``sign·V``.

    ``D(s) = sign·∇V(x + s d)·d`` is the directional derivative along the heading. ``D(0) > 0``
    (the heading is the ascent direction of ``sign·V``); if ``D(s) < 0`` the extremum along the
    line lies within the step, and the secant root ``s·D(0)/(D(0) − D(s))`` is returned.
    """
    D0 = sign * float(sol.gradient(x)[0] @ d)
    if D0 <= 0.0:
        return 0.0
    x1 = x + s * d
    if not bool(sol.inside(x1)[0]):
        return s  # the simulator stops the move at the wall; beyond it V is extrapolated
    D1 = sign * float(sol.gradient(x1)[0] @ d)
    if D1 < 0.0:
        return s * D0 / (D0 - D1)
    return s
