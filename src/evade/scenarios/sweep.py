"""Parameter sweeps: the ``[sweep]`` section's values, their combinations, and applying one."""

from __future__ import annotations

import itertools
from dataclasses import replace
from typing import Any

from ..core.errors import EvadeError
from ..core.validate import integer, number
from ..policies import policy_options
from ..sim import Scenario

__all__ = ["SWEEPABLE", "apply_sweep", "not_sweepable", "sweep_points", "sweep_value"]

#: Parameters a ``[sweep]`` may vary, and the kind of value each takes: ``"int"`` (>= the
#: number given), ``"positive"`` or ``"nonnegative"`` (a float).
SWEEPABLE: dict[str, tuple[str, int | None]] = {
    "pursuers.count": ("int", 1),
    "pursuers.speed": ("nonnegative", None),
    "pursuers.radius": ("positive", None),
    "pursuers.capture_radius": ("positive", None),
    "pursuers.ring.radius": ("positive", None),
    "evader.speed": ("positive", None),
    "field.cells": ("int", 4),
    "field.C": ("positive", None),
    "field.q": ("positive", None),
    "field.g": ("nonnegative", None),
    "sim.dt": ("positive", None),
    "sim.steps": ("int", 1),
    "starts.min_separation": ("positive", None),
    "starts.clearance": ("nonnegative", None),
    # policy options (paper eq. 10's gains): set where the team's policy takes them
    "pursuers.params.closing_speed": ("nonnegative", None),
    "pursuers.params.turn_rate": ("nonnegative", None),
}


def not_sweepable(path: str) -> EvadeError:
    """The error for a ``[sweep]`` key that is not one of :data:`SWEEPABLE`."""
    return EvadeError(
        f"sweep.{path}: not a parameter that can be swept (one of {', '.join(SWEEPABLE)})"
    )


def sweep_value(path: str, value, where: str):
    """``value`` checked as a value of the sweepable parameter ``path``; errors name ``where``."""
    kind, minimum = SWEEPABLE[path]
    if kind == "int":
        return integer(value, where, minimum=minimum)
    return number(value, where, positive=kind == "positive", nonnegative=kind == "nonnegative")


def sweep_points(scenario: Scenario) -> list[tuple[tuple[str, Any], ...]]:
    """Every combination of the scenario's swept values, ``((path, value), ...)`` each.

    A scenario without a sweep has one point, ``()``. The order is that of the sweep's keys
    (the last one varying fastest).
    """
    if not scenario.sweep:
        return [()]
    paths = [path for path, _ in scenario.sweep]
    return [
        tuple(zip(paths, combo, strict=True))
        for combo in itertools.product(*(values for _, values in scenario.sweep))
    ]


def apply_sweep(scenario: Scenario, point) -> Scenario:
    """The scenario with the swept values of ``point`` (pairs or a dict) set, sweep removed.

    ``pursuers.count`` sets ``starts.count`` in uniform mode, else ``pursuers.ring.count``;
    ``pursuers.params.NAME`` sets the team's option NAME where its policy takes one (a team
    without it, e.g. ``voronoi`` for the surround-and-block gains, runs unchanged).
    """
    s = scenario
    items = point.items() if isinstance(point, dict) else point
    for path, value in items:
        if path not in SWEEPABLE:
            raise not_sweepable(path)
        value = sweep_value(path, value, f"sweep.{path}")
        section, _, key = path.partition(".")
        if path == "pursuers.count":
            if s.starts is not None and s.starts.mode == "uniform":
                s = s.with_(starts={"count": value})
            elif s.pursuers.ring is not None:
                s = s.with_(pursuers={"ring": replace(s.pursuers.ring, count=value)})
            else:
                raise EvadeError(
                    'sweep.pursuers.count: needs pursuers.ring or [starts] mode = "uniform" '
                    "(explicit pursuers.starts fix the count)"
                )
        elif path == "pursuers.ring.radius":
            if s.pursuers.ring is None:
                raise EvadeError("sweep.pursuers.ring.radius: the scenario has no pursuers.ring")
            s = s.with_(pursuers={"ring": replace(s.pursuers.ring, radius=value)})
        elif key.startswith("params."):
            name = key[len("params.") :]
            if name in policy_options("pursuer", s.pursuers.policy):
                s = s.with_(pursuers={"params": {**s.pursuers.params, name: value}})
        elif section == "starts":
            if s.starts is None:
                raise EvadeError(f"sweep.{path}: the scenario has no [starts] section")
            s = s.with_(starts={key: value})
        else:
            s = s.with_(**{section: {key: value}})
    return replace(s, sweep=())
