"""The reference solve: SciPy's sparse LU on the very same system as the multigrid's."""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from ..core.errors import SolverError
from ..discretization.stencil import Stencil, stencil_matrix
from .multigrid import MGResult

__all__ = ["direct_solve"]


def direct_solve(st: Stencil, b: np.ndarray, *, tol: float = 1e-10) -> MGResult:
    """Solve ``A x = b`` by sparse LU; raise :class:`SolverError` if the relative residual
    ``|b − A x| / |b|`` exceeds ``max(tol, 1e-10)`` or ``x`` is not finite.

    Examples
    --------
    >>> import numpy as np
    >>> from evade.discretization import Stencil
    >>> wx = np.array([[0.0, 1.0, 0.0]]); wy = np.zeros((2, 2))
    >>> st = Stencil.planar(np.array([[2.0, 2.0]]), wx, wy, np.ones((1, 2), np.uint8))
    >>> direct_solve(st, np.array([[1.0, 1.0]])).x.tolist()
    [[1.0, 1.0]]
    """
    A = stencil_matrix(st)
    x = spla.spsolve(A.tocsc(), b.ravel())
    bn = float(np.linalg.norm(b)) or 1.0
    res = float(np.linalg.norm(b.ravel() - A @ x)) / bn
    if not np.all(np.isfinite(x)) or res > max(tol, 1e-10):
        raise SolverError(f"direct solve failed: relative residual {res:.3g}")
    return MGResult(x.reshape(st.shape), [res], 1)
