"""Many episodes of one world stepped together: the engine of the batched RL environments.

Each episode has its own seed, starts and policies, exactly as a lone :class:`~evade.Engine`
would build them; what is shared is the physics, done for every agent of every episode at
once: one speed cap, one :class:`~evade.sim.mover.Mover` call over all the moves, one
closest-approach test. A move depends only on its own start and displacement, so each
episode's positions are the ones its own :class:`~evade.Engine` computes (tested).
"""

from __future__ import annotations

import os

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..policies import State
from .capture import closest_approach_batch
from .config import Scenario
from .engine import _cap_speed, _dm, _start, _velocities, build_policies
from .mover import Mover

__all__ = ["BatchEngine"]


class BatchEngine:
    """``size`` episodes of one scenario's world and team, stepped together.

    Parameters
    ----------
    scenario : Scenario
        The world, team size, speeds, ``sim.dt`` and ``sim.steps`` (the step limit of every
        episode); an episode may be reset with a scenario of its own (its starts or
        policies), of the same world, dimension and team size.
    size : int
        Episodes (≥ 1).
    threads : int, optional
        Threads on which the episodes' scripted policies act (each episode's policies are its
        own objects; the compiled field kernels release the GIL, so a Poisson evader's solves
        run on several cores at once). The results do not depend on it. None (the default):
        the machine's cores (at most ``size``) where a scripted policy solves a field (it
        has a ``field``: the Poisson and harmonic evaders), else 1, decided at the first
        step (:attr:`threads` is None until then).
    cores : int, optional
        The cores that ``threads=None`` counts (default: the machine's); a share of them where
        several engines run side by side, as the vector environments' worker processes do.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import load_scenario
    >>> from evade.sim.batch import BatchEngine
    >>> s = load_scenario("open-square").with_(evader=dict(policy="flee"))
    >>> be = BatchEngine(s, size=3)
    >>> for k in range(3):
    ...     be.reset(k, seed=k)
    >>> be.step()  # every policy acts
    >>> be.positions.shape, be.steps.tolist()
    ((3, 5, 2), [1, 1, 1])
    """

    def __init__(
        self, scenario: Scenario, size: int, threads: int | None = None, cores: int | None = None
    ):
        self.scenario = scenario
        self.threads = None if threads is None else validate.integer(threads, "threads", minimum=1)
        self.cores = None if cores is None else validate.integer(cores, "cores", minimum=1)
        self._pool = None
        self.world = scenario.world
        self.size = validate.integer(size, "num_envs", minimum=1)
        self.dt = validate.number(scenario.sim.dt, "sim.dt", positive=True)
        self.max_steps = validate.integer(scenario.sim.steps, "sim.steps", minimum=0)
        self.capture_radius = float(scenario.pursuers.capture_radius)
        self.team_size = L = len(np.asarray(scenario.pursuer_starts).reshape(-1, self.world.dim))
        if L == 0:
            raise EvadeError("pursuers: the team is empty; give `starts` or a `ring`")
        d = self.dim = self.world.dim
        B = self.size
        self.positions = np.zeros((B, L + 1, d))
        self.velocities = np.zeros((B, L + 1, d))
        self.steps = np.zeros(B, dtype=np.int64)
        self.captured = np.zeros(B, dtype=bool)
        self.capture_time = np.full(B, np.nan)
        self.min_distance = np.full(B, np.inf)
        self.evaders: list = [None] * B
        self.pursuers: list = [None] * B
        self.scenarios: list[Scenario] = [scenario] * B
        self._mover = Mover(self.world)
        self._speeds = np.array(
            [float(scenario.evader.speed)] + [float(scenario.pursuers.speed)] * L
        ).reshape(-1, 1)

    def _auto_threads(self) -> int:
        """``threads=None``: the cores (at most the episodes) where a scripted policy solves a
        field, else 1 (Python-bound policies gain nothing from threads)."""
        policies = [p for p in self.evaders + self.pursuers if p is not None]
        if any(getattr(p, "field", None) is not None for p in policies):
            return max(1, min(self.size, self.cores or os.cpu_count() or 1))
        return 1

    def close(self) -> None:
        """Stop the worker threads, if any (a later step starts them again)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def reset(self, index: int, seed: int, scenario: Scenario | None = None) -> None:
        """Start episode ``index`` afresh from ``seed`` (policies built as
        :meth:`Engine.reset <evade.Engine.reset>` builds them), at ``scenario``'s starts."""
        s = self.scenario if scenario is None else scenario
        if s.world != self.world:
            raise EvadeError("scenario: every episode of a batch is in the same world")
        x0 = _start(self.world, s.evader.start, "evader.start")
        P0 = np.asarray(s.pursuer_starts, dtype=float).reshape(-1, self.dim)
        if len(P0) != self.team_size:
            raise EvadeError(
                f"pursuers: every episode of a batch has {self.team_size} pursuers, got {len(P0)}"
            )
        P0 = np.array([_start(self.world, p, f"pursuers.starts[{i}]") for i, p in enumerate(P0)])
        self.evaders[index], self.pursuers[index] = build_policies(s, seed, self.team_size)
        self.scenarios[index] = s
        self.positions[index, 0] = x0
        self.positions[index, 1:] = P0
        self.velocities[index] = 0.0
        self.steps[index] = 0
        dm = _dm(x0, P0)
        self.min_distance[index] = dm
        self.captured[index] = dm <= self.capture_radius
        self.capture_time[index] = 0.0 if self.captured[index] else np.nan

    def state(self, index: int) -> State:
        """Episode ``index``'s state as its policies see it."""
        X, V = self.positions[index], self.velocities[index]
        return State(
            t=float(self.steps[index] * self.dt),
            step=int(self.steps[index]),
            evader=X[0].copy(),
            evader_velocity=V[0].copy(),
            pursuers=X[1:].copy(),
            pursuer_velocities=V[1:].copy(),
        )

    @property
    def dm(self) -> np.ndarray:
        """DM of every episode now, (B,)."""
        R = self.positions[:, 1:] - self.positions[:, :1]
        return np.sqrt(np.add.reduce(R * R, axis=2).min(axis=1))

    @property
    def done(self) -> np.ndarray:
        """Episodes at their step limit or caught, (B,)."""
        return (self.steps >= self.max_steps) | self.captured

    def step(self, evader_velocities=None, pursuer_velocities=None, active=None) -> None:
        """Advance the ``active`` episodes (default: all) by one step.

        ``evader_velocities`` (B, d) and ``pursuer_velocities`` (B, L, d) replace the
        policies where given (rows of inactive episodes are ignored); NaN rows of
        ``pursuer_velocities`` (all entries NaN) ask the team policy for those pursuers, as
        :meth:`Engine.step <evade.Engine.step>` does.
        """
        B, L, d = self.size, self.team_size, self.dim
        act = np.ones(B, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        idx = np.flatnonzero(act)
        if not len(idx):
            return
        if np.any(self.done[idx]):
            raise RuntimeError("BatchEngine.step: an active episode is over; reset it first")
        V = np.empty((B, L + 1, d))
        if evader_velocities is not None:
            V[:, 0] = np.asarray(evader_velocities, dtype=float).reshape(B, d)
        if pursuer_velocities is not None:
            V[:, 1:] = np.asarray(pursuer_velocities, dtype=float).reshape(B, L, d)

        need_e = evader_velocities is None
        if pursuer_velocities is None:
            need_p = np.ones(B, dtype=bool)
            holes = None
        else:
            holes = np.isnan(V[:, 1:]).all(axis=2)  # (B, L): the team policy moves these
            need_p = holes.any(axis=1)
        # one snapshot for every policy of the step: views of it are safe to keep
        Xs = self.positions.copy() if need_e or need_p.any() else None
        Vs = self.velocities.copy() if Xs is not None else None
        t_steps = self.steps * self.dt

        def scripted(e: int) -> None:
            if not (need_e or need_p[e]):
                return
            st = State(
                t=float(t_steps[e]), step=int(self.steps[e]), evader=Xs[e, 0],
                evader_velocity=Vs[e, 0], pursuers=Xs[e, 1:], pursuer_velocities=Vs[e, 1:],
            )  # fmt: skip
            s = self.scenarios[e]
            if need_e:
                V[e, 0] = _velocities(self.evaders[e].act(st), (d,), "evader", s.evader.policy)
            if need_p[e]:
                vp = _velocities(self.pursuers[e].act(st), (L, d), "pursuers", s.pursuers.policy)
                if holes is None:
                    V[e, 1:] = vp
                else:
                    V[e, 1:][holes[e]] = vp[holes[e]]

        # a team class that moves many teams at once (its `act_batch`, the values of `act`)
        team = idx[need_p[idx]] if holes is None else idx[:0]
        if len(team) > 1 and not need_e:
            teams = [self.pursuers[e] for e in team]
            kind = type(teams[0])
            batch = getattr(kind, "act_batch", None)
            if batch is not None and all(type(t) is kind for t in teams):
                W = batch(teams, Xs[team], Vs[team])
                if W is not None:
                    V[team, 1:] = W
                    need_p[team] = False

        if self.threads is None:
            self.threads = self._auto_threads()
        if self.threads > 1 and len(idx) > 1 and (need_e or need_p[idx].any()):
            if self._pool is None:
                from concurrent.futures import ThreadPoolExecutor

                self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="evade-batch")
            list(self._pool.map(scripted, idx.tolist()))
        else:
            for e in idx:
                scripted(e)
        Va = V[idx]
        if not np.isfinite(Va).all():
            raise EvadeError("actions: a velocity is not finite")
        n = len(idx) * (L + 1)
        Va = _cap_speed(Va.reshape(n, d), np.tile(self._speeds, (len(idx), 1)))
        X = self.positions[idx].reshape(n, d)
        X1 = self._mover.move(X, Va * self.dt).reshape(len(idx), L + 1, d)
        X = X.reshape(len(idx), L + 1, d)
        R0 = X[:, :1] - X[:, 1:]
        R1 = X1[:, :1] - X1[:, 1:]
        tau, closest = closest_approach_batch(R0, R1, self.capture_radius)
        self.min_distance[idx] = np.minimum(self.min_distance[idx], closest)
        caught = ~np.isnan(tau) & ~self.captured[idx]
        # as Engine computes it: k·dt + τ·dt
        self.capture_time[idx[caught]] = self.steps[idx[caught]] * self.dt + tau[caught] * self.dt
        self.captured[idx[caught]] = True
        self.velocities[idx] = (X1 - X) / self.dt
        self.positions[idx] = X1
        self.steps[idx] += 1
