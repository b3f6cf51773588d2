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

The 2-D kernels are compiled with Numba when it is installed (cached on disk, so a second
process does not compile again) and fall back to NumPy otherwise; the NumPy versions, written
for any dimension, double as the slow reference the tests compare against.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..core.compiled import HAVE_NUMBA
from ..core.errors import SolverError
from ..discretization.stencil import Stencil, axis_slice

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


# ---------------------------------------------------------------------------------------
# reference kernels (NumPy, any dimension)


def _lo(d: int, a: int) -> tuple[slice, ...]:
    return axis_slice(d, a, slice(None, -1))


def _hi(d: int, a: int) -> tuple[slice, ...]:
    return axis_slice(d, a, slice(1, None))


def _interior(d: int, a: int) -> tuple[slice, ...]:
    return axis_slice(d, a, slice(1, -1))


def np_matvec(st: Stencil, x: np.ndarray) -> np.ndarray:
    """``A x``."""
    d = x.ndim
    y = st.diag * x
    for a in reversed(range(d)):
        w = st.faces[a][_interior(d, a)]
        y[_hi(d, a)] -= w * x[_lo(d, a)]
        y[_lo(d, a)] -= w * x[_hi(d, a)]
    return y


def np_residual(st: Stencil, x: np.ndarray, b: np.ndarray, r: np.ndarray) -> None:
    """``r ← b − A x``."""
    r[...] = b - np_matvec(st, x)


def np_rbgs(st: Stencil, x: np.ndarray, b: np.ndarray, color: int) -> None:
    """One Gauss–Seidel half-sweep over the cells whose index sum has parity ``color``."""
    d = x.ndim
    s = b.copy()
    for a in reversed(range(d)):
        w = st.faces[a][_interior(d, a)]
        s[_hi(d, a)] += w * x[_lo(d, a)]
        s[_lo(d, a)] += w * x[_hi(d, a)]
    mask = np.sum(np.indices(x.shape), axis=0) % 2 == color
    x[mask] = (s / st.diag)[mask]


def np_restrict(r: np.ndarray, rc: np.ndarray) -> None:
    """``rc ← Σ`` of the 2^d children of every coarse cell."""
    rc[...] = 0.0
    for offset in itertools.product((0, 1), repeat=r.ndim):
        part = r[tuple(slice(o, None, 2) for o in offset)]
        rc[tuple(slice(0, n) for n in part.shape)] += part


def np_prolong_add(x: np.ndarray, ec: np.ndarray, active: np.ndarray) -> None:
    """``x += `` the coarse correction copied to its children (active cells only)."""
    E = ec
    for a in range(x.ndim):
        E = np.repeat(E, 2, axis=a)
    x += E[tuple(slice(0, n) for n in x.shape)] * active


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


def np_coarsen(f: Stencil, c: Stencil) -> None:
    """The coarse level ``c`` from the fine level ``f`` (merging 2^d cells).

    A coarse face along axis ``a`` lies on the even fine faces ``2, 4, ..., 2(n_c − 1)``; it
    is open by the sum of the 2^(d−1) fine faces it covers, halved (a face 2^(d−1) times
    larger, over twice the distance). A coarse cell's Robin term is the sum of its
    children's (boundary measures add).
    """
    d = f.ndim
    act = f.active.astype(bool)
    robin = np.where(act, f.diag - f.face_sum(), 0.0)
    rc = np.zeros(c.shape)
    np_restrict(robin, rc)
    cnt = np.zeros(c.shape)
    np_restrict(act.astype(float), cnt)
    for a in range(d):
        nca = c.shape[a]
        wc = c.faces[a]
        wc[...] = 0.0
        on = f.faces[a][axis_slice(d, a, slice(2, 2 * nca - 1, 2))]
        for b in range(d):
            if b != a:
                on = _pair_sum(on, b, c.shape[b])
        wc[axis_slice(d, a, slice(1, nca))] = 0.5 * on
    c.active[...] = (cnt > 0).astype(np.uint8)
    c.diag[...] = np.where(c.active > 0, c.face_sum() + rc, 1.0)


class NumpyKernels:
    """The reference kernels, for a stencil of any dimension."""

    name = "numpy"

    matvec = staticmethod(np_matvec)
    residual = staticmethod(np_residual)
    rbgs = staticmethod(np_rbgs)
    restrict = staticmethod(np_restrict)
    prolong_add = staticmethod(np_prolong_add)
    coarsen = staticmethod(np_coarsen)

    @staticmethod
    def matvec_dot(st: Stencil, p: np.ndarray, Ap: np.ndarray) -> float:
        Ap[...] = np_matvec(st, p)
        return float(np.vdot(p, Ap))

    @staticmethod
    def cg_step(x, r, p, Ap, alpha: float) -> float:
        x += alpha * p
        r -= alpha * Ap
        return float(np.vdot(r, r))

    @staticmethod
    def direction(p, z, beta: float) -> None:
        p *= beta
        p += z

    @staticmethod
    def dot(a, b) -> float:
        return float(np.vdot(a, b))

    def bind(self, st: Stencil) -> LevelOps:
        """The operators of one level with its arrays bound (called many times per solve)."""
        return LevelOps(
            rbgs=lambda x, b, color: self.rbgs(st, x, b, color),
            residual=lambda x, b, r: self.residual(st, x, b, r),
            matvec_dot=lambda p, Ap: self.matvec_dot(st, p, Ap),
        )


def _alternating(rbgs):
    """``sweeps(x, b, first, count)``: ``count`` half-sweeps of alternating colour."""

    def sweeps(x, b, first: int, count: int) -> None:
        for h in range(count):
            rbgs(x, b, (first + h) % 2)

    return sweeps


@dataclass(frozen=True)
class LevelOps:
    """A level's smoother, residual and ``pᵀAp`` with the level's arrays bound; the arrays
    are patched in place, never replaced, so a binding stays valid. ``sweeps(x, b, first,
    count)`` runs ``count`` half-sweeps of alternating colour (fused into one pass over the
    grid by the compiled 3-D kernel; the same numbers as ``rbgs`` one after the other)."""

    rbgs: Any
    residual: Any
    matvec_dot: Any
    sweeps: Any = None
    #: ``(x, b, rc)``: the residual restricted to the next level at once (None: residual,
    #: then restrict)
    residual_restrict: Any = None

    def __post_init__(self):
        if self.sweeps is None:
            object.__setattr__(self, "sweeps", _alternating(self.rbgs))


class NumbaKernels(NumpyKernels):
    """The compiled kernels (:mod:`evade.solver.nb_plane`, :mod:`evade.solver.nb_space`,
    :mod:`evade.solver.nb_common`): all of them in 2-D; in 3-D the smoother, residual,
    ``pᵀAp`` and transfers (coarsening stays NumPy); other dimensions fall back to the NumPy
    reference."""

    name = "numba"

    def __init__(self):
        from . import nb_common, nb_plane, nb_space

        self._nb, self._nb2, self._nb3 = nb_common, nb_plane, nb_space

    def matvec(self, st: Stencil, x: np.ndarray) -> np.ndarray:
        if st.ndim != 2:
            return np_matvec(st, x)
        y = np.empty_like(x)
        self._nb2.nb_matvec(x, st.diag, st.wx, st.wy, y)
        return y

    def residual(self, st: Stencil, x, b, r) -> None:
        if st.ndim == 3:
            return self._nb3.nb_residual3(x, b, st.diag, *st.faces, r, _row(st))
        if st.ndim != 2:
            return np_residual(st, x, b, r)
        self._nb2.nb_residual(x, b, st.diag, st.wx, st.wy, r)

    def rbgs(self, st: Stencil, x, b, color: int) -> None:
        if st.ndim == 3:
            return self._nb3.nb_rbgs3(x, b, st.diag, *st.faces, color, _row(st))
        if st.ndim != 2:
            return np_rbgs(st, x, b, color)
        self._nb2.nb_rbgs(x, b, st.diag, st.wx, st.wy, color)

    def restrict(self, r, rc) -> None:
        if r.ndim == 3:
            return self._nb3.nb_restrict3(r, rc)
        if r.ndim != 2:
            return np_restrict(r, rc)
        self._nb2.nb_restrict(r, rc)

    def prolong_add(self, x, ec, active) -> None:
        if x.ndim == 3:
            return self._nb3.nb_prolong_add3(x, ec, active)
        if x.ndim != 2:
            return np_prolong_add(x, ec, active)
        self._nb2.nb_prolong_add(x, ec, active)

    def coarsen(self, f: Stencil, c: Stencil) -> None:
        if f.ndim != 2:
            return np_coarsen(f, c)
        self._nb2.nb_coarsen(f.diag, f.wx, f.wy, f.active, c.diag, c.wx, c.wy, c.active)

    def matvec_dot(self, st: Stencil, p, Ap) -> float:
        if st.ndim == 3:
            return self._nb3.nb_matvec_dot3(p, st.diag, *st.faces, Ap, _row(st))
        if st.ndim != 2:
            return NumpyKernels.matvec_dot(st, p, Ap)
        return self._nb2.nb_matvec_dot(p, st.diag, st.wx, st.wy, Ap)

    def cg_step(self, x, r, p, Ap, alpha: float) -> float:
        return self._nb.nb_cg_step(x, r, p, Ap, alpha)

    def direction(self, p, z, beta: float) -> None:
        self._nb.nb_direction(p, z, beta)

    def dot(self, a, b) -> float:
        return self._nb.nb_dot(a, b)

    def bind(self, st: Stencil, inv: np.ndarray | None = None) -> LevelOps:
        """``inv``: the level's inverse diagonal, kept up to date by the caller (the 3-D
        sweeps use it)."""
        if st.ndim == 3:
            nb, d, (az, ay, ax), tmp = self._nb3, st.diag, st.faces, _row(st)
            inv = 1.0 / d if inv is None else inv
            return LevelOps(
                rbgs=lambda x, b, color: nb.nb_rbgs3(x, b, d, az, ay, ax, color, tmp),
                residual=lambda x, b, r: nb.nb_residual3(x, b, d, az, ay, ax, r, tmp),
                matvec_dot=lambda p, Ap: nb.nb_matvec_dot3(p, d, az, ay, ax, Ap, tmp),
                sweeps=lambda x, b, first, count: nb.nb_sweeps3(
                    x, b, inv, az, ay, ax, first, count, tmp
                ),
                residual_restrict=lambda x, b, rc: nb.nb_residual_restrict3(
                    x, b, d, az, ay, ax, rc, tmp
                ),
            )
        if st.ndim != 2:
            return NumpyKernels.bind(self, st)
        nb, d, wx, wy = self._nb2, st.diag, st.wx, st.wy
        rbgs, res, mvd = nb.nb_rbgs, nb.nb_residual, nb.nb_matvec_dot
        return LevelOps(
            rbgs=lambda x, b, color: rbgs(x, b, d, wx, wy, color),
            residual=lambda x, b, r: res(x, b, d, wx, wy, r),
            matvec_dot=lambda p, Ap: mvd(p, d, wx, wy, Ap),
        )


def _row(st: Stencil) -> np.ndarray:
    """A work row of the level's length (the 3-D kernels' scratch)."""
    return np.empty(st.shape[-1])


def kernels(use_numba: bool = True) -> NumpyKernels:
    """The kernel set: compiled when ``use_numba`` and Numba is installed, else NumPy."""
    if use_numba and HAVE_NUMBA:
        return NumbaKernels()
    return NumpyKernels()


def _coarse_like(f: Stencil) -> Stencil:
    d = f.ndim
    shape = tuple((n + 1) // 2 for n in f.shape)
    faces = []
    for a in range(d):
        fs = list(shape)
        fs[a] += 1
        faces.append(np.empty(fs))
    return Stencil(np.empty(shape), tuple(faces), np.empty(shape, dtype=np.uint8))


def build_hierarchy(fine: Stencil, use_numba: bool = True) -> list[Stencil]:
    """Coarse levels of ``fine`` down to about :data:`_COARSEST` cells."""
    k = kernels(use_numba)
    levels = [fine]
    while levels[-1].diag.size > _COARSEST and min(levels[-1].shape) > 2:
        f = levels[-1]
        c = _coarse_like(f)
        k.coarsen(f, c)
        levels.append(c)
    return levels


Box = tuple[tuple[int, int], ...]  # (lo, hi) cell bounds per array axis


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


def coarsen_box(f: Stencil, c: Stencil, box: Box, k) -> None:
    """Recompute the coarse cells of ``box`` (``(lo, hi)`` per axis) of ``c``, and the faces
    between and around them, from the fine level ``f``, exactly as :func:`build_hierarchy`
    would.

    The kernel runs on a block one coarse cell wider on every side (so that the faces on the
    box's edge are interior faces of the block), and only the box is written back.
    """
    d = f.ndim
    block = [(max(lo - 1, 0), min(hi + 1, n)) for (lo, hi), n in zip(box, c.shape, strict=True)]
    fine_cells = tuple(
        slice(2 * b0, min(2 * b1, n)) for (b0, b1), n in zip(block, f.shape, strict=True)
    )

    def faces_of(cells, a):
        sl = list(cells)
        sl[a] = slice(cells[a].start, cells[a].stop + 1)
        return tuple(sl)

    sub = Stencil(
        np.ascontiguousarray(f.diag[fine_cells]),
        tuple(np.ascontiguousarray(f.faces[a][faces_of(fine_cells, a)]) for a in range(d)),
        np.ascontiguousarray(f.active[fine_cells]),
    )
    out = _coarse_like(sub)
    k.coarsen(sub, out)
    # write back the box; its outer faces only where they are interior to the block (or are
    # the domain's own edge, where the block's zero is right)
    dst = tuple(slice(lo, hi) for lo, hi in box)
    src = tuple(slice(lo - b0, hi - b0) for (lo, hi), (b0, _) in zip(box, block, strict=True))
    c.diag[dst] = out.diag[src]
    c.active[dst] = out.active[src]
    for a in range(d):
        c.faces[a][faces_of(dst, a)] = out.faces[a][faces_of(src, a)]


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
        self.k = kernels(use_numba)
        #: the levels' inverse diagonals where a compiled smoother multiplies by them
        self._inv = None
        if isinstance(self.k, NumbaKernels) and levels[0].ndim == 3:
            self._inv = [1.0 / s.diag for s in levels]
            self.ops = [self.k.bind(lv, inv) for lv, inv in zip(levels, self._inv, strict=True)]
        else:
            self.ops = [self.k.bind(lv) for lv in levels]
        self._dense = None
        self._x = [np.zeros(lv.shape) for lv in levels]
        self._b = [np.zeros(lv.shape) for lv in levels]
        self._r = [np.zeros(lv.shape) for lv in levels]
        #: the whole cycle in one compiled call (2-D with Numba), else level by level
        self.compiled = isinstance(self.k, NumbaKernels) and levels[0].ndim == 2
        self._packed = self._pack() if self.compiled else None
        self.factorize()

    def _pack(self):
        """The levels' arrays in Numba typed lists (views of the same memory, so in-place
        updates of the hierarchy are seen), for :func:`~.nb_plane.nb_vcycle`."""
        from numba.typed import List

        lv = self.levels
        self._inv = [1.0 / s.diag for s in lv]
        width = max(s.shape[-1] for s in lv)
        return [
            List([s.diag for s in lv]),
            List(self._inv),
            List([s.faces[1] for s in lv]),
            List([s.faces[0] for s in lv]),
            List([s.active for s in lv]),
            List(self._x),
            List(self._b),
            np.empty(width),
        ]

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
        """(Re)factorise the coarsest level, unless its matrix is the one factorised last."""
        A = dense_matrix(self.levels[-1])
        if self._dense is not None and np.array_equal(A, self._dense):
            return
        try:
            L = np.linalg.cholesky(A)
        except np.linalg.LinAlgError:
            raise SolverError("multigrid: the coarsest level is not positive definite") from None
        self._chol = (L, True)
        self._lower = L
        self._dense = A

    def compiled_args(self) -> tuple:
        """The arguments :func:`~.nb_plane.nb_vcycle` takes before ``(r, z)``."""
        return (*self._packed, self._lower, self.nu)

    def __call__(self, r: np.ndarray) -> np.ndarray:
        """Apply the cycle to ``r``; the returned array is reused by the next call."""
        if self.compiled:
            from .nb_plane import nb_vcycle

            nb_vcycle(*self.compiled_args(), np.ascontiguousarray(r, dtype=float), self._x[0])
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
        op.sweeps(x, b, 0, 2 * self.nu)  # ν times red then black
        if op.residual_restrict is not None:
            op.residual_restrict(x, b, self._b[level + 1])
        else:
            r = self._r[level]
            op.residual(x, b, r)
            k.restrict(r, self._b[level + 1])
        self._cycle(level + 1)
        k.prolong_add(x, self._x[level + 1], lv.active)
        op.sweeps(x, b, 1, 2 * self.nu)  # ν times black then red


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
        self._k = kernels(use_numba)
        self._cycle = VCycle(levels, nu=self.nu, use_numba=use_numba)
        #: 3-D levels coarsened box by box in compiled code
        self._box3 = isinstance(self._k, NumbaKernels) and levels[0].ndim == 3
        if self._cycle.compiled or self._box3:
            from . import nb_plane, nb_space

            self._nb = nb_plane if self._cycle.compiled else nb_space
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
            cells = np.array(
                [[b[0].start, b[0].stop, b[1].start, b[1].stop] for b in boxes], dtype=np.int64
            ).reshape(-1, 4)
            D, INV, WX, WY, ACT = self._cycle.compiled_args()[:5]
            if self._nb.nb_update_levels(D, INV, WX, WY, ACT, cells, self.box_overhead):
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
                    if self._cycle.compiled:  # in place, no sub-arrays
                        (j0, j1), (i0, i1) = coarse
                        self._nb.nb_coarsen_box(
                            f.diag, f.wx, f.wy, f.active, c.diag, c.wx, c.wy, c.active,
                            j0, j1, i0, i1,
                        )  # fmt: skip
                    elif self._box3:
                        self._nb.nb_coarsen_box3(
                            f.diag, *f.faces, f.active, c.diag, *c.faces, c.active,
                            np.array([v for lohi in coarse for v in lohi], dtype=np.int64),
                        )  # fmt: skip
                    else:
                        coarsen_box(f, c, coarse, k)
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
    """:func:`_pcg` with the iterations in :func:`~.nb_plane.nb_pcg_iterate` (one call for
    the whole solve, or one per iteration when a ``monitor`` looks at every iterate)."""
    from . import nb_common, nb_plane

    fine = M.levels[0]
    b = np.ascontiguousarray(b, dtype=float)
    if x0 is None:
        x = np.zeros(fine.shape)
    elif own and isinstance(x0, np.ndarray) and x0.dtype == float and x0.flags.c_contiguous:
        x = x0.reshape(fine.shape)  # the caller's own scratch array: no copy
    else:
        x = np.array(x0, dtype=float).reshape(fine.shape)
    d0, wx0, wy0 = fine.diag, fine.faces[1], fine.faces[0]
    r = np.empty_like(x)
    bb, rr = nb_plane.nb_start(x, b, d0, wx0, wy0, fine.active, r)
    bn = math.sqrt(bb) or 1.0
    hist = [math.sqrt(rr) / bn]
    if hist[-1] <= tol:
        return MGResult(x, hist, 0)
    if monitor is not None:
        monitor(x, hist)
    args = M.compiled_args()
    p, z, Ap = np.empty_like(x), np.empty_like(x), np.empty_like(x)
    nb_plane.nb_vcycle(*args, r, z)
    p[...] = z
    state = np.array([nb_common.nb_dot(r, z), 1.0])
    count = 1 if monitor is not None else maxiter
    while len(hist) <= maxiter:
        count = min(count, maxiter + 1 - len(hist))
        out = nb_plane.nb_pcg_iterate(*args, b, x, r, p, z, Ap, state, tol, bn, count)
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
