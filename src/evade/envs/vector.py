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
    ):
        check_render_mode(render_mode, self.metadata["render_modes"])
        mode = _autoreset_mode(autoreset_mode)
        s = env_scenario(scenario, evader, pursuers, field_cells)
        L = int(s.pursuers.count)
        learned = [AGENT_EVADER] if self._learned == AGENT_EVADER else agent_names(L)[1:]
        self.num_envs = validate.integer(num_envs, "num_envs", minimum=1)
        self.core = BatchCore(
            s, learned, self.num_envs, max_steps=max_episode_steps, n_rays=n_rays,
            field_features=field_features, rewards=rewards, threads=threads,
        )  # fmt: skip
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
        for k, sd in enumerate(self._seeds(seed)):
            self.core.reset(k, sd)
        self._autoreset[:] = False
        return self._obs(self.core.observe()), self.core.info()

    def step(self, actions):
        B, d = self.num_envs, self.core.dim
        a = check_action(actions, (B, *self._action_shape), "the batch of " + self._who()).reshape(
            B, self._k, d
        )
        resets = np.flatnonzero(self._autoreset)
        for k in resets:
            self.core.reset(k, int(self._rng.integers(0, 2**31 - 1)))
        active = ~self._autoreset
        reward, terminated, truncated = self.core.step(a, active)
        done = terminated | truncated
        obs = self._obs(self.core.observe())
        info = self.core.info()
        if self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP:
            if done.any():  # the ended episodes start again now, their ends kept in the info
                ended = np.flatnonzero(done)
                final_obs = np.full(B, None, dtype=object)
                for k in ended:
                    final_obs[k] = obs[k].copy()
                    self.core.reset(k, int(self._rng.integers(0, 2**31 - 1)))
                final_info = info
                obs = np.array(obs)
                obs[ended] = self._obs(self.core.observe(ended))  # only theirs observed again
                info = self.core.info()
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
        X = self.core.engine.positions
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
    """``num_envs`` episodes of ``evade/Evade-v0`` stepped together (keyword arguments as
    :class:`~evade.envs.single.EvadeEnv`'s, and ``threads``: threads on which the
    episodes' scripted policies act, e.g. Poisson evaders' solves on several cores; the
    results do not depend on it. None, the default: the machine's cores where a scripted
    policy solves a field, else 1, as :class:`~evade.sim.batch.BatchEngine` decides;
    ``autoreset_mode``, default ``AutoresetMode.NEXT_STEP``, or ``SAME_STEP``: when an ended
    episode starts again, module notes).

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
    """``num_envs`` episodes of ``evade/Pursue-v0`` stepped together (keyword arguments as
    :class:`~evade.envs.single.PursueEnv`'s; the scripted evader defaults to ``poisson``)."""

    _learned = "pursuers"

    def __init__(self, num_envs: int = 8, scenario=None, *, evader="poisson", **kwargs):
        super().__init__(num_envs, scenario, evader=evader, **kwargs)
