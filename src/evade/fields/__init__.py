"""Fields: the Poisson evasion field, the harmonic baseline and their solutions."""

from .config import FieldConfig
from .harmonic import HarmonicField
from .poisson import PoissonField
from .solution import FieldGrid, FieldSolution

__all__ = ["FieldConfig", "FieldGrid", "FieldSolution", "HarmonicField", "PoissonField"]
