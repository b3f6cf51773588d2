"""The simulator: scenarios as frozen configuration, fixed-step kinematics, results."""

from .config import EvaderConfig, PursuersConfig, Ring, Scenario, SimConfig, Starts
from .output import trajectory_columns, write_trajectory_csv
from .simulate import Result, simulate

__all__ = [
    "EvaderConfig",
    "PursuersConfig",
    "Result",
    "Ring",
    "Scenario",
    "SimConfig",
    "Starts",
    "simulate",
    "trajectory_columns",
    "write_trajectory_csv",
]
