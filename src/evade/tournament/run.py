"""Tournaments: every evader against every pursuer team, over scenarios and seeds, at scale.

An *episode* is (scenario, evader, pursuer team, seed[, swept values]). Its seed draws the
start positions (the scenario's ``[starts]`` section says how) and every random choice of the
policies; nothing else does, so an episode gives the same row wherever it runs::

    rows = evade.tournament(["ring-of-eight"], ["poisson", "flee"], "all", seeds=20,
                            out="out/t", workers=2)

Seeds
-----
Each episode's randomness comes from ``numpy.random.SeedSequence`` entropy hashed (SHA-256)
from its key: the start positions from ``("starts", base_seed, scenario, seed)`` — the same
starts for every evader, pursuer team and swept value of a scenario and seed (paired
comparisons) — and the simulation seed (``sim.seed``, the policies' random streams) from
``("sim", base_seed, scenario, evader, pursuers, seed, swept values)``.

Files in the output folder
--------------------------
``tournament.json``
    The settings (evaders, pursuers, scenarios each with a SHA-256 of its content, seeds,
    base seed, steps override, the episodes.csv columns). A re-run into the same folder must
    have the same settings; it then runs only the missing episodes (resume).
``episodes.csv``
    One row per episode, appended (flushed and fsynced) as each finishes, by the parent
    process only: ``scenario, evader, pursuers, seed, <swept parameters>, captured,
    capture_time, min_distance, mean_distance, steps, seconds``. Floats are written with
    ``repr`` (they read back exactly); ``capture_time`` is empty when not captured; a swept
    parameter's column is empty for scenarios that do not sweep it. On resume a torn last
    line (a crash mid-write) is cut off, and an episode already in the file is never run or
    written again.
``summary.csv``, ``capture_rate.png``, ``survival.png``
    Written when every episode is done: per (scenario, evader, pursuers[, swept values]) the
    episodes, captures, capture rate with its Wilson 95 % interval, the Kaplan–Meier median
    survival time (uncaught episodes censored at their duration; empty if the survival never
    falls to 1/2 — ``followup`` is the longest episode), mean DM, smallest DM and mean of the
    episodes' smallest DM.

Execution
---------
``workers=0``: in this process, one episode after another. ``workers=N`` (default: all
cores): a pool of N processes (``forkserver``; each warmed once so that the first field solve
does not count against an episode). ``dask="local"``: a Dask ``LocalCluster`` of N
single-threaded worker processes; ``dask="tcp://host:port"``: an existing Dask cluster (its
workers must have ``evade`` installed). Dask is an optional extra (``pip install
'evade[dask]'``). A worker that dies has its episodes re-run elsewhere (Dask reschedules
them); a duplicate result is dropped when written.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import sys
import time
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import EvadeError
from ..sim import Ring, Scenario

__all__ = [
    "EPISODE_COLUMNS",
    "SUMMARY_COLUMNS",
    "Episode",
    "Suite",
    "Table",
    "TournamentTable",
    "builtin_suites",
    "episode_scenario",
    "load_suite",
    "plan_tournament",
    "run_episode",
    "sample_starts",
    "tournament",
]

#: The fixed columns of episodes.csv; the swept parameters go between the two groups.
KEY_COLUMNS = ("scenario", "evader", "pursuers", "seed")
RESULT_COLUMNS = ("captured", "capture_time", "min_distance", "mean_distance", "steps", "seconds")
EPISODE_COLUMNS = (*KEY_COLUMNS, *RESULT_COLUMNS)
#: The columns of summary.csv after the group's key columns.
SUMMARY_COLUMNS = (
    "episodes",
    "captures",
    "capture_rate",
    "capture_rate_lo",
    "capture_rate_hi",
    "median_survival",
    "followup",
    "mean_dm",
    "min_dm",
    "mean_min_dm",
)
MANIFEST = "tournament.json"
EPISODES = "episodes.csv"
SUMMARY = "summary.csv"
PLOTS = ("capture_rate.png", "survival.png")
_FORMAT = "evade-tournament/1"
# settings that must match for a resume (the manifest's other keys are informational)
_COMPARED = ("evaders", "pursuers", "scenarios", "seeds", "base_seed", "steps", "columns")

# start sampling: candidates per batch, batches per agent, attempts of a whole configuration
_BATCH = 64
_BATCHES = 32
_ATTEMPTS = 50
_RING_TRIES = 1000
# resubmissions of a Dask task lost with its worker (on top of Dask's own rescheduling)
_DASK_RETRIES = 3


# ---------------------------------------------------------------------------------------------
# tables


class Table(Sequence):
    """Rows (dicts) with a fixed column order; ``str(table)`` is a Markdown table."""

    def __init__(self, columns: Sequence[str], rows: Iterable[dict]):
        self.columns = tuple(columns)
        self.rows = [dict(r) for r in rows]

    def __len__(self) -> int:
        return len(self.rows)

    def __getitem__(self, i):
        return self.rows[i]

    def column(self, name: str) -> list:
        """The values of one column."""
        if name not in self.columns:
            raise KeyError(f"no column {name!r} (columns: {', '.join(self.columns)})")
        return [r.get(name) for r in self.rows]

    def to_markdown(self) -> str:
        from ..core.tables import format_table

        return format_table(self.rows, self.columns)

    def to_csv(self, path) -> Path:
        """Write the table as CSV (atomically)."""
        from ..core.tables import write_table

        return write_table(Path(path), self.rows, self.columns)

    def to_pandas(self):  # pragma: no cover - pandas is not a dependency
        import pandas as pd

        return pd.DataFrame(self.rows, columns=list(self.columns))

    def __str__(self) -> str:
        return self.to_markdown()

    def __repr__(self) -> str:
        return f"<{type(self).__name__}: {len(self.rows)} rows x {len(self.columns)} columns>"


class TournamentTable(Table):
    """The summary table of a tournament, one row per (scenario, evader, pursuers[, sweep]).

    Attributes
    ----------
    episodes : Table
        Every episode's row (values parsed: bools, floats, ints), in plan order.
    out : Path or None
        The output folder.
    info : dict
        ``ran`` (episodes run now), ``resumed`` (found done), ``executor``, ``workers``,
        ``wall_s`` (time spent running episodes) and ``episode_s`` (the sum of their own
        ``seconds``).
    """

    def __init__(self, columns, rows, *, episodes: Table, out: Path | None, info: dict):
        super().__init__(columns, rows)
        self.episodes = episodes
        self.out = out
        self.info = dict(info)


# ---------------------------------------------------------------------------------------------
# episodes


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


def _cell(value) -> str:
    """A CSV cell: repr for floats (round-trips), true/false, empty for None."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return str(value)


def _entropy(*parts) -> list[int]:
    """SeedSequence entropy from a key: SHA-256 of its JSON, as eight 32-bit words."""
    text = json.dumps(parts, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    digest = hashlib.sha256(text.encode("ascii")).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4)]


def _seed_sequences(ep: Episode) -> tuple[np.random.SeedSequence, int]:
    """(the start-sampling stream's SeedSequence, the simulation seed) of an episode."""
    starts = np.random.SeedSequence(_entropy("starts", ep.base_seed, ep.name, ep.seed))
    sim = np.random.SeedSequence(
        _entropy(
            "sim",
            ep.base_seed,
            ep.name,
            ep.evader,
            ep.pursuers,
            ep.seed,
            [list(p) for p in ep.point],
        )
    )
    return starts, int(sim.generate_state(2, dtype=np.uint64)[0] >> np.uint64(1))


def sample_starts(scenario: Scenario, rng: np.random.Generator) -> Scenario:
    """The scenario with start positions drawn as its ``[starts]`` section says (and the
    section removed); unchanged when it has none. Raises EvadeError when no placement is
    found within a bounded number of tries."""
    st = scenario.starts
    if st is None:
        return scenario
    world = scenario.world
    pu = scenario.pursuers
    clearance = float(pu.radius if st.clearance is None else st.clearance)
    if st.mode == "ring":
        ring = pu.ring
        centre = np.asarray(scenario.evader.start, dtype=float)
        for _ in range(_RING_TRIES):
            r = Ring(int(ring.count), float(ring.radius), float(rng.uniform(0.0, 360.0)))
            if np.all(world.signed_distance(r.positions(centre)) < -clearance):
                return replace(scenario, pursuers=replace(pu, ring=r, starts=None), starts=None)
        raise EvadeError(
            f"starts: no phase of the ring ({ring.count} pursuers, radius {ring.radius:g}) "
            f"keeps every member {clearance:g} from the walls and obstacles after "
            f"{_RING_TRIES} tries"
        )
    if st.mode != "uniform":
        raise EvadeError(f"starts.mode: unknown mode {st.mode!r} (one of ring, uniform)")
    count = int(st.count if st.count is not None else pu.count)
    sep = float(st.min_separation)
    apart = 2.0 * float(pu.radius)
    x0, y0, x1, y1 = world.bounds
    lo, hi = np.array([x0, y0]), np.array([x1, y1])
    for _ in range(_ATTEMPTS):
        evader = None
        placed: list[np.ndarray] = []
        for agent in range(count + 1):
            point = None
            for _ in range(_BATCHES):
                C = rng.uniform(lo, hi, size=(_BATCH, 2))
                ok = world.signed_distance(C) < -clearance
                if agent > 0:
                    ok &= np.linalg.norm(C - evader, axis=1) >= sep
                    for q in placed:
                        ok &= np.linalg.norm(C - q, axis=1) >= apart
                hits = np.flatnonzero(ok)
                if hits.size:
                    point = C[hits[0]]
                    break
            if point is None:
                break
            if agent == 0:
                evader = point
            else:
                placed.append(point)
        if len(placed) == count:
            return replace(
                scenario,
                evader=replace(scenario.evader, start=(float(evader[0]), float(evader[1]))),
                pursuers=replace(
                    pu, starts=tuple((float(q[0]), float(q[1])) for q in placed), ring=None
                ),
                starts=None,
            )
    raise EvadeError(
        f"starts: could not place the evader and {count} pursuers in the free space "
        f"(clearance {clearance:g}, min_separation {sep:g}, pursuers {apart:g} apart) after "
        f"{_ATTEMPTS} attempts; lower starts.min_separation, starts.clearance or the count"
    )


def episode_scenario(ep: Episode) -> Scenario:
    """The concrete scenario an episode simulates: starts drawn, ``sim.seed`` set."""
    from ..scenarios import validate_scenario

    starts_ss, sim_seed = _seed_sequences(ep)
    s = sample_starts(ep.scenario, np.random.default_rng(starts_ss))
    s = replace(s, sim=replace(s.sim, seed=sim_seed), starts=None, sweep=())
    return validate_scenario(s)


def _label(ep: Episode) -> str:
    sweep = "".join(f", {p}={v}" for p, v in ep.point)
    return f"({ep.name}, {ep.evader} vs {ep.pursuers}, seed {ep.seed}{sweep})"


def run_episode(ep: Episode) -> list[str]:
    """Run one episode; returns its episodes.csv row (strings)."""
    from ..core.errors import SolverError
    from ..sim import simulate

    t0 = time.perf_counter()
    try:
        result = simulate(episode_scenario(ep))
    except (EvadeError, SolverError) as exc:
        raise type(exc)(f"episode {_label(ep)}: {exc}") from None
    m = result.metrics()
    seconds = time.perf_counter() - t0
    return [
        *ep.key,
        _cell(bool(m["captured"])),
        _cell(m["capture_time"]),
        _cell(float(m["min_distance"])),
        _cell(float(m["mean_distance"])),
        _cell(int(m["steps"])),
        _cell(seconds),
    ]


def _run_chunk(episodes: Sequence[Episode]) -> list[list[str]]:
    return [run_episode(ep) for ep in episodes]


# ---------------------------------------------------------------------------------------------
# planning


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
        from .. import __version__

        return {
            "format": _FORMAT,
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
    from ..core.files import jsonable
    from ..scenarios import scenario_to_dict

    text = json.dumps(jsonable(scenario_to_dict(s)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _names(value, kind: str, flag: str) -> list[str]:
    """A list of policy names from a list, a comma-separated string or ``"all"``."""
    from ..policies import policy_names, policy_options

    if isinstance(value, str):
        if value.strip() == "all":
            return policy_names(kind)
        value = [t.strip() for t in value.split(",")]
    names = list(value)
    if not names:
        raise EvadeError(f"{flag}: needs at least one policy")
    seen = set()
    for n in names:
        if not isinstance(n, str) or not n:
            raise EvadeError(f"{flag}: empty or non-text policy name in {value!r}")
        if n == "all":
            return policy_names(kind)
        if n in seen:
            raise EvadeError(f"{flag}: {n!r} is listed twice")
        seen.add(n)
        policy_options(kind, n, flag)  # raises "FLAG: unknown ... policy 'x' (known: ...)"
    return names


def _scenario_list(value) -> list[Scenario]:
    from ..scenarios import builtin_scenarios, load_scenario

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
    if isinstance(seeds, int | np.integer):
        if seeds < 1:
            raise EvadeError(f"--seeds: expected a positive count, got {seeds}")
        return list(range(int(seeds)))
    out = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
            raise EvadeError(f"--seeds: seeds must be integers >= 0, got {s!r}")
        out.append(int(s))
    if not out:
        raise EvadeError("--seeds: needs at least one seed")
    if len(set(out)) != len(out):
        raise EvadeError("--seeds: a seed is listed twice")
    return out


def _with_policies(s: Scenario, evader: str, pursuers: str, steps: int | None) -> Scenario:
    from ..scenarios import policy_params_for

    changes: dict[str, Any] = {}
    if evader != s.evader.policy:
        params = policy_params_for("evader", evader, s.evader.params)
        changes["evader"] = {"policy": evader, "params": params}
    if pursuers != s.pursuers.policy:
        params = policy_params_for("pursuers", pursuers, s.pursuers.params)
        changes["pursuers"] = {"policy": pursuers, "params": params}
    if steps is not None:
        changes["sim"] = {"steps": int(steps)}
    return s.with_(**changes) if changes else s


def plan_tournament(
    scenarios, evaders, pursuers, seeds, *, base_seed: int = 0, steps: int | None = None
) -> Plan:
    """Resolve and validate the settings; list every episode (seed-major order)."""
    from ..scenarios import apply_sweep, sweep_points, sweep_value, validate_scenario

    scen = _scenario_list(scenarios)
    evs = _names(evaders, "evader", "--evaders")
    pus = _names(pursuers, "pursuer", "--pursuers")
    seed_list = _seed_list(seeds)
    if isinstance(base_seed, bool) or not isinstance(base_seed, int) or base_seed < 0:
        raise EvadeError(f"--base-seed: expected an integer >= 0, got {base_seed!r}")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 1):
        raise EvadeError(f"--steps: expected a positive integer, got {steps!r}")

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
                base = validate_scenario(_with_policies(s, ev, pu, steps))
                for j, point in enumerate(pts):
                    cells[i, j, ev, pu] = apply_sweep(base, point)
        # the starts can be drawn (checked once per point, with a throwaway stream)
        for j in range(len(pts)):
            sample_starts(cells[i, j, evs[0], pus[0]], np.random.default_rng(0))

    episodes = []
    for seed in seed_list:
        for i, s in enumerate(scen):
            for j, point in enumerate(points[i]):
                values = dict(point)
                swept = [_cell(values.get(p)) for p in params]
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


# ---------------------------------------------------------------------------------------------
# suites


@dataclass(frozen=True)
class Suite:
    """A named tournament: scenarios, evaders, pursuer teams, seeds (a suite TOML file)."""

    name: str
    description: str
    scenarios: tuple[Scenario, ...]
    evaders: tuple[str, ...]
    pursuers: tuple[str, ...]
    seeds: int
    base_seed: int = 0
    steps: int | None = None


_SUITE_KEYS = (
    "name",
    "description",
    "evaders",
    "pursuers",
    "seeds",
    "base_seed",
    "steps",
    "scenario",
)


def _suite_files() -> dict[str, Any]:
    from ..scenarios import builtin_dir

    out = {}
    for entry in builtin_dir().iterdir():
        n = entry.name
        if n.startswith("suite-") and n.endswith(".toml") and entry.is_file():
            out[n[len("suite-") : -len(".toml")]] = entry
    return dict(sorted(out.items()))


def builtin_suites() -> dict[str, str]:
    """Names of the built-in suites and their descriptions."""
    out = {}
    for name, entry in _suite_files().items():
        doc = tomllib.loads(entry.read_text(encoding="utf-8"))
        out[name] = str(doc.get("description", ""))
    return out


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and key != "sweep":
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def load_suite(name_or_path) -> Suite:
    """Load a suite by built-in name (``paper``) or from a TOML file.

    The file holds ``name``, ``description``, ``evaders``, ``pursuers`` (lists), ``seeds`` (a
    count), optional ``base_seed`` and ``steps``, and one ``[[scenario]]`` table per scenario:
    a scenario document (as in a scenario file) or ``base = "NAME_OR_FILE"`` plus the keys
    that override the base's (tables merge key by key; in ``pursuers`` a ``starts`` replaces
    the base's ``ring`` and vice versa).
    """
    from ..scenarios import load_scenario, parse_toml, scenario_from_dict, scenario_to_dict

    files = _suite_files()
    path = Path(name_or_path)
    if path.is_file():
        source, text, here = str(path), path.read_text(encoding="utf-8"), path.parent
    elif str(name_or_path) in files:
        source = f"built-in suite {name_or_path}"
        text, here = files[str(name_or_path)].read_text(encoding="utf-8"), None
    else:
        raise EvadeError(
            f"--suite: no file {str(name_or_path)!r} and no built-in suite of that name "
            f"(built-ins: {', '.join(files) or 'none'})"
        )
    doc = parse_toml(text, source)
    for key in doc:
        if key not in _SUITE_KEYS:
            raise EvadeError(f"{key}: unknown key in {source} (allowed: {', '.join(_SUITE_KEYS)})")
    for key in ("evaders", "pursuers", "seeds", "scenario"):
        if key not in doc:
            raise EvadeError(f"{key}: missing in {source}")
    scenarios = []
    for k, entry in enumerate(doc["scenario"]):
        if not isinstance(entry, dict):
            raise EvadeError(f"scenario[{k}]: expected a table in {source}")
        entry = dict(entry)
        base_ref = entry.pop("base", None)
        if base_ref is not None:
            ref = Path(base_ref)
            if here is not None and not ref.is_absolute() and (here / ref).is_file():
                ref = here / ref
            base = scenario_to_dict(load_scenario(str(ref) if ref.is_file() else base_ref))
            pu = entry.get("pursuers", {})
            if isinstance(pu, dict) and ("starts" in pu or "ring" in pu):
                base["pursuers"].pop("ring", None)
                base["pursuers"].pop("starts", None)
            entry = _merge(base, entry)
        scenarios.append(scenario_from_dict(entry, source=f"{source}, scenario[{k}]"))
    seeds = doc["seeds"]
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise EvadeError(f"seeds: expected a positive count, got {seeds!r} (in {source})")
    return Suite(
        name=str(doc.get("name", path.stem)),
        description=str(doc.get("description", "")),
        scenarios=tuple(scenarios),
        evaders=tuple(_names(doc["evaders"], "evader", "evaders")),
        pursuers=tuple(_names(doc["pursuers"], "pursuer", "pursuers")),
        seeds=seeds,
        base_seed=int(doc.get("base_seed", 0)),
        steps=doc.get("steps"),
    )


# ---------------------------------------------------------------------------------------------
# the episode log (episodes.csv) and the manifest


def _csv_line(cells: Sequence[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


def _describe_seeds(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    return ",".join(map(str, seeds[:8])) + (",..." if len(seeds) > 8 else "")


def _manifest_diff(saved: dict, now: dict) -> list[str]:
    diffs = []
    for key in _COMPARED:
        a, b = saved.get(key), now.get(key)
        if a == b:
            continue
        if key == "scenarios" and isinstance(a, list):
            names_a = [d.get("name") for d in a if isinstance(d, dict)]
            names_b = [d["name"] for d in b]
            if names_a == names_b:
                changed = [
                    d["name"]
                    for d, e in zip(b, a, strict=True)
                    if d.get("sha256") != e.get("sha256")
                ]
                diffs.append(f"scenario {', '.join(changed)} changed since the saved run")
            else:
                diffs.append(f"scenarios {','.join(map(str, names_a))} vs {','.join(names_b)}")
        elif key == "seeds" and isinstance(a, list):
            diffs.append(f"seeds {_describe_seeds(a)} vs {_describe_seeds(b)}")
        elif isinstance(a, list) and isinstance(b, list):
            diffs.append(f"{key} {','.join(map(str, a))} vs {','.join(map(str, b))}")
        else:
            diffs.append(f"{key} {json.dumps(a)} vs {json.dumps(b)}")
    return diffs


def _check_folder(out: Path, manifest: dict) -> bool:
    """Refuse a folder that is not this tournament's; True if it holds a saved manifest."""
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise EvadeError(f"--out: {out} exists and is not a folder")
        mpath = out / MANIFEST
        if mpath.is_file():
            try:
                saved = json.loads(mpath.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise EvadeError(f"--out: cannot read {mpath}: {exc}") from None
            if not isinstance(saved, dict) or saved.get("format") != _FORMAT:
                raise EvadeError(f"--out: {mpath} is not an evade tournament manifest")
            diffs = _manifest_diff(saved, manifest)
            if diffs:
                raise EvadeError(
                    f"--out: {out} holds a tournament with other settings "
                    f"({'; '.join(diffs)} — saved vs now); resume with the same settings or "
                    "choose another --out"
                )
            return True
        if any(out.iterdir()):
            raise EvadeError(
                f"--out: {out} exists and is not a tournament folder (no {MANIFEST}); "
                "choose another --out"
            )
    return False


class _Log:
    """Rows of the episodes done, by key; appends new ones to episodes.csv when there is one.

    The parent process is the only writer. Each row goes out in one write, then flush and
    fsync, so a crash leaves at most a torn last line, which opening the log cuts off.
    """

    def __init__(self, plan: Plan, out: Path | None):
        self.columns = plan.columns
        self.nkey = len(KEY_COLUMNS) + len(plan.params)
        self.wanted = {ep.key for ep in plan.episodes}
        self.done: dict[tuple[str, ...], list[str]] = {}
        self.file = None
        self.path = None
        if out is None:
            return
        from ..core.files import write_text

        manifest = plan.manifest()
        had = _check_folder(out, manifest)
        out.mkdir(parents=True, exist_ok=True)
        self.path = out / EPISODES
        f = open(self.path, "a+b")  # noqa: SIM115 - held open for the whole run
        self.file = f
        try:
            _lock(f, out)
            if not had:
                manifest["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
                write_text(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
            self._load(f)
        except BaseException:
            self.close()
            raise

    def _load(self, f) -> None:
        f.seek(0)
        data = f.read()
        header = _csv_line(self.columns).encode("utf-8")
        if not data or not data.startswith(header):
            if data and b"\n" in data:
                first = data.split(b"\n", 1)[0].decode("utf-8", "replace")
                raise EvadeError(
                    f"{self.path}: header {first!r} does not match this tournament's columns "
                    f"{','.join(self.columns)}"
                )
            # empty, or a header torn by a crash: start over
            f.truncate(0)
            self._append(header)
            return
        good = len(header)
        lines = data[good:].split(b"\n")
        tail = lines.pop()  # after the last newline: empty, or a torn row
        torn = bool(tail)
        for n, raw in enumerate(lines):
            try:
                cells = next(csv.reader([raw.decode("utf-8")]))
            except (UnicodeDecodeError, StopIteration, csv.Error):
                cells = []
            last = n == len(lines) - 1
            if len(cells) != len(self.columns):
                if last and not torn:
                    torn = True  # a last line with a wrong field count: torn too
                    break
                raise EvadeError(
                    f"{self.path}: line {n + 2} has {len(cells)} fields, expected "
                    f"{len(self.columns)}; the file was changed by hand?"
                )
            key = tuple(cells[: self.nkey])
            if key not in self.wanted:
                raise EvadeError(
                    f"{self.path}: line {n + 2} ({', '.join(key)}) is not an episode of this "
                    "tournament"
                )
            self.done.setdefault(key, cells)
            good += len(raw) + 1
        if torn or good != len(data):
            f.truncate(good)
            os.fsync(f.fileno())

    def add(self, row: list[str]) -> bool:
        """Record a finished episode; False (and nothing written) if its key is done."""
        key = tuple(row[: self.nkey])
        if key in self.done:
            return False
        if len(row) != len(self.columns):
            raise EvadeError(f"internal: a row of {len(row)} cells, expected {len(self.columns)}")
        self.done[key] = row
        if self.file is not None:
            self._append(_csv_line(row).encode("utf-8"))
        return True

    def _append(self, data: bytes) -> None:
        self.file.write(data)
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


def _lock(f, out: Path) -> None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        raise EvadeError(f"--out: another evade tournament is writing to {out}") from None


# ---------------------------------------------------------------------------------------------
# executors


def _warm() -> None:
    """Load the compiled kernels and policies once in a worker (a two-step tiny run)."""
    global _WARM
    if _WARM:
        return
    from ..fields import FieldConfig
    from ..policies import policy_names
    from ..sim import PursuersConfig, SimConfig, simulate

    s = Scenario(
        field=FieldConfig(cells=24),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((1.0, 1.0), (8.0, 8.0)), radius=0.7
        ),
        sim=SimConfig(steps=2),
    )
    with contextlib.suppress(Exception):
        simulate(s.with_(evader={"policy": "poisson"}))
        for name in policy_names("pursuer"):
            simulate(s.with_(evader={"policy": "flee"}, pursuers={"policy": name}))
    _WARM = True


_WARM = False


def _worker_init() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _warm()


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children():
    """Child processes started in this block use one thread each (no oversubscription)."""
    old = {k: os.environ.get(k) for k in _THREAD_VARS}
    for k in _THREAD_VARS:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _run_serial(episodes, on_row, workers) -> None:
    for ep in episodes:
        on_row(run_episode(ep))


def _run_pool(episodes, on_row, workers: int, chunksize: int = 1) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["evade._tournament"])
    chunks = iter([episodes[i : i + chunksize] for i in range(0, len(episodes), chunksize)])
    with _single_threaded_children():
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        try:
            pending = set()

            def fill():
                while len(pending) < 2 * workers:
                    chunk = next(chunks, None)
                    if chunk is None:
                        return
                    pending.add(pool.submit(_run_chunk, chunk))

            fill()
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    try:
                        rows = fut.result()
                    except BrokenProcessPool:
                        raise EvadeError(
                            "a worker process died (out of memory? a script that calls "
                            'evade.tournament needs the `if __name__ == "__main__":` guard, '
                            "since workers import the main module); finished episodes are "
                            "saved, run again to resume"
                        ) from None
                    for row in rows:
                        on_row(row)
                fill()
        except BaseException:
            _terminate(pool)
            raise
        pool.shutdown(wait=True)


def _terminate(pool) -> None:
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=5)


def _run_dask(episodes, on_row, workers: int, address: str) -> None:
    from ..core.errors import SolverError

    try:
        import logging

        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise EvadeError(
            "--dask: needs Dask distributed (the optional extra: pip install 'evade[dask]')"
        ) from None
    cluster = None
    with _single_threaded_children():
        if address == "local":
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            client = Client(cluster)
        else:
            try:
                client = Client(address, timeout="20s")
            except OSError as exc:
                raise EvadeError(
                    f"--dask: cannot reach the scheduler at {address}: {exc}"
                ) from None
    futures = []
    try:
        with contextlib.suppress(Exception):
            client.run(_warm)
        futures = client.map(run_episode, episodes, pure=False)
        episode_of = dict(zip(futures, episodes, strict=True))
        tries: dict[tuple[str, ...], int] = {}
        queue = as_completed(futures)
        for fut in queue:
            ep = episode_of.pop(fut)
            try:
                row = fut.result()
            except (EvadeError, SolverError, KeyboardInterrupt):
                raise  # the episode's own error: the same wherever it runs
            except Exception as exc:
                # lost with its worker (killed, KilledWorker, a result gone before gathered):
                # run it again, a bounded number of times
                tries[ep.key] = tries.get(ep.key, 0) + 1
                if tries[ep.key] > _DASK_RETRIES:
                    raise EvadeError(
                        f"--dask: episode {_label(ep)} failed {_DASK_RETRIES + 1} times: "
                        f"{type(exc).__name__}: {exc}"
                    ) from None
                again = client.submit(run_episode, ep, pure=False)
                episode_of[again] = ep
                futures.append(again)
                queue.add(again)
                continue
            on_row(row)
            fut.release()
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise
    finally:
        with contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


# ---------------------------------------------------------------------------------------------
# progress


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class _Progress:
    """``tournament: 120/1080 episodes (11%), 2.31/s, ETA 6m55s`` on stderr.

    Redrawn in place (at most 5 times a second) when stderr is a terminal; otherwise one line
    per 10 % and a final one.
    """

    def __init__(self, total: int, resumed: int, enabled: bool, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self.total = total
        self.resumed = resumed
        self.done = 0
        self.t0 = time.perf_counter()
        self.last_draw = 0.0
        self.last_decile = -1

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = self.total - self.resumed - self.done
        eta = left / rate if rate > 0 else float("inf")
        n = self.resumed + self.done
        pct = 100 * n // max(self.total, 1)
        extra = f", {self.resumed} resumed" if self.resumed else ""
        return (
            f"tournament: {n}/{self.total} episodes ({pct}%){extra}, {rate:.2f}/s, "
            f"ETA {_duration(eta) if left else '0s'}"
        )

    def update(self) -> None:
        self.done += 1
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.tty:
            if now - self.last_draw >= 0.2 or self.resumed + self.done == self.total:
                self.last_draw = now
                print(f"\r\033[K{self.line()}", end="", file=self.stream, flush=True)
        else:
            decile = 10 * (self.resumed + self.done) // max(self.total, 1)
            if decile != self.last_decile and decile < 10:
                self.last_decile = decile
                print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if not self.enabled:
            return
        if self.tty:
            print(f"\r\033[K{self.line()}", file=self.stream, flush=True)
        else:
            print(self.line(), file=self.stream, flush=True)


# ---------------------------------------------------------------------------------------------
# summary


def _parse_row(columns: Sequence[str], cells: Sequence[str], params: Sequence[str]) -> dict:
    row = dict(zip(columns, cells, strict=True))
    out: dict[str, Any] = {
        "scenario": row["scenario"],
        "evader": row["evader"],
        "pursuers": row["pursuers"],
        "seed": int(row["seed"]),
    }
    for p in params:
        v = row[p]
        out[p] = None if v == "" else (int(v) if v.lstrip("-").isdigit() else float(v))
    out["captured"] = row["captured"] == "true"
    out["capture_time"] = None if row["capture_time"] == "" else float(row["capture_time"])
    out["min_distance"] = float(row["min_distance"])
    out["mean_distance"] = float(row["mean_distance"])
    out["steps"] = int(row["steps"])
    out["seconds"] = float(row["seconds"])
    return out


def _summarize(plan: Plan, log: _Log) -> tuple[list[dict], list[dict], dict]:
    """(episode rows parsed, summary rows, survival estimates by group key)."""
    from .stats import kaplan_meier, wilson_interval

    groups: dict[tuple, dict] = {}
    episodes = []
    for ep in plan.episodes:
        cells = log.done.get(ep.key)
        gkey = (ep.name, ep.evader, ep.pursuers, *ep.key[len(KEY_COLUMNS) :])
        g = groups.setdefault(gkey, {"rows": [], "durations": [], "events": [], "point": ep.point})
        if cells is None:
            continue
        r = _parse_row(plan.columns, cells, plan.params)
        episodes.append(r)
        g["rows"].append(r)
        dt = float(ep.scenario.sim.dt)
        g["durations"].append(r["capture_time"] if r["captured"] else r["steps"] * dt)
        g["events"].append(r["captured"])
    summary, survival = [], {}
    for gkey, g in groups.items():
        rows = g["rows"]
        n = len(rows)
        k = sum(r["captured"] for r in rows)
        lo, hi = wilson_interval(k, n)
        km = kaplan_meier(g["durations"], g["events"])
        survival[gkey] = km
        out = dict(zip(plan.group_columns, gkey, strict=True))
        out.update({p: None for p in plan.params})
        out.update(dict(g["point"]))
        out.update(
            episodes=n,
            captures=k,
            capture_rate=k / n if n else None,
            capture_rate_lo=lo if n else None,
            capture_rate_hi=hi if n else None,
            median_survival=km.median,
            followup=max(g["durations"]) if n else None,
            mean_dm=float(np.mean([r["mean_distance"] for r in rows])) if n else None,
            min_dm=float(min(r["min_distance"] for r in rows)) if n else None,
            mean_min_dm=float(np.mean([r["min_distance"] for r in rows])) if n else None,
        )
        summary.append(out)
    return episodes, summary, survival


def format_summary(summary: Sequence[dict], params: Sequence[str] = ()) -> str:
    """The printed table: capture rate with its interval, median survival, DM."""
    from ..core.tables import format_table

    rows = []
    for r in summary:
        d = {"scenario": r["scenario"], "evader": r["evader"], "pursuers": r["pursuers"]}
        for p in params:
            d[p] = "" if r.get(p) is None else format(r[p], "g")
        d["n"] = str(r["episodes"])
        if r["episodes"]:
            d["capture rate [95% CI]"] = (
                f"{r['capture_rate']:.2f} [{r['capture_rate_lo']:.2f}, {r['capture_rate_hi']:.2f}]"
            )
            med = r["median_survival"]
            d["median survival"] = f"{med:.2f}" if med is not None else f"> {r['followup']:.4g}"
            d["mean DM"] = f"{r['mean_dm']:.3f}"
            d["min DM"] = f"{r['min_dm']:.3f}"
            d["mean min DM"] = f"{r['mean_min_dm']:.3f}"
        rows.append(d)
    cols = [
        "scenario",
        "evader",
        "pursuers",
        *params,
        "n",
        "capture rate [95% CI]",
        "median survival",
        "mean DM",
        "min DM",
        "mean min DM",
    ]
    return format_table(rows, cols)


# ---------------------------------------------------------------------------------------------
# the entry point


def tournament(
    scenarios=None,
    evaders=None,
    pursuers=None,
    seeds=None,
    *,
    suite=None,
    out=None,
    workers: int | None = None,
    dask: str | None = None,
    steps: int | None = None,
    base_seed: int | None = None,
    progress: bool = False,
    plots: bool = True,
    chunksize: int = 1,
) -> TournamentTable:
    """Run every (scenario, evader, pursuer team, seed[, swept values]) episode.

    Parameters
    ----------
    scenarios : list of names, files or Scenario objects, a comma-separated string, or "all"
        (the built-ins). Default: the suite's, else ``ring-of-eight``.
    evaders, pursuers : list of policy names, a comma-separated string or "all". Default:
        the suite's, else ``"all"``.
    seeds : int or list of int
        A count N (seeds 0 … N−1) or the seeds themselves. Default: the suite's, else 10.
    suite : str or path, optional
        A built-in suite (``"paper"``) or a suite TOML file; explicit arguments override it.
    out : path, optional
        Output folder (episodes.csv, summary.csv, plots, tournament.json). Re-running into it
        with the same settings resumes; other settings are refused. None: nothing written.
    workers : int, optional
        Processes (default: all cores); 0 runs in this process. With ``dask="local"``, the
        cluster's worker count.
    dask : "local" or a scheduler address, optional
        Run on a Dask ``LocalCluster`` or an existing cluster instead of a process pool.
    steps : int, optional
        Override ``sim.steps`` of every scenario.
    base_seed : int, default 0
        Mixed into every episode's seed material (a different base: new starts, new noise).
    progress : bool, default False
        Show a progress line (done/total, rate, ETA) on stderr.
    plots : bool, default True
        Write capture_rate.png and survival.png (with ``out``).
    chunksize : int, default 1
        Episodes per task sent to a pool worker.

    Returns
    -------
    TournamentTable
        The summary, one row per (scenario, evader, pursuers[, swept values]), columns
        ``scenario, evader, pursuers, <swept>, episodes, captures, capture_rate,
        capture_rate_lo, capture_rate_hi, median_survival, followup, mean_dm, min_dm,
        mean_min_dm``; ``.episodes`` holds every episode's row.
    """
    from ..scenarios import DEFAULT_SCENARIO

    s = load_suite(suite) if suite is not None else None
    plan = plan_tournament(
        scenarios if scenarios is not None else (list(s.scenarios) if s else [DEFAULT_SCENARIO]),
        evaders if evaders is not None else (list(s.evaders) if s else "all"),
        pursuers if pursuers is not None else (list(s.pursuers) if s else "all"),
        seeds if seeds is not None else (s.seeds if s else 10),
        base_seed=base_seed if base_seed is not None else (s.base_seed if s else 0),
        steps=steps if steps is not None else (s.steps if s else None),
    )
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 0
    ):
        raise EvadeError(f"--workers: expected an integer >= 0, got {workers!r}")
    if not isinstance(chunksize, int) or chunksize < 1:
        raise EvadeError(f"chunksize: expected a positive integer, got {chunksize!r}")
    if dask is not None:
        if not isinstance(dask, str) or not dask:
            raise EvadeError(f"--dask: expected 'local' or a scheduler address, got {dask!r}")
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise EvadeError(
                "--dask: needs Dask distributed (the optional extra: pip install 'evade[dask]')"
            )
        executor, n = "dask", workers or _cpu_count()
    elif workers == 0:
        executor, n = "serial", 1
    else:
        executor, n = "pool", workers or _cpu_count()

    out_path = Path(out).absolute() if out is not None else None
    log = _Log(plan, out_path)
    try:
        todo = [ep for ep in plan.episodes if ep.key not in log.done]
        resumed = len(plan.episodes) - len(todo)
        bar = _Progress(len(plan.episodes), resumed, progress)
        seconds = []

        def on_row(row):
            if log.add(row):
                seconds.append(float(row[-1]))
                bar.update()

        t0 = time.perf_counter()
        if todo:
            if executor == "serial":
                _run_serial(todo, on_row, n)
            elif executor == "pool":
                n = min(n, len(todo))
                _run_pool(todo, on_row, n, chunksize)
            else:
                _run_dask(todo, on_row, n, dask)
        wall = time.perf_counter() - t0
        bar.close()
    finally:
        log.close()

    missing = [ep for ep in plan.episodes if ep.key not in log.done]
    if missing:  # pragma: no cover - an executor returned without every result
        raise EvadeError(f"{len(missing)} episodes did not finish, e.g. {_label(missing[0])}")
    episodes, summary, survival = _summarize(plan, log)
    columns = [*plan.group_columns, *SUMMARY_COLUMNS]
    if out_path is not None:
        from ..core.tables import write_table

        write_table(out_path / SUMMARY, summary, columns)
        if plots:
            from .. import viz as tp

            tp.plot_capture_rate(summary, plan.params, out_path / PLOTS[0])
            tp.plot_survival(survival, plan, out_path / PLOTS[1])
    info = {
        "ran": len(seconds),
        "resumed": len(plan.episodes) - len(seconds),
        "executor": executor,
        "workers": n,
        "wall_s": wall,
        "episode_s": float(sum(seconds)),
    }
    ep_table = Table([*KEY_COLUMNS, *plan.params, *RESULT_COLUMNS], episodes)
    return TournamentTable(columns, summary, episodes=ep_table, out=out_path, info=info)
