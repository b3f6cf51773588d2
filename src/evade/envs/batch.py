"""Many episodes of an environment stepped together, over :class:`~evade.sim.batch.BatchEngine`
(the physics of every episode in one call) and one :class:`~evade.envs.core.Observer` call.
"""

from __future__ import annotations

import numpy as np

from ..core import validate
from ..fields import Accuracy, FieldBatch, PoissonField
from ..sim.batch import BatchEngine
from .core import Game, field_features

__all__ = ["BatchCore"]


class BatchCore(Game):
    """``size`` episodes of :class:`~evade.envs.core.EnvCore`'s game, stepped together.

    The same observations, rewards and ends as ``size`` separate :class:`EnvCore` (tested);
    with ``field_features`` the fields are a :class:`~evade.FieldBatch` (one set-up, shared).
    """

    def __init__(
        self,
        scenario,
        learned,
        size: int,
        *,
        max_steps: int | None = None,
        n_rays: int | None = None,
        field_features: bool = False,
        rewards=None,
        threads: int | None = None,
        cores: int | None = None,
    ):
        super().__init__(scenario, learned, max_steps, n_rays, field_features, rewards)
        self.size = validate.integer(size, "num_envs", minimum=1)
        self.engine = BatchEngine(
            scenario.with_(sim=dict(steps=self.max_steps)), self.size, threads=threads,
            cores=cores,
        )  # fmt: skip
        self._fields = None
        if self.field_features:
            field = PoissonField.from_config(scenario.world, scenario.field)
            self._fields = FieldBatch(field, self.size)
        self._sols = [None] * self.size
        self._accuracy = Accuracy()
        self._dm = np.zeros(self.size)

    def reset(self, index: int, seed: int) -> None:
        """Start episode ``index`` from ``seed`` (starts drawn as :class:`EnvCore` draws them)."""
        self.engine.reset(index, int(seed), self.episode_scenario(seed))
        self._sols[index] = None
        self._dm[index] = self.engine.dm[index]

    def step(self, actions: np.ndarray, active: np.ndarray):
        """Step the ``active`` episodes with the learned agents' actions (B, k, d), each row in
        [-1, 1]^d. Returns the evader's rewards, terminated and truncated, (B,) each (zero and
        False for inactive episodes)."""
        eng = self.engine
        B, d = self.size, self.dim
        A = np.asarray(actions, dtype=float).reshape(B, len(self.learned), d)
        ve = vp = None
        r = 0
        if self.evader_learned:
            ve = A[:, 0] * self.speeds[0]
            r = 1
        if len(self.learned_rows):
            vp = np.full((B, self.team_size, d), np.nan)
            vp[:, self.learned_rows] = A[:, r:] * self.speeds[1]
        was = eng.captured.copy()
        eng.step(ve, vp, active=active)
        dm = eng.dm
        rw = self.rewards
        newly = eng.captured & ~was
        reward = np.where(newly, -rw.capture, rw.survive)
        if rw.dm_shaping:
            reward = reward + rw.dm_shaping * (dm - self._dm)
        self._dm = np.where(active, dm, self._dm)
        terminated = eng.captured & active
        truncated = ~terminated & (eng.steps >= self.max_steps) & active
        reward = np.where(active, reward, 0.0)
        return reward, terminated, truncated

    def start(self, seeds) -> tuple[np.ndarray, dict]:
        """Start every episode, episode k from ``seeds[k]``; returns :meth:`observe` and
        :meth:`info` (what a vector environment's reset reports)."""
        for k, sd in enumerate(seeds):
            self.reset(k, sd)
        return self.observe(), self.info()

    def advance(self, resets, actions: np.ndarray, active: np.ndarray):
        """Start the episodes of ``resets`` (pairs ``(index, seed)``) again, then :meth:`step`
        the ``active`` ones; returns (observations, rewards, terminated, truncated, info), what
        a vector environment's step reports."""
        for k, sd in resets:
            self.reset(k, sd)
        reward, terminated, truncated = self.step(actions, active)
        return self.observe(), reward, terminated, truncated, self.info()

    def restart(self, resets) -> tuple[np.ndarray, dict]:
        """Start the episodes of ``resets`` (pairs ``(index, seed)``, by increasing index)
        again; returns their observations, (len(resets), L + 1, :attr:`obs_size`), the
        others' fields left as they are, and :meth:`info` of every episode (what a
        ``SAME_STEP`` autoreset reports)."""
        rows = [int(k) for k, _ in resets]
        for k, sd in resets:
            self.reset(int(k), int(sd))
        return self.observe(np.array(rows, dtype=int)), self.info()

    def positions(self) -> np.ndarray:
        """Every agent's position in every episode, (B, L + 1, d) (a copy)."""
        return self.engine.positions.copy()

    def observe(self, rows=None) -> np.ndarray:
        """Every episode's observations, (B, L + 1, :attr:`obs_size`) float32; or only those
        of the episodes ``rows`` (an index array), (len(rows), L + 1, :attr:`obs_size`), the
        others' fields left as they are."""
        X, V = self.engine.positions, self.engine.velocities
        if rows is not None:
            rows = np.asarray(rows, dtype=int)
            X, V = X[rows], V[rows]
        F = None
        if self.field_features:
            radius = float(self.scenario.pursuers.radius)
            if rows is None:
                sols = self._fields.solve(
                    pursuers=list(X[:, 1:]), radius=radius, x0=self._sols, tol=1e-8,
                    accuracy=self._accuracy, points=list(X[:, :1]),
                )  # fmt: skip
                self._sols = list(sols)
            else:
                sols = []
                for j, b in enumerate(rows):
                    sol = self._fields.fields[b].solve(
                        X[j, 1:], radius, x0=self._sols[b], tol=1e-8,
                        accuracy=self._accuracy, points=X[j, :1],
                    )  # fmt: skip
                    self._sols[b] = sol
                    sols.append(sol)
            F = np.stack([field_features(sol, X[j]) for j, sol in enumerate(sols)])
        return self.observer(X, V, F)

    def close(self) -> None:
        """Stop the field batch's threads, if any."""
        if self._fields is not None:
            self._fields.close()
        self.engine.close()

    def info(self) -> dict:
        """Per-episode time, DM, capture and step count, arrays (B,)."""
        eng = self.engine
        return {
            "t": eng.steps * eng.dt,
            "dm": eng.dm,
            "captured": eng.captured.copy(),
            "step": eng.steps.copy(),
        }
