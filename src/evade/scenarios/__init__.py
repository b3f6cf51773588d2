"""Scenario files: TOML in, a validated :class:`~evade.Scenario` out, and back; the built-ins.

The built-in scenarios and tournament suites are the ``*.toml`` files of this folder.
"""

from .loader import (
    DEFAULT_SCENARIO,
    SWEEPABLE,
    apply_sweep,
    builtin_dir,
    builtin_scenarios,
    load_scenario,
    parse_toml,
    policy_params_for,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
    sweep_points,
    sweep_value,
    validate_scenario,
)

__all__ = [
    "DEFAULT_SCENARIO",
    "SWEEPABLE",
    "apply_sweep",
    "builtin_dir",
    "builtin_scenarios",
    "load_scenario",
    "parse_toml",
    "policy_params_for",
    "scenario_from_dict",
    "scenario_to_dict",
    "scenario_to_toml",
    "sweep_points",
    "sweep_value",
    "validate_scenario",
]
