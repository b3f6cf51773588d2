"""The kernel sets of the multigrid, chosen once per hierarchy from a table by dimension.

:func:`kernels` returns the NumPy reference (:class:`~evade.solver.reference.NumpyKernels`,
any dimension) or, with Numba, the compiled set of the stencil's dimension: a class that
calls only its own dimension's compiled module (``_MODULES``, looked up through
:func:`evade.core.compiled.kernels`) and the shared CG vector kernels of
:mod:`evade.solver.nb_common`. Each set declares what it can do, and the V-cycle and CG read
these capabilities instead of testing the dimension:

- ``whole_cycle``: the whole V-cycle and each CG iteration are one compiled call
  (:class:`CompiledPlane`: ``nb_vcycle``, ``nb_pcg_iterate``, ``nb_update_levels``); else
  the cycle runs level by level;
- ``uses_inv``: the smoother multiplies by the levels' inverse diagonals, which the cycle
  keeps up to date;
- ``coarsen_box(f, c, box)``: a box of a coarse level recomputed in place (compiled in 2-D
  and 3-D; the NumPy reference works on a copied block).
"""

from __future__ import annotations

import numpy as np

from ..core import compiled
from ..discretization.stencil import Stencil
from .reference import Box, LevelOps, NumpyKernels

__all__ = ["CompiledKernels", "CompiledPlane", "CompiledSpace", "kernels"]

#: the compiled solver kernels of each dimension
_MODULES = {2: "evade.solver.nb_plane", 3: "evade.solver.nb_space"}
_COMMON = "evade.solver.nb_common"


class CompiledKernels(NumpyKernels):
    """The compiled CG vector kernels (:mod:`evade.solver.nb_common`) over the NumPy level
    kernels: the set of a dimension with no compiled module of its own."""

    name = "numba"

    def __init__(self):
        self._nb = compiled.kernels(_COMMON)

    def cg_step(self, x, r, p, Ap, alpha: float) -> float:
        return self._nb.nb_cg_step(x, r, p, Ap, alpha)

    def direction(self, p, z, beta: float) -> None:
        self._nb.nb_direction(p, z, beta)

    def dot(self, a, b) -> float:
        return self._nb.nb_dot(a, b)


class CompiledPlane(CompiledKernels):
    """All the kernels of the plane compiled (:mod:`evade.solver.nb_plane`), the whole
    V-cycle and each CG iteration in one call."""

    whole_cycle = True
    uses_inv = True

    def __init__(self):
        super().__init__()
        self._nb2 = nb = compiled.kernels(_MODULES[2])
        #: ``vcycle(*packed, lower, nu, r, z)`` and ``pcg_iterate(*packed, lower, nu, b, x, r,
        #: p, z, Ap, state, tol, bn, count)``: the compiled cycle and CG iterations
        self.vcycle = nb.nb_vcycle
        self.pcg_iterate = nb.nb_pcg_iterate

    def matvec(self, st: Stencil, x: np.ndarray) -> np.ndarray:
        y = np.empty_like(x)
        self._nb2.nb_matvec(x, st.diag, st.wx, st.wy, y)
        return y

    def residual(self, st: Stencil, x, b, r) -> None:
        self._nb2.nb_residual(x, b, st.diag, st.wx, st.wy, r)

    def rbgs(self, st: Stencil, x, b, color: int) -> None:
        self._nb2.nb_rbgs(x, b, st.diag, st.wx, st.wy, color)

    def restrict(self, r, rc) -> None:
        self._nb2.nb_restrict(r, rc)

    def prolong_add(self, x, ec, active) -> None:
        self._nb2.nb_prolong_add(x, ec, active)

    def coarsen(self, f: Stencil, c: Stencil) -> None:
        self._nb2.nb_coarsen(f.diag, f.wx, f.wy, f.active, c.diag, c.wx, c.wy, c.active)

    def matvec_dot(self, st: Stencil, p, Ap) -> float:
        return self._nb2.nb_matvec_dot(p, st.diag, st.wx, st.wy, Ap)

    def bind(self, st: Stencil, inv: np.ndarray | None = None) -> LevelOps:
        """The level's operators (``inv`` is not used: the whole cycle has its own)."""
        nb, d, wx, wy = self._nb2, st.diag, st.wx, st.wy
        rbgs, res, mvd = nb.nb_rbgs, nb.nb_residual, nb.nb_matvec_dot
        return LevelOps(
            rbgs=lambda x, b, color: rbgs(x, b, d, wx, wy, color),
            residual=lambda x, b, r: res(x, b, d, wx, wy, r),
            matvec_dot=lambda p, Ap: mvd(p, d, wx, wy, Ap),
        )

    def coarsen_box(self, f: Stencil, c: Stencil, box: Box) -> None:
        """In place, no sub-arrays."""
        (j0, j1), (i0, i1) = box
        self._nb2.nb_coarsen_box(
            f.diag, f.wx, f.wy, f.active, c.diag, c.wx, c.wy, c.active, j0, j1, i0, i1
        )

    def pack(self, levels: list[Stencil], inv, xs, bs) -> list:
        """The levels' arrays in Numba typed lists (views of the same memory, so in-place
        updates of the hierarchy are seen), for :func:`~.nb_plane.nb_vcycle`."""
        from numba.typed import List

        width = max(s.shape[-1] for s in levels)
        return [
            List([s.diag for s in levels]),
            List(inv),
            List([s.faces[1] for s in levels]),
            List([s.faces[0] for s in levels]),
            List([s.active for s in levels]),
            List(xs),
            List(bs),
            np.empty(width),
        ]

    def start(self, x, b, fine: Stencil, r) -> tuple[float, float]:
        """``r ← b − A x`` on the fine level; returns ``(bᵀb, rᵀr)``."""
        return self._nb2.nb_start(x, b, fine.diag, fine.faces[1], fine.faces[0], fine.active, r)

    def update_levels(self, args, boxes, box_overhead: int) -> bool:
        """The coarse levels above the fine ``boxes`` brought up to date (``args``: the
        packed levels); True when the coarsest level changed."""
        cells = np.array(
            [[b[0].start, b[0].stop, b[1].start, b[1].stop] for b in boxes], dtype=np.int64
        ).reshape(-1, 4)
        D, INV, WX, WY, ACT = args[:5]
        return self._nb2.nb_update_levels(D, INV, WX, WY, ACT, cells, box_overhead)


class CompiledSpace(CompiledKernels):
    """The compiled kernels of space (:mod:`evade.solver.nb_space`): the smoother, residual,
    ``pᵀAp``, transfers and box coarsening; whole levels are coarsened by the NumPy
    reference and the cycle runs level by level."""

    uses_inv = True

    def __init__(self):
        super().__init__()
        self._nb3 = compiled.kernels(_MODULES[3])

    def residual(self, st: Stencil, x, b, r) -> None:
        return self._nb3.nb_residual3(x, b, st.diag, *st.faces, r, _row(st))

    def rbgs(self, st: Stencil, x, b, color: int) -> None:
        return self._nb3.nb_rbgs3(x, b, st.diag, *st.faces, color, _row(st))

    def restrict(self, r, rc) -> None:
        return self._nb3.nb_restrict3(r, rc)

    def prolong_add(self, x, ec, active) -> None:
        return self._nb3.nb_prolong_add3(x, ec, active)

    def matvec_dot(self, st: Stencil, p, Ap) -> float:
        return self._nb3.nb_matvec_dot3(p, st.diag, *st.faces, Ap, _row(st))

    def bind(self, st: Stencil, inv: np.ndarray | None = None) -> LevelOps:
        """``inv``: the level's inverse diagonal, kept up to date by the caller (the fused
        sweeps use it)."""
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

    def coarsen_box(self, f: Stencil, c: Stencil, box: Box) -> None:
        """In place, from the fine level."""
        self._nb3.nb_coarsen_box3(
            f.diag, *f.faces, f.active, c.diag, *c.faces, c.active,
            np.array([v for lohi in box for v in lohi], dtype=np.int64),
        )  # fmt: skip


def _row(st: Stencil) -> np.ndarray:
    """A work row of the level's length (the 3-D kernels' scratch)."""
    return np.empty(st.shape[-1])


#: the compiled kernel set of each dimension (others: :class:`CompiledKernels`)
_SETS = {2: CompiledPlane, 3: CompiledSpace}


def kernels(use_numba: bool = True, ndim: int = 2) -> NumpyKernels:
    """The kernel set for stencils of dimension ``ndim``: compiled when ``use_numba`` and
    Numba is installed, else the NumPy reference.

    Examples
    --------
    >>> from evade.solver.levels import kernels
    >>> kernels(False, ndim=3).name, kernels(False).whole_cycle
    ('numpy', False)
    """
    if use_numba and compiled.HAVE_NUMBA:
        return _SETS.get(ndim, CompiledKernels)()
    return NumpyKernels()
