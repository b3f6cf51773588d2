"""Discretization: the cut-cell finite-volume system of a field on a Cartesian grid."""

from .assembly import MIN_RADIUS_CELLS, CutCellGrid, Discs
from .stencil import Stencil, stencil_matrix

__all__ = ["MIN_RADIUS_CELLS", "CutCellGrid", "Discs", "Stencil", "stencil_matrix"]
