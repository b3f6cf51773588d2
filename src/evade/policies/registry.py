"""Policy registry: evaders and pursuer teams plug in by name, loaded lazily.

A policy is a class ``Policy(ctx, **options)`` with ``act(state)`` and ``info()`` (the
:class:`~evade.policies.base.Policy` protocol). Options are keyword-only ``__init__``
parameters with defaults; scenario files pass them as extra keys of ``[evader]`` or
``[pursuers]``.

A name maps to an *entry point*, a ``"module:Class"`` string that is imported only when the
policy is first looked up (as Gymnasium registers environments), or to a class registered
directly, or to a :class:`Preset`: another registered policy with other option defaults, as
data (``poisson-strong`` is ``poisson`` with the strongest setting's options). The registry
never imports the implementations itself: listing the names costs nothing, and a policy with
heavy dependencies loads only when it is used.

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
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..core.errors import EvadeError
from .base import PolicyContext

__all__ = [
    "EVADERS",
    "PURSUERS",
    "Preset",
    "entry_point",
    "make_evader",
    "make_pursuers",
    "parse_policy_names",
    "policy_class",
    "policy_names",
    "policy_options",
    "preset_of",
    "register_evader",
    "register_learned_preset",
    "register_pursuer",
    "runnable_names",
    "unregister",
]


def _frozen(mapping) -> MappingProxyType:
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True)
class Preset:
    """A registered name for another policy with other option defaults: data, not a class.

    Parameters
    ----------
    base : str
        What it presets: a ``"module:Class"`` entry point (loaded lazily), or the registered
        name of a policy that is not itself a preset.
    options : Mapping
        Option defaults that replace the base policy's; options given when the policy is
        built still win.
    by_dim : Mapping of int to Mapping, optional
        Further defaults for worlds of one dimension (e.g. ``{3: {"reach": 0.0}}``: an
        option the preset was not measured with in space keeps the base's value there).
    summary : str
        One line for the listings and the documentation.

    Examples
    --------
    >>> from evade.policies import make_evader, preset_of
    >>> preset_of("evader", "poisson").base
    'evade.policies.evaders.poisson:PoissonEvader'
    >>> sorted(preset_of("evader", "poisson").options)  # reach_speed: the speed model's
    ['reach', 'trapped']
    >>> preset_of("evader", "poisson-paper") is None  # the class's own defaults
    True
    """

    base: str
    options: Mapping[str, Any] = field(default_factory=dict)
    by_dim: Mapping[int, Mapping[str, Any]] = field(default_factory=dict)
    summary: str = ""

    def __post_init__(self):
        object.__setattr__(self, "options", _frozen(self.options))
        object.__setattr__(
            self, "by_dim", _frozen({int(d): _frozen(o) for d, o in self.by_dim.items()})
        )

    def defaults(self, dim: int | None = None) -> dict[str, Any]:
        """The option defaults it sets, in a world of dimension ``dim`` (None: any)."""
        out = dict(self.options)
        if dim is not None:
            out.update(self.by_dim.get(int(dim), {}))
        return out


#: the strongest setting on the held-out scenes (docs/model.md §7), as evader options: discs
#: grown by a quarter of the pursuers' reach at their current speeds, and the flee evader's
#: heading where the field shows no way out. The registered ``poisson``'s defaults.
STRONG_OPTIONS = MappingProxyType({"reach": 0.25, "reach_speed": "current", "trapped": "flee"})

_POISSON = "evade.policies.evaders.poisson:PoissonEvader"
#: the strongest setting as a preset of the Poisson evader: its options but ``reach_speed``,
#: left to the one speed model ``speeds`` (whose default, ``"current"``, is the setting's),
#: so that ``speeds`` reaches every part; grown balls were not measured in space, where it
#: keeps the paper's discs (its trapped rule applies)
STRONG_PRESET = Preset(
    _POISSON,
    {k: v for k, v in STRONG_OPTIONS.items() if k != "reach_speed"},
    by_dim={3: {"reach": 0.0}},
    summary="the Poisson evader, strongest setting",
)

#: name → ``"module:Class"`` entry point, the class itself (once loaded or registered), or a
#: :class:`Preset` of another name.
EVADERS: dict[str, str | type | Preset] = {
    # the Poisson evader with the strongest setting on the held-out scenes (the default)
    "poisson": STRONG_PRESET,
    # the paper's plain field: the class's own defaults (the demo and the paper suite)
    "poisson-paper": _POISSON,
    # the name the strongest setting had before it became the default
    "poisson-strong": STRONG_PRESET,
    "harmonic": "evade.policies.evaders.harmonic:HarmonicEvader",
    "modified-hpf": "evade.policies.evaders.modified_hpf:ModifiedHPFEvader",
    "random-walk": "evade.policies.evaders.basic:RandomWalkEvader",
    # a network trained in the environments, run in NumPy from a checkpoint (option checkpoint)
    "learned": "evade.policies.learned:LearnedEvader",
    "flee": "evade.policies.evaders.basic:FleeEvader",
    "straight": "evade.policies.evaders.basic:StraightEvader",
}
_GEODESIC = {"metric": "geodesic"}

#: name → ``"module:Class"`` entry point, the class itself, or a :class:`Preset`.
PURSUERS: dict[str, str | type | Preset] = {
    "pure-pursuit": "evade.policies.pursuers.basic:PurePursuit",
    "surround-block": "evade.policies.pursuers.basic:SurroundBlock",
    "voronoi": "evade.policies.pursuers.voronoi:VoronoiPursuit",
    # one shared network for every pursuer, from a checkpoint (option checkpoint)
    "learned": "evade.policies.learned:LearnedPursuers",
    # the same teams measuring distance along the free space
    "pure-pursuit-geodesic": Preset("pure-pursuit", _GEODESIC, summary="pure-pursuit, geodesic"),
    "surround-block-geodesic": Preset(
        "surround-block", _GEODESIC, summary="surround-block, geodesic"
    ),
    "voronoi-geodesic": Preset("voronoi", _GEODESIC, summary="voronoi, geodesic"),
}

_KINDS = ("evader", "pursuer")

#: the shipped checkpoints (``NAME.npz``, with the training record ``NAME.json`` beside it)
SHIPPED_CHECKPOINTS = Path(__file__).resolve().parent / "checkpoints"


def _register_shipped(folder: Path = SHIPPED_CHECKPOINTS) -> list[tuple[str, str]]:
    """Register every shipped checkpoint as a preset of the ``learned`` policy of its role,
    named as its file (the record's ``role``, ``scenario`` and ``opponents`` say what it
    is; the checkpoint itself is read only when the policy is built). A name already taken
    is left alone. Returns the (kind, name) pairs registered."""
    done = []
    if not folder.is_dir():
        return done
    for rec in sorted(folder.glob("*.json")):
        if not rec.with_suffix(".npz").is_file():
            continue
        try:
            data = json.loads(rec.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        kind = data.get("role") if isinstance(data, dict) else None
        if kind not in _KINDS or rec.stem in _table(kind):
            continue
        against = ", ".join(str(o) for o in data.get("opponents", ()))
        summary = f"learned (PPO) on {data.get('scenario', '?')} against {against or '?'}"
        _table(kind)[rec.stem] = Preset("learned", {"checkpoint": rec.stem}, summary=summary)
        done.append((kind, rec.stem))
    return done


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
        # the same class, entry point or preset again (a module reloaded, say) is fine
        if old is not None and old is not obj and _key(old) != _key(obj):
            raise ValueError(f"{kind} policy {name!r} is already registered")
        table[name] = obj
        if isinstance(obj, type) and not obj.__dict__.get("name"):
            obj.name = name  # the first name it was registered under (aliases keep it)
        return obj

    if target is None:
        return add  # used as a class decorator
    if isinstance(target, Preset):
        base = target.base if ":" in target.base else table.get(target.base)
        if base is None or isinstance(base, Preset):
            raise ValueError(
                f"{kind} preset {name!r}: its base {target.base!r} must be a registered "
                "policy that is not itself a preset"
            )
        add(target)
        return None
    if isinstance(target, str):
        if ":" not in target:
            raise ValueError(f"entry point must look like 'module:Class', got {target!r}")
        add(target)
        return None
    return add(target)


def _path(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _key(obj):
    """What identifies a registration: a preset itself, else its ``"module:Class"``."""
    if isinstance(obj, Preset):
        return obj
    return obj if isinstance(obj, str) else _path(obj)


def register_evader(name: str, entry_point: str | type | None = None):
    """Register an evader policy under ``name``.

    ``register_evader(name, "module:Class")`` adds a lazily loaded entry point;
    ``register_evader(name, Class)`` or ``@register_evader(name)`` on a class adds the class;
    ``register_evader(name, Preset("poisson-paper", {...}))`` another name's policy with
    other option defaults (the base may be a registered name that is not itself a preset,
    or a ``"module:Class"``).

    Examples
    --------
    >>> import numpy as np
    >>> from evade import load_scenario, register_evader, simulate
    >>> from evade.policies import PolicyBase, unregister
    >>> @register_evader("sit-still")
    ... class SitStill(PolicyBase):
    ...     def act(self, state):
    ...         return np.zeros(2)
    >>> s = load_scenario("open-square").with_(evader=dict(policy="sit-still"), sim=dict(steps=5))
    >>> simulate(s).evader[-1].tolist()
    [5.5, 4.5]
    >>> unregister("evader", "sit-still")
    """
    return _register("evader", name, entry_point)


def register_pursuer(name: str, entry_point: str | type | None = None):
    """Register a pursuer-team policy under ``name`` (as :func:`register_evader`).

    Examples
    --------
    >>> import numpy as np
    >>> from evade import load_scenario, register_pursuer, simulate
    >>> from evade.policies import PolicyBase, unregister
    >>> @register_pursuer("statues")
    ... class Statues(PolicyBase):
    ...     def act(self, state):
    ...         return np.zeros_like(state.pursuers)  # one velocity per pursuer: (L, 2)
    >>> s = load_scenario("open-square").with_(
    ...     evader=dict(policy="flee"), pursuers=dict(policy="statues"), sim=dict(steps=5)
    ... )
    >>> simulate(s).pursuers[-1].tolist() == s.pursuer_starts.tolist()
    True
    >>> unregister("pursuer", "statues")
    """
    return _register("pursuer", name, entry_point)


def register_learned_preset(
    kind: str, name: str, checkpoint: str, *, summary: str = "", options=None
) -> Preset:
    """Register ``name`` as the ``learned`` policy of ``kind`` with ``checkpoint`` as its
    default: a :class:`Preset` (data), so the command line and tournaments name a trained
    network directly. ``checkpoint`` is a shipped name (or a file); it is read only when the
    policy is built. Returns the preset.

    Examples
    --------
    >>> p = register_learned_preset("pursuer", "my-team", "my-team.npz", summary="a test")
    >>> p.base, dict(p.options), preset_of("pursuer", "my-team") is p
    ('learned', {'checkpoint': 'my-team.npz'}, True)
    >>> unregister("pursuer", "my-team")
    """
    if not isinstance(checkpoint, str) or not checkpoint:
        raise ValueError(f"{kind} preset {name!r}: checkpoint must be a non-empty string")
    preset = Preset("learned", {**dict(options or {}), "checkpoint": checkpoint},
                    summary=summary or f"learned, checkpoint {checkpoint}")  # fmt: skip
    _register(kind, name, preset)
    return preset


def unregister(kind: str, name: str) -> None:
    """Remove a registered policy (for tests and notebooks); unknown names are ignored."""
    _table(kind).pop(name, None)


def policy_names(kind: str) -> list[str]:
    """The registered names of ``kind`` (``"evader"`` or ``"pursuer"``), sorted; imports
    nothing."""
    return sorted(_table(kind))


def runnable_names(kind: str) -> list[str]:
    """The registered names of ``kind`` that can be built without options: every one but
    the policies whose class ``requires_options`` (the ``learned`` ones: no network without
    a checkpoint) that no preset gives; sorted. Imports the classes of those that are not
    presets.

    Examples
    --------
    >>> "learned" in policy_names("pursuer"), "learned" in runnable_names("pursuer")
    (True, False)
    """
    out = []
    for name in policy_names(kind):
        need = tuple(getattr(policy_class(kind, name), "requires_options", ()) or ())
        preset = preset_of(kind, name)
        given = set(preset.options) if preset is not None else set()
        if all(o in given for o in need):
            out.append(name)
    return out


def parse_policy_names(value, kind: str, flag: str, *, allow_all: bool = True) -> list[str]:
    """Policy names from a list or a comma-separated string, each checked to be registered.

    ``"all"`` (alone or in the list, when ``allow_all``) stands for every registered name
    that can be built without options (:func:`runnable_names`: not the ``learned`` policies
    themselves, which need a checkpoint, but the presets that name one). Errors name
    ``flag``: an empty name, a name listed twice, an unknown policy.

    Examples
    --------
    >>> parse_policy_names("flee, poisson", "evader", "--evaders")
    ['flee', 'poisson']
    >>> parse_policy_names("all", "pursuer", "--pursuers") == runnable_names("pursuer")
    True
    """
    text = value
    if isinstance(value, str):
        if allow_all and value.strip() == "all":
            return runnable_names(kind)
        value = [t.strip() for t in value.split(",")]
    names = list(value)
    if not names:
        raise EvadeError(f"{flag}: needs at least one policy")
    seen = set()
    for n in names:
        if not isinstance(n, str) or not n:
            example = ",".join(policy_names(kind)[:2])
            raise EvadeError(f"{flag}: empty name in {text!r} (give e.g. {example})")
        if allow_all and n == "all":
            return runnable_names(kind)
        if n in seen:
            raise EvadeError(f"{flag}: {n!r} is listed twice")
        seen.add(n)
        policy_class(kind, n, flag)  # raises "FLAG: unknown ... policy 'x' (known: ...)"
    return names


def entry_point(kind: str, name: str) -> str:
    """The ``"module:Class"`` a name stands for (without importing it; a preset's base's)."""
    obj = _table(kind)[name]
    if isinstance(obj, Preset):
        return obj.base if ":" in obj.base else entry_point(kind, obj.base)
    return obj if isinstance(obj, str) else _path(obj)


def preset_of(kind: str, name: str) -> Preset | None:
    """The :class:`Preset` a name stands for, or None for a policy of its own."""
    obj = _table(kind).get(name)
    return obj if isinstance(obj, Preset) else None


def _load(kind: str, name: str, target: str) -> type:
    obj = _import(kind, name, target)
    _table(kind)[name] = obj
    return obj


def _import(kind: str, name: str, target: str, stamp: bool = True) -> type:
    """The class an entry point names (``name``: the policy it is for, in errors; with
    ``stamp``, the class's ``name`` where it has none: a preset does not name its base)."""
    module, _, attr = target.partition(":")
    try:
        obj = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise EvadeError(f"{kind} policy {name!r}: cannot load {target!r} ({exc})") from None
    if not isinstance(obj, type):
        raise EvadeError(f"{kind} policy {name!r}: {target!r} is not a class")
    if stamp and not obj.__dict__.get("name"):
        obj.name = name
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
    if isinstance(obj, Preset):
        if ":" in obj.base:
            return _import(kind, name, obj.base, stamp=False)
        return policy_class(kind, obj.base, where)
    return _load(kind, name, obj) if isinstance(obj, str) else obj


def _own_options(cls: type) -> dict[str, inspect.Parameter]:
    """A class's options: the fields of its ``Options`` dataclass where it has one (options
    in one validated, frozen dataclass), else its keyword-only ``__init__`` parameters."""
    spec = getattr(cls, "Options", None)
    if spec is not None and hasattr(spec, "__dataclass_fields__"):
        return {
            f.name: inspect.Parameter(
                f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default, annotation=f.type
            )
            for f in spec.__dataclass_fields__.values()
            if f.init
        }
    params = inspect.signature(cls.__init__).parameters
    return {k: p for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}


def policy_options(
    kind: str, name: str, where: str = "policy", *, dim: int | None = None
) -> dict[str, inspect.Parameter]:
    """The keyword options a policy accepts, as ``inspect.Parameter`` objects, with their
    defaults (a preset's where ``name`` is one; ``dim``: its defaults in a world of that
    dimension)."""
    options = _own_options(policy_class(kind, name, where))
    preset = preset_of(kind, name)
    if preset is not None:
        for k, v in preset.defaults(dim).items():
            if k not in options:
                raise EvadeError(
                    f"{where}: the {kind} preset {name!r} sets {k!r}, which is not an option "
                    f"of its base {preset.base!r} (known: {', '.join(sorted(options))})"
                )
            options[k] = options[k].replace(default=v)
    return options


def _make(kind: str, name: str, ctx: PolicyContext, options, where: str):
    cls = policy_class(kind, name, where)
    preset = preset_of(kind, name)
    given = dict(options or {})
    if preset is not None:
        policy_options(kind, name, where)  # a preset's options are its base's
        given = {**preset.defaults(ctx.world.dim), **given}
    return cls(ctx, **given)


def make_evader(name: str, ctx: PolicyContext, options: dict[str, Any] | None = None):
    """Build the evader policy ``name``.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import FieldConfig, PolicyContext, State, World, make_evader
    >>> ctx = PolicyContext(world=World(), speed=1.0, dt=0.05, rng=np.random.default_rng(0),
    ...                     field=FieldConfig(cells=32), pursuer_radius=0.5, capture_radius=0.15,
    ...                     evader_speed=1.0, pursuer_speed=1.0, team_size=1)
    >>> state = State(t=0.0, step=0, evader=np.array([5.0, 5.0]), evader_velocity=np.zeros(2),
    ...               pursuers=np.array([[3.0, 5.0]]), pursuer_velocities=np.zeros((1, 2)))
    >>> make_evader("flee", ctx).act(state).round(3).tolist()  # straight away from the pursuer
    [1.0, 0.0]
    """
    return _make("evader", name, ctx, options, "evader.policy")


def make_pursuers(name: str, ctx: PolicyContext, options: dict[str, Any] | None = None):
    """Build the pursuer-team policy ``name``.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import FieldConfig, PolicyContext, State, World, make_pursuers
    >>> ctx = PolicyContext(world=World(), speed=1.0, dt=0.05, rng=np.random.default_rng(0),
    ...                     field=FieldConfig(cells=32), pursuer_radius=0.5, capture_radius=0.15,
    ...                     evader_speed=1.0, pursuer_speed=1.0, team_size=2)
    >>> state = State(t=0.0, step=0, evader=np.array([5.0, 5.0]), evader_velocity=np.zeros(2),
    ...               pursuers=np.array([[3.0, 5.0], [5.0, 8.0]]),
    ...               pursuer_velocities=np.zeros((2, 2)))
    >>> make_pursuers("pure-pursuit", ctx).act(state).round(3).tolist()  # each at the evader
    [[1.0, 0.0], [0.0, -1.0]]
    """
    return _make("pursuer", name, ctx, options, "pursuers.policy")


_register_shipped()
