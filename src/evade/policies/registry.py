"""Policy registry: evaders and pursuer teams plug in by name, loaded lazily.

A policy is a class ``Policy(ctx, **options)`` with ``act(state)`` and ``info()`` (the
:class:`~evade.policies.base.Policy` protocol). Options are keyword-only ``__init__``
parameters with defaults; scenario files pass them as extra keys of ``[evader]`` or
``[pursuers]``.

A name maps to an *entry point*, a ``"module:Class"`` string that is imported only when the
policy is first looked up (as Gymnasium registers environments), or to a class registered
directly. The registry never imports the implementations itself: listing the names costs
nothing, and a policy with heavy dependencies loads only when it is used.

Examples
--------
>>> from evade.policies import policy_names, register_evader
>>> "poisson" in policy_names("evader")
True
>>> register_evader("my-flee", "evade.policies.evaders.basic:FleeEvader")
>>> "my-flee" in policy_names("evader")
True
>>> unregister("evader", "my-flee")
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

from ..core.errors import EvadeError
from .base import PolicyContext

__all__ = [
    "EVADERS",
    "PURSUERS",
    "entry_point",
    "make_evader",
    "make_pursuers",
    "policy_class",
    "policy_names",
    "policy_options",
    "register_evader",
    "register_pursuer",
    "unregister",
]

#: name → ``"module:Class"`` entry point or the class itself (once loaded or registered).
EVADERS: dict[str, str | type] = {
    "poisson": "evade.policies.evaders.poisson:PoissonEvader",
    "harmonic": "evade.policies.evaders.harmonic:HarmonicEvader",
    "random-walk": "evade.policies.evaders.basic:RandomWalkEvader",
    "flee": "evade.policies.evaders.basic:FleeEvader",
    "straight": "evade.policies.evaders.basic:StraightEvader",
}
#: name → ``"module:Class"`` entry point or the class itself.
PURSUERS: dict[str, str | type] = {
    "pure-pursuit": "evade.policies.pursuers.basic:PurePursuit",
    "surround-block": "evade.policies.pursuers.basic:SurroundBlock",
    "voronoi": "evade.policies.pursuers.voronoi:VoronoiPursuit",
}

_KINDS = ("evader", "pursuer")


def _table(kind: str) -> dict[str, str | type]:
    if kind not in _KINDS:
        raise ValueError(f"policy kind must be 'evader' or 'pursuer', got {kind!r}")
    return EVADERS if kind == "evader" else PURSUERS


def _register(kind: str, name: str, target):
    table = _table(kind)
    if not isinstance(name, str) or not name:
        raise ValueError(f"{kind} policy name must be a non-empty string, got {name!r}")

    def add(obj):
        old = table.get(name)
        if old is not None and old is not obj:
            # the same class or entry point again (a module reloaded, say) is fine
            path = obj if isinstance(obj, str) else _path(obj)
            if (old if isinstance(old, str) else _path(old)) != path:
                raise ValueError(f"{kind} policy {name!r} is already registered")
        table[name] = obj
        if isinstance(obj, type):
            obj.name = name
        return obj

    if target is None:
        return add  # used as a class decorator
    if isinstance(target, str):
        if ":" not in target:
            raise ValueError(f"entry point must look like 'module:Class', got {target!r}")
        add(target)
        return None
    return add(target)


def _path(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def register_evader(name: str, entry_point: str | type | None = None):
    """Register an evader policy under ``name``.

    ``register_evader(name, "module:Class")`` adds a lazily loaded entry point;
    ``register_evader(name, Class)`` or ``@register_evader(name)`` on a class adds the class.
    """
    return _register("evader", name, entry_point)


def register_pursuer(name: str, entry_point: str | type | None = None):
    """Register a pursuer-team policy under ``name`` (as :func:`register_evader`)."""
    return _register("pursuer", name, entry_point)


def unregister(kind: str, name: str) -> None:
    """Remove a registered policy (for tests and notebooks); unknown names are ignored."""
    _table(kind).pop(name, None)


def policy_names(kind: str) -> list[str]:
    """The registered names of ``kind`` (``"evader"`` or ``"pursuer"``), sorted; imports
    nothing."""
    return sorted(_table(kind))


def entry_point(kind: str, name: str) -> str:
    """The ``"module:Class"`` a name stands for (without importing it)."""
    obj = _table(kind)[name]
    return obj if isinstance(obj, str) else _path(obj)


def _load(kind: str, name: str, target: str) -> type:
    module, _, attr = target.partition(":")
    try:
        obj = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise EvadeError(f"{kind} policy {name!r}: cannot load {target!r} ({exc})") from None
    if not isinstance(obj, type):
        raise EvadeError(f"{kind} policy {name!r}: {target!r} is not a class")
    obj.name = name
    _table(kind)[name] = obj
    return obj


def policy_class(kind: str, name: str, where: str = "policy") -> type:
    """The class registered as ``name``, imported on first use.

    Raises :class:`~evade.EvadeError` naming ``where`` for an unknown name.
    """
    table = _table(kind)
    if not isinstance(name, str) or name not in table:
        known = ", ".join(sorted(table))
        raise EvadeError(f"{where}: unknown {kind} policy {name!r} (known: {known})")
    obj = table[name]
    return _load(kind, name, obj) if isinstance(obj, str) else obj


def policy_options(kind: str, name: str, where: str = "policy") -> dict[str, inspect.Parameter]:
    """The keyword options a policy accepts, as ``inspect.Parameter`` objects."""
    cls = policy_class(kind, name, where)
    params = inspect.signature(cls.__init__).parameters
    return {k: p for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}


def make_evader(name: str, ctx: PolicyContext, options: dict[str, Any] | None = None):
    """Build the evader policy ``name``."""
    return policy_class("evader", name, "evader.policy")(ctx, **(options or {}))


def make_pursuers(name: str, ctx: PolicyContext, options: dict[str, Any] | None = None):
    """Build the pursuer-team policy ``name``."""
    return policy_class("pursuer", name, "pursuers.policy")(ctx, **(options or {}))
