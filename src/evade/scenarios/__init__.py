"""Scenario files: TOML in, a validated :class:`~evade.Scenario` out, and back; the built-ins.

The built-in scenarios and tournament suites are the ``*.toml`` files of this folder. The
modules, from the bottom up:

* :mod:`.schema`: the sections and keys of a scenario file (its layout is documented there);
* :mod:`.shapes`: shape tables to :class:`~evade.Shape` and back;
* :mod:`.options`: policy options, checked against the policy's signature;
* :mod:`.sweep`: the ``[sweep]`` section (:data:`SWEEPABLE`, :func:`apply_sweep`);
* :mod:`.validate`: :func:`validate_scenario` (the rules are listed there);
* :mod:`.parse`: TOML and dicts to a scenario; :mod:`.write`: a scenario to dicts and TOML;
* :mod:`.builtin`: the built-in scenarios and :func:`load_scenario`.

The field-by-field checks themselves are those of :mod:`evade.core.validate`.
"""

from .builtin import DEFAULT_SCENARIO, builtin_dir, builtin_scenarios, load_scenario
from .options import policy_params_for, with_policies
from .parse import parse_toml, scenario_from_dict
from .sweep import SWEEPABLE, apply_sweep, sweep_points, sweep_value
from .validate import validate_scenario
from .write import scenario_to_dict, scenario_to_toml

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
    "with_policies",
]
