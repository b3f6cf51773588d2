"""Policy registry: evaders and pursuer teams plug in by name.

A policy is a class ``Policy(ctx, **options)`` with one method ``act(state)``. An evader's
``act`` returns its velocity, shape (2,); a pursuer team's returns one velocity per pursuer,
shape (L, 2). Options are keyword-only ``__init__`` parameters with defaults; scenario files
pass them as extra keys of ``[evader]`` or ``[pursuers]``.
"""

from __future__ import annotations

import inspect
from typing import Any

from ..core.errors import EvadeError
from .base import PolicyContext, State

__all__ = [
    "EVADERS",
    "PURSUERS",
    "PolicyContext",
    "State",
    "make_evader",
    "make_pursuers",
    "policy_names",
    "policy_options",
    "register_evader",
    "register_pursuer",
]

EVADERS: dict[str, type] = {}
PURSUERS: dict[str, type] = {}


def _register(table: dict[str, type], kind: str, name: str):
    def deco(cls):
        if name in table and table[name] is not cls:
            raise ValueError(f"{kind} policy {name!r} is already registered")
        table[name] = cls
        cls.name = name
        return cls

    return deco


def register_evader(name: str):
    """Class decorator adding an evader policy under ``name``."""
    return _register(EVADERS, "evader", name)


def register_pursuer(name: str):
    """Class decorator adding a pursuer-team policy under ``name``."""
    return _register(PURSUERS, "pursuer", name)


def _table(kind: str) -> dict[str, type]:
    _load_builtins()
    return EVADERS if kind == "evader" else PURSUERS


def policy_names(kind: str) -> list[str]:
    """The registered names of ``kind`` (``"evader"`` or ``"pursuer"``), sorted."""
    return sorted(_table(kind))


def _lookup(kind: str, name: str, where: str) -> type:
    table = _table(kind)
    if name not in table:
        known = ", ".join(sorted(table))
        raise EvadeError(f"{where}: unknown {kind} policy {name!r} (known: {known})")
    return table[name]


def policy_options(kind: str, name: str, where: str = "policy") -> dict[str, inspect.Parameter]:
    """The keyword options a policy accepts, as ``inspect.Parameter`` objects."""
    cls = _lookup(kind, name, where)
    params = inspect.signature(cls.__init__).parameters
    return {k: p for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}


def make_evader(name: str, ctx: PolicyContext, options: dict[str, Any] | None = None):
    """Build the evader policy ``name``."""
    return _lookup("evader", name, "evader.policy")(ctx, **(options or {}))


def make_pursuers(name: str, ctx: PolicyContext, options: dict[str, Any] | None = None):
    """Build the pursuer-team policy ``name``."""
    return _lookup("pursuer", name, "pursuers.policy")(ctx, **(options or {}))


def _load_builtins() -> None:
    from . import builtin  # noqa: F401  (registers the built-in policies)
