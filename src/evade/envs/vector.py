"""Natively batched vector environments for ``evade/Evade-v0`` and ``evade/Pursue-v0``.

``gymnasium.make_vec("evade/Evade-v0", num_envs=N, vectorization_mode="vector_entry_point")``
makes :class:`EvadeVectorEnv`: N episodes stepped together by one
:class:`~evade.envs.batch.BatchCore` (one physics call over every agent of every episode, one
observation call), not N environments in a loop. Episodes end independently and reset at the
next step (``metadata["autoreset_mode"]`` is ``AutoresetMode.NEXT_STEP``, Gymnasium's
default): the step after an episode's last one returns its first observation of the next
episode, with reward 0 and neither terminated nor truncated, and ignores its action. With
``autoreset_mode=AutoresetMode.SAME_STEP`` an episode instead starts again within the step
that ends it: that step returns the new episode's first observation and its end (reward,
terminated or truncated), the last observation in ``info["final_obs"]`` and the last step's
info in ``info["final_info"]`` (masks ``info["_final_obs"]``, ``info["_final_info"]``), as
Gymnasium's own vector environments do (what :mod:`evade.envs.sb3` builds on).
``workers`` > 1 the episodes are split over worker processes
(:class:`~evade.envs.workers.WorkerBatch`), with the same numbers.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..core import validate
from ..core.errors import EvadeError
from .batch import BatchCore
from .core import AGENT_EVADER, agent_names, check_action, check_render_mode, env_scenario
from .workers import WorkerBatch, check_workers

__all__ = ["EvadeVectorEnv", "PursueVectorEnv"]


class _EvadeVector(VectorEnv):
    metadata: ClassVar[dict] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 20,
    }
    _learned = AGENT_EVADER

    def __init__(
        self,
        num_envs: int = 8,
        scenario=None,
        *,
        evader=None,
        pursuers=None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        n_rays: int | None = None,
        field_features: bool = False,
        field_cells: int | None = None,
        rewards=None,
        render_width: int = 480,
        threads: int | None = None,
        autoreset_mode=AutoresetMode.NEXT_STEP,
        workers: int = 1,
    ):
        check_render_mode(render_mode, self.metadata["render_modes"])
        mode = _autoreset_mode(autoreset_mode)
        s = env_scenario(scenario, evader, pursuers, field_cells)
        L = int(s.pursuers.count)
        learned = [AGENT_EVADER] if self._learned == AGENT_EVADER else agent_names(L)[1:]
        self.num_envs = validate.integer(num_envs, "num_envs", minimum=1)
        self.workers = check_workers(workers, self.num_envs)
        kw = dict(
            max_steps=max_episode_steps, n_rays=n_rays, field_features=field_features,
            rewards=rewards, threads=threads,
        )  # fmt: skip
        if self.workers == 1:
            self.core = BatchCore(s, learned, self.num_envs, **kw)
        else:
            self.core = WorkerBatch(s, learned, self.num_envs, workers=self.workers, **kw)
        self.scenario = s
        self.render_mode = render_mode
        fps = max(1, round(1.0 / float(s.sim.dt)))
        self.metadata = dict(self.metadata, render_fps=fps, autoreset_mode=mode)
        d, n, k = self.core.dim, self.core.obs_size, len(learned)
        self._k = k
        self._action_shape = (k * d,) if k > 1 else (d,)
        self.single_action_space = spaces.Box(-1.0, 1.0, self._action_shape, dtype=np.float32)
        low = np.tile(self.core.observer.low(self.core.field_features), k)
        self.single_observation_space = spaces.Box(low, np.ones(k * n, dtype=np.float32))
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._width = validate.integer(render_width, "render_width", minimum=16)
        self._frames = None
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._rng = np.random.default_rng()

    def _obs(self, O: np.ndarray) -> np.ndarray:
        if self._learned == AGENT_EVADER:
            return O[:, 0]
        return O[:, 1:].reshape(len(O), -1)

    def _sign(self) -> float:
        return 1.0 if self._learned == AGENT_EVADER else -1.0

    def _seeds(self, seed) -> list[int]:
        """An int seeds episode k with ``seed + k`` (Gymnasium's rule); a list, one each."""
        if seed is None:
            return [int(v) for v in self._rng.integers(0, 2**31 - 1, self.num_envs)]
        if isinstance(seed, int | np.integer):
            self._rng = np.random.default_rng(int(seed))
            return [int(seed) + k for k in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise EvadeError(f"seed: expected {self.num_envs} seeds, got {len(seeds)}")
        out = []
        for k, v in enumerate(seeds):
            out.append(
                int(self._rng.integers(0, 2**31 - 1))
                if v is None
                else validate.integer(v, f"seed[{k}]", minimum=0)
            )
        return out

    def reset(self, *, seed=None, options: dict | None = None):
        O, info = self.core.start(self._seeds(seed))
        self._autoreset[:] = False
        return self._obs(O), info

    def step(self, actions):
        B, d = self.num_envs, self.core.dim
        a = check_action(actions, (B, *self._action_shape), "the batch of " + self._who()).reshape(
            B, self._k, d
        )
        again = np.flatnonzero(self._autoreset)
        resets = [(int(k), int(self._rng.integers(0, 2**31 - 1))) for k in again]
        active = ~self._autoreset
        O, reward, terminated, truncated, info = self.core.advance(resets, a, active)
        obs = self._obs(O)
        done = terminated | truncated
        if self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP:
            if done.any():  # the ended episodes start again now, their ends kept in the info
                ended = np.flatnonzero(done)
                final_obs = np.full(B, None, dtype=object)
                for k in ended:
                    final_obs[k] = obs[k].copy()
                again = [(int(k), int(self._rng.integers(0, 2**31 - 1))) for k in ended]
                final_info = info
                O2, info = self.core.restart(again)  # only theirs observed again
                obs = np.array(obs)
                obs[ended] = self._obs(O2)
                info.update(
                    final_obs=final_obs, _final_obs=done, final_info=final_info, _final_info=done
                )
        else:
            self._autoreset = done
        return obs, self._sign() * reward, terminated, truncated, info

    def _who(self) -> str:
        return "evaders" if self._learned == AGENT_EVADER else "pursuer teams"

    def render(self):
        """A frame of every episode, (B, H, W, 3) uint8 (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        from ..viz.frames import FrameRenderer

        if self._frames is None:
            self._frames = FrameRenderer(self.scenario.world, self._width)
        s = self.scenario
        X = self.core.positions()
        return np.stack([
            self._frames.frame(
                X[b, 0], X[b, 1:], pursuer_radius=float(s.pursuers.radius),
                capture_radius=float(s.pursuers.capture_radius),
            )
            for b in range(self.num_envs)
        ])  # fmt: skip

    def close_extras(self, **kwargs):
        self.core.close()


def _autoreset_mode(value) -> AutoresetMode:
    """``NEXT_STEP`` or ``SAME_STEP`` (an :class:`AutoresetMode` or its value), else one
    clear error."""
    modes = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
    try:
        mode = AutoresetMode(value)
    except ValueError:
        mode = None
    if mode not in modes:
        known = ", ".join(m.name for m in modes)
        raise EvadeError(f"autoreset_mode: expected one of {known}, got {value!r}")
    return mode


class EvadeVectorEnv(_EvadeVector):
    """``num_envs`` episodes of ``evade/Evade-v0`` stepped together.

    Parameters
    ----------
    num_envs : int, default 8
        Episodes.
    scenario, evader, pursuers, max_episode_steps, render_mode, n_rays : optional
        As :class:`~evade.envs.single.EvadeEnv`'s.
    field_features, field_cells, rewards, render_width : optional
        As :class:`~evade.envs.single.EvadeEnv`'s.
    threads : int, optional
        Threads on which the episodes' scripted policies act (e.g. Poisson evaders' solves
        on several cores), in each worker process where ``workers`` > 1; the results do not
        depend on it. None, the default: the machine's cores (shared out over the workers)
        where a scripted policy solves a field, else 1, as
        :class:`~evade.sim.batch.BatchEngine` decides.
    autoreset_mode : AutoresetMode, default ``AutoresetMode.NEXT_STEP``
        Or ``SAME_STEP``: when an ended episode starts again (module notes).
    workers : int, default 1
        Processes the episodes are split over, in [1, ``num_envs``], each stepping a
        contiguous slice of them in parallel (:class:`~evade.envs.workers.WorkerBatch`):
        the Python work of a step holds its interpreter's lock, one per process, which
        threads take turns at. 1: every episode in this process. The results do not depend on
        it: every episode's numbers, seeds included, are the in-process ones (tested). The
        workers are spawned (start up in a second or two: a script must guard the
        environment's making with ``if __name__ == "__main__":``), an error in one comes
        back as its own type and message, a worker that dies is a clear
        :class:`~evade.EvadeError`, and :meth:`close` stops them.

    Notes
    -----
    Autoreset is Gymnasium's ``NEXT_STEP`` by default (module notes). :meth:`reset` with an
    int seed starts episode k from ``seed + k``; the episodes started again by the autoreset
    draw their seeds from a generator seeded by it.

    Examples
    --------
    >>> import gymnasium as gym
    >>> import evade
    >>> envs = gym.make_vec("evade/Evade-v0", num_envs=4, vectorization_mode="vector_entry_point",
    ...                     scenario="open-square")
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape[0], envs.metadata["autoreset_mode"].name
    (4, 'NEXT_STEP')
    >>> obs, rewards, terminated, truncated, info = envs.step(envs.action_space.sample())
    """

    _learned = AGENT_EVADER


class PursueVectorEnv(_EvadeVector):
    """``num_envs`` episodes of ``evade/Pursue-v0`` stepped together: the pursuer team
    learned, the scripted evader by default ``poisson``.

    Parameters
    ----------
    num_envs : int, default 8
        Episodes.
    scenario : optional
        As :class:`~evade.envs.single.PursueEnv`'s.
    evader : str or mapping, default "poisson"
        The scripted evader.
    **kwargs
        As :class:`EvadeVectorEnv`'s: ``threads`` and ``workers`` among them (a Poisson
        evader's batch gains most from ``workers``: its solves release the interpreter's
        lock, the rest of its step does not).

    Examples
    --------
    >>> import gymnasium as gym
    >>> import evade
    >>> envs = gym.make_vec("evade/Pursue-v0", num_envs=2, vectorization_mode="vector_entry_point",
    ...                     scenario="open-square", evader="flee")
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape == (2, envs.single_observation_space.shape[0])
    True
    """

    _learned = "pursuers"

    def __init__(self, num_envs: int = 8, scenario=None, *, evader="poisson", **kwargs):
        super().__init__(num_envs, scenario, evader=evader, **kwargs)
