"""Policy options in ``[evader]`` and ``[pursuers]``: checked against the policy's signature.

Every key of those sections that is not one of :data:`~.schema.EVADER_KEYS` /
:data:`~.schema.PURSUER_KEYS` is an option of the section's policy: a keyword parameter of its
constructor. An option must exist, and its value must be of the parameter's annotated type
(or, without an annotation, of its default's type); integers given for a float become floats.
"""

from __future__ import annotations

import inspect
import types
import typing

from ..core.errors import EvadeError
from ..core.validate import is_integer, is_number, number, show, type_name
from ..policies import policy_options

__all__ = ["check_params", "policy_params_for", "with_policies"]

# annotation names (as strings, under ``from __future__ import annotations``) -> value types
_ANNOTATION_NAMES = {
    "float": float,
    "int": int,
    "bool": bool,
    "str": str,
    "None": type(None),
    "NoneType": type(None),
    "tuple": list,
    "list": list,
    "Sequence": list,
}

_TYPE_WORDS = {
    float: "a number",
    int: "an integer",
    bool: "a boolean",
    str: "a string",
    list: "a list",
    type(None): "none",
}


def _policy_kind(section: str) -> str:
    """``"evader"`` for the ``evader`` section, ``"pursuer"`` for ``pursuers``."""
    return "evader" if section == "evader" else "pursuer"


def _options_for(section: str, policy: str) -> dict[str, inspect.Parameter]:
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
            mapped = _ANNOTATION_NAMES.get(base)
            if mapped is None:
                return None  # an annotation we do not interpret: accept any value
            alts.append(mapped)
        return alts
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
    if float in alts and is_number(value):
        return number(value, where)
    if int in alts and is_integer(value):
        return int(value)
    if str in alts and isinstance(value, str):
        return value
    if list in alts and isinstance(value, list | tuple):
        out = []
        for k, v in enumerate(value):
            if is_number(v):
                v = number(v, f"{where}[{k}]")
            out.append(v)
        return tuple(out) if isinstance(param.default, tuple) else out
    want = " or ".join(dict.fromkeys(_TYPE_WORDS[a] for a in alts))
    raise EvadeError(f"{where}: expected {want}, got {show(value)} ({type_name(value)})")


def check_params(section: str, policy: str, params: dict, reserved) -> dict:
    """The options ``params`` of ``policy``, checked (ints given for floats become floats).

    Parameters
    ----------
    section : str
        ``"evader"`` or ``"pursuers"``; errors name ``{section}.{key}``.
    policy : str
        The registered policy name (an unknown one raises, naming ``{section}.policy``).
    params : dict
        The section's keys other than ``reserved``.
    reserved : sequence of str
        The section's own keys, listed in the message for an unknown key.
    """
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


def with_policies(
    scenario,
    *,
    evader: str | None = None,
    pursuers: str | None = None,
    steps: int | None = None,
    seed: int | None = None,
):
    """``scenario`` with other policies (keeping the options the new policy accepts) and
    other ``sim.steps`` / ``sim.seed``; arguments left as None change nothing.

    Used wherever a flag swaps a policy (``evade run --evader``, the tournament's grid).

    Examples
    --------
    >>> from evade import load_scenario
    >>> s = with_policies(load_scenario("ring-of-eight"), evader="flee", steps=10)
    >>> s.evader.policy, s.evader.params, s.sim.steps
    ('flee', {}, 10)
    """
    s = scenario
    changes: dict = {}
    if evader is not None and evader != s.evader.policy:
        params = policy_params_for("evader", evader, s.evader.params)
        changes["evader"] = {"policy": evader, "params": params}
    if pursuers is not None and pursuers != s.pursuers.policy:
        params = policy_params_for("pursuers", pursuers, s.pursuers.params)
        changes["pursuers"] = {"policy": pursuers, "params": params}
    sim: dict = {}
    if steps is not None:
        sim["steps"] = int(steps)
    if seed is not None:
        sim["seed"] = int(seed)
    if sim:
        changes["sim"] = sim
    return s.with_(**changes) if changes else s


def policy_params_for(section: str, policy: str, params: dict) -> dict:
    """The subset of ``params`` that policy ``policy`` accepts (used when a CLI flag swaps it)."""
    options = _options_for(section, policy)
    return {k: v for k, v in params.items() if k in options}
