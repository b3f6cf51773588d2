"""PettingZoo environment ``pursuit_evasion_v0``: the evader and its pursuers as agents.

The module convention of PettingZoo's own environments: :func:`parallel_env` builds the
:class:`~pettingzoo.ParallelEnv`, :func:`env` the AEC form (through PettingZoo's conversion,
with its order-enforcing wrappers), :func:`raw_env` the bare AEC one.

Examples
--------
>>> from evade.envs import pursuit_evasion_v0
>>> penv = pursuit_evasion_v0.parallel_env(scenario="open-square", max_cycles=5)
>>> obs, infos = penv.reset(seed=0)
>>> penv.agents
['evader', 'pursuer_0', 'pursuer_1', 'pursuer_2', 'pursuer_3']
>>> while penv.agents:
...     actions = {a: penv.action_space(a).sample() for a in penv.agents}
...     obs, rewards, terminations, truncations, infos = penv.step(actions)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from ..core import validate
from ..core.errors import EvadeError
from .core import AGENT_EVADER, EnvCore, agent_names, check_action, check_render_mode, env_scenario
from .render import Renderer

__all__ = ["PursuitEvasionEnv", "env", "parallel_env", "raw_env"]


class PursuitEvasionEnv(ParallelEnv):
    """The pursuit-evasion game as a PettingZoo ``ParallelEnv``.

    Parameters
    ----------
    scenario : str, path or Scenario, default "two-in-clutter"
        A built-in name, a TOML file or a :class:`~evade.Scenario` (its ``[starts]`` drawn
        anew at every reset from the reset's seed).
    scripted : mapping, optional
        Agents moved by a registered policy instead of actions:
        ``{"evader": "poisson"}`` (the evader's policy), ``{"pursuer_1": "pure-pursuit"}``
        (the team policy, whose rows for the scripted pursuers are used; every scripted
        pursuer must name the same team policy). A value may also be
        ``{"policy": NAME, **options}``. The other agents are learned; only they are in
        :attr:`agents` and take actions.
    max_cycles : int, optional
        Truncation after this many steps (default the scenario's ``sim.steps``); may be
        changed between episodes (``env.max_cycles = N``).
    render_mode : {"rgb_array", "human"}, optional
    n_rays, field_features, field_cells, rewards, render_width
        As for :class:`~evade.envs.single.EvadeEnv`.

    Notes
    -----
    Observations: each agent's own (:class:`~evade.envs.core.EnvCore`, class notes). Actions:
    a Box in [-1, 1]^d per agent, the velocity over its top speed (clipped; capped and kept
    out of walls by the simulator); a non-finite action or one of the wrong shape raises
    :class:`~evade.EvadeError` naming the agent. A learned agent given no action stands
    still. Rewards: the evader's as in the single-agent environments; every pursuer gets the
    team's, its negative. At capture every agent is terminated; at ``max_cycles`` truncated.
    """

    metadata: ClassVar[dict] = {
        "name": "pursuit_evasion_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario=None,
        *,
        scripted: Mapping | None = None,
        max_cycles: int | None = None,
        render_mode: str | None = None,
        n_rays: int | None = None,
        field_features: bool = False,
        field_cells: int | None = None,
        rewards=None,
        render_width: int = 480,
    ):
        check_render_mode(render_mode, self.metadata["render_modes"])
        s = env_scenario(scenario)
        names = agent_names(int(s.pursuers.count))
        scripted = dict(scripted or {})
        for a in scripted:
            if a not in names:
                raise EvadeError(
                    f"scripted: unknown agent {a!r} (this scenario has {', '.join(names)})"
                )
        team = {a: p for a, p in scripted.items() if a != AGENT_EVADER}
        kinds = {repr(v) for v in team.values()}
        if len(kinds) > 1:
            raise EvadeError(
                "scripted: the scripted pursuers move by one team policy; got "
                + ", ".join(f"{a}={p!r}" for a, p in team.items())
            )
        s = env_scenario(
            s, scripted.get(AGENT_EVADER), next(iter(team.values())) if team else None,
            field_cells,
        )  # fmt: skip
        self.scenario = s
        learned = [a for a in names if a not in scripted]
        if not learned:
            raise EvadeError("scripted: every agent is scripted; leave at least one to learn")
        self.possible_agents = learned
        self.agents = []
        self._core = EnvCore(
            s, learned, max_steps=max_cycles, n_rays=n_rays,
            field_features=field_features, rewards=rewards,
        )  # fmt: skip
        self.max_cycles = self._core.max_steps
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=max(1, round(1.0 / float(s.sim.dt))))
        d, n = self._core.dim, self._core.obs_size
        low = self._core.observer.low(self._core.field_features)
        high = np.ones(n, dtype=np.float32)
        self._obs_spaces = {a: spaces.Box(low, high, dtype=np.float32) for a in learned}
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (d,), dtype=np.float32) for a in learned}
        self._rows = [names.index(a) for a in learned]
        self._render_width = validate.integer(render_width, "render_width", minimum=16)
        self._renderer = None
        self._window = None
        self._rng = np.random.default_rng()

    # the very same space object comes back for an agent at every call (made once above)
    def observation_space(self, agent):
        return self._obs_spaces[agent]

    def action_space(self, agent):
        return self._act_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        episode = int(seed) if seed is not None else int(self._rng.integers(0, 2**31 - 1))
        self._core.max_steps = validate.integer(self.max_cycles, "max_cycles", minimum=1)
        O = self._core.reset(episode)
        self.agents = list(self.possible_agents)
        info = self._core.info()
        if self.render_mode == "human":
            self.render()
        return self._split(O), {a: dict(info) for a in self.agents}

    def _split(self, O: np.ndarray) -> dict:
        return {a: O[r] for a, r in zip(self.possible_agents, self._rows, strict=True)}

    def step(self, actions):
        if not self.agents:
            raise EvadeError("step: the episode is over; call reset()")
        d = self._core.dim
        if not isinstance(actions, Mapping):
            raise EvadeError(
                f"actions: expected a dict of agent name to action, got {type(actions).__name__}"
            )
        unknown = [a for a in actions if a not in self.possible_agents]
        if unknown:
            raise EvadeError(
                f"actions: unknown agent {unknown[0]!r} (the learned agents: "
                f"{', '.join(self.possible_agents)})"
            )
        A = None
        if len(actions) == len(self.possible_agents):
            try:  # every learned agent acted: check them all at once (real numbers only)
                A = np.array([actions[a] for a in self.possible_agents])
                A = A.astype(float) if A.dtype.kind in "biuf" else None
            except (KeyError, TypeError, ValueError, OverflowError):
                A = None
            if A is not None and (A.shape != (len(actions), d) or not np.isfinite(A).all()):
                A = None
        if A is None:  # name the agent whose action is wrong, or stand the idle still
            A = np.zeros((len(self.possible_agents), d))
            for k, a in enumerate(self.possible_agents):
                if a in actions and actions[a] is not None:
                    A[k] = check_action(actions[a], (d,), a)
        else:
            np.clip(A, -1.0, 1.0, out=A)
        O, r, terminated, truncated = self._core.step(A)
        obs = self._split(O)
        rewards = {a: (r if a == AGENT_EVADER else -r) for a in self.agents}
        terms = dict.fromkeys(self.agents, terminated)
        truncs = dict.fromkeys(self.agents, truncated)
        info = self._core.info()
        infos = {a: dict(info) for a in self.agents}
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = Renderer(self._core, self._render_width)
        img = self._renderer.frame()
        if self.render_mode == "rgb_array":
            return img
        self._window = self._renderer.show(img, self._window, self.metadata["render_fps"])
        return None

    def state(self) -> np.ndarray:
        """The global state: every agent's position and velocity, float32 (L + 1)·2d."""
        X, V = self._core.positions()
        return np.concatenate([X, V], axis=1).ravel().astype(np.float32)

    def close(self):
        if self._window is not None:
            self._renderer.close_window(self._window)
            self._window = None


def parallel_env(**kwargs) -> PursuitEvasionEnv:
    """The :class:`PursuitEvasionEnv` (keyword arguments as there)."""
    return PursuitEvasionEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC form without PettingZoo's order-enforcing wrapper."""
    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs):
    """The AEC form: PettingZoo's conversion of :func:`parallel_env` (with the
    order-enforcing wrapper PettingZoo's own environments carry)."""
    return parallel_to_aec(parallel_env(**kwargs))
