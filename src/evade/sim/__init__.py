"""The simulator: scenarios as frozen configuration, fixed-step kinematics, results."""

from .config import EvaderConfig, PursuersConfig, Ring, Scenario, Shell, SimConfig, Starts
from .engine import Engine, StepInfo, policy_context
from .mover import Mover
from .output import trajectory_columns, write_trajectory_csv
from .result import Result
from .simulate import simulate
from .starts import sample_starts

__all__ = [
    "Engine",
    "EvaderConfig",
    "Mover",
    "PursuersConfig",
    "Result",
    "Ring",
    "Scenario",
    "Shell",
    "SimConfig",
    "Starts",
    "StepInfo",
    "policy_context",
    "sample_starts",
    "simulate",
    "trajectory_columns",
    "write_trajectory_csv",
]
