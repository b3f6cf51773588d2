"""What a policy sees and is built with: the :class:`State` of a step and its context."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fields.config import FieldConfig
from ..geometry import World

__all__ = ["PolicyContext", "State"]


@dataclass(frozen=True)
class State:
    """What every agent sees at a step: time and everybody's position and last velocity."""

    t: float
    step: int
    evader: np.ndarray  # (2,)
    evader_velocity: np.ndarray  # (2,), the velocity used in the previous step
    pursuers: np.ndarray  # (L, 2)
    pursuer_velocities: np.ndarray  # (L, 2)


@dataclass(frozen=True)
class PolicyContext:
    """What a policy is built with: the map, its speed, the step, its random stream."""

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
