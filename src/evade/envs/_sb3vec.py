"""The Stable-Baselines3 ``VecEnv`` classes of :mod:`evade.envs.sb3` (this module imports
Stable-Baselines3; :mod:`evade.envs.sb3` imports it only when one is made)."""

from __future__ import annotations

import warnings

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from ..core.errors import EvadeError
from .vector import PursueVectorEnv, _EvadeVector

__all__ = ["EpisodeVecEnv", "PursuerVecEnv"]

#: what the slots' infos carry from the native environment's info, per episode
_INFO_KEYS = ("t", "dm", "captured", "step")


class _SlotVecEnv(VecEnv):
    """``k`` slots per episode of a native vector environment in ``SAME_STEP`` mode."""

    _k: int = 1

    def __init__(self, venv, k: int, observation_space, action_space):
        if not isinstance(venv, _EvadeVector):
            raise EvadeError(
                "expected one of evade's native vector environments (EvadeVectorEnv, "
                f"PursueVectorEnv), got {type(venv).__name__}"
            )
        if venv.metadata.get("autoreset_mode") is not AutoresetMode.SAME_STEP:
            raise EvadeError(
                "the native vector environment must start ended episodes again in the step "
                "that ends them: make it with autoreset_mode=AutoresetMode.SAME_STEP"
            )
        self.venv = venv
        self.episodes = int(venv.num_envs)
        self._k = int(k)
        self._actions = None
        super().__init__(self.episodes * self._k, observation_space, action_space)

    # -- the slots ----------------------------------------------------------------------

    def _slot_obs(self, obs: np.ndarray) -> np.ndarray:
        """Observations (B, ...) of the native environment as the slots' (B·k, ...)."""
        shape = (self.num_envs, *self.observation_space.shape)
        return np.array(obs, dtype=np.float32).reshape(shape)

    def _native_actions(self, actions: np.ndarray) -> np.ndarray:
        a = np.asarray(actions)
        want = (self.num_envs, *self.action_space.shape)
        if a.shape != want:
            raise EvadeError(f"actions: expected one per slot, shape {want}, got {a.shape}")
        return a.reshape(self.episodes, *self.venv.single_action_space.shape)

    def _infos(self, info: dict) -> list[dict]:
        cols = [np.asarray(info[key]).tolist() for key in _INFO_KEYS]
        k = self._k
        return [
            self._slot_info(dict(zip(_INFO_KEYS, row, strict=True)), s % k)
            for row in zip(*cols, strict=True)
            for s in range(k)
        ]

    def _slot_info(self, info: dict, agent: int) -> dict:
        return info

    # -- VecEnv ---------------------------------------------------------------------------

    def seed(self, seed: int | None = None):
        """Seeds for the next :meth:`reset`: episode ``b`` gets ``seed + b`` (every slot of an
        episode the same), and the episodes started after it draw theirs from ``seed``."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**31 - 1))
        self._seeds = [int(seed) + s // self._k for s in range(self.num_envs)]
        return self._seeds

    def reset(self) -> np.ndarray:
        seeds = self._seeds[:: self._k]
        if all(s is None for s in seeds):
            arg = None
        elif all(s is not None and s == seeds[0] + b for b, s in enumerate(seeds)):
            arg = int(seeds[0])  # the native rule: episode b from seed + b, the rest from seed
        else:
            arg = seeds
        obs, info = self.venv.reset(seed=arg)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = self._infos(info)
        return self._slot_obs(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._native_actions(actions)

    def step_wait(self):
        if self._actions is None:
            raise EvadeError("step_wait: call step_async(actions) first")
        actions, self._actions = self._actions, None
        obs, reward, terminated, truncated, info = self.venv.step(actions)
        k = self._k
        done = terminated | truncated
        rewards = np.repeat(np.asarray(reward, dtype=np.float32), k)
        dones = np.repeat(done, k)
        infos = self._infos(info)
        time_limit = np.repeat(truncated & ~terminated, k).tolist()
        if done.any():
            ended = np.flatnonzero(done)
            final = self._infos(info["final_info"])
            last = np.stack([info["final_obs"][b] for b in ended])
            last = np.array(last, dtype=np.float32).reshape(len(ended) * k, -1)
            for j, b in enumerate(ended):
                for i in range(k):
                    s = b * k + i
                    self.reset_infos[s] = infos[s]
                    infos[s] = final[s]
                    infos[s]["terminal_observation"] = last[j * k + i].reshape(
                        self.observation_space.shape
                    )
        for s, flag in enumerate(time_limit):
            infos[s]["TimeLimit.truncated"] = flag
        return self._slot_obs(obs), rewards, dones, infos

    def close(self) -> None:
        self.venv.close()

    # every slot is an episode of the one native environment: attributes and methods are
    # its own, read, set or called once whatever the indices, one entry per index back

    def get_attr(self, attr_name: str, indices=None) -> list:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        out = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [out for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        # the episodes are rows of one native environment, never Gymnasium-wrapped envs
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> list:
        """One frame per episode (not per slot), H×W×3 uint8 (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"the render mode is {self.render_mode}; frames need render_mode='rgb_array'",
                stacklevel=2,
            )
            return [None] * self.episodes
        return list(self.venv.render())


class EpisodeVecEnv(_SlotVecEnv):
    """Stable-Baselines3's ``VecEnv`` over one of evade's native vector environments, one slot
    per episode (see :func:`evade.envs.sb3.make_vec_env`).

    Parameters
    ----------
    venv : EvadeVectorEnv or PursueVectorEnv
        Made with ``autoreset_mode=AutoresetMode.SAME_STEP``.
    """

    def __init__(self, venv):
        super().__init__(
            venv, 1, venv.single_observation_space, venv.single_action_space
        )  # fmt: skip


class PursuerVecEnv(_SlotVecEnv):
    """Stable-Baselines3's ``VecEnv`` with every pursuer of every episode one slot (see
    :func:`evade.envs.sb3.make_pursuer_vec_env`): slot ``b·L + i`` is ``pursuer_i`` of
    episode ``b``, with its own observation, action and reward.

    Parameters
    ----------
    venv : PursueVectorEnv
        Made with ``autoreset_mode=AutoresetMode.SAME_STEP``.
    """

    def __init__(self, venv):
        if not isinstance(venv, PursueVectorEnv):
            raise EvadeError(
                f"PursuerVecEnv: expected a PursueVectorEnv, got {type(venv).__name__}"
            )
        L = int(venv.scenario.pursuers.count)
        self.team_size = L
        single = venv.single_observation_space
        n = single.shape[0] // L
        obs_space = spaces.Box(single.low[:n], single.high[:n], dtype=np.float32)
        d = venv.single_action_space.shape[0] // L
        act_space = spaces.Box(-1.0, 1.0, (d,), dtype=np.float32)
        super().__init__(venv, L, obs_space, act_space)

    def _slot_info(self, info: dict, agent: int) -> dict:
        info["agent"] = f"pursuer_{agent}"
        return info
