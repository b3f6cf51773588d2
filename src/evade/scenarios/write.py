"""Writing: a :class:`~evade.Scenario` to the TOML-shaped dict and to TOML text (its keys and
values written by tomli-w)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import tomli_w

from ..core.errors import EvadeError
from ..core.validate import is_integer, is_number, show
from ..sim import Scenario
from .shapes import shape_to_dict

__all__ = ["scenario_to_dict", "scenario_to_toml"]


def _plain(value):
    """Option values as TOML-friendly Python values."""
    if type(value).__module__ == "numpy" and getattr(value, "ndim", 0) >= 1:
        value = value.tolist()
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if is_integer(value):
        return int(value)
    if is_number(value):
        return float(value)
    return value


def scenario_to_dict(scenario: Scenario) -> dict:
    """The TOML-shaped dict of a scenario; ``scenario_from_dict`` reads it back unchanged.

    Examples
    --------
    >>> from evade import load_scenario, scenario_from_dict, scenario_to_dict
    >>> s = load_scenario("ring-of-eight")
    >>> d = scenario_to_dict(s)
    >>> d["pursuers"]["ring"], d["sim"]["dt"]
    ({'count': 8, 'radius': 2.0, 'phase': 0.0}, 0.05)
    >>> scenario_from_dict(d) == s
    True
    """
    s = scenario
    field = {"cells": int(s.field.cells)}
    for key in ("C", "q", "g", "pursuer_q", "pursuer_g"):
        if getattr(s.field, key) is not None:
            field[key] = float(getattr(s.field, key))
    evader = {
        "policy": s.evader.policy,
        "start": _plain(s.evader.start),
        "speed": float(s.evader.speed),
    }
    evader.update({k: _plain(v) for k, v in s.evader.params.items()})
    pursuers: dict[str, Any] = {"policy": s.pursuers.policy}
    if s.pursuers.ring is not None:
        ring = s.pursuers.ring
        pursuers["ring"] = {
            "count": int(ring.count),
            "radius": float(ring.radius),
            "phase": float(ring.phase),
        }
    elif s.pursuers.shell is not None:
        shell = s.pursuers.shell
        pursuers["shell"] = {
            "count": int(shell.count),
            "radius": float(shell.radius),
            "rotation": [float(v) for v in shell.rotation],
        }
    elif s.pursuers.starts is not None:
        pursuers["starts"] = [_plain(p) for p in s.pursuers.starts]
    pursuers.update(
        speed=float(s.pursuers.speed),
        radius=float(s.pursuers.radius),
        capture_radius=float(s.pursuers.capture_radius),
    )
    pursuers.update({k: _plain(v) for k, v in s.pursuers.params.items()})
    return {
        "name": s.name,
        "description": s.description,
        "world": _world_to_dict(s.world),
        "field": field,
        "evader": evader,
        "pursuers": pursuers,
        "sim": {"dt": float(s.sim.dt), "steps": int(s.sim.steps), "seed": int(s.sim.seed)},
        **_extras_to_dict(s),
    }


def _world_to_dict(world) -> dict:
    """``[world]``: boundary and obstacles; a map world names its map (an absolute path, so
    the scenario reads back from any folder) and its boundary only if it is not the map's."""
    grid = world.grid
    if grid is None:
        return {
            "boundary": shape_to_dict(world.boundary),
            "obstacles": [shape_to_dict(o) for o in world.obstacles],
        }
    if grid.source is None:
        raise EvadeError(
            "world.map: this occupancy grid was not read from a map file, so a scenario "
            "cannot name it (load it with World.from_map)"
        )
    out: dict[str, Any] = {"map": str(Path(grid.source).resolve())}
    if world.boundary != grid.rectangle:
        out["boundary"] = shape_to_dict(world.boundary)
    out["obstacles"] = [shape_to_dict(o) for o in world.obstacles]
    return out


def _extras_to_dict(s: Scenario) -> dict:
    """The optional ``starts`` and ``sweep`` sections (left out when not set)."""
    out: dict[str, Any] = {}
    if s.starts is not None:
        starts: dict[str, Any] = {
            "mode": s.starts.mode,
            "min_separation": float(s.starts.min_separation),
        }
        if s.starts.clearance is not None:
            starts["clearance"] = float(s.starts.clearance)
        if s.starts.count is not None:
            starts["count"] = int(s.starts.count)
        out["starts"] = starts
    if s.sweep:
        out["sweep"] = {path: [_plain(v) for v in values] for path, values in s.sweep}
    return out


# TOML's integers are signed 64-bit ones
_INT_RANGE = (-(2**63), 2**63 - 1)


def _toml_scalar(value, where: str) -> str:
    """A string, boolean, integer or float as TOML, written (escaped) by tomli-w."""
    is_int = isinstance(value, int) and not isinstance(value, bool)
    if is_int and not _INT_RANGE[0] <= value <= _INT_RANGE[1]:
        raise EvadeError(f"{where}: {value} does not fit TOML's 64-bit integers")
    try:
        line = tomli_w.dumps({"v": value})  # one key, one line: 'v = <value>'
    except (TypeError, ValueError):
        raise EvadeError(f"{where}: cannot write {show(value)} to TOML") from None
    return line.removeprefix("v = ").removesuffix("\n")


def _toml_key(key: str) -> str:
    """A key as TOML: bare where it may be, else quoted (and escaped) by tomli-w."""
    return tomli_w.dumps({key: 0}).removesuffix(" = 0\n")


def _toml_value(value, where: str) -> str:
    """A value on one line: lists as ``[a, b]``, tables as ``{ k = v }`` (inline), the
    scalars in them written by tomli-w. ``None`` (which TOML cannot hold) is an error."""
    if isinstance(value, dict):
        inner = ", ".join(
            f"{_toml_key(k)} = {_toml_value(v, f'{where}.{k}')}" for k, v in value.items()
        )
        return "{ " + inner + " }" if inner else "{}"
    if isinstance(value, list | tuple):
        items = (_toml_value(v, f"{where}[{k}]") for k, v in enumerate(value))
        return "[" + ", ".join(items) + "]"
    if value is None:
        raise EvadeError(f"{where}: cannot write None to TOML")
    return _toml_scalar(value, where)


def scenario_to_toml(scenario: Scenario) -> str:
    """The scenario as a TOML document that :func:`~evade.load_scenario` reads back unchanged.

    The layout of the built-in files: one section per part, one key a line, shapes and points
    inline, the obstacles one a line. Every key and every string, number and boolean in it is
    written (quoted and escaped) by tomli-w. Options set to ``None`` (which TOML cannot hold)
    are left out; a ``None`` anywhere else, or an integer beyond TOML's 64 bits, is an
    :class:`~evade.EvadeError` naming the field.

    Examples
    --------
    >>> import tomllib
    >>> from evade import load_scenario, scenario_from_dict, scenario_to_toml
    >>> s = load_scenario("open-square")
    >>> text = scenario_to_toml(s)
    >>> text.splitlines()[0], "[pursuers]" in text
    ('name = "open-square"', True)
    >>> scenario_from_dict(tomllib.loads(text)) == s
    True
    """
    d = scenario_to_dict(scenario)
    lines = [
        f"name = {_toml_value(d['name'], 'name')}",
        f"description = {_toml_value(d['description'], 'description')}",
        "",
        "[world]",
    ]
    world = d["world"]
    for key in ("map", "boundary"):
        if key in world:
            lines.append(f"{key} = {_toml_value(world[key], f'world.{key}')}")
    obstacles = world["obstacles"]
    if obstacles:  # one a line
        lines.append("obstacles = [")
        lines += [
            f"    {_toml_value(o, f'world.obstacles[{k}]')}," for k, o in enumerate(obstacles)
        ]
        lines.append("]")
    else:
        lines.append("obstacles = []")
    for section in ("field", "evader", "pursuers", "sim", "starts", "sweep"):
        if section not in d:
            continue
        lines += ["", f"[{section}]"]
        lines += [
            f"{_toml_key(k)} = {_toml_value(v, f'{section}.{k}')}"
            for k, v in d[section].items()
            if v is not None
        ]
    return "\n".join(lines) + "\n"
