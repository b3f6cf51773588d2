"""evade: evasive navigation among intelligent pursuers with a Poisson potential field.

The public API is re-exported here. The package is layered (docs/architecture.md):
core → geometry → discretization → solver → fields → policies → sim → scenarios → viz →
tournament, bench, testing → cli; each layer imports only the layers below it.
"""

from .core.errors import EvadeError, SolverError
from .core.version import __version__ as __version__
from .fields import (
    Accuracy,
    FieldBatch,
    FieldConfig,
    FieldSolution,
    HarmonicField,
    ModifiedHarmonicField,
    PoissonField,
)
from .geometry import (
    Box,
    Circle,
    Cylinder,
    OccupancyGrid,
    Polygon,
    Rectangle,
    Shape,
    Sphere,
    World,
    team_shape,
)
from .policies import (
    Policy,
    PolicyContext,
    Preset,
    State,
    make_evader,
    make_pursuers,
    register_evader,
    register_pursuer,
)
from .scenarios import (
    builtin_scenarios,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
    validate_scenario,
)
from .sim import (
    Engine,
    EvaderConfig,
    PursuersConfig,
    Result,
    Ring,
    Scenario,
    Shell,
    SimConfig,
    Starts,
    simulate,
)
from .tournament import Table, TournamentTable, load_suite, tournament

__all__ = [
    "Accuracy",
    "Box",
    "Circle",
    "Cylinder",
    "Engine",
    "EvadeError",
    "EvaderConfig",
    "FieldBatch",
    "FieldConfig",
    "FieldSolution",
    "HarmonicField",
    "ModifiedHarmonicField",
    "OccupancyGrid",
    "PoissonField",
    "Policy",
    "PolicyContext",
    "Polygon",
    "Preset",
    "PursuersConfig",
    "Rectangle",
    "Result",
    "Ring",
    "Scenario",
    "Shape",
    "Shell",
    "SimConfig",
    "SolverError",
    "Sphere",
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
    "team_shape",
    "tournament",
    "validate_scenario",
]

# Gymnasium ids evade/Evade-v0 and evade/Pursue-v0 (and PettingZoo's registry entry), when
# the `rl` extra is installed; the environments themselves load only when one is made
from .envs import register_envs as _register_envs

_register_envs()
