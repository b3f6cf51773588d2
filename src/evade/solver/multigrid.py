"""Geometric multigrid for the cut-cell system, used as the preconditioner of CG.

The system is the five-point finite-volume operator of docs/model.md §4 stored as arrays: ``diag``
(ny, nx), ``wx`` (ny, nx+1) the couplings across vertical faces and ``wy`` (ny+1, nx) across
horizontal ones (``A x = diag·x − Σ w·x_neighbour``). Unused cells have ``diag = 1`` and no
couplings.

Coarse levels merge 2×2 cells and are built from the fine level's own coefficients, so they
see the obstacles and the pursuer discs exactly as the fine grid does: a coarse face is open
by the mean of the two fine faces it covers (the finite-volume coefficient on a face twice as
long, over a distance twice as long), and a coarse cell's Robin term is the sum of its
children's, since boundary lengths add. Transfers are piecewise constant (sum down, copy up),
the smoother is red-black Gauss–Seidel, ordered red-black before the coarse correction and
black-red after, so that the V-cycle is a symmetric preconditioner and CG may use it.

The kernels are compiled with Numba when it is installed (cached on disk, so a second process
does not compile again) and fall back to NumPy otherwise; the NumPy versions double as the
slow reference the tests compare against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..core.compiled import HAVE_NUMBA
from ..core.errors import SolverError
from ..discretization.stencil import Stencil

__all__ = [
    "MGResult",
    "MultilevelSolver",
    "VCycle",
    "build_hierarchy",
    "coarsen_box",
    "mg_pcg",
    "multilevel_solver",
]

# coarsen until a level is about this small, then solve it densely
_COARSEST = 64
#: the fixed cost of updating one box of a level, in cells of kernel work (measured: a box
#: costs about as much as coarsening this many cells of a whole level)
BOX_OVERHEAD = 3000


# ---------------------------------------------------------------------------------------
# reference kernels (NumPy)


def np_matvec(x, diag, wx, wy):
    y = diag * x
    y[:, 1:] -= wx[:, 1:-1] * x[:, :-1]
    y[:, :-1] -= wx[:, 1:-1] * x[:, 1:]
    y[1:, :] -= wy[1:-1, :] * x[:-1, :]
    y[:-1, :] -= wy[1:-1, :] * x[1:, :]
    return y


def np_matvec_dot(p, diag, wx, wy, Ap):
    Ap[...] = np_matvec(p, diag, wx, wy)
    return float(np.vdot(p, Ap))


def np_cg_step(x, r, p, Ap, alpha):
    x += alpha * p
    r -= alpha * Ap
    return float(np.vdot(r, r))


def np_direction(p, z, beta):
    p *= beta
    p += z


def np_residual(x, b, diag, wx, wy, r):
    r[...] = b - np_matvec(x, diag, wx, wy)


def np_rbgs(x, b, diag, wx, wy, color):
    ny, nx = x.shape
    J, I = np.indices((ny, nx))
    mask = (J + I) % 2 == color
    s = b.copy()
    s[:, 1:] += wx[:, 1:-1] * x[:, :-1]
    s[:, :-1] += wx[:, 1:-1] * x[:, 1:]
    s[1:, :] += wy[1:-1, :] * x[:-1, :]
    s[:-1, :] += wy[1:-1, :] * x[1:, :]
    x[mask] = (s / diag)[mask]


def np_restrict(r, rc):
    rc[...] = 0.0
    for a in (0, 1):
        for c in (0, 1):
            part = r[a::2, c::2]
            rc[: part.shape[0], : part.shape[1]] += part


def np_prolong_add(x, ec, active):
    ny, nx = x.shape
    x += np.repeat(np.repeat(ec, 2, axis=0), 2, axis=1)[:ny, :nx] * active


def _pair_sum(f: np.ndarray, axis: int, n: int) -> np.ndarray:
    """Sum neighbouring pairs along ``axis`` (a lone last entry is kept), giving ``n``."""
    out_shape = list(f.shape)
    out_shape[axis] = n
    out = np.zeros(out_shape)
    even = f.take(np.arange(0, f.shape[axis], 2), axis=axis)
    odd = f.take(np.arange(1, f.shape[axis], 2), axis=axis)
    out += even
    sl = [slice(None)] * f.ndim
    sl[axis] = slice(0, odd.shape[axis])
    out[tuple(sl)] += odd
    return out


def np_coarsen(diag, wx, wy, active, dc, wxc, wyc, ac):
    nyc, nxc = dc.shape
    act = active.astype(bool)
    robin = np.where(act, diag - (wx[:, :-1] + wx[:, 1:] + wy[:-1, :] + wy[1:, :]), 0.0)
    rc = np.zeros((nyc, nxc))
    np_restrict(robin, rc)
    cnt = np.zeros((nyc, nxc))
    np_restrict(act.astype(float), cnt)
    # interior coarse faces lie on the even fine faces 2, 4, ..., 2(n_c − 1)
    wxc[...] = 0.0
    wxc[:, 1:nxc] = 0.5 * _pair_sum(wx[:, 2 : 2 * nxc - 1 : 2], 0, nyc)
    wyc[...] = 0.0
    wyc[1:nyc, :] = 0.5 * _pair_sum(wy[2 : 2 * nyc - 1 : 2, :], 1, nxc)
    ac[...] = (cnt > 0).astype(np.uint8)
    faces = wxc[:, :-1] + wxc[:, 1:] + wyc[:-1, :] + wyc[1:, :]
    dc[...] = np.where(ac > 0, faces + rc, 1.0)


def _kernels(use_numba: bool):
    if use_numba and HAVE_NUMBA:
        from .kernels import (
            nb_cg_step,
            nb_coarsen,
            nb_direction,
            nb_dot,
            nb_matvec,
            nb_matvec_dot,
            nb_prolong_add,
            nb_rbgs,
            nb_residual,
            nb_restrict,
        )

        def matvec(x, diag, wx, wy):
            y = np.empty_like(x)
            nb_matvec(x, diag, wx, wy, y)
            return y

        return dict(
            matvec=matvec,
            matvec_dot=nb_matvec_dot,
            cg_step=nb_cg_step,
            direction=nb_direction,
            dot=nb_dot,
            residual=nb_residual,
            rbgs=nb_rbgs,
            restrict=nb_restrict,
            prolong_add=nb_prolong_add,
            coarsen=nb_coarsen,
        )
    return dict(
        matvec=np_matvec,
        matvec_dot=np_matvec_dot,
        cg_step=np_cg_step,
        direction=np_direction,
        dot=lambda a, b: float(np.vdot(a, b)),
        residual=np_residual,
        rbgs=np_rbgs,
        restrict=np_restrict,
        prolong_add=np_prolong_add,
        coarsen=np_coarsen,
    )


def _coarse_like(f: Stencil) -> Stencil:
    ny, nx = f.shape
    nyc, nxc = (ny + 1) // 2, (nx + 1) // 2
    return Stencil(
        np.empty((nyc, nxc)),
        np.empty((nyc, nxc + 1)),
        np.empty((nyc + 1, nxc)),
        np.empty((nyc, nxc), dtype=np.uint8),
    )


def build_hierarchy(fine: Stencil, use_numba: bool = True) -> list[Stencil]:
    """Coarse levels of ``fine`` down to about :data:`_COARSEST` cells."""
    k = _kernels(use_numba)
    levels = [fine]
    while levels[-1].diag.size > _COARSEST and min(levels[-1].shape) > 2:
        f = levels[-1]
        c = _coarse_like(f)
        k["coarsen"](f.diag, f.wx, f.wy, f.active, c.diag, c.wx, c.wy, c.active)
        levels.append(c)
    return levels


def _bounds(box) -> tuple[int, int, int, int]:
    cj, ci = box
    return (int(cj.start), int(cj.stop), int(ci.start), int(ci.stop))


def _merge(boxes: list[tuple[int, int, int, int]]) -> list[tuple[int, int, int, int]]:
    """Boxes ``(j0, j1, i0, i1)`` with every overlapping or touching pair replaced by their
    bounding box (repeated until none overlap), so that no cell is coarsened twice."""
    out = [b for b in boxes if b[0] < b[1] and b[2] < b[3]]
    merged = True
    while merged:
        merged = False
        for a in range(len(out)):
            for b in range(a + 1, len(out)):
                p, q = out[a], out[b]
                if p[0] <= q[1] and q[0] <= p[1] and p[2] <= q[3] and q[2] <= p[3]:
                    out[a] = (min(p[0], q[0]), max(p[1], q[1]), min(p[2], q[2]), max(p[3], q[3]))
                    del out[b]
                    merged = True
                    break
            if merged:
                break
    return out


def coarsen_box(f: Stencil, c: Stencil, J0: int, J1: int, I0: int, I1: int, kernels) -> None:
    """Recompute the coarse cells ``[J0:J1, I0:I1]`` of ``c`` (and the faces between and
    around them) from the fine level ``f``, exactly as :func:`build_hierarchy` would.

    The kernel runs on a block one coarse cell wider on every side (so that the faces on the
    box's edge are interior faces of the block), and only the box is written back.
    """
    nyc, nxc = c.shape
    ny, nx = f.shape
    a0, a1 = max(J0 - 1, 0), min(J1 + 1, nyc)
    b0, b1 = max(I0 - 1, 0), min(I1 + 1, nxc)
    fj = slice(2 * a0, min(2 * a1, ny))
    fi = slice(2 * b0, min(2 * b1, nx))
    sub = Stencil(
        np.ascontiguousarray(f.diag[fj, fi]),
        np.ascontiguousarray(f.wx[fj, fi.start : fi.stop + 1]),
        np.ascontiguousarray(f.wy[fj.start : fj.stop + 1, fi]),
        np.ascontiguousarray(f.active[fj, fi]),
    )
    out = _coarse_like(sub)
    kernels["coarsen"](sub.diag, sub.wx, sub.wy, sub.active, out.diag, out.wx, out.wy, out.active)
    # write back the box; its outer faces only where they are interior to the block (or are
    # the domain's own edge, where the block's zero is right)
    lj, li = slice(J0 - a0, J1 - a0), slice(I0 - b0, I1 - b0)
    c.diag[J0:J1, I0:I1] = out.diag[lj, li]
    c.active[J0:J1, I0:I1] = out.active[lj, li]
    c.wx[J0:J1, I0 : I1 + 1] = out.wx[lj, I0 - b0 : I1 - b0 + 1]
    c.wy[J0 : J1 + 1, I0:I1] = out.wy[J0 - a0 : J1 - a0 + 1, li]


def dense_matrix(lvl: Stencil) -> np.ndarray:
    ny, nx = lvl.shape
    n = ny * nx
    A = np.diag(lvl.diag.ravel())
    idx = np.arange(n).reshape(ny, nx)
    a, b = idx[:, :-1].ravel(), idx[:, 1:].ravel()
    w = lvl.wx[:, 1:-1].ravel()
    A[a, b] -= w
    A[b, a] -= w
    a, b = idx[:-1, :].ravel(), idx[1:, :].ravel()
    w = lvl.wy[1:-1, :].ravel()
    A[a, b] -= w
    A[b, a] -= w
    return A


class VCycle:
    """A symmetric V(ν, ν) cycle on a hierarchy: the preconditioner ``z ≈ A⁻¹ r``."""

    def __init__(self, levels: list[Stencil], nu: int = 1, use_numba: bool = True):
        self.levels = levels
        self.nu = nu
        self.k = _kernels(use_numba)
        self.factorize()
        self._x = [np.zeros(lv.shape) for lv in levels]
        self._b = [np.zeros(lv.shape) for lv in levels]
        self._r = [np.zeros(lv.shape) for lv in levels]

    def factorize(self) -> None:
        """(Re)factorise the coarsest level (after its coefficients changed)."""
        try:
            self._chol = sla.cho_factor(dense_matrix(self.levels[-1]))
        except np.linalg.LinAlgError:
            raise SolverError("multigrid: the coarsest level is not positive definite") from None

    def __call__(self, r: np.ndarray) -> np.ndarray:
        """Apply the cycle to ``r``; the returned array is reused by the next call."""
        self._b[0][...] = r
        self._cycle(0)
        return self._x[0]

    def _cycle(self, level: int) -> None:
        lv = self.levels[level]
        x, b = self._x[level], self._b[level]
        if level == len(self.levels) - 1:
            x[...] = sla.cho_solve(self._chol, b.ravel(), check_finite=False).reshape(x.shape)
            return
        k = self.k
        x[...] = 0.0
        for _ in range(self.nu):
            k["rbgs"](x, b, lv.diag, lv.wx, lv.wy, 0)
            k["rbgs"](x, b, lv.diag, lv.wx, lv.wy, 1)
        r = self._r[level]
        k["residual"](x, b, lv.diag, lv.wx, lv.wy, r)
        k["restrict"](r, self._b[level + 1])
        self._cycle(level + 1)
        k["prolong_add"](x, self._x[level + 1], lv.active)
        for _ in range(self.nu):
            k["rbgs"](x, b, lv.diag, lv.wx, lv.wy, 1)
            k["rbgs"](x, b, lv.diag, lv.wx, lv.wy, 0)


@dataclass(frozen=True)
class MGResult:
    x: np.ndarray
    residuals: list[float]
    iterations: int


class MultilevelSolver:
    """Set up once, solve many times: a multigrid hierarchy and its preconditioned CG.

    Built by :func:`multilevel_solver` (the set-up: coarse levels from the fine
    coefficients, the coarsest level factorised). The fine :class:`Stencil`'s arrays may be
    patched in place between solves (the field does so around the moving discs); then
    :meth:`update` with the changed cell boxes recomputes only the coarse cells above them
    and refactors the small coarsest level, which gives the very hierarchy a fresh set-up
    would.

    Attributes
    ----------
    levels : list of Stencil
        ``levels[0]`` is the fine system; each next level merges 2×2 cells.

    Examples
    --------
    >>> import numpy as np
    >>> from evade.discretization import Stencil
    >>> n = 16
    >>> wx = np.ones((n, n + 1)); wx[:, [0, -1]] = 0
    >>> wy = np.ones((n + 1, n)); wy[[0, -1], :] = 0
    >>> diag = wx[:, :-1] + wx[:, 1:] + wy[:-1, :] + wy[1:, :] + 0.1
    >>> ml = multilevel_solver(Stencil(diag, wx, wy, np.ones((n, n), np.uint8)))
    >>> out = ml.solve(np.ones((n, n)), tol=1e-10)
    >>> bool(out.residuals[-1] <= 1e-10), len(ml.levels)
    (True, 2)
    """

    def __init__(self, levels: list[Stencil], nu: int = 2, use_numba: bool = True):
        self.levels = levels
        self.nu = int(nu)
        self.use_numba = bool(use_numba)
        self._k = _kernels(use_numba)
        self._cycle = VCycle(levels, nu=self.nu, use_numba=use_numba)
        #: cells' worth of work one box update costs; past the level's size a level is redone
        #: whole (0: always box by box)
        self.box_overhead = BOX_OVERHEAD

    @property
    def fine(self) -> Stencil:
        return self.levels[0]

    def update(self, boxes=None) -> None:
        """Bring the coarse levels up to date with the fine level's coefficients.

        ``boxes`` lists the fine cell boxes ``(slice_y, slice_x)`` whose coefficients (their
        diagonal, activity, or any face of theirs) changed since the set-up or the last
        update; ``None`` recomputes every level.
        """
        k = self._k
        cur = None if boxes is None else _merge([_bounds(b) for b in boxes])
        for f, c in zip(self.levels[:-1], self.levels[1:], strict=True):
            if cur is not None and not cur:
                return  # nothing changed from here down (the coarsest level included)
            if cur is not None:
                # a box costs a kernel call (about BOX_OVERHEAD cells' worth of work) plus its
                # cells; past the cost of the whole level, redo the level (and those below)
                cost = sum((j1 - j0) * (i1 - i0) for j0, j1, i0, i1 in cur)
                if cost + self.box_overhead * len(cur) >= f.diag.size:
                    cur = None
            if cur is None:
                k["coarsen"](f.diag, f.wx, f.wy, f.active, c.diag, c.wx, c.wy, c.active)
                continue
            # a fine box [j0, j1) covers the coarse cells [j0 // 2, ceil(j1 / 2))
            nyc, nxc = c.shape
            nxt = []
            for j0, j1, i0, i1 in cur:
                J0, J1 = max(j0 // 2, 0), min((j1 + 1) // 2, nyc)
                I0, I1 = max(i0 // 2, 0), min((i1 + 1) // 2, nxc)
                if J0 < J1 and I0 < I1:
                    coarsen_box(f, c, J0, J1, I0, I1, k)
                    nxt.append((J0, J1, I0, I1))
            cur = _merge(nxt)
        self._cycle.factorize()

    def cycle(self, r: np.ndarray) -> np.ndarray:
        """One symmetric V-cycle applied to ``r`` (``≈ A⁻¹ r``); the array is reused."""
        return self._cycle(r)

    def aspreconditioner(self):
        """The V-cycle as a SciPy ``LinearOperator`` on flat vectors (for scipy's Krylov
        solvers)."""
        from scipy.sparse.linalg import LinearOperator

        shape = self.fine.shape
        n = shape[0] * shape[1]
        return LinearOperator(
            (n, n), matvec=lambda r: self.cycle(np.reshape(r, shape)).ravel().copy()
        )

    def solve(
        self, b: np.ndarray, x0: np.ndarray | None = None, *, tol: float = 1e-8, maxiter: int = 100
    ) -> MGResult:
        """Solve ``A x = b`` by CG preconditioned with one V-cycle per iteration.

        Stops when ``|b − A x| / |b| ≤ tol`` (confirmed on the true residual); raises
        :class:`SolverError` when ``maxiter`` iterations do not get there or the iteration
        breaks down.
        """
        return _pcg(self.fine, self._cycle, self._k, b, x0, tol, maxiter)


def multilevel_solver(fine: Stencil, nu: int = 2, use_numba: bool = True) -> MultilevelSolver:
    """The set-up: the hierarchy of ``fine`` and the factorised coarsest level."""
    return MultilevelSolver(build_hierarchy(fine, use_numba), nu=nu, use_numba=use_numba)


def mg_pcg(
    fine: Stencil,
    b: np.ndarray,
    x0: np.ndarray | None = None,
    *,
    tol: float = 1e-8,
    maxiter: int = 100,
    nu: int = 2,
    use_numba: bool = True,
) -> MGResult:
    """Solve ``A x = b`` by CG preconditioned with one multigrid V-cycle per iteration.

    Stops when ``|b − A x| / |b| ≤ tol``; raises :class:`SolverError` when ``maxiter``
    iterations do not get there or the iteration breaks down.
    """
    return multilevel_solver(fine, nu=nu, use_numba=use_numba).solve(
        b, x0, tol=tol, maxiter=maxiter
    )


def _pcg(fine: Stencil, M, k, b, x0, tol: float, maxiter: int) -> MGResult:
    x = np.zeros(fine.shape) if x0 is None else np.array(x0, dtype=float).reshape(fine.shape)
    x *= fine.active  # unused cells are exactly zero
    bn = math.sqrt(k["dot"](b, b)) or 1.0
    r = np.empty_like(x)
    k["residual"](x, b, fine.diag, fine.wx, fine.wy, r)
    hist = [math.sqrt(k["dot"](r, r)) / bn]
    if hist[-1] <= tol:
        return MGResult(x, hist, 0)
    p = M(r).copy()
    rz = k["dot"](r, p)
    Ap = np.empty_like(x)
    for it in range(1, maxiter + 1):
        pAp = k["matvec_dot"](p, fine.diag, fine.wx, fine.wy, Ap)
        if not (pAp > 0 and math.isfinite(pAp)):
            raise SolverError(f"multigrid-CG broke down at iteration {it} (pᵀAp = {pAp:.3g})")
        rr = k["cg_step"](x, r, p, Ap, rz / pAp)
        hist.append(math.sqrt(rr) / bn)
        if hist[-1] <= tol:
            # confirm with the true residual (guards against drift of the recurrence)
            k["residual"](x, b, fine.diag, fine.wx, fine.wy, r)
            true = math.sqrt(k["dot"](r, r)) / bn
            if true <= tol:
                hist[-1] = true
                return MGResult(x, hist, it)
        z = M(r)
        rz_new = k["dot"](r, z)
        k["direction"](p, z, rz_new / rz)
        rz = rz_new
    raise SolverError(
        f"multigrid-CG did not reach tol={tol:g} in {maxiter} iterations "
        f"(relative residual {hist[-1]:.3g})"
    )
