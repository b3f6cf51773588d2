"""Discretization: the cut-cell finite-volume system of a field on a Cartesian grid."""

from .assembly import MIN_RADIUS_CELLS, CutCellGrid, Discs, check_resolved
from .stencil import Stencil, axis_slice, stencil_matrix

__all__ = [
    "MIN_RADIUS_CELLS",
    "CutCellGrid",
    "Discs",
    "Stencil",
    "axis_slice",
    "check_resolved",
    "stencil_matrix",
]
