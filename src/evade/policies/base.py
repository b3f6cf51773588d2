"""What a policy sees and is built with: the :class:`State` of a step and its context."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..fields.config import FieldConfig
from ..geometry import World

__all__ = ["Policy", "PolicyBase", "PolicyContext", "State", "policy_info"]


@dataclass(frozen=True)
class State:
    """What every agent sees at a step: time and everybody's position and last velocity.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import State
    >>> s = State(t=0.0, step=0, evader=np.array([5.0, 5.0]), evader_velocity=np.zeros(2),
    ...           pursuers=np.array([[1.0, 2.0], [9.0, 8.0]]), pursuer_velocities=np.zeros((2, 2)))
    >>> s.pursuers.shape, np.linalg.norm(s.pursuers - s.evader, axis=1).tolist()
    ((2, 2), [5.0, 5.0])
    """

    t: float
    step: int
    evader: np.ndarray  # (2,)
    evader_velocity: np.ndarray  # (2,), the velocity used in the previous step
    pursuers: np.ndarray  # (L, 2)
    pursuer_velocities: np.ndarray  # (L, 2)


@dataclass(frozen=True)
class PolicyContext:
    """What a policy is built with: the map, its speed, the step, its random stream.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import FieldConfig, PolicyContext, World, make_evader
    >>> ctx = PolicyContext(world=World(), speed=1.0, dt=0.05, rng=np.random.default_rng(0),
    ...                     field=FieldConfig(cells=32), pursuer_radius=0.5, capture_radius=0.15,
    ...                     evader_speed=1.0, pursuer_speed=1.0, team_size=2)
    >>> make_evader("flee", ctx).ctx is ctx, ctx.world.size
    (True, 10.0)
    """

    world: World
    speed: float
    dt: float
    rng: np.random.Generator
    field: FieldConfig
    pursuer_radius: float
    capture_radius: float
    evader_speed: float
    pursuer_speed: float
    team_size: int


@runtime_checkable
class Policy(Protocol):
    """The interface every evader and pursuer team implements.

    A policy class is built as ``Cls(ctx, **options)`` (options keyword-only, with defaults)
    and then called once per step. :func:`evade.testing.check_policy` checks a policy against
    this contract.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import Policy
    >>> class Still:
    ...     def act(self, state):
    ...         return np.zeros(2)
    ...     def info(self):
    ...         return {}
    >>> isinstance(Still(), Policy), isinstance(object(), Policy)
    (True, False)
    """

    def act(self, state: State) -> np.ndarray:
        """The velocity wanted now: shape (d,) for an evader, (L, d) for a team of L.

        Finite, no faster than ``ctx.speed`` (the simulator caps it anyway), a function of
        the state and of ``ctx.rng`` only (so a run is fixed by its seed); ``state`` is not
        modified.
        """
        ...

    def info(self) -> Mapping[str, Any]:
        """What the policy computed at its last ``act``, for plots, logs and observers.

        Keys are the policy's own (e.g. the Poisson evader's ``equilibrium``, ``target`` and
        ``path``); an empty mapping when there is nothing to tell.
        """
        ...


def policy_info(policy) -> Mapping[str, Any]:
    """What ``policy`` reports: its ``info()``.

    Policies written for evade's first interface had ``act`` alone, and an evader could show
    its equilibrium as an ``equilibrium`` attribute; they still run: without ``info()``, this
    reports ``{"equilibrium": policy.equilibrium}`` when the attribute exists, else ``{}``.
    (This is the one place that looks; :func:`evade.testing.check_policy` asks for ``info()``.)

    Examples
    --------
    >>> class Old:
    ...     equilibrium = None
    ...     def act(self, state):
    ...         return (0.0, 0.0)
    >>> policy_info(Old())
    {'equilibrium': None}
    """
    info = getattr(type(policy), "info", None)
    if info is not None:
        return policy.info()
    if hasattr(policy, "equilibrium"):
        return {"equilibrium": policy.equilibrium}
    return {}


class PolicyBase:
    """A convenient base class: keeps ``ctx`` and has an empty :meth:`info`.

    Examples
    --------
    >>> import numpy as np
    >>> class Still(PolicyBase):
    ...     def act(self, state):
    ...         return np.zeros(2)
    >>> isinstance(Still(None), Policy)
    True
    """

    #: The registered name (set by the registry when the class is loaded).
    name: str = ""
    #: True for a policy that reads a file when it is built (a learned policy's
    #: checkpoint): a tournament builds it once when planned, so that a missing or bad
    #: file stops the run before anything is written.
    loads_files: bool = False
    #: Options without which the policy cannot be built (a learned policy's checkpoint):
    #: ``all`` in a tournament leaves it out unless a preset gives them.
    requires_options: tuple[str, ...] = ()

    def __init__(self, ctx: PolicyContext):
        self.ctx = ctx

    def act(self, state: State) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def info(self) -> dict[str, Any]:
        """Nothing to tell (override to report what ``act`` computed)."""
        return {}

    @classmethod
    def example_options(cls, world: World) -> dict[str, Any]:
        """Options that make a working policy in ``world``, for checkers and demos (only a
        policy with required options needs to say more than ``{}``)."""
        return {}

    @classmethod
    def example_game(cls, options: Mapping[str, Any]) -> tuple[int, int] | None:
        """The one game ``(team size, dimension)`` the policy can be built for with
        ``options``, for checkers to pick a scenario of it; None (the default) for a policy
        made for any game. A learned policy answers from its checkpoint."""
        return None
