"""Stable-Baselines3 ``VecEnv`` adapters over the natively batched environments (the ``train``
extra: ``pip install 'evade[train]'``).

Stable-Baselines3 keeps its own vector API and does not take Gymnasium's vector
environments: its ``reset()`` returns the observations alone, ``step`` returns
``(obs, rewards, dones, infos)`` with ``dones = terminated | truncated`` and a list of one info
dict per slot, and an ended episode starts again within the step that ends it, its last
observation in ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``
true when it ended at the step limit rather than by capture. Two forms:

- :func:`make_vec_env`: one slot per episode of ``evade/Evade-v0`` (a learned evader) or
  ``evade/Pursue-v0`` (the whole pursuer team as one agent, one action for all of it);
- :func:`make_pursuer_vec_env`: every pursuer of every episode one slot, its own observation
  (from its own point of view), its own action and the team's reward, so that one network
  drives each pursuer (a shared-parameter team), the way SuperSuit turns a PettingZoo
  parallel environment into a ``VecEnv``.

Both step their B episodes together through the native vector environment
(:class:`~evade.envs.vector.EvadeVectorEnv`, :class:`~evade.envs.vector.PursueVectorEnv`: one
physics call over every agent of every episode, one observation call), made in Gymnasium's
``SAME_STEP`` autoreset mode; each slot's info also carries the episode's ``t``, ``dm``,
``captured`` and ``step`` (the last step's for an ended episode). Importing this module
needs no Stable-Baselines3; making an adapter does (the classes, :class:`EpisodeVecEnv` and
:class:`PursuerVecEnv`, are imported from here only when first used).

Examples
--------
A shared-parameter pursuer team (one network for every pursuer) trained by PPO:

>>> from stable_baselines3 import PPO
>>> from evade.envs.sb3 import make_pursuer_vec_env
>>> vec = make_pursuer_vec_env(4, scenario="open-square", evader="flee", seed=0)
>>> vec.num_envs  # four episodes of a team of four
16
>>> model = PPO("MlpPolicy", vec, n_steps=16, batch_size=64, n_epochs=1, seed=0)
>>> model = model.learn(total_timesteps=256)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..core.errors import EvadeError

if TYPE_CHECKING:  # made on first use (module ``__getattr__``): they import Stable-Baselines3
    from ._sb3vec import EpisodeVecEnv, PursuerVecEnv

__all__ = ["EpisodeVecEnv", "PursuerVecEnv", "make_pursuer_vec_env", "make_vec_env"]

_CLASSES = ("EpisodeVecEnv", "PursuerVecEnv")


def _impl():
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        raise EvadeError(
            "evade.envs.sb3: needs Stable-Baselines3 (the optional extra: "
            "pip install 'evade[train]')"
        ) from None
    from . import _sb3vec

    return _sb3vec


def __getattr__(name: str):
    if name in _CLASSES:
        return getattr(_impl(), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _native(env_id: str, num_envs: int, kwargs: dict):
    import gymnasium
    from gymnasium.vector import AutoresetMode

    from . import ENV_IDS, register_envs

    if env_id not in ENV_IDS:
        raise EvadeError(f"env_id: expected one of {', '.join(ENV_IDS)}, got {env_id!r}")
    if "autoreset_mode" in kwargs:
        raise EvadeError("autoreset_mode: the adapter sets it (SAME_STEP); leave it out")
    register_envs()
    return gymnasium.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP, **kwargs,
    )  # fmt: skip


def make_vec_env(env_id: str = "evade/Evade-v0", num_envs: int = 8, *, seed=None, **env_kwargs):
    """A Stable-Baselines3 ``VecEnv`` of ``num_envs`` episodes of ``env_id``, one slot each.

    Parameters
    ----------
    env_id : {"evade/Evade-v0", "evade/Pursue-v0"}
        The learned evader, or the whole pursuer team as one agent (its observation and
        action the team's, concatenated).
    num_envs : int, default 8
        Episodes stepped together (one native vector environment).
    seed : int, optional
        Seeds the first reset (episode ``b`` from ``seed + b``) and the episodes after it.
    **env_kwargs
        As for the environment (``scenario``, ``evader``, ``pursuers``,
        ``max_episode_steps``, ``rewards``, ``render_mode="rgb_array"``, ``threads`` …).

    Returns
    -------
    EpisodeVecEnv
        A ``stable_baselines3.common.vec_env.VecEnv``; ``.venv`` is the native vector
        environment.

    Examples
    --------
    >>> from evade.envs.sb3 import make_vec_env
    >>> import numpy as np
    >>> vec = make_vec_env("evade/Evade-v0", 4, scenario="open-square", seed=0)
    >>> obs = vec.reset()  # the observations alone
    >>> obs.shape == (4, *vec.observation_space.shape)
    True
    >>> obs, rewards, dones, infos = vec.step(np.zeros((4, 2)))
    >>> dones.dtype, sorted(infos[0])
    (dtype('bool'), ['TimeLimit.truncated', 'captured', 'dm', 'step', 't'])
    """
    vec = _impl().EpisodeVecEnv(_native(env_id, num_envs, env_kwargs))
    if seed is not None:
        vec.seed(seed)
    return vec


def make_pursuer_vec_env(num_episodes: int = 8, *, seed=None, **env_kwargs):
    """A Stable-Baselines3 ``VecEnv`` with every pursuer of ``num_episodes`` episodes of
    ``evade/Pursue-v0`` one slot: ``num_envs = num_episodes × L`` for a team of L, slot
    ``b·L + i`` being ``pursuer_i`` of episode ``b``.

    Each slot observes from its own pursuer's point of view (the observation of
    :class:`~evade.envs.core.EnvCore`: itself, the evader first, then its mates by
    distance, its range readings), acts with its own velocity (a Box in [-1, 1]^d) and
    receives the team's reward (the negative of the evader's). All of an episode's slots end
    together; each slot's ``terminal_observation`` is its own pursuer's last observation and
    its info names the agent (``info["agent"]``).

    Parameters
    ----------
    num_episodes : int, default 8
        Episodes stepped together (one native :class:`~evade.envs.vector.PursueVectorEnv`).
    seed : int, optional
        Seeds the first reset (episode ``b`` from ``seed + b``) and the episodes after it.
    **env_kwargs
        As for ``evade/Pursue-v0`` (``scenario``, ``evader`` (default ``poisson``),
        ``max_episode_steps``, ``rewards``, ``threads`` …).

    Returns
    -------
    PursuerVecEnv
        A ``stable_baselines3.common.vec_env.VecEnv``.

    Examples
    --------
    >>> from evade.envs.sb3 import make_pursuer_vec_env
    >>> vec = make_pursuer_vec_env(2, scenario="open-square", evader="flee")
    >>> vec.num_envs, vec.team_size, vec.action_space.shape
    (8, 4, (2,))
    >>> vec.reset().shape == (8, *vec.observation_space.shape)
    True
    """
    vec = _impl().PursuerVecEnv(_native("evade/Pursue-v0", num_episodes, env_kwargs))
    if seed is not None:
        vec.seed(seed)
    return vec
