"""One episode: its key and seed material, the concrete scenario it simulates, and its run."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..core.errors import EvadeError, SolverError
from ..scenarios import validate_scenario
from ..sim import Scenario, sample_starts, simulate
from .layout import SHAPE_COLUMNS, cell
from .seeds import sim_seed, starts_seed_sequence

__all__ = ["Episode", "episode_scenario", "label", "run_chunk", "run_episode"]


@dataclass(frozen=True)
class Episode:
    """One episode to run: its scenario (policies, sweep values and steps applied; starts not
    yet drawn), key cells and seed material."""

    scenario: Scenario
    name: str
    evader: str
    pursuers: str
    seed: int
    point: tuple[tuple[str, Any], ...]
    base_seed: int
    key: tuple[str, ...]


def _seed_sequences(ep: Episode) -> tuple[np.random.SeedSequence, int]:
    """(the start-sampling stream's SeedSequence, the simulation seed) of an episode."""
    starts = starts_seed_sequence(ep.base_seed, ep.name, ep.seed)
    return starts, sim_seed(ep.base_seed, ep.name, ep.evader, ep.pursuers, ep.seed, ep.point)


def episode_scenario(ep: Episode) -> Scenario:
    """The concrete scenario an episode simulates: starts drawn, ``sim.seed`` set."""
    starts_ss, simulation_seed = _seed_sequences(ep)
    s = sample_starts(ep.scenario, np.random.default_rng(starts_ss))
    s = replace(s, sim=replace(s.sim, seed=simulation_seed), starts=None, sweep=())
    return validate_scenario(s)


def label(ep: Episode) -> str:
    """The episode as its error messages name it: ``(scenario, evader vs team, seed N, ...)``."""
    sweep = "".join(f", {p}={v}" for p, v in ep.point)
    return f"({ep.name}, {ep.evader} vs {ep.pursuers}, seed {ep.seed}{sweep})"


def run_episode(ep: Episode) -> list[str]:
    """Run one episode; returns its episodes.csv row (strings)."""
    t0 = time.perf_counter()
    try:
        result = simulate(episode_scenario(ep))
    except (EvadeError, SolverError) as exc:
        raise type(exc)(f"episode {label(ep)}: {exc}") from None
    m = result.metrics()
    seconds = time.perf_counter() - t0
    return [
        *ep.key,
        cell(bool(m["captured"])),
        cell(m["capture_time"]),
        cell(float(m["min_distance"])),
        cell(float(m["mean_distance"])),
        cell(int(m["steps"])),
        *(cell(float(m[c])) for c in SHAPE_COLUMNS),
        cell(seconds),
    ]


def run_chunk(episodes: Sequence[Episode]) -> list[list[str]]:
    """Run several episodes (one task of a pool worker); returns their rows."""
    return [run_episode(ep) for ep in episodes]
