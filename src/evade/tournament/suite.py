"""Suites: named tournaments (scenarios, evaders, pursuer teams, seeds) in TOML files."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core import validate
from ..core.errors import EvadeError
from ..policies import parse_policy_names
from ..scenarios import (
    builtin_dir,
    load_scenario,
    parse_toml,
    scenario_from_dict,
    scenario_to_dict,
)
from ..sim import Scenario

__all__ = ["Suite", "builtin_suites", "load_suite"]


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
    "extends",
    "sweep",
)


def _suite_files() -> dict[str, Any]:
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


def _read(name_or_path):
    """``(doc, source, folder)`` of a suite file or built-in suite (folder None for those)."""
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
    return doc, source, here


def _entries(doc: dict, source: str, here) -> list[tuple[dict, str, Any]]:
    """The suite's own ``[[scenario]]`` tables as scenario documents (bases merged in), each
    with where it came from and the folder its relative paths (``world.map``) start in: the
    suite file's, or the built-ins' for a built-in suite."""
    out = []
    for k, entry in enumerate(doc.get("scenario", [])):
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
        out.append(
            (entry, f"{source}, scenario[{k}]", here if here is not None else builtin_dir())
        )
    return out


def load_suite(name_or_path) -> Suite:
    """Load a suite by built-in name (``paper``) or from a TOML file.

    The file holds ``name``, ``description``, ``evaders``, ``pursuers`` (lists), ``seeds`` (a
    count), optional ``base_seed`` and ``steps``, and one ``[[scenario]]`` table per scenario:
    a scenario document (as in a scenario file) or ``base = "NAME_OR_FILE"`` plus the keys
    that override the base's (tables merge key by key; in ``pursuers`` a ``starts`` replaces
    the base's ``ring`` and vice versa). ``extends = "SUITE"`` (a built-in name or a file)
    takes that suite's scenarios first, and its evaders, teams and seeds where the file does
    not give them; a suite-wide ``sweep`` table is added to every scenario's own sweep (the
    strength study: ``sweep = { "pursuers.speed" = [0.6, 0.8, 1.0] }``).

    Examples
    --------
    >>> from evade import load_suite
    >>> suite = load_suite("paper")
    >>> suite.name, suite.evaders, suite.seeds
    ('paper', ('poisson-paper', 'flee', 'random-walk'), 40)
    >>> suite.scenarios[0].name, suite.scenarios[0].field.cells, suite.scenarios[0].starts.mode
    ('ring-of-eight', 64, 'ring')
    >>> strength = load_suite("strength")
    >>> [p for p, _ in strength.scenarios[0].sweep]
    ['pursuers.speed']
    """
    doc, source, here = _read(name_or_path)
    entries = _entries(doc, source, here)
    parent = doc.get("extends")
    if parent is not None:
        if not isinstance(parent, str):
            raise EvadeError(f"extends: expected a suite name or file, got {parent!r} in {source}")
        ref = Path(parent)
        if here is not None and not ref.is_absolute() and (here / ref).is_file():
            parent = str(here / ref)
        pdoc, psource, phere = _read(parent)
        if "extends" in pdoc:
            raise EvadeError(f"extends: {parent!r} extends another suite itself (in {source})")
        entries = _entries(pdoc, psource, phere) + entries
        doc = {**{k: v for k, v in pdoc.items() if k != "scenario"}, **doc}
    for key in ("evaders", "pursuers", "seeds"):
        if key not in doc:
            raise EvadeError(f"{key}: missing in {source}")
    if not entries:
        raise EvadeError(f"scenario: missing in {source}")
    wide = doc.get("sweep")
    if wide is not None and not isinstance(wide, dict):
        raise EvadeError(f"sweep: expected a table of parameter lists in {source}")
    scenarios = []
    for entry, where, folder in entries:
        if wide:
            entry = {**entry, "sweep": {**entry.get("sweep", {}), **wide}}
        scenarios.append(scenario_from_dict(entry, source=where, folder=folder))
    try:
        seeds = validate.integer(doc["seeds"], "seeds", minimum=1)
    except EvadeError as exc:
        raise EvadeError(f"{exc} (in {source})") from None
    return Suite(
        name=str(doc.get("name", Path(str(name_or_path)).stem)),
        description=str(doc.get("description", "")),
        scenarios=tuple(scenarios),
        evaders=tuple(parse_policy_names(doc["evaders"], "evader", "evaders")),
        pursuers=tuple(parse_policy_names(doc["pursuers"], "pursuer", "pursuers")),
        seeds=seeds,
        base_seed=int(doc.get("base_seed", 0)),
        steps=doc.get("steps"),
    )
