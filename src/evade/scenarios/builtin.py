"""The built-in scenarios (the ``*.toml`` files of this package) and :func:`load_scenario`."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ..core.errors import EvadeError
from ..sim import Scenario
from .parse import parse_toml, scenario_from_dict
from .validate import validate_scenario

__all__ = ["DEFAULT_SCENARIO", "builtin_dir", "builtin_scenarios", "load_scenario"]

#: The built-in scenario used when none is named (the paper's Figs. 12-17).
DEFAULT_SCENARIO = "ring-of-eight"


def builtin_dir():
    """The folder (an importlib resource) of the built-in scenarios and tournament suites."""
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
    """Names of the built-in scenarios and their one-line descriptions.

    Examples
    --------
    >>> from evade import builtin_scenarios
    >>> scenarios = builtin_scenarios()
    >>> "ring-of-eight" in scenarios and "two-in-clutter" in scenarios
    True
    >>> scenarios["open-square"].split(",")[0]
    'Empty 10x10 room'
    """
    out = {}
    for name, entry in _builtin_files().items():
        try:
            doc = tomllib.loads(entry.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError:  # pragma: no cover - shipped files are tested
            doc = {}
        desc = doc.get("description", "")
        out[name] = desc if isinstance(desc, str) else ""
    return out


def load_scenario(path_or_name) -> Scenario:
    """Load a scenario from a TOML file or by built-in name (see :func:`builtin_scenarios`).

    A path to an existing file wins over a built-in of the same name. The result is validated
    with :func:`~evade.validate_scenario`.

    Examples
    --------
    >>> from pathlib import Path
    >>> from evade import load_scenario, scenario_to_toml
    >>> s = load_scenario("two-in-clutter")
    >>> s.name, s.pursuers.policy, s.pursuers.count
    ('two-in-clutter', 'pure-pursuit', 2)
    >>> _ = Path("mine.toml").write_text(scenario_to_toml(s.with_(name="mine")), encoding="utf-8")
    >>> load_scenario("mine.toml") == s.with_(name="mine")
    True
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
        doc = parse_toml(text, str(path))
        return scenario_from_dict(doc, source=str(path), folder=path.parent)
    builtins = _builtin_files()
    name = str(path_or_name)
    if isinstance(path_or_name, str) and name in builtins:
        text = builtins[name].read_text(encoding="utf-8")
        source = f"built-in scenario {name}"
        doc = parse_toml(text, source)
        doc.setdefault("name", name)
        return scenario_from_dict(doc, source=source, folder=Path(str(builtin_dir())))
    if path.exists():
        raise EvadeError(f"scenario: {path} is not a file")
    raise EvadeError(
        f"scenario: no file {name!r} and no built-in scenario of that name "
        f"(built-ins: {', '.join(builtins) or 'none'})"
    )
