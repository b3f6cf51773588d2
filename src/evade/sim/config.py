"""Frozen configuration dataclasses: a :class:`Scenario` and its parts.

These are plain values, buildable in Python; ``evade.load_scenario`` fills them from TOML and
validates every field at that boundary.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..fields.config import FieldConfig
from ..geometry import Rectangle, World

__all__ = [
    "EvaderConfig",
    "PursuersConfig",
    "Ring",
    "Scenario",
    "SimConfig",
    "Starts",
]


@dataclass(frozen=True)
class EvaderConfig:
    """The evader: its policy name, start, maximum speed and policy options.

    Examples
    --------
    >>> from evade import EvaderConfig, Scenario, validate_scenario
    >>> ev = EvaderConfig(policy="straight", start=(2.0, 3.0), params={"heading": 90.0})
    >>> s = validate_scenario(Scenario(evader=ev).with_(pursuers=dict(starts=((8.0, 8.0),))))
    >>> s.evader.policy, s.evader.start, s.evader.speed
    ('straight', (2.0, 3.0), 1.0)
    """

    policy: str = "poisson"
    start: tuple[float, float] = (5.0, 5.0)
    speed: float = 1.0
    params: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True)
class Ring:
    """Pursuers evenly spaced on a circle around the evader's start.

    ``phase`` (degrees) is the angle of the first pursuer.

    Examples
    --------
    >>> from evade import Ring
    >>> Ring(count=4, radius=2.0).positions((5.0, 5.0)).round(6).tolist()
    [[7.0, 5.0], [5.0, 7.0], [3.0, 5.0], [5.0, 3.0]]
    >>> Ring(count=3, radius=1.0, phase=90.0).positions((0.0, 0.0))[0].round(6).tolist()
    [0.0, 1.0]
    """

    count: int
    radius: float
    phase: float = 0.0

    def positions(self, center) -> np.ndarray:
        """The ring around ``center``; around a 3-D centre it lies in its horizontal plane."""
        ang = np.deg2rad(self.phase) + 2.0 * np.pi * np.arange(self.count) / self.count
        c = np.asarray(center, dtype=float)
        cols = [np.cos(ang), np.sin(ang)] + [np.zeros(self.count)] * (c.size - 2)
        return c + self.radius * np.column_stack(cols)


@dataclass(frozen=True)
class Shell:
    """Pursuers spread evenly over a sphere around the evader's start (the 3-D ring).

    Directions: the vertices of an icosahedron for 12, a Fibonacci sphere otherwise, turned
    by the unit quaternion ``rotation`` ``(w, x, y, z)`` (drawn per seed with
    ``[starts] mode = "ring"``).

    Examples
    --------
    >>> from evade import Shell
    >>> P = Shell(count=12, radius=2.0).positions((5.0, 5.0, 2.0))
    >>> P.shape, bool(np.allclose(np.linalg.norm(P - (5.0, 5.0, 2.0), axis=1), 2.0))
    ((12, 3), True)
    """

    count: int
    radius: float
    rotation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def directions(self) -> np.ndarray:
        """The ``count`` unit vectors, rotated."""
        n = int(self.count)
        if n == 12:
            t = (1.0 + math.sqrt(5.0)) / 2.0
            base = []
            for a in (-1.0, 1.0):
                for b in (-t, t):
                    base += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
            U = np.array(base)
        else:
            k = np.arange(n) + 0.5
            z = 1.0 - 2.0 * k / n
            r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
            phi = np.pi * (3.0 - math.sqrt(5.0)) * np.arange(n)
            U = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
        U = U / np.linalg.norm(U, axis=1, keepdims=True)
        return U @ _rotation_matrix(self.rotation).T

    def positions(self, center) -> np.ndarray:
        return np.asarray(center, dtype=float) + self.radius * self.directions()


def _rotation_matrix(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class PursuersConfig:
    """The pursuer team: policy, starts (explicit or a ring), speed, δ and capture radius.

    Examples
    --------
    >>> from evade import PursuersConfig, Ring
    >>> team = PursuersConfig(policy="pure-pursuit", ring=Ring(count=3, radius=1.5))
    >>> team.count, team.positions((5.0, 5.0)).shape
    (3, (3, 2))
    >>> PursuersConfig(starts=((1.0, 1.0), (9.0, 9.0))).positions((5.0, 5.0)).tolist()
    [[1.0, 1.0], [9.0, 9.0]]
    """

    policy: str = "surround-block"
    starts: tuple[tuple[float, float], ...] | None = None
    ring: Ring | None = None
    speed: float = 1.0
    radius: float = 0.3
    capture_radius: float = 0.15
    params: dict[str, Any] = dataclasses.field(default_factory=dict)
    shell: Shell | None = None

    def positions(self, evader_start) -> np.ndarray:
        """Start positions, shape (L, d) with d the dimension of ``evader_start``."""
        if self.ring is not None:
            return self.ring.positions(evader_start)
        if self.shell is not None:
            return self.shell.positions(evader_start)
        d = np.asarray(evader_start, dtype=float).size
        return np.asarray(self.starts if self.starts is not None else [], dtype=float).reshape(
            -1, d
        )

    @property
    def count(self) -> int:
        if self.ring is not None:
            return self.ring.count
        if self.shell is not None:
            return self.shell.count
        return len(self.starts or ())


@dataclass(frozen=True)
class SimConfig:
    """Fixed-step kinematics: step ``dt``, number of ``steps`` and the one ``seed``.

    Examples
    --------
    >>> from evade import Scenario, SimConfig
    >>> sim = SimConfig(dt=0.1, steps=50, seed=7)
    >>> sim.duration
    5.0
    >>> Scenario(sim=sim).with_(sim=dict(steps=10)).sim
    SimConfig(dt=0.1, steps=10, seed=7)
    """

    dt: float = 0.05
    steps: int = 600
    seed: int = 0

    @property
    def duration(self) -> float:
        return self.dt * self.steps


@dataclass(frozen=True)
class Starts:
    """How a tournament draws an episode's start positions from its seed (``[starts]``).

    ``simulate`` ignores this and starts the agents where the scenario puts them; the
    tournament samples new starts for every seed.

    ``mode="ring"``
        The pursuers stand on ``pursuers.ring`` around ``evader.start``, the ring's phase drawn
        uniformly from [0°, 360°) (redrawn while a member would start within ``clearance`` of a
        wall or obstacle).
    ``mode="uniform"``
        The evader and ``count`` pursuers (default: the scenario's pursuer count) are drawn
        uniformly from the free space, each at least ``clearance`` from every wall and obstacle,
        every pursuer at least ``min_separation`` from the evader and ``2·pursuers.radius`` from
        the other pursuers (rejection sampling, a bounded number of tries).

    ``clearance`` defaults to ``pursuers.radius``.

    Examples
    --------
    >>> from evade import Starts, load_scenario, scenario_to_dict
    >>> s = load_scenario("two-in-clutter").with_(starts=Starts(min_separation=3.0))
    >>> s.starts.mode, s.starts.min_separation
    ('uniform', 3.0)
    >>> scenario_to_dict(s)["starts"]
    {'mode': 'uniform', 'min_separation': 3.0}
    """

    mode: str = "uniform"
    min_separation: float = 1.0
    clearance: float | None = None
    count: int | None = None


@dataclass(frozen=True)
class Scenario:
    """Everything one simulation needs.

    Examples
    --------
    >>> from evade import Scenario, Circle, World
    >>> s = Scenario(world=World(obstacles=[Circle((3, 3), 1.0)]))
    >>> s.with_(evader=dict(policy="flee")).evader.policy
    'flee'
    """

    world: World = dataclasses.field(
        default_factory=lambda: World(boundary=Rectangle((0, 0), (10, 10)))
    )
    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    evader: EvaderConfig = dataclasses.field(default_factory=EvaderConfig)
    pursuers: PursuersConfig = dataclasses.field(default_factory=PursuersConfig)
    sim: SimConfig = dataclasses.field(default_factory=SimConfig)
    name: str = "custom"
    description: str = ""
    #: How a tournament draws the start positions (None: as written).
    starts: Starts | None = None
    #: Parameters a tournament sweeps: ``(("pursuers.count", (2, 4, 8)), ...)``, every
    #: combination of the values (see ``evade.scenarios.SWEEPABLE``).
    sweep: tuple[tuple[str, tuple[Any, ...]], ...] = ()

    def with_(self, **parts) -> Scenario:
        """A copy with some parts replaced; a dict updates that part's fields.

        ``s.with_(sim=dict(steps=10), evader=dict(policy="flee"))``
        """
        changes = {}
        for key, value in parts.items():
            if isinstance(value, dict) and key in ("field", "evader", "pursuers", "sim"):
                value = replace(getattr(self, key), **value)
            elif isinstance(value, dict) and key == "starts":
                value = replace(self.starts if self.starts is not None else Starts(), **value)
            changes[key] = value
        return replace(self, **changes)

    @property
    def grid_spacing(self) -> float:
        """Cell size h of the field grid."""
        return self.world.size / self.field.cells

    @property
    def pursuer_starts(self) -> np.ndarray:
        return self.pursuers.positions(self.evader.start)
