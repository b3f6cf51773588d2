"""Gymnasium environments: ``evade/Evade-v0`` (learn the evader) and ``evade/Pursue-v0``
(learn the whole pursuer team), thin adapters over :class:`~evade.envs.core.EnvCore`."""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..core import validate
from .core import (
    AGENT_EVADER,
    EnvCore,
    agent_names,
    check_action,
    check_render_mode,
    env_scenario,
)
from .render import Renderer

__all__ = ["EvadeEnv", "PursueEnv"]

_DOC_KWARGS = """
    Parameters
    ----------
    scenario : str, path or Scenario, default "two-in-clutter"
        A built-in name, a TOML file or a :class:`~evade.Scenario`. Its ``[starts]``
        section, if any, is drawn anew at every reset from the reset's seed.
    evader, pursuers : str or mapping, optional
        Replace the scenario's evader or pursuer policy: a registered name
        (``evade.policies.policy_names()``), or ``{"policy": NAME, **options}``.
    max_episode_steps : int, optional
        Truncation after this many steps (default the scenario's ``sim.steps``).
        ``gymnasium.make(..., max_episode_steps=N)`` instead wraps the environment in
        Gymnasium's ``TimeLimit``, on top of this limit.
    render_mode : {"rgb_array", "human"}, optional
        ``"rgb_array"``: :meth:`render` returns an H×W×3 uint8 frame (the room drawn once,
        the agents painted in; tens of microseconds a frame). ``"human"``: the frame is
        shown in a matplotlib window at every step (nothing with a non-interactive backend).
    n_rays : int, optional
        Range readings to the walls along fixed directions (8 in the plane, 14 in space).
    field_features : bool, default False
        Add the Poisson field's unit gradient and the direction to its equilibrium N
        (evade's own contribution; one field solve per step).
    field_cells : int, optional
        The scenario's field grid (``field.cells``) replaced, for the scripted Poisson
        evader and the field features.
    rewards : mapping, optional
        ``survive`` (default 0.05 per step survived, the evader's), ``capture`` (default
        10, taken from the evader when caught) and ``dm_shaping`` (default 0: adds
        ``k·(DM(t+1) − DM(t))``, potential-based). The pursuers get the negative.
    render_width : int, default 480
        Frame width in pixels.
"""


class _EvadeGym(gym.Env):
    """What the two single-agent environments share."""

    metadata: ClassVar[dict] = {"render_modes": ["human", "rgb_array"], "render_fps": 20}
    _learned: str = AGENT_EVADER

    def __init__(
        self,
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
    ):
        check_render_mode(render_mode, self.metadata["render_modes"])
        s = env_scenario(scenario, evader, pursuers, field_cells)
        L = int(s.pursuers.count)
        learned = [AGENT_EVADER] if self._learned == AGENT_EVADER else agent_names(L)[1:]
        self.core = EnvCore(
            s, learned, max_steps=max_episode_steps, n_rays=n_rays,
            field_features=field_features, rewards=rewards,
        )  # fmt: skip
        self.scenario = s
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=max(1, round(1.0 / float(s.sim.dt))))
        d, n = self.core.dim, self.core.obs_size
        k = len(learned)
        self._action_shape = (k * d,) if k > 1 else (d,)
        self.action_space = spaces.Box(-1.0, 1.0, self._action_shape, dtype=np.float32)
        low = np.tile(self.core.observer.low(self.core.field_features), k)
        self.observation_space = spaces.Box(low, np.ones(k * n, dtype=np.float32))
        self._render_width = validate.integer(render_width, "render_width", minimum=16)
        self._renderer = None
        self._window = None

    def _obs(self, O: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _sign(self) -> float:
        return 1.0 if self._learned == AGENT_EVADER else -1.0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        O = self.core.reset(seed if seed is not None else episode_seed)
        if self.render_mode == "human":
            self.render()
        return self._obs(O), self.core.info()

    def step(self, action):
        who = "the evader" if self._learned == AGENT_EVADER else "the pursuer team"
        a = check_action(action, self._action_shape, who)
        O, r, terminated, truncated = self.core.step(a)
        if self.render_mode == "human":
            self.render()
        return self._obs(O), self._sign() * r, terminated, truncated, self.core.info()

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode None; make the env with one")
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.core, self._render_width)
        img = self._renderer.frame()
        if self.render_mode == "rgb_array":
            return img
        self._window = self._renderer.show(img, self._window, self.metadata["render_fps"])
        return None

    def close(self):
        if self._window is not None:
            self._renderer.close_window(self._window)
            self._window = None


class EvadeEnv(_EvadeGym):
    __doc__ = (
        """``evade/Evade-v0``: the agent is the evader, against a scripted pursuer team.

    Observation: the evader's (:class:`~evade.envs.core.EnvCore`, class notes), a float32
    Box in [-1, 1]. Action: a Box in [-1, 1]^d, the velocity over the evader's top speed
    (clipped to the box; the simulator caps the speed and keeps the move out of walls). A
    non-finite action or one of the wrong shape raises :class:`~evade.EvadeError` naming the
    evader. Reward: ``survive`` per step survived, ``−capture`` at capture, optional DM
    shaping. ``terminated`` at capture, ``truncated`` at the step limit.
    """
        + _DOC_KWARGS
        + """
    Examples
    --------
    >>> import gymnasium as gym
    >>> import evade  # registers the environments
    >>> env = gym.make("evade/Evade-v0", scenario="open-square", max_episode_steps=20)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape == env.observation_space.shape, obs.dtype
    (True, dtype('float32'))
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    """
    )

    _learned = AGENT_EVADER

    def __init__(self, scenario=None, **kwargs):
        super().__init__(scenario, **kwargs)

    def _obs(self, O):
        return O[0]


class PursueEnv(_EvadeGym):
    __doc__ = (
        """``evade/Pursue-v0``: the agent controls the whole pursuer team, against a scripted
    evader (default ``poisson``, the Poisson field's evader).

    Observation: the L pursuers' observations (:class:`~evade.envs.core.EnvCore`, class
    notes) one after the other, a float32 Box of L·n values. Action: a Box in [-1, 1]^(L·d),
    pursuer i's velocity over the team's top speed in entries ``i·d … i·d + d − 1``
    (clipped; the simulator caps each speed). Reward: the negative of the evader's
    (``−survive`` per step, ``+capture`` at capture). ``terminated`` at capture,
    ``truncated`` at the step limit.
    """
        + _DOC_KWARGS
        + """
    Examples
    --------
    >>> import gymnasium as gym
    >>> import evade
    >>> env = gym.make("evade/Pursue-v0", scenario="open-square", evader="flee")
    >>> obs, info = env.reset(seed=1)
    >>> env.action_space.shape  # four pursuers in the plane
    (8,)
    """
    )

    _learned = "pursuers"

    def __init__(self, scenario=None, *, evader="poisson", **kwargs):
        super().__init__(scenario, evader=evader, **kwargs)

    def _obs(self, O):
        return O[1:].ravel()
