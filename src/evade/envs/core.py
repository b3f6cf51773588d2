"""The simulation behind every RL environment: one :class:`~evade.Engine`, the observations
and the rewards. No Gymnasium or PettingZoo here: the API classes are thin adapters over it.

Agents are named ``"evader"`` and ``"pursuer_0"`` … ``"pursuer_{L-1}"``. Each is either
*learned* (its velocity comes from an action) or *scripted* (the scenario's registered
policy moves it: the evader's policy, or the pursuer team's, whose rows of the scripted
pursuers are used). An action is a vector in [-1, 1]^d, the velocity as a fraction of the
agent's top speed; it is clipped to that box, and the engine then caps the speed (a diagonal
action of norm √2 moves at top speed) and keeps the move out of the walls.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..policies import policy_info
from ..policies.observation import FieldObservation, Observer, field_features
from ..scenarios import load_scenario
from ..sim import Engine, Scenario, sample_starts

__all__ = [
    "AGENT_EVADER",
    "EnvCore",
    "Game",
    "Observer",
    "Rewards",
    "agent_names",
    "check_render_mode",
    "env_scenario",
    "field_features",
    "resolve_scenario",
]

AGENT_EVADER = "evader"


def agent_names(team_size: int) -> list[str]:
    """``["evader", "pursuer_0", …]`` for a team of ``team_size``."""
    return [AGENT_EVADER] + [f"pursuer_{i}" for i in range(team_size)]


@dataclass(frozen=True)
class Rewards:
    """The evader's reward per step; the pursuers get its negative (a zero-sum game).

    Parameters
    ----------
    survive : float, default 0.05
        Paid to the evader for every step it is not caught (with ``dt = 0.05`` the return of
        an uncaught evader is the seconds it survived).
    capture : float, default 10.0
        Taken from the evader in the step it is caught.
    dm_shaping : float, default 0.0
        Potential-based shaping by DM: ``dm_shaping · (DM(t+1) − DM(t))`` is added (it does
        not change which policies are optimal; Ng, Harada and Russell 1999).
    """

    survive: float = 0.05
    capture: float = 10.0
    dm_shaping: float = 0.0

    @classmethod
    def from_kwargs(cls, value) -> Rewards:
        if value is None:
            return cls()
        if isinstance(value, Rewards):
            return value
        if not isinstance(value, Mapping):
            raise EvadeError(f"rewards: expected a mapping of terms, got {value!r}")
        known = {"survive", "capture", "dm_shaping"}
        extra = sorted(set(value) - known)
        if extra:
            names = ", ".join(sorted(known))
            raise EvadeError(f"rewards: unknown term {extra[0]!r} (known: {names})")
        return cls(**{k: validate.number(v, f"rewards.{k}") for k, v in value.items()})


def check_render_mode(mode, modes) -> str | None:
    """``mode`` if it is None or one of ``modes``, else one clear error."""
    if mode is not None and mode not in modes:
        raise EvadeError(f"render_mode: unknown mode {mode!r} (known: {', '.join(modes)})")
    return mode


def env_scenario(scenario, evader=None, pursuers=None, field_cells=None) -> Scenario:
    """:func:`resolve_scenario` (default ``two-in-clutter``) with the field's grid replaced
    by ``field_cells``, validated again (the discs must be resolved by the new grid)."""
    s = resolve_scenario("two-in-clutter" if scenario is None else scenario, evader, pursuers)
    if field_cells is not None:
        s = s.with_(field=dict(cells=validate.integer(field_cells, "field_cells", minimum=8)))
        s = load_scenario(s)
    return s


def resolve_scenario(scenario, evader=None, pursuers=None) -> Scenario:
    """The scenario of an environment: a built-in name, a TOML path or a :class:`Scenario`,
    with its evader or pursuer policy replaced when ``evader`` / ``pursuers`` is given (a
    registered name, or a mapping ``{"policy": NAME, **options}``)."""
    s = load_scenario("open-square" if scenario is None else scenario)
    for role, spec in (("evader", evader), ("pursuers", pursuers)):
        if spec is None:
            continue
        if isinstance(spec, str):
            part = {"policy": spec, "params": {}}
        elif isinstance(spec, Mapping):
            if "policy" not in spec:
                raise EvadeError(f"{role}: a mapping needs a 'policy' key, got {dict(spec)!r}")
            opts = {k: v for k, v in spec.items() if k != "policy"}
            part = {"policy": spec["policy"], "params": opts}
        else:
            raise EvadeError(f"{role}: expected a policy name or a mapping, got {spec!r}")
        s = s.with_(**{role: part})
    return load_scenario(s)


class Game:
    """What every environment's core has: the agents (learned or scripted), the step limit,
    the :class:`Observer` and the :class:`Rewards` of a scenario."""

    def __init__(self, scenario, learned, max_steps, n_rays, field_features, rewards):
        self.scenario = scenario
        self.dim = scenario.world.dim
        self.team_size = int(scenario.pursuers.count)
        self.agents = agent_names(self.team_size)
        learned = list(learned)
        for a in learned:
            if a not in self.agents:
                raise EvadeError(
                    f"agents: unknown agent {a!r} (this scenario has {', '.join(self.agents)})"
                )
        self.learned = [a for a in self.agents if a in learned]
        self.evader_learned = AGENT_EVADER in self.learned
        self.learned_rows = np.array(
            [i for i, a in enumerate(self.agents[1:]) if a in self.learned], dtype=int
        )
        self.max_steps = validate.integer(
            scenario.sim.steps if max_steps is None else max_steps, "max_episode_steps", minimum=1
        )
        self.observer = Observer(scenario, n_rays)
        self.n_rays = self.observer.n_rays
        self.field_features = bool(field_features)
        self.obs_size = self.observer.size + (2 * self.dim if self.field_features else 0)
        self.speeds = self.observer.speeds
        self.rewards = Rewards.from_kwargs(rewards)

    def episode_scenario(self, seed: int) -> Scenario:
        """The scenario of an episode: its ``[starts]`` drawn from their own stream of the
        seed (the run itself is seeded with the seed)."""
        s = self.scenario
        if s.starts is not None:
            s = sample_starts(s, np.random.default_rng([int(seed), 1]))
        return s


class EnvCore(Game):
    """One episode at a time of a scenario, stepped with the learned agents' actions.

    Parameters
    ----------
    scenario : Scenario
        Its ``[starts]`` section, if any, is drawn anew at every reset from the reset's seed.
    learned : iterable of str
        The agents whose velocities come from actions; the others are scripted.
    max_steps : int, optional
        Truncation after this many steps (default ``scenario.sim.steps``).
    n_rays : int, optional
        Range readings per agent (default 8 in the plane, 14 in space).
    field_features : bool, default False
        Add the Poisson field's features (below) to every observation.
    rewards : Rewards or mapping, optional

    Notes
    -----
    The observation of an agent (float32, every entry in [-1, 1] or [0, 1]; built by
    :class:`~evade.policies.observation.Observer`, which the learned policies call too):

    1. its position, ``2(x − lo)/(hi − lo) − 1`` over the room's bounding box (d values);
    2. its velocity over its top speed (d);
    3. the others, each as its position relative to the agent over the room's diagonal and
       its velocity relative to the agent's over twice the fastest top speed (2d each):
       for the evader the pursuers sorted by distance; for a pursuer the evader first,
       then its team mates sorted by distance;
    4. ``n_rays`` range readings along fixed directions over the room's diagonal
       (:class:`~evade.geometry.rays.RayCaster`);
    5. with ``field_features``: for the evader the unit ∇V at its position and the unit
       direction to the field's equilibrium N; for a pursuer the unit direction to N and
       the unit ∇V at the evader (the way the field would send it). Zero where undefined.
       The field is the evader's Poisson field for the pursuers where they are
       (``scenario.field``), solved at every step, warm-started, stopped by the accuracy
       rule.
    """

    def __init__(
        self,
        scenario: Scenario,
        learned,
        *,
        max_steps: int | None = None,
        n_rays: int | None = None,
        field_features: bool = False,
        rewards=None,
    ):
        super().__init__(scenario, learned, max_steps, n_rays, field_features, rewards)
        self._field = None
        if self.field_features:
            self._field = FieldObservation(
                scenario.world, scenario.field, scenario.pursuers.radius
            )
        self._engine = None
        self._episode_scenario = None
        self.captured = False

    # -- episodes ------------------------------------------------------------------------

    @property
    def engine(self) -> Engine:
        """The :class:`~evade.Engine` of the current episode."""
        if self._engine is None:
            raise RuntimeError("call reset() first")
        return self._engine

    def reset(self, seed: int) -> np.ndarray:
        """A new episode from ``seed``; returns every agent's observation, (L + 1, n)."""
        s = self.episode_scenario(seed)
        if self._engine is None or s is not self._episode_scenario:
            self._engine = Engine(s)
            self._episode_scenario = s
        eng = self._engine
        eng.max_steps = self.max_steps
        eng.reset(seed=int(seed))
        if self._field is not None:
            self._field.reset()
        self.captured = eng.captured
        self._dm = eng.dm
        return self.observe()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, float, bool, bool]:
        """One step with the learned agents' actions, rows in the order of :attr:`learned`
        (each already checked and in [-1, 1]^d). Returns (observations, the evader's reward,
        terminated, truncated)."""
        eng = self.engine
        d = self.dim
        A = np.asarray(actions, dtype=float).reshape(len(self.learned), d)
        ve = vp = None
        r = 0
        if self.evader_learned:
            ve = A[0] * self.speeds[0]
            r = 1
        if len(self.learned_rows):
            if len(self.learned_rows) == self.team_size:
                vp = A[r:] * self.speeds[1]
            else:  # NaN rows: the engine asks the team policy for the scripted pursuers
                vp = np.full((self.team_size, d), np.nan)
                vp[self.learned_rows] = A[r:] * self.speeds[1]
        info = eng.step(evader_velocity=ve, pursuer_velocities=vp)
        newly = info.captured and not self.captured
        self.captured = info.captured
        rw = self.rewards
        reward = -rw.capture if newly else rw.survive
        if rw.dm_shaping:
            reward += rw.dm_shaping * (info.dm - self._dm)
        self._dm = info.dm
        terminated = bool(info.captured)
        truncated = bool(not terminated and eng.step_count >= self.max_steps)
        return self.observe(), float(reward), terminated, truncated

    # -- observations ----------------------------------------------------------------------

    def positions(self) -> tuple[np.ndarray, np.ndarray]:
        """Every agent's position and last velocity, (L + 1, d) each (the evader first)."""
        return self.engine.agent_arrays()

    def observe(self) -> np.ndarray:
        """Every agent's observation, (L + 1, :attr:`obs_size`) float32 (class notes)."""
        X, V = self.positions()
        F = None if self._field is None else self._field(X)
        return self.observer.observe_one(X, V, F)

    def equilibrium(self) -> np.ndarray | None:
        """The field's N at the last observation (field features), else the scripted evader's."""
        sol = None if self._field is None else self._field.solution
        if sol is not None:
            return np.asarray(sol.equilibrium(), dtype=float)
        if self._engine is not None and not self.evader_learned:
            e = policy_info(self._engine.evader).get("equilibrium")
            return None if e is None else np.asarray(e, dtype=float)
        return None

    def info(self) -> dict:
        """What every step reports: time, DM, capture, the step count."""
        eng = self.engine
        k = eng.step_count
        return {"t": k * eng.dt, "dm": float(self._dm), "captured": self.captured, "step": k}


def check_action(action, shape: tuple[int, ...], who: str) -> np.ndarray:
    """An action as a float array of ``shape``, clipped to [-1, 1]; a clear error naming the
    agent for anything but real numbers (complex numbers, strings and an integer beyond the
    floats included), a wrong shape or a non-finite entry."""
    try:
        raw = np.asarray(action)
        if raw.dtype.kind not in "biufO":  # complex numbers, strings, bytes...
            raise TypeError
        a = raw.astype(float)
    except (TypeError, ValueError, OverflowError):  # not real numbers, or an int beyond floats
        raise EvadeError(
            f"action of {who}: expected numbers of shape {shape}, got {validate.show(action)}"
        ) from None
    if a.shape != shape:
        if a.size == math.prod(shape) and a.ndim <= 1 and len(shape) == 1:
            a = a.reshape(shape)
        else:
            raise EvadeError(f"action of {who}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise EvadeError(f"action of {who}: every entry must be finite, got {a.tolist()}")
    return np.clip(a, -1.0, 1.0)
