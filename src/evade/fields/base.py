"""What the cut-cell fields share: the linear solve, the warm start, the accuracy rule."""

from __future__ import annotations

import math

import numpy as np

from ..core.compiled import HAVE_NUMBA
from ..core.errors import EvadeError
from ..discretization.assembly import CutCellGrid
from ..discretization.stencil import Stencil
from ..solver import direct_solve, multilevel_solver
from .config import Accuracy
from .sampling import extrapolated, sampler
from .solution import FieldSolution

__all__ = ["AccuracyMonitor", "CutCellField", "extrapolated", "pursuer_array"]


class CutCellField(CutCellGrid):
    """A field on a :class:`CutCellGrid`: solves its system (multigrid or direct)."""

    #: iteration cap of the multigrid-CG solver (it raises past it)
    maxiter = 100
    #: use the compiled kernels (False: the NumPy reference path)
    use_numba = HAVE_NUMBA
    #: warm starts extrapolate linearly in time from the last two solutions
    extrapolate = True

    def _solve_linear(
        self, st: Stencil, b: np.ndarray, method: str, tol: float, x0, solver=None, monitor=None
    ):
        tol = float(tol)
        if not (math.isfinite(tol) and 0 < tol < 1):
            raise EvadeError(f"tol: must be a number in (0, 1), got {tol!r}")
        if method == "direct":
            out = direct_solve(st, b, tol=tol)
            return out.x, out.residuals, out.iterations
        if method == "multigrid":
            own = isinstance(x0, FieldSolution)  # the warm start below is a fresh array
            if isinstance(x0, FieldSolution):
                x0 = self.warm_start(x0, st) if x0.field is self else None
            elif x0 is not None:
                x0 = np.asarray(x0, dtype=float)
                if x0.shape != self.shape or not np.all(np.isfinite(x0)):
                    raise EvadeError(f"x0: expected finite cell values of shape {self.shape}")
            if solver is None:
                solver = multilevel_solver(st, use_numba=self.use_numba)
            out = solver.solve(
                b, x0, tol=tol, maxiter=self.maxiter, monitor=monitor, overwrite_x0=own
            )
            return out.x, out.residuals, out.iterations
        raise EvadeError(f"method: unknown solver {method!r} (known: multigrid, direct)")

    def changed_boxes(self) -> list[tuple[slice, ...]] | None:
        """The cell boxes the last system update changed (None: unknown, assume all)."""
        return None

    def warm_start(self, prev: FieldSolution, st) -> np.ndarray:
        """The previous V extended past the free region's edge, 0 where the new system has
        no free cells (``st``: the new :class:`Stencil`, or its active cells as an array).

        Fields that know which boxes changed (:class:`~evade.PoissonField`) extrapolate in
        time and repair only those boxes instead.
        """
        active = st.active > 0 if isinstance(st, Stencil) else np.asarray(st, dtype=bool)
        return np.where(active, prev.extended_values(), 0.0)


class AccuracyMonitor:
    """The :class:`Accuracy` rule as the multigrid's ``monitor``: looks at every iterate.

    ``free`` marks the candidates for N (cells whose centre is free), ``active`` the cells
    with free area; ``points`` (m, d) are where the direction of ∇V must be accurate.
    ``look(x)``, when given, returns ``(N's cell, N, ∇V at the points or None)`` for an
    iterate; else the look of the grid's dimension (:func:`~.sampling.sampler`) is used.
    """

    def __init__(self, grid, active, free, points, accuracy: Accuracy, look=None):
        self.grid = grid
        self.active = active
        self.candidates = free if np.any(free) else active
        d = active.ndim
        self.points = np.zeros((0, d)) if points is None else np.asarray(points, float)
        if look is None:
            look = sampler(d).look(grid, active, self.candidates, self.points)
        self.look = look
        self.accuracy = accuracy
        self._last = None

    def __call__(self, x: np.ndarray, residuals: list[float]) -> bool:
        """True when the iterate ``x`` (after ``len(residuals) − 1`` iterations) is
        accurate enough; called first with the warm start itself."""
        k, N, G = self.look(x)
        last, self._last = self._last, (k, N, G)
        if last is None or len(residuals) < 2 or k != last[0]:
            return False
        rho = min(max(residuals[-1] / max(residuals[-2], 1e-300), 0.1), 0.5)
        factor = rho / (1.0 - rho)
        d = N - last[1]
        # np.linalg.norm of a vector: the square root of its dot product with itself
        if factor * math.sqrt(d.dot(d)) / self.grid.h > self.accuracy.equilibrium:
            return False
        if G is None:
            return True
        if G.shape[1] == 2:
            cross = np.abs(G[:, 0] * last[2][:, 1] - G[:, 1] * last[2][:, 0])
        else:
            cross = np.linalg.norm(np.cross(G, last[2]), axis=1)
        angle = np.degrees(np.arctan2(cross, np.sum(G * last[2], axis=1)))
        return bool(factor * float(np.max(angle)) <= self.accuracy.angle)


def pursuer_array(pursuers, dim: int = 2) -> np.ndarray:
    """Pursuer positions checked at the boundary: an (L, ``dim``) float array (one point, or
    L points flat, may be given as a flat array); (0, ``dim``) when there are none."""
    P = np.asarray(pursuers if pursuers is not None else [], dtype=float)
    if P.size == 0:
        return np.zeros((0, dim))
    if P.ndim == 1 and P.size % dim == 0:
        P = P.reshape(-1, dim)
    if P.ndim != 2 or P.shape[1] != dim:
        raise EvadeError(
            f"pursuers: expected an (L, {dim}) array of positions, got {np.shape(pursuers)}"
        )
    if not np.all(np.isfinite(P)):
        raise EvadeError("pursuers: positions must be finite")
    return P
