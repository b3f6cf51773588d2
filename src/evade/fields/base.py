"""What both cut-cell fields share: the linear solve and the warm start."""

from __future__ import annotations

import math

import numpy as np

from ..core.compiled import HAVE_NUMBA
from ..core.errors import EvadeError
from ..discretization.assembly import CutCellGrid
from ..discretization.stencil import Stencil
from ..solver import direct_solve, multilevel_solver
from .config import Accuracy
from .sampling import PLANE, WARM_LAYERS, extend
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

    def changed_boxes(self) -> list[tuple[slice, slice]] | None:
        """The cell boxes the last system update changed (None: unknown, assume all)."""
        return None

    def warm_start(self, prev: FieldSolution, st: Stencil) -> np.ndarray:
        """The previous V, extrapolated in time, with the cells a disc has just uncovered
        filled by extrapolation in space.

        In time: where ``prev`` was itself warm-started (``prev.prior``) and
        :attr:`extrapolate` is on, ``2·V − V_prior`` in the cells free in both (the discs
        move smoothly, so this start is an order closer). In space: only the boxes around
        the discs can hold uncovered cells, so only they are extended.
        """
        if self.extrapolate and prev.prior is not None:
            x = extrapolated(prev.V, prev.prior, self.use_numba)
        else:
            x = np.where(prev.active, prev.V, 0.0)
        boxes = self.changed_boxes()
        if boxes is None:  # no incremental workspace: extend everywhere
            return np.where(st.active > 0, prev.extended_values(), 0.0)
        m = WARM_LAYERS
        if self.use_numba and st.ndim == 2:
            from .nb_plane import nb_fill_uncovered

            if boxes:
                cells = np.array([(cj.start, cj.stop, ci.start, ci.stop) for cj, ci in boxes])
                nb_fill_uncovered(x, prev.V, st.active > 0, prev.active, cells, m)
            return x
        for cj, ci in boxes:
            wj = slice(max(cj.start - m, 0), min(cj.stop + m, self.ny))
            wi = slice(max(ci.start - m, 0), min(ci.stop + m, self.nx))
            new = (st.active[wj, wi] > 0) & ~prev.active[wj, wi]
            if np.any(new):
                E = extend(prev.V[wj, wi], m)
                x[wj, wi] = np.where(new, E, x[wj, wi])
        return x


class AccuracyMonitor:
    """The :class:`Accuracy` rule as the multigrid's ``monitor``: looks at every iterate.

    ``free`` marks the candidates for N (cells whose centre is free), ``active`` the cells
    with free area; ``points`` (m, d) are where the direction of ∇V must be accurate.
    ``look(x)``, when given, returns ``(N's cell, N, ∇V at the points or None)`` for an
    iterate (the 3-D field's); else the planar sampler's look is used.
    """

    def __init__(self, grid, active, free, points, accuracy: Accuracy, look=None):
        self.grid = grid
        self.active = active
        self.candidates = free if np.any(free) else active
        self.points = np.zeros((0, 2)) if points is None else np.asarray(points, float)
        if look is None:
            look = PLANE.look(grid, active, self.candidates, self.points)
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
        if factor * float(np.linalg.norm(N - last[1])) / self.grid.h > self.accuracy.equilibrium:
            return False
        if G is None:
            return True
        if G.shape[1] == 2:
            cross = np.abs(G[:, 0] * last[2][:, 1] - G[:, 1] * last[2][:, 0])
        else:
            cross = np.linalg.norm(np.cross(G, last[2]), axis=1)
        angle = np.degrees(np.arctan2(cross, np.sum(G * last[2], axis=1)))
        return bool(factor * float(np.max(angle)) <= self.accuracy.angle)


def extrapolated(V: np.ndarray, prior: np.ndarray, use_numba: bool) -> np.ndarray:
    """``2·V − prior`` where both are known (not NaN), ``V`` where only it is, else 0."""
    if use_numba:
        from .nb_plane import nb_extrapolate

        out = np.empty_like(V)
        nb_extrapolate(V, prior, out)
        return out
    known = np.isfinite(V)
    return np.where(known & np.isfinite(prior), 2.0 * V - prior, np.where(known, V, 0.0))


def pursuer_array(pursuers) -> np.ndarray:
    P = np.asarray(pursuers if pursuers is not None else [], dtype=float)
    if P.size == 0:
        return np.zeros((0, 2))
    P = P.reshape(-1, 2) if P.ndim == 1 else P
    if P.ndim != 2 or P.shape[1] != 2:
        raise EvadeError(f"pursuers: expected an (L, 2) array of positions, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise EvadeError("pursuers: positions must be finite")
    return P
