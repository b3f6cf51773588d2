"""Policies: evaders and pursuer teams, and the registry that names them (docs/model.md §6–§7).

Every policy is a class ``Policy(ctx, **options)`` with one method ``act(state)``: an evader
returns its velocity, shape (2,); a pursuer team returns one velocity per pursuer, shape
(L, 2). The simulator caps every velocity at the agent's maximum speed and keeps every move
out of the obstacles, so a policy only decides where it wants to go.

Evaders
-------
``poisson``
    Follows the equilibrium N(t) of the Poisson evasion field (paper eqs. 8–9, Fig. 7) along
    the widest path of the field (``mode="equilibrium"``), or climbs its gradient
    (``mode="gradient"``); a line search makes it settle at a maximum without chatter.
    Its defaults are the strongest setting on the held-out scenes (``STRONG_OPTIONS``:
    discs grown into the region each pursuer reaches first, and the flee heading where the
    field shows no way out); ``poisson-strong`` is the same.
``poisson-paper``
    The same evader on the paper's plain field (the class's own defaults).
``harmonic``
    Descends the harmonic field of paper eq. 2 toward a fixed ``target``.
``random-walk``
    Independent uniform increments in x and y each step (paper Fig. 12).
``flee``
    Khatib-style artificial potential: repulsion from every pursuer and from nearby walls.
``straight``
    Constant velocity at a fixed ``heading``.
``learned``
    A network trained in the environments, run in NumPy from a ``checkpoint``
    (:mod:`evade.policies.learned`).

Pursuer teams
-------------
``pure-pursuit``
    Everybody heads straight at the evader.
``surround-block``
    The paper's cooperative surround-and-block law (eq. 10).
``voronoi``
    Voronoi-partition pursuit (Zhou et al., Automatica 2016).
``learned``
    One shared network for every pursuer, each on its own observation, from a
    ``checkpoint`` (:mod:`evade.policies.learned`; :func:`register_learned_preset` names a
    shipped one).
"""

from .base import Policy, PolicyBase, PolicyContext, State, policy_info
from .registry import (
    EVADERS,
    PURSUERS,
    Preset,
    entry_point,
    make_evader,
    make_pursuers,
    parse_policy_names,
    policy_class,
    policy_names,
    policy_options,
    preset_of,
    register_evader,
    register_learned_preset,
    register_pursuer,
    unregister,
)

__all__ = [
    "EVADERS",
    "PURSUERS",
    "Policy",
    "PolicyBase",
    "PolicyContext",
    "Preset",
    "State",
    "entry_point",
    "make_evader",
    "make_pursuers",
    "parse_policy_names",
    "policy_class",
    "policy_info",
    "policy_names",
    "policy_options",
    "preset_of",
    "register_evader",
    "register_learned_preset",
    "register_pursuer",
    "unregister",
]
