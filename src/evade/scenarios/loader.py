"""Scenario files: TOML in, a validated :class:`~evade.Scenario` out (and back again).

The file format mirrors the dataclasses of ``_config.py``::

    name = "ring-of-eight"
    description = "..."
    [world]
    boundary = { rectangle = [[0, 0], [10, 10]] }  # or circle = {..}, polygon = [..]
    obstacles = [{ circle = { center = [3, 3], radius = 1 } }, { rectangle = [[6, 1], [7, 4]] }]
    [field]
    cells = 128          # C, q, g, and the optional pursuer_q, pursuer_g
    [evader]
    policy = "poisson"   # start, speed; any other key is an option of the policy
    [pursuers]
    policy = "surround-block"
    ring = { count = 8, radius = 2.0 }   # or starts = [[2, 2], [8, 8]]
    [sim]
    dt = 0.05            # steps, seed
    [starts]             # optional: how a tournament draws the starts from its seed
    mode = "uniform"     # or "ring" (pursuers.ring with a random phase)
    min_separation = 2.0 # uniform: least evader-pursuer distance; clearance, count optional
    [sweep]              # optional: a tournament runs every combination of these values
    "pursuers.count" = [2, 4, 8]
    "pursuers.speed" = [0.8, 1.0]

Missing sections and keys take the dataclass defaults. Every problem raises
:class:`~evade.EvadeError` with one line that starts with the offending field, e.g.
``pursuers.radius: must be positive, got -0.3``.

Rules checked by :func:`validate_scenario` (also for scenarios built in Python):

* ``field.cells`` is an integer >= 4, ``sim.steps`` a positive integer, ``sim.seed`` an
  integer >= 0;
* ``field.C``, ``q`` (and ``pursuer_q`` when given), ``evader.speed``, ``pursuers.radius``,
  ``pursuers.capture_radius``, ``sim.dt`` and ``ring.radius`` are finite and positive;
  ``field.g`` and ``pursuer_g`` are finite and not negative (the paper takes g > 0; g = 0 is
  still a well-posed problem);
* ``pursuers.speed`` may be zero (pursuers that stand still: a static test case), never
  negative;
* there is at least one pursuer, given either by ``starts`` or by ``ring``, not both;
* every agent starts strictly inside the free space (inside the boundary, outside every
  obstacle), and no pursuer starts within the capture radius of the evader;
* the field grid resolves the pursuer circles: ``pursuers.radius >= 1.5 h`` with
  ``h = world.size / field.cells``;
* the policies exist and their options are known and of the annotated type;
* ``[starts]``: ``mode`` is ``"ring"`` (needs ``pursuers.ring``) or ``"uniform"``;
  ``min_separation`` is positive and larger than ``pursuers.capture_radius``, ``clearance``
  (default ``pursuers.radius``) zero or positive, ``count`` (uniform only) a positive integer;
* ``[sweep]``: every key is one of :data:`SWEEPABLE`, every value a non-empty list of distinct
  valid values, and every combination of them is a valid scenario. ``pursuers.count`` needs a
  ring or ``[starts] mode = "uniform"``; ``pursuers.ring.radius`` a ring; ``starts.*`` a
  ``[starts]`` section.
"""

from __future__ import annotations

import inspect
import json
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ..core.errors import EvadeError
from ..discretization import MIN_RADIUS_CELLS
from ..fields import FieldConfig
from ..geometry import Circle, Polygon, Rectangle, Shape, World
from ..sim import EvaderConfig, PursuersConfig, Ring, Scenario, SimConfig, Starts

__all__ = [
    "DEFAULT_SCENARIO",
    "SWEEPABLE",
    "apply_sweep",
    "builtin_dir",
    "builtin_scenarios",
    "load_scenario",
    "parse_toml",
    "policy_params_for",
    "scenario_from_dict",
    "scenario_to_dict",
    "scenario_to_toml",
    "sweep_points",
    "sweep_value",
    "validate_scenario",
]

#: The built-in scenario used when none is named (the paper's Figs. 12-17).
DEFAULT_SCENARIO = "ring-of-eight"

#: Fewest grid cells along the room's longer side.
MIN_CELLS = 4

_TOP_KEYS = (
    "name",
    "description",
    "world",
    "field",
    "evader",
    "pursuers",
    "sim",
    "starts",
    "sweep",
)
_WORLD_KEYS = ("boundary", "obstacles")
_FIELD_KEYS = ("cells", "C", "q", "g", "pursuer_q", "pursuer_g")
_EVADER_KEYS = ("policy", "start", "speed")
_PURSUER_KEYS = ("policy", "starts", "ring", "speed", "radius", "capture_radius")
_RING_KEYS = ("count", "radius", "phase")
_SIM_KEYS = ("dt", "steps", "seed")
_SHAPE_KINDS = ("circle", "rectangle", "polygon")
_STARTS_KEYS = ("mode", "min_separation", "clearance", "count")
_STARTS_MODES = ("ring", "uniform")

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
}


# ---------------------------------------------------------------------------------------------
# scalar checks (shared by the parser and by validate_scenario)


def _show(value) -> str:
    """A short TOML-ish rendering of a value for error messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _type_name(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list | tuple):
        return "a list"
    return type(value).__name__


def _is_number(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int | float):
        return True
    # numpy scalars from Python-built scenarios
    return (
        type(value).__module__ == "numpy" and hasattr(value, "dtype") and value.dtype.kind in "iuf"
    )


def _is_integer(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    return (
        type(value).__module__ == "numpy" and hasattr(value, "dtype") and value.dtype.kind in "iu"
    )


def _number(value, where: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if not _is_number(value):
        raise EvadeError(f"{where}: expected a number, got {_show(value)} ({_type_name(value)})")
    x = float(value)
    if not math.isfinite(x):
        raise EvadeError(f"{where}: must be finite, got {_show(value)}")
    if positive and x <= 0:
        raise EvadeError(f"{where}: must be positive, got {_show(value)}")
    if nonnegative and x < 0:
        raise EvadeError(f"{where}: must be zero or positive, got {_show(value)}")
    return x


def _integer(value, where: str, *, minimum: int | None = None) -> int:
    if not _is_integer(value):
        raise EvadeError(f"{where}: expected an integer, got {_show(value)} ({_type_name(value)})")
    n = int(value)
    if minimum is not None and n < minimum:
        what = {0: "zero or positive", 1: "positive"}.get(minimum, f">= {minimum}")
        raise EvadeError(f"{where}: must be {what}, got {n}")
    return n


def _string(value, where: str) -> str:
    if not isinstance(value, str):
        raise EvadeError(f"{where}: expected a string, got {_show(value)} ({_type_name(value)})")
    return value


def _table(value, where: str) -> dict:
    if not isinstance(value, dict):
        raise EvadeError(f"{where}: expected a table, got {_show(value)} ({_type_name(value)})")
    return value


def _list(value, where: str) -> list:
    if type(value).__module__ == "numpy" and getattr(value, "ndim", 0) >= 1:
        return list(value)  # an array from a Python-built scenario
    if not isinstance(value, list | tuple):
        raise EvadeError(f"{where}: expected a list, got {_show(value)} ({_type_name(value)})")
    return list(value)


def _point(value, where: str) -> tuple[float, float]:
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__len__") or len(value) != 2:
        raise EvadeError(f"{where}: expected a point [x, y], got {_show(value)}")
    x, y = value
    return (_number(x, f"{where}[0]"), _number(y, f"{where}[1]"))


def _check_keys(d: dict, allowed, where: str, *, extra: str = "") -> None:
    for key in d:
        if key not in allowed:
            path = f"{where}.{key}" if where else str(key)
            scope = f"in [{where}]" if where else "at the top level"
            raise EvadeError(f"{path}: unknown key (allowed {scope}: {', '.join(allowed)}{extra})")


# ---------------------------------------------------------------------------------------------
# shapes


def _shape_from_dict(spec, where: str) -> Shape:
    spec = _table(spec, where)
    kinds = list(spec)
    if len(kinds) != 1 or kinds[0] not in _SHAPE_KINDS:
        got = ", ".join(map(str, kinds)) or "none"
        raise EvadeError(
            f"{where}: expected exactly one of {', '.join(_SHAPE_KINDS)}, got keys {got}"
        )
    kind = kinds[0]
    body = spec[kind]
    at = f"{where}.{kind}"
    try:
        if kind == "circle":
            body = _table(body, at)
            _check_keys(body, ("center", "radius"), at)
            for key in ("center", "radius"):
                if key not in body:
                    raise EvadeError(f"{at}.{key}: missing (a circle needs center and radius)")
            center = _point(body["center"], f"{at}.center")
            radius = _number(body["radius"], f"{at}.radius", positive=True)
            return Circle(center, radius)
        if kind == "rectangle":
            corners = _list(body, at)
            if len(corners) != 2:
                raise EvadeError(
                    f"{at}: expected two opposite corners [[x0, y0], [x1, y1]], "
                    f"got {len(corners)} items"
                )
            a = _point(corners[0], f"{at}[0]")
            b = _point(corners[1], f"{at}[1]")
            return Rectangle(a, b)
        verts = _list(body, at)
        pts = tuple(_point(v, f"{at}[{k}]") for k, v in enumerate(verts))
        return Polygon(pts)
    except EvadeError as exc:
        msg = str(exc)
        if msg.startswith(where):
            raise
        head, sep, rest = msg.partition(": ")
        if sep and head.split(".")[0].split(" ")[0] == kind:
            msg = rest  # the geometry's own "rectangle: ..." prefix
        raise EvadeError(f"{at}: {msg}") from None


def _shape_to_dict(shape: Shape) -> dict:
    if isinstance(shape, Circle):
        return {"circle": {"center": list(shape.center), "radius": shape.radius}}
    if isinstance(shape, Rectangle):
        return {"rectangle": [list(shape.lower), list(shape.upper)]}
    if isinstance(shape, Polygon):
        return {"polygon": [list(v) for v in shape.vertices]}
    raise EvadeError(f"world: cannot write shape {shape!r} to a scenario file")


def _shape_label(shape: Shape) -> str:
    return type(shape).__name__.lower()


# ---------------------------------------------------------------------------------------------
# policy options


def _policy_kind(section: str) -> str:
    return "evader" if section == "evader" else "pursuer"


def _options_for(section: str, policy: str) -> dict[str, inspect.Parameter]:
    from ..policies import policy_options

    return policy_options(_policy_kind(section), policy, f"{section}.policy")


def _annotation_alternatives(annotation) -> list | None:
    """The accepted types of an option, or None when anything goes."""
    if annotation is inspect.Parameter.empty:
        return None
    if isinstance(annotation, str):
        alts = []
        for part in annotation.split("|"):
            part = part.strip()
            base = part.split("[", 1)[0].strip().rsplit(".", 1)[-1]
            mapped = {
                "float": float,
                "int": int,
                "bool": bool,
                "str": str,
                "None": type(None),
                "NoneType": type(None),
                "tuple": list,
                "list": list,
                "Sequence": list,
            }.get(base)
            if mapped is None:
                return None  # an annotation we do not interpret: accept any value
            alts.append(mapped)
        return alts
    import types
    import typing

    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        alts = []
        for arg in typing.get_args(annotation):
            sub = _annotation_alternatives(arg)
            if sub is None:
                return None
            alts.extend(sub)
        return alts
    if annotation is None or annotation is type(None):
        return [type(None)]
    if origin in (tuple, list) or annotation in (tuple, list):
        return [list]
    if annotation in (float, int, bool, str):
        return [annotation]
    return None


def _check_option(value, param: inspect.Parameter, where: str):
    """Check (and coerce ints to floats for) one policy option."""
    alts = _annotation_alternatives(param.annotation)
    if alts is None and param.annotation is inspect.Parameter.empty:
        default = param.default
        if default is not inspect.Parameter.empty and default is not None:
            t = type(default)
            if t in (float, int, bool, str):
                alts = [t]
            elif t in (tuple, list):
                alts = [list]
    if alts is None:
        return value
    if value is None and type(None) in alts:
        return None
    if bool in alts and isinstance(value, bool):
        return value
    if float in alts and _is_number(value):
        return _number(value, where)
    if int in alts and _is_integer(value):
        return int(value)
    if str in alts and isinstance(value, str):
        return value
    if list in alts and isinstance(value, list | tuple):
        out = []
        for k, v in enumerate(value):
            if _is_number(v):
                v = _number(v, f"{where}[{k}]")
            out.append(v)
        return tuple(out) if isinstance(param.default, tuple) else out
    names = {
        float: "a number",
        int: "an integer",
        bool: "a boolean",
        str: "a string",
        list: "a list",
        type(None): "none",
    }
    want = " or ".join(dict.fromkeys(names[a] for a in alts))
    raise EvadeError(f"{where}: expected {want}, got {_show(value)} ({_type_name(value)})")


def _check_params(section: str, policy: str, params: dict, reserved) -> dict:
    options = _options_for(section, policy)
    out = {}
    for key, value in params.items():
        where = f"{section}.{key}"
        if key not in options:
            accepted = ", ".join(k for k in options if k not in reserved) or "none"
            raise EvadeError(
                f"{where}: unknown key; [{section}] takes {', '.join(reserved)} and the "
                f"options of {_policy_kind(section)} policy {policy!r} ({accepted})"
            )
        out[key] = _check_option(value, options[key], where)
    return out


def policy_params_for(section: str, policy: str, params: dict) -> dict:
    """The subset of ``params`` that policy ``policy`` accepts (used when a CLI flag swaps it)."""
    options = _options_for(section, policy)
    return {k: v for k, v in params.items() if k in options}


# ---------------------------------------------------------------------------------------------
# dict <-> Scenario


def scenario_from_dict(d: dict, source: str | None = None) -> Scenario:
    """Build and validate a :class:`Scenario` from a parsed TOML document.

    ``source`` (a file name) is appended to error messages.
    """
    try:
        scenario = _from_dict(d, source)
        return validate_scenario(scenario)
    except EvadeError as exc:
        if source is None:
            raise
        raise EvadeError(f"{exc} (in {source})") from None


def _from_dict(d: dict, source: str | None) -> Scenario:
    d = _table(d, "scenario")
    _check_keys(d, _TOP_KEYS, "")
    parts: dict[str, Any] = {}

    if "name" in d:
        parts["name"] = _string(d["name"], "name")
    elif source is not None:
        parts["name"] = Path(source).stem
    if "description" in d:
        parts["description"] = _string(d["description"], "description")

    w = _table(d.get("world", {}), "world")
    _check_keys(w, _WORLD_KEYS, "world")
    world_kw: dict[str, Any] = {}
    if "boundary" in w:
        world_kw["boundary"] = _shape_from_dict(w["boundary"], "world.boundary")
    if "obstacles" in w:
        obstacles = _list(w["obstacles"], "world.obstacles")
        world_kw["obstacles"] = tuple(
            _shape_from_dict(o, f"world.obstacles[{k}]") for k, o in enumerate(obstacles)
        )
    parts["world"] = World(**world_kw)

    f = _table(d.get("field", {}), "field")
    _check_keys(f, _FIELD_KEYS, "field")
    field_kw: dict[str, Any] = {}
    if "cells" in f:
        field_kw["cells"] = _integer(f["cells"], "field.cells", minimum=MIN_CELLS)
    for key in ("C", "q", "g", "pursuer_q", "pursuer_g"):
        if key in f:
            field_kw[key] = _number(f[key], f"field.{key}", nonnegative=key.endswith("g"))
    parts["field"] = FieldConfig(**field_kw)

    e = _table(d.get("evader", {}), "evader")
    ev_kw: dict[str, Any] = {}
    if "policy" in e:
        ev_kw["policy"] = _string(e["policy"], "evader.policy")
    if "start" in e:
        ev_kw["start"] = _point(e["start"], "evader.start")
    if "speed" in e:
        ev_kw["speed"] = _number(e["speed"], "evader.speed", positive=True)
    ev_params = {k: v for k, v in e.items() if k not in _EVADER_KEYS}
    policy = ev_kw.get("policy", EvaderConfig.policy)
    ev_kw["params"] = _check_params("evader", policy, ev_params, _EVADER_KEYS)
    parts["evader"] = EvaderConfig(**ev_kw)

    p = _table(d.get("pursuers", {}), "pursuers")
    pu_kw: dict[str, Any] = {}
    if "policy" in p:
        pu_kw["policy"] = _string(p["policy"], "pursuers.policy")
    if "starts" in p and "ring" in p:
        raise EvadeError("pursuers.ring: give either pursuers.starts or pursuers.ring, not both")
    if "starts" in p:
        starts = _list(p["starts"], "pursuers.starts")
        if not starts:
            raise EvadeError("pursuers.starts: needs at least one pursuer, got []")
        pu_kw["starts"] = tuple(_point(s, f"pursuers.starts[{k}]") for k, s in enumerate(starts))
    if "ring" in p:
        r = _table(p["ring"], "pursuers.ring")
        _check_keys(r, _RING_KEYS, "pursuers.ring")
        for key in ("count", "radius"):
            if key not in r:
                raise EvadeError(
                    f"pursuers.ring.{key}: missing (a ring needs count and radius, phase is "
                    "optional)"
                )
        ring_kw = {
            "count": _integer(r["count"], "pursuers.ring.count", minimum=1),
            "radius": _number(r["radius"], "pursuers.ring.radius", positive=True),
        }
        if "phase" in r:
            ring_kw["phase"] = _number(r["phase"], "pursuers.ring.phase")
        pu_kw["ring"] = Ring(**ring_kw)
    if "speed" in p:
        pu_kw["speed"] = _number(p["speed"], "pursuers.speed", nonnegative=True)
    if "radius" in p:
        pu_kw["radius"] = _number(p["radius"], "pursuers.radius", positive=True)
    if "capture_radius" in p:
        pu_kw["capture_radius"] = _number(
            p["capture_radius"], "pursuers.capture_radius", positive=True
        )
    pu_params = {k: v for k, v in p.items() if k not in _PURSUER_KEYS}
    policy = pu_kw.get("policy", PursuersConfig.policy)
    pu_kw["params"] = _check_params("pursuers", policy, pu_params, _PURSUER_KEYS)
    parts["pursuers"] = PursuersConfig(**pu_kw)

    s = _table(d.get("sim", {}), "sim")
    _check_keys(s, _SIM_KEYS, "sim")
    sim_kw: dict[str, Any] = {}
    if "dt" in s:
        sim_kw["dt"] = _number(s["dt"], "sim.dt", positive=True)
    if "steps" in s:
        sim_kw["steps"] = _integer(s["steps"], "sim.steps", minimum=1)
    if "seed" in s:
        sim_kw["seed"] = _integer(s["seed"], "sim.seed", minimum=0)
    parts["sim"] = SimConfig(**sim_kw)

    if "starts" in d:
        parts["starts"] = _starts_from_dict(d["starts"])
    if "sweep" in d:
        parts["sweep"] = _sweep_from_dict(d["sweep"])

    return Scenario(**parts)


def _starts_from_dict(value) -> Starts:
    t = _table(value, "starts")
    _check_keys(t, _STARTS_KEYS, "starts")
    if "mode" not in t:
        raise EvadeError(f"starts.mode: missing (one of {', '.join(map(_show, _STARTS_MODES))})")
    kw: dict[str, Any] = {"mode": _string(t["mode"], "starts.mode")}
    if "min_separation" in t:
        kw["min_separation"] = _number(t["min_separation"], "starts.min_separation")
    if "clearance" in t:
        kw["clearance"] = _number(t["clearance"], "starts.clearance")
    if "count" in t:
        kw["count"] = _integer(t["count"], "starts.count", minimum=1)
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
    t = _table(value, "sweep")
    out = []
    for path, v in _flatten_sweep(t, ""):
        values = _list(v, f"sweep.{path}")
        if path in SWEEPABLE:  # unknown paths are reported by validate_scenario
            values = [sweep_value(path, x, f"sweep.{path}[{k}]") for k, x in enumerate(values)]
        out.append((path, tuple(values)))
    return tuple(out)


def sweep_value(path: str, value, where: str):
    kind, minimum = SWEEPABLE[path]
    if kind == "int":
        return _integer(value, where, minimum=minimum)
    return _number(value, where, positive=kind == "positive", nonnegative=kind == "nonnegative")


def sweep_points(scenario: Scenario) -> list[tuple[tuple[str, Any], ...]]:
    """Every combination of the scenario's swept values, ``((path, value), ...)`` each.

    A scenario without a sweep has one point, ``()``. The order is that of the sweep's keys
    (the last one varying fastest).
    """
    import itertools

    if not scenario.sweep:
        return [()]
    paths = [path for path, _ in scenario.sweep]
    return [
        tuple(zip(paths, combo, strict=True))
        for combo in itertools.product(*(values for _, values in scenario.sweep))
    ]


def apply_sweep(scenario: Scenario, point) -> Scenario:
    """The scenario with the swept values of ``point`` (pairs or a dict) set, sweep removed.

    ``pursuers.count`` sets ``starts.count`` in uniform mode, else ``pursuers.ring.count``.
    """
    from dataclasses import replace

    s = scenario
    items = point.items() if isinstance(point, dict) else point
    for path, value in items:
        if path not in SWEEPABLE:
            raise EvadeError(
                f"sweep.{path}: not a parameter that can be swept (one of {', '.join(SWEEPABLE)})"
            )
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
        elif section == "starts":
            if s.starts is None:
                raise EvadeError(f"sweep.{path}: the scenario has no [starts] section")
            s = s.with_(starts={key: value})
        else:
            s = s.with_(**{section: {key: value}})
    return replace(s, sweep=())


def _validate_starts(s: Scenario) -> None:
    st = s.starts
    if not isinstance(st, Starts):
        raise EvadeError(f"starts: expected a Starts, got {type(st).__name__}")
    mode = _string(st.mode, "starts.mode")
    if mode not in _STARTS_MODES:
        raise EvadeError(
            f"starts.mode: unknown mode {_show(mode)} (one of "
            f"{', '.join(map(_show, _STARTS_MODES))})"
        )
    capture = float(s.pursuers.capture_radius)
    sep = _number(st.min_separation, "starts.min_separation", positive=True)
    if st.clearance is not None:
        clearance = _number(st.clearance, "starts.clearance", nonnegative=True)
        if clearance >= s.world.size / 2:
            raise EvadeError(
                f"starts.clearance: {clearance:g} leaves no room in a world of size "
                f"{s.world.size:g}"
            )
    if mode == "ring":
        if s.pursuers.ring is None:
            raise EvadeError('starts.mode: "ring" needs pursuers.ring (a count and a radius)')
        if st.count is not None:
            raise EvadeError(
                'starts.count: only for mode = "uniform" (a ring has pursuers.ring.count)'
            )
        return
    if st.count is not None:
        _integer(st.count, "starts.count", minimum=1)
    if sep <= capture:
        raise EvadeError(
            f"starts.min_separation: {sep:g} must exceed pursuers.capture_radius = {capture:g}"
        )
    x0, y0, x1, y1 = s.world.bounds
    if sep >= math.hypot(x1 - x0, y1 - y0):
        raise EvadeError(
            f"starts.min_separation: {sep:g} is more than the room's diagonal "
            f"{math.hypot(x1 - x0, y1 - y0):.3g}"
        )


def _validate_sweep(s: Scenario) -> None:
    sweep = s.sweep
    if not isinstance(sweep, tuple | list):
        raise EvadeError(f"sweep: expected pairs (path, values), got {type(sweep).__name__}")
    seen = set()
    for item in sweep:
        if not isinstance(item, tuple | list) or len(item) != 2:
            raise EvadeError(f"sweep: expected pairs (path, values), got {_show(item)}")
        path, values = item
        path = _string(path, "sweep")
        if path not in SWEEPABLE:
            raise EvadeError(
                f"sweep.{path}: not a parameter that can be swept (one of {', '.join(SWEEPABLE)})"
            )
        if path in seen:
            raise EvadeError(f"sweep.{path}: listed twice")
        seen.add(path)
        values = _list(values, f"sweep.{path}")
        if not values:
            raise EvadeError(f"sweep.{path}: needs at least one value, got []")
        checked = [sweep_value(path, v, f"sweep.{path}[{k}]") for k, v in enumerate(values)]
        if len(set(checked)) != len(checked):
            raise EvadeError(f"sweep.{path}: a value is listed twice in {_show(values)}")
    for point in sweep_points(s):
        try:
            validate_scenario(apply_sweep(s, point))
        except EvadeError as exc:
            at = ", ".join(f"{p} = {_show(v)}" for p, v in point)
            raise EvadeError(f"sweep ({at}): {exc}") from None


def _plain(value):
    """Option values as TOML-friendly Python values."""
    if type(value).__module__ == "numpy" and getattr(value, "ndim", 0) >= 1:
        value = value.tolist()
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if _is_integer(value):
        return int(value)
    if _is_number(value):
        return float(value)
    return value


def scenario_to_dict(scenario: Scenario) -> dict:
    """The TOML-shaped dict of a scenario; ``scenario_from_dict`` reads it back unchanged."""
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
        "world": {
            "boundary": _shape_to_dict(s.world.boundary),
            "obstacles": [_shape_to_dict(o) for o in s.world.obstacles],
        },
        "field": field,
        "evader": evader,
        "pursuers": pursuers,
        "sim": {"dt": float(s.sim.dt), "steps": int(s.sim.steps), "seed": int(s.sim.seed)},
        **_extras_to_dict(s),
    }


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


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isfinite(value):
            return repr(value)
        return "nan" if value != value else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        inner = ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items())
        return "{ " + inner + " }" if inner else "{}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise EvadeError(f"scenario: cannot write {value!r} to TOML")


def _toml_key(key: str) -> str:
    bare = key.replace("-", "").replace("_", "").isalnum() and key.isascii()
    return key if bare else json.dumps(key)


def scenario_to_toml(scenario: Scenario) -> str:
    """The scenario as a TOML document that :func:`load_scenario` reads back unchanged.

    Options set to ``None`` (which TOML cannot hold) are left out.
    """
    d = scenario_to_dict(scenario)
    lines = [f"name = {_toml_value(d['name'])}", f"description = {_toml_value(d['description'])}"]
    lines += ["", "[world]", f"boundary = {_toml_value(d['world']['boundary'])}"]
    obstacles = d["world"]["obstacles"]
    if obstacles:
        lines.append("obstacles = [")
        lines += [f"    {_toml_value(o)}," for o in obstacles]
        lines.append("]")
    else:
        lines.append("obstacles = []")
    for section in ("field", "evader", "pursuers", "sim", "starts", "sweep"):
        if section not in d:
            continue
        lines += ["", f"[{section}]"]
        lines += [
            f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d[section].items() if v is not None
        ]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# semantic checks


def _where_is(world: World, point, where: str) -> None:
    """Raise unless ``point`` lies strictly inside the free space."""
    import numpy as np

    P = np.asarray([point], dtype=float)
    x, y = (float(v) for v in point)
    at = f"({x:g}, {y:g})"
    if world.boundary.signed_distance(P)[0] >= 0.0:
        raise EvadeError(f"{where}: {at} is outside the boundary (or on the wall)")
    for k, obstacle in enumerate(world.obstacles):
        if obstacle.signed_distance(P)[0] <= 0.0:
            raise EvadeError(
                f"{where}: {at} is inside world.obstacles[{k}] ({_shape_label(obstacle)})"
            )


def validate_scenario(scenario: Scenario) -> Scenario:
    """Check a scenario's values and geometry; return it unchanged or raise EvadeError.

    Used by :func:`load_scenario` and by the CLI for scenarios changed by flags; call it on
    scenarios built in Python before a long run.
    """
    import numpy as np

    s = scenario
    if not isinstance(s, Scenario):
        raise EvadeError(f"scenario: expected a Scenario, got {type(s).__name__}")
    _string(s.name, "name")
    _string(s.description, "description")
    if not isinstance(s.world, World):
        raise EvadeError(f"world: expected a World, got {type(s.world).__name__}")

    f = s.field
    _integer(f.cells, "field.cells", minimum=MIN_CELLS)
    for key in ("C", "q", "g", "pursuer_q", "pursuer_g"):
        value = getattr(f, key)
        if value is not None or key in ("C", "q", "g"):
            g_like = key.endswith("g")
            _number(value, f"field.{key}", positive=not g_like, nonnegative=g_like)

    e = s.evader
    _string(e.policy, "evader.policy")
    start = _point(e.start, "evader.start")
    _number(e.speed, "evader.speed", positive=True)
    if not isinstance(e.params, dict):
        raise EvadeError("evader: params must be a dict of policy options")
    _check_params("evader", e.policy, e.params, _EVADER_KEYS)

    p = s.pursuers
    _string(p.policy, "pursuers.policy")
    _number(p.speed, "pursuers.speed", nonnegative=True)
    radius = _number(p.radius, "pursuers.radius", positive=True)
    capture = _number(p.capture_radius, "pursuers.capture_radius", positive=True)
    if not isinstance(p.params, dict):
        raise EvadeError("pursuers: params must be a dict of policy options")
    _check_params("pursuers", p.policy, p.params, _PURSUER_KEYS)

    if p.starts is not None and p.ring is not None:
        raise EvadeError("pursuers.ring: give either pursuers.starts or pursuers.ring, not both")
    if p.ring is not None:
        _integer(p.ring.count, "pursuers.ring.count", minimum=1)
        _number(p.ring.radius, "pursuers.ring.radius", positive=True)
        _number(p.ring.phase, "pursuers.ring.phase")
        labels = [f"pursuers.ring member {k}" for k in range(p.ring.count)]
        positions = p.ring.positions(start)
    elif p.starts is not None:
        starts = _list(p.starts, "pursuers.starts")
        if not starts:
            raise EvadeError("pursuers.starts: needs at least one pursuer, got []")
        positions = np.array([_point(q, f"pursuers.starts[{k}]") for k, q in enumerate(starts)])
        labels = [f"pursuers.starts[{k}]" for k in range(len(starts))]
    else:
        raise EvadeError("pursuers: no pursuers; give pursuers.starts or pursuers.ring")

    s_ = s.sim
    _number(s_.dt, "sim.dt", positive=True)
    _integer(s_.steps, "sim.steps", minimum=1)
    _integer(s_.seed, "sim.seed", minimum=0)

    _where_is(s.world, start, "evader.start")
    for label, q in zip(labels, positions, strict=True):
        _where_is(s.world, q, label)
        d = math.hypot(q[0] - start[0], q[1] - start[1])
        if d <= capture:
            raise EvadeError(
                f"{label}: starts {d:.3g} from the evader, within "
                f"pursuers.capture_radius = {capture:g}"
            )

    h = s.world.size / f.cells
    if radius < MIN_RADIUS_CELLS * h * (1 - 1e-12):
        need = math.ceil(MIN_RADIUS_CELLS * s.world.size / radius)
        raise EvadeError(
            f"pursuers.radius: {radius:g} is too small for the field grid (h = world size "
            f"{s.world.size:g} / field.cells {f.cells} = {h:.3g}; need radius >= "
            f"{MIN_RADIUS_CELLS:g}·h = {MIN_RADIUS_CELLS * h:.3g}); use field.cells >= {need} "
            "or a larger radius"
        )
    if getattr(s, "starts", None) is not None:
        _validate_starts(s)
    if getattr(s, "sweep", ()):
        _validate_sweep(s)
    return s


# ---------------------------------------------------------------------------------------------
# loading


def builtin_dir():
    return resources.files(__package__)


def _builtin_files() -> dict[str, Any]:
    out = {}
    for entry in builtin_dir().iterdir():
        # suite-*.toml are tournament suites (evade.tournament), not scenarios
        if (
            entry.name.endswith(".toml")
            and not entry.name.startswith("suite-")
            and entry.is_file()
        ):
            out[entry.name[: -len(".toml")]] = entry
    return dict(sorted(out.items()))


def builtin_scenarios() -> dict[str, str]:
    """Names of the built-in scenarios and their one-line descriptions."""
    out = {}
    for name, entry in _builtin_files().items():
        try:
            doc = tomllib.loads(entry.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError:  # pragma: no cover - shipped files are tested
            doc = {}
        desc = doc.get("description", "")
        out[name] = desc if isinstance(desc, str) else ""
    return out


def parse_toml(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = " ".join(str(exc).split())
        raise EvadeError(f"{source}: invalid TOML: {msg}") from None


def load_scenario(path_or_name) -> Scenario:
    """Load a scenario from a TOML file or by built-in name (see :func:`builtin_scenarios`).

    A path to an existing file wins over a built-in of the same name. The result is validated
    with :func:`validate_scenario`.
    """
    if isinstance(path_or_name, Scenario):
        return validate_scenario(path_or_name)
    if not isinstance(path_or_name, str | Path):
        raise EvadeError(
            f"scenario: expected a file path or a built-in name, got {type(path_or_name).__name__}"
        )
    path = Path(path_or_name)
    if path.is_file():
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise EvadeError(f"scenario: cannot read {path}: {exc.strerror or exc}") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise EvadeError(f"{path}: not a UTF-8 text file") from None
        return scenario_from_dict(parse_toml(text, str(path)), source=str(path))
    builtins = _builtin_files()
    name = str(path_or_name)
    if isinstance(path_or_name, str) and name in builtins:
        text = builtins[name].read_text(encoding="utf-8")
        source = f"built-in scenario {name}"
        doc = parse_toml(text, source)
        doc.setdefault("name", name)
        return scenario_from_dict(doc, source=source)
    if path.exists():
        raise EvadeError(f"scenario: {path} is not a file")
    raise EvadeError(
        f"scenario: no file {name!r} and no built-in scenario of that name "
        f"(built-ins: {', '.join(builtins) or 'none'})"
    )
