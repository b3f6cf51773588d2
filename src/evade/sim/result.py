"""The record of one simulated run, and its summary numbers."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..geometry.formation import TeamShape, team_shape
from .config import Scenario

__all__ = ["Result"]


@dataclass(frozen=True)
class Result:
    """One simulated run.

    Attributes
    ----------
    scenario : Scenario
    times : ndarray (T+1,)
        ``k·dt`` for the recorded steps (``T = steps``, fewer when the run stopped at capture).
    evader : ndarray (T+1, 2)
    pursuers : ndarray (T+1, L, 2)
    dm : ndarray (T+1,)
        DM(t) = minᵢ |x − x_pᵢ| (paper eq. 12) at the recorded times.
    equilibrium : ndarray (T+1, 2)
        The evader's field equilibrium N(t) computed from the positions at ``times``; NaN
        where the evader has no field.
    captured : bool
    capture_time : float or None
        The first moment DM reached the capture radius, interpolated within the step.
    min_distance : float
        The smallest DM over the run, closest approaches within steps included.
    discs : tuple of ndarray or None
        ``(centres (T+1, L, d), radii (T+1, L))``: the discs the evader's field was solved
        for at each recorded time (its ``info()["discs"]``: moved by ``lead``, grown by
        ``reach``), NaN where it solved none; None when the evader reports no discs, or for
        a result read back from files (they are not written). The pictures draw these.
    spread, gap : ndarray (T+1,)
        The team's shape at the recorded times (:func:`evade.geometry.formation.team_shape`,
        docs/model.md §8): the pursuers' mean distance to their centroid, and the apex angle
        in radians of the widest empty cone of their bearings at the evader (the largest
        angular gap in the plane; 2π/k for k pursuers evenly round it, near 2π when the team
        trails in one bunch). Computed from ``evader`` and ``pursuers`` when first asked for.

    Examples
    --------
    >>> from evade import load_scenario, simulate
    >>> s = load_scenario("open-square")
    >>> r = simulate(s.with_(field=dict(cells=32), pursuers=dict(radius=0.5), sim=dict(steps=10)))
    >>> r.steps, r.evader.shape, r.pursuers.shape, r.distances.shape
    (10, (11, 2), (11, 4, 2), (11, 4))
    >>> bool(r.dm.min() >= r.min_distance), r.metrics()["pursuer_count"]
    (True, 4)
    >>> r.spread.shape, r.gap.shape, bool(r.metrics()["mean_gap"] == r.gap.mean())
    ((11,), (11,), True)
    """

    scenario: Scenario
    times: np.ndarray
    evader: np.ndarray
    pursuers: np.ndarray
    dm: np.ndarray
    equilibrium: np.ndarray
    captured: bool
    capture_time: float | None
    min_distance: float
    discs: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def distances(self) -> np.ndarray:
        """Dᵢ(t) = |x − x_pᵢ| (paper eq. 11), shape (T+1, L)."""
        return np.linalg.norm(self.pursuers - self.evader[:, None, :], axis=2)

    @cached_property
    def _shape(self) -> TeamShape:
        return team_shape(self.evader, self.pursuers)

    @property
    def spread(self) -> np.ndarray:
        """The pursuers' mean distance to their centroid at each recorded time, (T+1,)."""
        return self._shape.spread

    @property
    def gap(self) -> np.ndarray:
        """The widest angular gap of the pursuers' bearings around the evader at each
        recorded time, in radians, (T+1,) (in 3-D the apex angle of the widest empty cone)."""
        return self._shape.gap

    @property
    def steps(self) -> int:
        """Steps actually run."""
        return len(self.times) - 1

    @property
    def dt(self) -> float:
        return float(self.scenario.sim.dt)

    def metrics(self) -> dict:
        """Summary numbers of the run, as plain Python values (JSON-ready).

        Besides the outcome and DM: the team's shape (:attr:`spread`, :attr:`gap`) as
        ``mean_spread``, ``min_spread``, ``final_spread``, ``mean_gap``, ``final_gap`` and
        ``gap_over_pi_fraction``, the fraction of recorded times with a gap over π (every
        pursuer in one open half-plane, or half-space, through the evader).
        """
        s = self.scenario
        spread, gap = self.spread, self.gap
        return {
            "scenario": s.name,
            "evader": s.evader.policy,
            "pursuers": s.pursuers.policy,
            "pursuer_count": int(self.pursuers.shape[1]),
            "seed": int(s.sim.seed),
            "dt": self.dt,
            "steps": self.steps,
            "duration": float(self.times[-1]),
            "captured": bool(self.captured),
            "capture_time": None if self.capture_time is None else float(self.capture_time),
            "min_distance": float(self.min_distance),
            "mean_distance": float(np.mean(self.dm)),
            "final_distance": float(self.dm[-1]),
            "mean_spread": float(np.mean(spread)),
            "min_spread": float(np.min(spread)),
            "final_spread": float(spread[-1]),
            "mean_gap": float(np.mean(gap)),
            "final_gap": float(gap[-1]),
            "gap_over_pi_fraction": float(np.mean(gap > math.pi + GAP_TOL)),
        }


#: a gap counts as over π when it is by more than this (bearings in one plane through a 3-D
#: evader give π up to rounding)
GAP_TOL = 1e-9
