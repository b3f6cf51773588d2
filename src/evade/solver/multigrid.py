"""Geometric multigrid for the cut-cell system, used as the preconditioner of CG.

The system is the (2d + 1)-point finite-volume operator of docs/model.md §4 stored as arrays
(:class:`~evade.discretization.Stencil`): ``diag`` and one array of face couplings per axis,
e.g. in 2-D ``wx`` (ny, nx+1) across vertical faces and ``wy`` (ny+1, nx) across horizontal
ones (``A x = diag·x − Σ w·x_neighbour``). Unused cells have ``diag = 1`` and no couplings.

Coarse levels merge 2×2 cells (2^d in d dimensions) and are built from the fine level's own
coefficients, so they see the obstacles and the pursuer discs exactly as the fine grid does:
a coarse face is open by half the sum of the fine faces it covers (the finite-volume
coefficient on a face twice as long, over a distance twice as long), and a coarse cell's
Robin term is the sum of its children's, since boundary lengths add. Transfers are
piecewise constant (sum down, copy up), the smoother is red-black Gauss–Seidel, ordered
red-black before the coarse correction and black-red after, so that the V-cycle is a
symmetric preconditioner and CG may use it.

The kernels are compiled with Numba when it is installed (cached on disk, so a second
process does not compile again) and fall back to NumPy otherwise; the NumPy versions
(:mod:`evade.solver.reference`), written for any dimension, double as the slow reference the
tests compare against. The kernel set is chosen once per hierarchy from a table by dimension
(:func:`~evade.solver.levels.kernels`), and the cycle and CG read its capabilities
(``whole_cycle``, ``uses_inv``, ``coarsen_box``) rather than the dimension.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..core.compiled import HAVE_NUMBA as HAVE_NUMBA
from ..core.errors import SolverError
from ..discretization.stencil import Stencil as Stencil
from .levels import CompiledKernels, kernels
from .reference import Box, LevelOps, NumpyKernels, _coarse_like, _hi, _interior, _lo, coarsen_box
from .reference import _pair_sum as _pair_sum
from .reference import np_coarsen as np_coarsen
from .reference import np_matvec as np_matvec
from .reference import np_prolong_add as np_prolong_add
from .reference import np_rbgs as np_rbgs
from .reference import np_residual as np_residual
from .reference import np_restrict as np_restrict

__all__ = [
    "MGResult",
    "MultilevelSolver",
    "NumbaKernels",
    "NumpyKernels",
    "VCycle",
    "build_hierarchy",
    "coarsen_box",
    "dense_matrix",
    "kernels",
    "mg_pcg",
    "multilevel_solver",
]

# coarsen until a level is about this small, then solve it densely
_COARSEST = 64
#: the fixed cost of updating one box of a level, in cells of kernel work (measured here: a
#: box through the NumPy-level path costs about 17 µs, as much as coarsening 8,000 cells of
#: a whole level; the compiled in-place kernel about 1 µs, 500 cells)
BOX_OVERHEAD = 8000
BOX_OVERHEAD_COMPILED = 500

#: the former name of the compiled kernel set's base (re-exported)
NumbaKernels = CompiledKernels


def build_hierarchy(fine: Stencil, use_numba: bool = True) -> list[Stencil]:
    """Coarse levels of ``fine`` down to about :data:`_COARSEST` cells."""
    k = kernels(use_numba, fine.ndim)
    levels = [fine]
    while levels[-1].diag.size > _COARSEST and min(levels[-1].shape) > 2:
        f = levels[-1]
        c = _coarse_like(f)
        k.coarsen(f, c)
        levels.append(c)
    return levels


def _bounds(box) -> Box:
    return tuple((int(s.start), int(s.stop)) for s in box)


def _widen(box: Box, shape: tuple[int, ...]) -> Box:
    """``box`` one cell larger on every side (clipped to the grid)."""
    return tuple((max(lo - 1, 0), min(hi + 1, n)) for (lo, hi), n in zip(box, shape, strict=True))


def merge_boxes(boxes: list[Box]) -> list[Box]:
    """Boxes with each one that overlaps or touches an earlier (merged) box folded into that
    box's bounding box: one greedy pass. Overlaps that remain cost work, not correctness
    (coarsening a cell twice gives the same values)."""
    out: list[list[list[int]]] = []
    for box in boxes:
        if any(lo >= hi for lo, hi in box):
            continue
        for m in out:
            if all(a0 <= b1 and b0 <= a1 for (a0, a1), (b0, b1) in zip(m, box, strict=True)):
                for axis, (lo, hi) in enumerate(box):
                    m[axis][0] = min(m[axis][0], lo)
                    m[axis][1] = max(m[axis][1], hi)
                break
        else:
            out.append([[lo, hi] for lo, hi in box])
    return [tuple((lo, hi) for lo, hi in m) for m in out]


def dense_matrix(lvl: Stencil) -> np.ndarray:
    """The level's matrix as a dense array (for the coarsest level's factorisation)."""
    d, shape = lvl.ndim, lvl.shape
    n = lvl.diag.size
    A = np.diag(lvl.diag.ravel())
    idx = np.arange(n).reshape(shape)
    for ax in reversed(range(d)):
        a = idx[_lo(d, ax)].ravel()
        b = idx[_hi(d, ax)].ravel()
        w = lvl.faces[ax][_interior(d, ax)].ravel()
        A[a, b] -= w
        A[b, a] -= w
    return A


class VCycle:
    """A symmetric V(ν, ν) cycle on a hierarchy: the preconditioner ``z ≈ A⁻¹ r``."""

    def __init__(self, levels: list[Stencil], nu: int = 1, use_numba: bool = True):
        self.levels = levels
        self.nu = nu
        #: the kernel set of the levels' dimension, chosen once
        self.k = kernels(use_numba, levels[0].ndim)
        #: the levels' inverse diagonals where a compiled smoother multiplies by them
        self._inv = [1.0 / s.diag for s in levels] if self.k.uses_inv else None
        self._factorised = None
        #: the coarsest level's dense matrix, kept where the kernel set builds it in place
        #: (``dense_into``) and compares it with the one factorised last as it goes
        self._dense = None
        if self.k.dense_into is not None:
            n = levels[-1].diag.size
            self._dense = np.full((n, n), np.nan)
        self._work = None
        self._x = [np.zeros(lv.shape) for lv in levels]
        self._b = [np.zeros(lv.shape) for lv in levels]
        #: the whole cycle in one compiled call (the kernel set's ``whole_cycle``), else
        #: level by level on the reference's level operators (``ops``)
        self.compiled = self.k.whole_cycle
        if self.compiled:
            self.ops = None
            self._packed = self.k.pack(levels, self._inv, self._x, self._b)
        else:
            self.ops = [self.k.bind(lv) for lv in levels]
            self._r = [np.zeros(lv.shape) for lv in levels]
            self._packed = None
        self.factorize()

    def refresh(self, level: int, boxes) -> None:
        """Recompute the compiled cycle's inverse diagonal of ``level`` in ``boxes`` (lists of
        ``(lo, hi)`` per axis; None: the whole level) after its diagonal changed."""
        if self._inv is None:
            return
        d, inv = self.levels[level].diag, self._inv[level]
        if boxes is None:
            np.divide(1.0, d, out=inv)
            return
        for box in boxes:
            sl = tuple(slice(lo, hi) for lo, hi in box)
            np.divide(1.0, d[sl], out=inv[sl])

    def factorize(self) -> None:
        """(Re)factorise the coarsest level, unless its coefficients are those factorised
        last (compared array by array: cheaper than building the dense matrix)."""
        last = self.levels[-1]
        if self._dense is not None:
            # one compiled pass builds the matrix over the last one and compares the two
            if not self.k.dense_into(last, self._dense) and self._factorised is not None:
                return
            A, arrays = self._dense, None
        else:
            arrays = (last.diag, *last.faces)
            if self._factorised is not None and all(
                np.array_equal(a, b) for a, b in zip(arrays, self._factorised, strict=True)
            ):
                return
            A = dense_matrix(last)
        self._factorised = None
        try:
            L = np.linalg.cholesky(A)
        except np.linalg.LinAlgError:
            raise SolverError("multigrid: the coarsest level is not positive definite") from None
        self._chol = (L, True)
        self._lower = L
        #: what ``L`` factorises: copies of the coarsest level's coefficients (or True where
        #: the kept dense matrix is it)
        self._factorised = True if arrays is None else tuple(a.copy() for a in arrays)

    def work(self) -> tuple[np.ndarray, ...]:
        """Four fine-level work arrays of the compiled CG (``r, p, z, Ap``), kept between
        solves: fresh ones would cost their first touch of memory every solve."""
        if self._work is None:
            self._work = tuple(np.empty(self.levels[0].shape) for _ in range(4))
        return self._work

    def compiled_args(self) -> tuple:
        """The arguments the compiled cycle (the kernel set's ``vcycle``, e.g.
        :func:`~.nb_plane.nb_vcycle`) takes before ``(r, z)``."""
        return (*self._packed, self._lower, self.nu)

    def __call__(self, r: np.ndarray) -> np.ndarray:
        """Apply the cycle to ``r``; the returned array is reused by the next call."""
        if self.compiled:
            self.k.vcycle(*self.compiled_args(), np.ascontiguousarray(r, dtype=float), self._x[0])
            return self._x[0]
        self._b[0][...] = r
        self._cycle(0)
        return self._x[0]

    def _cycle(self, level: int) -> None:
        lv = self.levels[level]
        x, b = self._x[level], self._b[level]
        if level == len(self.levels) - 1:
            x[...] = sla.cho_solve(self._chol, b.ravel(), check_finite=False).reshape(x.shape)
            return
        k, op = self.k, self.ops[level]
        x[...] = 0.0
        for h in range(2 * self.nu):  # ν times red then black
            op.rbgs(x, b, h % 2)
        r = self._r[level]
        op.residual(x, b, r)
        k.restrict(r, self._b[level + 1])
        self._cycle(level + 1)
        k.prolong_add(x, self._x[level + 1], lv.active)
        for h in range(2 * self.nu):  # ν times black then red
            op.rbgs(x, b, (1 + h) % 2)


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
    >>> ml = multilevel_solver(Stencil.planar(diag, wx, wy, np.ones((n, n), np.uint8)))
    >>> out = ml.solve(np.ones((n, n)), tol=1e-10)
    >>> bool(out.residuals[-1] <= 1e-10), len(ml.levels)
    (True, 2)
    """

    def __init__(self, levels: list[Stencil], nu: int = 2, use_numba: bool = True):
        self.levels = levels
        self.nu = int(nu)
        self.use_numba = bool(use_numba)
        self._k = kernels(use_numba, levels[0].ndim)
        self._cycle = VCycle(levels, nu=self.nu, use_numba=use_numba)
        #: cells' worth of work one box update costs; past the level's size a level is redone
        #: whole (0: always box by box)
        self.box_overhead = BOX_OVERHEAD_COMPILED if self._cycle.compiled else BOX_OVERHEAD

    @property
    def fine(self) -> Stencil:
        return self.levels[0]

    def update(self, boxes=None) -> None:
        """Bring the coarse levels up to date with the fine level's coefficients.

        ``boxes`` lists the fine cell boxes (one slice per array axis) whose coefficients (their
        diagonal, activity, or any face of theirs, the faces on the box's edge included)
        changed since the set-up or the last update; each is widened by a cell on every side,
        so that the cells across a changed edge face are redone too. ``None`` recomputes every
        level.
        """
        if self._cycle.compiled and boxes is not None:
            args = self._cycle.compiled_args()
            if self._k.update_levels(args, boxes, self.box_overhead):
                self._cycle.factorize()
            return
        k = self._k
        shape = self.fine.shape
        cur = None if boxes is None else merge_boxes([_widen(_bounds(b), shape) for b in boxes])
        self._cycle.refresh(0, cur)
        for lv, (f, c) in enumerate(zip(self.levels[:-1], self.levels[1:], strict=True)):
            if cur is not None and not cur:
                return  # nothing changed from here down (the coarsest level included)
            if cur is not None:
                # a box costs a kernel call (about box_overhead cells' worth of work) plus its
                # cells; past the cost of the whole level, redo the level (and those below)
                cost = sum(math.prod(hi - lo for lo, hi in bx) for bx in cur)
                if cost + self.box_overhead * len(cur) >= f.diag.size:
                    cur = None
            if cur is None:
                k.coarsen(f, c)
                self._cycle.refresh(lv + 1, None)
                continue
            # a fine box [lo, hi) covers the coarse cells [lo // 2, ceil(hi / 2))
            nxt = []
            for bx in cur:
                coarse = tuple(
                    (max(lo // 2, 0), min((hi + 1) // 2, n))
                    for (lo, hi), n in zip(bx, c.shape, strict=True)
                )
                if all(lo < hi for lo, hi in coarse):
                    k.coarsen_box(f, c, coarse)
                    nxt.append(coarse)
            cur = merge_boxes(nxt)
            self._cycle.refresh(lv + 1, cur)
        self._cycle.factorize()

    def cycle(self, r: np.ndarray) -> np.ndarray:
        """One symmetric V-cycle applied to ``r`` (``≈ A⁻¹ r``); the array is reused."""
        return self._cycle(r)

    def aspreconditioner(self):
        """The V-cycle as a SciPy ``LinearOperator`` on flat vectors (for scipy's Krylov
        solvers)."""
        from scipy.sparse.linalg import LinearOperator

        shape = self.fine.shape
        n = math.prod(shape)
        return LinearOperator(
            (n, n), matvec=lambda r: self.cycle(np.reshape(r, shape)).ravel().copy()
        )

    def solve(
        self,
        b: np.ndarray,
        x0: np.ndarray | None = None,
        *,
        tol: float = 1e-8,
        maxiter: int = 100,
        monitor=None,
        overwrite_x0: bool = False,
    ) -> MGResult:
        """Solve ``A x = b`` by CG preconditioned with one V-cycle per iteration.

        Stops when ``|b − A x| / |b| ≤ tol`` (confirmed on the true residual), or earlier
        when ``monitor(x, residuals)`` returns True: it is called with the starting guess
        (its answer ignored) and then after every iteration with the iterate and the
        relative residuals so far (the fields' accuracy rule; ``x`` changes, keep a copy);
        raises :class:`SolverError` when ``maxiter`` iterations do not get there or the
        iteration breaks down. ``overwrite_x0`` lets the solve iterate in ``x0`` itself (a
        float array the caller no longer needs) instead of a copy.
        """
        if self._cycle.compiled:
            return _pcg_compiled(self._cycle, b, x0, tol, maxiter, monitor, overwrite_x0)
        return _pcg(
            self.fine, self._cycle, self._k, self._cycle.ops[0], b, x0, tol, maxiter, monitor,
            own=overwrite_x0,
        )  # fmt: skip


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


def _start(fine: Stencil, x0, own: bool = False) -> np.ndarray:
    """The starting iterate: ``x0`` (copied unless ``own``: the caller's scratch array) with
    the unused cells exactly zero."""
    if x0 is None:
        return np.zeros(fine.shape)
    if own and isinstance(x0, np.ndarray) and x0.dtype == float and x0.flags.c_contiguous:
        x = x0.reshape(fine.shape)
    else:
        x = np.array(x0, dtype=float).reshape(fine.shape)
    x *= fine.active
    return x


def _not_reached(tol: float, maxiter: int, last: float) -> SolverError:
    return SolverError(
        f"multigrid-CG did not reach tol={tol:g} in {maxiter} iterations "
        f"(relative residual {last:.3g})"
    )


def _pcg_compiled(M: VCycle, b, x0, tol: float, maxiter: int, monitor, own=False) -> MGResult:
    """:func:`_pcg` with the iterations in the kernel set's compiled ``pcg_iterate`` (e.g.
    :func:`~.nb_plane.nb_pcg_iterate`; one call for the whole solve, or one per iteration
    when a ``monitor`` looks at every iterate)."""
    k = M.k
    fine = M.levels[0]
    b = np.ascontiguousarray(b, dtype=float)
    if x0 is None:
        x = np.zeros(fine.shape)
    elif own and isinstance(x0, np.ndarray) and x0.dtype == float and x0.flags.c_contiguous:
        x = x0.reshape(fine.shape)  # the caller's own scratch array: no copy
    else:
        x = np.array(x0, dtype=float).reshape(fine.shape)
    r, p, z, Ap = M.work()
    bb, rr = k.start(x, b, fine, r)
    bn = math.sqrt(bb) or 1.0
    hist = [math.sqrt(rr) / bn]
    if hist[-1] <= tol:
        return MGResult(x, hist, 0)
    if monitor is not None:
        monitor(x, hist)
    args = M.compiled_args()
    # the first iteration sets p = z = M r up (z itself is next written by the next cycle)
    state = np.array([0.0, 2.0])
    count = 1 if monitor is not None else maxiter
    while len(hist) <= maxiter:
        count = min(count, maxiter + 1 - len(hist))
        out = k.pcg_iterate(*args, b, x, r, p, z, Ap, state, tol, bn, count)
        hist.extend(out.tolist())
        it = len(hist) - 1
        if not math.isfinite(hist[-1]):
            raise SolverError(f"multigrid-CG broke down at iteration {it}")
        if hist[-1] <= tol or (monitor is not None and monitor(x, hist)):
            return MGResult(x, hist, it)
    raise _not_reached(tol, maxiter, hist[-1])


def _pcg(
    fine: Stencil,
    M,
    k,
    op: LevelOps,
    b,
    x0,
    tol: float,
    maxiter: int,
    monitor=None,
    own: bool = False,
) -> MGResult:
    x = _start(fine, x0, own)
    bn = math.sqrt(k.dot(b, b)) or 1.0
    r = np.empty_like(x)
    op.residual(x, b, r)
    hist = [math.sqrt(k.dot(r, r)) / bn]
    if hist[-1] <= tol:
        return MGResult(x, hist, 0)
    if monitor is not None:
        monitor(x, hist)
    p = M(r).copy()
    rz = k.dot(r, p)
    Ap = np.empty_like(x)
    for it in range(1, maxiter + 1):
        pAp = op.matvec_dot(p, Ap)
        if not (pAp > 0 and math.isfinite(pAp)):
            raise SolverError(f"multigrid-CG broke down at iteration {it} (pᵀAp = {pAp:.3g})")
        rr = k.cg_step(x, r, p, Ap, rz / pAp)
        hist.append(math.sqrt(rr) / bn)
        if hist[-1] <= tol:
            # confirm with the true residual (guards against drift of the recurrence)
            op.residual(x, b, r)
            true = math.sqrt(k.dot(r, r)) / bn
            if true <= tol:
                hist[-1] = true
                return MGResult(x, hist, it)
        if monitor is not None and monitor(x, hist):
            return MGResult(x, hist, it)
        z = M(r)
        rz_new = k.dot(r, z)
        k.direction(p, z, rz_new / rz)
        rz = rz_new
    raise _not_reached(tol, maxiter, hist[-1])
