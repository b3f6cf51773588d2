"""Planning a tournament: the settings resolved and validated, and every episode listed."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..core.files import jsonable
from ..policies import parse_policy_names, policy_class
from ..scenarios import (
    apply_sweep,
    builtin_scenarios,
    load_scenario,
    scenario_to_dict,
    sweep_points,
    sweep_value,
    validate_scenario,
    with_policies,
)
from ..sim import Scenario, sample_starts, simulate
from .episode import Episode
from .layout import FORMAT, KEY_COLUMNS, RESULT_COLUMNS, cell

__all__ = ["Plan", "plan_tournament"]


@dataclass
class Plan:
    """Everything a tournament runs, and the settings stored in its manifest."""

    scenarios: list[Scenario]
    evaders: list[str]
    pursuers: list[str]
    seeds: list[int]
    base_seed: int
    steps: int | None
    params: list[str]
    episodes: list[Episode]

    @property
    def columns(self) -> list[str]:
        return [*KEY_COLUMNS, *self.params, *RESULT_COLUMNS]

    @property
    def group_columns(self) -> list[str]:
        return ["scenario", "evader", "pursuers", *self.params]

    def manifest(self) -> dict:
        from ..core.version import __version__

        return {
            "format": FORMAT,
            "evaders": list(self.evaders),
            "pursuers": list(self.pursuers),
            "scenarios": [{"name": s.name, "sha256": _scenario_hash(s)} for s in self.scenarios],
            "seeds": list(self.seeds),
            "base_seed": self.base_seed,
            "steps": self.steps,
            "columns": self.columns,
            "evade_version": __version__,
        }


def _scenario_hash(s: Scenario) -> str:
    text = json.dumps(jsonable(scenario_to_dict(s)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _scenario_list(value) -> list[Scenario]:
    if isinstance(value, str | Path | Scenario):
        value = [t.strip() for t in value.split(",")] if isinstance(value, str) else [value]
    items: list = []
    for v in value:
        if isinstance(v, str) and v == "all":
            items += list(builtin_scenarios())
        else:
            items.append(v)
    if not items:
        raise EvadeError("--scenarios: needs at least one scenario")
    out, seen = [], set()
    for v in items:
        if isinstance(v, str) and not v:
            raise EvadeError("--scenarios: empty scenario name")
        s = load_scenario(v)
        if s.name in seen:
            raise EvadeError(f"--scenarios: two scenarios are named {s.name!r}")
        if any(c in s.name for c in "\r\n") or not s.name:
            raise EvadeError(f"--scenarios: scenario name {s.name!r} must be one line of text")
        seen.add(s.name)
        out.append(s)
    return out


def _seed_list(seeds) -> list[int]:
    if isinstance(seeds, bool):
        raise EvadeError(f"--seeds: expected a count or a list of seeds, got {seeds!r}")
    if validate.is_integer(seeds):
        return list(range(validate.integer(seeds, "--seeds", minimum=1)))
    out = [validate.integer(s, "--seeds", minimum=0) for s in seeds]
    if not out:
        raise EvadeError("--seeds: needs at least one seed")
    if len(set(out)) != len(out):
        raise EvadeError("--seeds: a seed is listed twice")
    return out


def _build_policies(s: Scenario, where: str) -> None:
    """Build a scenario's policies (a run of no steps from drawn starts); an error names
    ``where``."""
    try:
        simulate(sample_starts(s, np.random.default_rng(0)).with_(sim={"steps": 0}))
    except EvadeError as exc:
        raise EvadeError(f"({where}): {exc}") from None


def plan_tournament(
    scenarios, evaders, pursuers, seeds, *, base_seed: int = 0, steps: int | None = None
) -> Plan:
    """Resolve and validate the settings; list every episode (seed-major order)."""
    scen = _scenario_list(scenarios)
    evs = parse_policy_names(evaders, "evader", "--evaders")
    pus = parse_policy_names(pursuers, "pursuer", "--pursuers")
    seed_list = _seed_list(seeds)
    base_seed = validate.integer(base_seed, "--base-seed", minimum=0)
    if steps is not None:
        steps = validate.integer(steps, "--steps", minimum=1)

    params: list[str] = []
    for s in scen:
        for path, _ in s.sweep:
            if steps is not None and path == "sim.steps":
                raise EvadeError(f"--steps: scenario {s.name!r} sweeps sim.steps")
            if path not in params:
                params.append(path)

    # per scenario: its sweep points and, per point and policy pair, the scenario to run
    cells: dict[tuple[int, int, str, str], Scenario] = {}
    points: list[list[tuple[tuple[str, Any], ...]]] = []
    for i, s in enumerate(scen):
        pts = [
            tuple((path, sweep_value(path, v, f"sweep.{path}")) for path, v in point)
            for point in sweep_points(s)
        ]
        points.append(pts)
        for ev in evs:
            for pu in pus:
                base = validate_scenario(with_policies(s, evader=ev, pursuers=pu, steps=steps))
                for j, point in enumerate(pts):
                    cells[i, j, ev, pu] = apply_sweep(base, point)
        # the starts can be drawn (checked once per point, with a throwaway stream)
        for j in range(len(pts)):
            sample_starts(cells[i, j, evs[0], pus[0]], np.random.default_rng(0))
    # a policy that reads a file when built (a learned one's checkpoint) is built once here,
    # so that a missing or mismatched file stops the tournament before anything is written
    reads = {(k, n) for k, names in (("evader", evs), ("pursuer", pus)) for n in names
             if getattr(policy_class(k, n), "loads_files", False)}  # fmt: skip
    if reads:
        for (i, _j, ev, pu), c in cells.items():
            if ("evader", ev) in reads or ("pursuer", pu) in reads:
                _build_policies(c, f"{scen[i].name}, {ev} vs {pu}")

    episodes = []
    for seed in seed_list:
        for i, s in enumerate(scen):
            for j, point in enumerate(points[i]):
                values = dict(point)
                swept = [cell(values.get(p)) for p in params]
                for ev in evs:
                    for pu in pus:
                        episodes.append(
                            Episode(
                                scenario=cells[i, j, ev, pu],
                                name=s.name,
                                evader=ev,
                                pursuers=pu,
                                seed=seed,
                                point=point,
                                base_seed=base_seed,
                                key=(s.name, ev, pu, str(seed), *swept),
                            )
                        )
    return Plan(scen, evs, pus, seed_list, base_seed, steps, params, episodes)
