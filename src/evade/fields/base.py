"""What both cut-cell fields share: the linear solve and the warm start."""

from __future__ import annotations

import math

import numpy as np

from ..core.compiled import HAVE_NUMBA
from ..core.errors import EvadeError
from ..discretization.assembly import CutCellGrid
from ..discretization.stencil import Stencil
from ..solver import direct_solve, mg_pcg
from .solution import FieldSolution, extend

__all__ = ["CutCellField", "pursuer_array"]

# layers of extrapolation that fill the cells a moving disc uncovers, for a warm start
_WARM_LAYERS = 8


class CutCellField(CutCellGrid):
    """A field on a :class:`CutCellGrid`: solves its system (multigrid or direct)."""

    #: iteration cap of the multigrid-CG solver (it raises past it)
    maxiter = 100
    #: use the compiled kernels (False: the NumPy reference path)
    use_numba = HAVE_NUMBA

    def _solve_linear(self, st: Stencil, b: np.ndarray, method: str, tol: float, x0, solver=None):
        tol = float(tol)
        if not (math.isfinite(tol) and 0 < tol < 1):
            raise EvadeError(f"tol: must be a number in (0, 1), got {tol!r}")
        if method == "direct":
            out = direct_solve(st, b, tol=tol)
            return out.x, out.residuals, out.iterations
        if method == "multigrid":
            if isinstance(x0, FieldSolution):
                x0 = self._warm_start(x0, st) if x0.field is self else None
            elif x0 is not None:
                x0 = np.asarray(x0, dtype=float)
                if x0.shape != self.shape or not np.all(np.isfinite(x0)):
                    raise EvadeError(f"x0: expected finite cell values of shape {self.shape}")
            if solver is None:
                out = mg_pcg(st, b, x0, tol=tol, maxiter=self.maxiter, use_numba=self.use_numba)
            else:
                out = solver.solve(b, x0, tol=tol, maxiter=self.maxiter)
            return out.x, out.residuals, out.iterations
        raise EvadeError(f"method: unknown solver {method!r} (known: multigrid, direct)")

    def changed_boxes(self) -> list[tuple[slice, slice]] | None:
        """The cell boxes the last system update changed (None: unknown, assume all)."""
        return None

    def _warm_start(self, prev: FieldSolution, st: Stencil) -> np.ndarray:
        """The previous V, with the cells a disc has just uncovered filled by extrapolation.

        Only the boxes around the discs can hold such cells, so only they are extended.
        """
        x = np.where(prev.active, prev.V, 0.0)
        boxes = self.changed_boxes()
        if boxes is None:  # no incremental workspace: extend everywhere
            return np.where(st.active > 0, prev.extended_values(), 0.0)
        m = _WARM_LAYERS
        for cj, ci in boxes:
            wj = slice(max(cj.start - m, 0), min(cj.stop + m, self.ny))
            wi = slice(max(ci.start - m, 0), min(ci.stop + m, self.nx))
            new = (st.active[wj, wi] > 0) & ~prev.active[wj, wi]
            if np.any(new):
                E = extend(prev.V[wj, wi], m)
                x[wj, wi] = np.where(new, E, x[wj, wi])
        return x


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
