"""Parsing: a TOML document (or the dict it parses to) to a validated :class:`~evade.Scenario`.

The layout of the document is described in :mod:`evade.scenarios.schema`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from ..core.errors import EvadeError
from ..core.validate import check_keys, integer, number, point, sequence, show, string, table
from ..fields import FieldConfig
from ..geometry import World, load_map
from ..sim import EvaderConfig, PursuersConfig, Ring, Scenario, Shell, SimConfig, Starts
from .options import check_params
from .schema import (
    EVADER_KEYS,
    FIELD_KEYS,
    MIN_CELLS,
    PURSUER_KEYS,
    RING_KEYS,
    SHELL_KEYS,
    SIM_KEYS,
    STARTS_KEYS,
    STARTS_MODES,
    TOP_KEYS,
    WORLD_KEYS,
)
from .shapes import shape_from_dict
from .sweep import SWEEPABLE, sweep_value
from .validate import check_rotation, validate_scenario

__all__ = ["parse_toml", "scenario_from_dict"]


def parse_toml(text: str, source: str) -> dict:
    """The dict of a TOML document; a syntax error raises EvadeError naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = " ".join(str(exc).split())
        raise EvadeError(f"{source}: invalid TOML: {msg}") from None


def scenario_from_dict(d: dict, source: str | None = None, *, folder=None) -> Scenario:
    """Build and validate a :class:`Scenario` from a parsed TOML document.

    ``source`` (a file name) is appended to error messages. A relative ``world.map`` is read
    from ``folder`` (the scenario file's folder; default: the current directory).

    Examples
    --------
    >>> from evade import scenario_from_dict
    >>> s = scenario_from_dict({"name": "duel", "evader": {"start": [5, 5]},
    ...                         "pursuers": {"policy": "pure-pursuit", "starts": [[1, 1]]}})
    >>> s.name, s.evader.start, s.pursuers.count, s.world.bounds
    ('duel', (5.0, 5.0), 1, (0.0, 0.0, 10.0, 10.0))
    """
    try:
        scenario = _from_dict(d, source, folder)
        return validate_scenario(scenario)
    except EvadeError as exc:
        if source is None:
            raise
        raise EvadeError(f"{exc} (in {source})") from None


def _from_dict(d: dict, source: str | None, folder=None) -> Scenario:
    d = table(d, "scenario")
    check_keys(d, TOP_KEYS, "")
    parts: dict[str, Any] = {}

    if "name" in d:
        parts["name"] = string(d["name"], "name")
    elif source is not None:
        parts["name"] = Path(source).stem
    if "description" in d:
        parts["description"] = string(d["description"], "description")

    parts["world"] = _world_from_dict(d.get("world", {}), folder)
    parts["field"] = _field_from_dict(d.get("field", {}))
    parts["evader"] = _evader_from_dict(d.get("evader", {}))
    parts["pursuers"] = _pursuers_from_dict(d.get("pursuers", {}))

    s = table(d.get("sim", {}), "sim")
    check_keys(s, SIM_KEYS, "sim")
    sim_kw: dict[str, Any] = {}
    if "dt" in s:
        sim_kw["dt"] = number(s["dt"], "sim.dt", positive=True)
    if "steps" in s:
        sim_kw["steps"] = integer(s["steps"], "sim.steps", minimum=1)
    if "seed" in s:
        sim_kw["seed"] = integer(s["seed"], "sim.seed", minimum=0)
    parts["sim"] = SimConfig(**sim_kw)

    if "starts" in d:
        parts["starts"] = _starts_from_dict(d["starts"])
    if "sweep" in d:
        parts["sweep"] = _sweep_from_dict(d["sweep"])

    return Scenario(**parts)


def _world_from_dict(value, folder=None) -> World:
    w = table(value, "world")
    check_keys(w, WORLD_KEYS, "world")
    world_kw: dict[str, Any] = {}
    if "map" in w:
        path = Path(string(w["map"], "world.map"))
        if not path.is_absolute() and folder is not None:
            path = Path(folder) / path
        world_kw["grid"] = load_map(path)
    if "boundary" in w:
        world_kw["boundary"] = shape_from_dict(w["boundary"], "world.boundary")
    if "obstacles" in w:
        obstacles = sequence(w["obstacles"], "world.obstacles")
        world_kw["obstacles"] = tuple(
            shape_from_dict(o, f"world.obstacles[{k}]") for k, o in enumerate(obstacles)
        )
    world = World(**world_kw)
    return world


def _field_from_dict(value) -> FieldConfig:
    f = table(value, "field")
    check_keys(f, FIELD_KEYS, "field")
    field_kw: dict[str, Any] = {}
    if "cells" in f:
        field_kw["cells"] = integer(f["cells"], "field.cells", minimum=MIN_CELLS)
    for key in ("C", "q", "g", "pursuer_q", "pursuer_g"):
        if key in f:
            field_kw[key] = number(f[key], f"field.{key}", nonnegative=key.endswith("g"))
    return FieldConfig(**field_kw)


def _evader_from_dict(value) -> EvaderConfig:
    e = table(value, "evader")
    ev_kw: dict[str, Any] = {}
    if "policy" in e:
        ev_kw["policy"] = string(e["policy"], "evader.policy")
    if "start" in e:
        ev_kw["start"] = point(e["start"], "evader.start")  # 2 or 3: checked against the world
    if "speed" in e:
        ev_kw["speed"] = number(e["speed"], "evader.speed", positive=True)
    ev_params = {k: v for k, v in e.items() if k not in EVADER_KEYS}
    policy = ev_kw.get("policy", EvaderConfig.policy)
    ev_kw["params"] = check_params("evader", policy, ev_params, EVADER_KEYS)
    return EvaderConfig(**ev_kw)


def _pursuers_from_dict(value) -> PursuersConfig:
    p = table(value, "pursuers")
    pu_kw: dict[str, Any] = {}
    if "policy" in p:
        pu_kw["policy"] = string(p["policy"], "pursuers.policy")
    given = [k for k in ("starts", "ring", "shell") if k in p]
    if len(given) > 1:
        a, b = given[0], given[1]
        raise EvadeError(f"pursuers.{b}: give either pursuers.{a} or pursuers.{b}, not both")
    if "starts" in p:
        starts = sequence(p["starts"], "pursuers.starts")
        if not starts:
            raise EvadeError("pursuers.starts: needs at least one pursuer, got []")
        pu_kw["starts"] = tuple(point(s, f"pursuers.starts[{k}]") for k, s in enumerate(starts))
    if "ring" in p:
        pu_kw["ring"] = _ring_from_dict(p["ring"])
    if "shell" in p:
        pu_kw["shell"] = _shell_from_dict(p["shell"])
    if "speed" in p:
        pu_kw["speed"] = number(p["speed"], "pursuers.speed", nonnegative=True)
    if "radius" in p:
        pu_kw["radius"] = number(p["radius"], "pursuers.radius", positive=True)
    if "capture_radius" in p:
        pu_kw["capture_radius"] = number(
            p["capture_radius"], "pursuers.capture_radius", positive=True
        )
    pu_params = {k: v for k, v in p.items() if k not in PURSUER_KEYS}
    policy = pu_kw.get("policy", PursuersConfig.policy)
    pu_kw["params"] = check_params("pursuers", policy, pu_params, PURSUER_KEYS)
    return PursuersConfig(**pu_kw)


def _shell_from_dict(value) -> Shell:
    r = table(value, "pursuers.shell")
    check_keys(r, SHELL_KEYS, "pursuers.shell")
    for key in ("count", "radius"):
        if key not in r:
            raise EvadeError(
                f"pursuers.shell.{key}: missing (a shell needs count and radius, rotation is "
                "optional)"
            )
    kw: dict[str, Any] = {
        "count": integer(r["count"], "pursuers.shell.count", minimum=1),
        "radius": number(r["radius"], "pursuers.shell.radius", positive=True),
    }
    if "rotation" in r:
        kw["rotation"] = check_rotation(r["rotation"], "pursuers.shell.rotation")
    return Shell(**kw)


def _ring_from_dict(value) -> Ring:
    r = table(value, "pursuers.ring")
    check_keys(r, RING_KEYS, "pursuers.ring")
    for key in ("count", "radius"):
        if key not in r:
            raise EvadeError(
                f"pursuers.ring.{key}: missing (a ring needs count and radius, phase is optional)"
            )
    ring_kw = {
        "count": integer(r["count"], "pursuers.ring.count", minimum=1),
        "radius": number(r["radius"], "pursuers.ring.radius", positive=True),
    }
    if "phase" in r:
        ring_kw["phase"] = number(r["phase"], "pursuers.ring.phase")
    return Ring(**ring_kw)


def _starts_from_dict(value) -> Starts:
    t = table(value, "starts")
    check_keys(t, STARTS_KEYS, "starts")
    if "mode" not in t:
        raise EvadeError(f"starts.mode: missing (one of {', '.join(map(show, STARTS_MODES))})")
    kw: dict[str, Any] = {"mode": string(t["mode"], "starts.mode")}
    if "min_separation" in t:
        kw["min_separation"] = number(t["min_separation"], "starts.min_separation")
    if "clearance" in t:
        kw["clearance"] = number(t["clearance"], "starts.clearance")
    if "count" in t:
        kw["count"] = integer(t["count"], "starts.count", minimum=1)
    return Starts(**kw)


def _flatten_sweep(t: dict, prefix: str) -> list[tuple[str, Any]]:
    out = []
    for key, value in t.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict):
            out += _flatten_sweep(value, path)
        else:
            out.append((path, value))
    return out


def _sweep_from_dict(value) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    t = table(value, "sweep")
    out = []
    for path, v in _flatten_sweep(t, ""):
        values = sequence(v, f"sweep.{path}")
        if path in SWEEPABLE:  # unknown paths are reported by validate_scenario
            values = [sweep_value(path, x, f"sweep.{path}[{k}]") for k, x in enumerate(values)]
        out.append((path, tuple(values)))
    return tuple(out)
