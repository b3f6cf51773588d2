"""The reference multigrid kernels: NumPy, for a stencil of any dimension.

They are the slow, readable definitions that the compiled kernel sets of
:mod:`evade.solver.levels` are tested against, and the kernel set used without Numba: ``A x``,
the residual, red-black Gauss–Seidel, the transfers (sum down, copy up) and the coarsening of
a whole level or of a box of it from the fine level's own coefficients (docs/model.md §4).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..discretization.stencil import Stencil, axis_slice

__all__ = ["LevelOps", "NumpyKernels", "coarsen_box"]

Box = tuple[tuple[int, int], ...]  # (lo, hi) cell bounds per array axis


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

    #: the whole V-cycle and each CG iteration run as one compiled call (``pack``,
    #: ``vcycle``, ``start``, ``pcg_iterate``, ``update_levels``); else level by level
    whole_cycle = False
    #: the smoother multiplies by the levels' inverse diagonals (the cycle keeps them)
    uses_inv = False
    #: ``dense_into(st, A)``: the level's dense matrix written over ``A`` in place, True
    #: when it differs from what ``A`` held (None: the cycle builds it with ``dense_matrix``)
    dense_into = None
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

    def coarsen_box(self, f: Stencil, c: Stencil, box: Box) -> None:
        """Recompute the coarse cells of ``box`` of ``c`` from ``f`` (:func:`coarsen_box`)."""
        coarsen_box(f, c, box, self)


@dataclass(frozen=True)
class LevelOps:
    """A level's smoother, residual and ``pᵀAp`` with the level's arrays bound (the NumPy
    reference's level-by-level cycle); the arrays are patched in place, never replaced, so a
    binding stays valid."""

    rbgs: Any
    residual: Any
    matvec_dot: Any


def _coarse_like(f: Stencil) -> Stencil:
    d = f.ndim
    shape = tuple((n + 1) // 2 for n in f.shape)
    faces = []
    for a in range(d):
        fs = list(shape)
        fs[a] += 1
        faces.append(np.empty(fs))
    return Stencil(np.empty(shape), tuple(faces), np.empty(shape, dtype=np.uint8))


def coarsen_box(f: Stencil, c: Stencil, box: Box, k) -> None:
    """Recompute the coarse cells of ``box`` (``(lo, hi)`` per axis) of ``c``, and the faces
    between and around them, from the fine level ``f``, exactly as
    :func:`~evade.solver.build_hierarchy` would.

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
