"""Fields: the Poisson evasion field, the harmonic baseline and their solutions."""

from .batch import FieldBatch
from .config import Accuracy, FieldConfig
from .harmonic import HarmonicField
from .modified_hpf import ModifiedHarmonicField, ModifiedHarmonicSolution
from .poisson import PoissonField
from .solution import FieldGrid, FieldSolution

__all__ = [
    "Accuracy",
    "FieldBatch",
    "FieldConfig",
    "FieldGrid",
    "FieldSolution",
    "HarmonicField",
    "ModifiedHarmonicField",
    "ModifiedHarmonicSolution",
    "PoissonField",
]
