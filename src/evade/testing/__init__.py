"""Tools to test evade and the policies plugged into it.

:func:`check_policy` checks a registered evader or pursuer team against the policy contract,
in the spirit of Gymnasium's ``check_env``; :mod:`evade.testing.convergence` has the closed
forms of the field and the helpers that measure convergence to them.

This layer imports only from ``evade.core``, ``geometry``, ``fields``, ``policies``, ``sim``
and ``scenarios``.

Examples
--------
>>> from evade.testing import check_policy
>>> check_policy("evader", "flee")
"""

from . import convergence
from .policies import (
    CONTRACT,
    PolicyCheckError,
    check_all_policies,
    check_policy,
    check_scenario,
    check_states,
    scenario_for,
)

__all__ = [
    "CONTRACT",
    "PolicyCheckError",
    "check_all_policies",
    "check_policy",
    "check_scenario",
    "check_states",
    "convergence",
    "scenario_for",
]
