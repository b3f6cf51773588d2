"""The record of one simulated run, and its summary numbers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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

    Examples
    --------
    >>> from evade import load_scenario, simulate
    >>> s = load_scenario("open-square")
    >>> r = simulate(s.with_(field=dict(cells=32), pursuers=dict(radius=0.5), sim=dict(steps=10)))
    >>> r.steps, r.evader.shape, r.pursuers.shape, r.distances.shape
    (10, (11, 2), (11, 4, 2), (11, 4))
    >>> bool(r.dm.min() >= r.min_distance), r.metrics()["pursuer_count"]
    (True, 4)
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

    @property
    def steps(self) -> int:
        """Steps actually run."""
        return len(self.times) - 1

    @property
    def dt(self) -> float:
        return float(self.scenario.sim.dt)

    def metrics(self) -> dict:
        """Summary numbers of the run, as plain Python values (JSON-ready)."""
        s = self.scenario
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
        }
