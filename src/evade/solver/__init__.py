"""Solvers of the field's linear system: multigrid-preconditioned CG, set up once.

:func:`multilevel_solver` builds a :class:`MultilevelSolver` (the hierarchy and the factorised
coarsest level); its ``solve(b, x0, tol)`` runs CG preconditioned by one V-cycle, ``update``
refreshes the hierarchy above changed boxes of the fine system, and ``aspreconditioner()``
hands the V-cycle to SciPy's Krylov solvers. :func:`direct_solve` (sparse LU of the same
system) is the reference, ``method="direct"`` of the fields. The stencil and the NumPy
reference kernels (:mod:`evade.solver.reference`) work in any dimension; the compiled kernels
are per dimension (:mod:`evade.solver.nb_plane`, :mod:`evade.solver.nb_space`, with
:mod:`evade.solver.nb_common`), one set chosen per hierarchy by
:func:`evade.solver.levels.kernels`.
"""

from .direct import direct_solve
from .multigrid import (
    MGResult,
    MultilevelSolver,
    VCycle,
    build_hierarchy,
    coarsen_box,
    mg_pcg,
    multilevel_solver,
)

__all__ = [
    "MGResult",
    "MultilevelSolver",
    "VCycle",
    "build_hierarchy",
    "coarsen_box",
    "direct_solve",
    "mg_pcg",
    "multilevel_solver",
]
