"""Policies: evaders and pursuer teams, and the registry that names them."""

from .base import PolicyContext, State
from .registry import (
    EVADERS,
    PURSUERS,
    make_evader,
    make_pursuers,
    policy_names,
    policy_options,
    register_evader,
    register_pursuer,
)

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
