"""evade: evasive navigation among intelligent pursuers with a Poisson potential field.

The public API is re-exported here; everything in a module whose name starts with ``_`` is
private.
"""

from ._config import (
    EvaderConfig,
    FieldConfig,
    PursuersConfig,
    Ring,
    Scenario,
    SimConfig,
    Starts,
)
from ._errors import EvadeError, SolverError
from ._field import FieldSolution, HarmonicField, PoissonField
from ._geometry import Circle, Polygon, Rectangle, Shape, World
from ._registry import (
    PolicyContext,
    State,
    make_evader,
    make_pursuers,
    register_evader,
    register_pursuer,
)
from ._scenario import (
    builtin_scenarios,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
    validate_scenario,
)
from ._simulate import Result, simulate
from ._tournament import Table, TournamentTable, load_suite, tournament

__version__ = "0.1.0"

__all__ = [
    "Circle",
    "EvadeError",
    "EvaderConfig",
    "FieldConfig",
    "FieldSolution",
    "HarmonicField",
    "PoissonField",
    "PolicyContext",
    "Polygon",
    "PursuersConfig",
    "Rectangle",
    "Result",
    "Ring",
    "Scenario",
    "Shape",
    "SimConfig",
    "SolverError",
    "Starts",
    "State",
    "Table",
    "TournamentTable",
    "World",
    "builtin_scenarios",
    "load_scenario",
    "load_suite",
    "make_evader",
    "make_pursuers",
    "register_evader",
    "register_pursuer",
    "scenario_from_dict",
    "scenario_to_dict",
    "scenario_to_toml",
    "simulate",
    "tournament",
    "validate_scenario",
]
