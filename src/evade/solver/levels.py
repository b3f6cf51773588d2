"""The kernel sets of the multigrid, chosen once per hierarchy from a table by dimension.

:func:`kernels` returns the NumPy reference (:class:`~evade.solver.reference.NumpyKernels`,
any dimension) or, with Numba, the compiled set of the stencil's dimension: a class that
calls only its own dimension's compiled module (``_MODULES``, looked up through
:func:`evade.core.compiled.kernels`) and the shared CG vector kernels of
:mod:`evade.solver.nb_common`. Each set declares what it can do, and the V-cycle and CG read
these capabilities instead of testing the dimension:

- ``whole_cycle``: the whole V-cycle and each CG iteration are one compiled call
  (:class:`CompiledPlane`: ``nb_vcycle``, ``nb_pcg_iterate``, ``nb_update_levels``;
  :class:`CompiledSpace`: ``nb_vcycle3``, ``nb_pcg_iterate3``, ``nb_update_levels3``); else
  the cycle runs level by level on the NumPy reference's level kernels;
- ``uses_inv``: the smoother multiplies by the levels' inverse diagonals, which the cycle
  keeps up to date;
- ``coarsen_box(f, c, box)``: a box of a coarse level recomputed in place (compiled in 2-D
  and 3-D; the NumPy reference works on a copied block).

So there are two execution paths: the NumPy reference, level by level, and the compiled
set of the dimension, a call per cycle.
"""

from __future__ import annotations

import numpy as np

from ..core import compiled
from ..discretization.stencil import Stencil
from .reference import Box, NumpyKernels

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


class _CompiledWhole(CompiledKernels):
    """A compiled set whose whole V-cycle and CG iterations are one call each: what the
    planar and spatial sets share (the packed levels, the hierarchy update's boxes)."""

    whole_cycle = True
    uses_inv = True
    #: the order of the levels' face arrays (by array axis) in the packed arguments
    face_order: tuple[int, ...] = ()
    #: the module's ``nb_update_levels`` kernel
    _update = None

    def pack(self, levels: list[Stencil], inv, xs, bs) -> list:
        """The levels' arrays in Numba typed lists (views of the same memory, so in-place
        updates of the hierarchy are seen), for the compiled cycle (e.g.
        :func:`~.nb_plane.nb_vcycle`): diagonals, inverse diagonals, faces
        (:attr:`face_order`), activities, work arrays and a work row."""
        from numba.typed import List

        width = max(s.shape[-1] for s in levels)
        return [
            List([s.diag for s in levels]),
            List(inv),
            *(List([s.faces[a] for s in levels]) for a in self.face_order),
            List([s.active for s in levels]),
            List(xs),
            List(bs),
            np.empty(width),
        ]

    def update_levels(self, args, boxes, box_overhead: int) -> bool:
        """The coarse levels above the fine ``boxes`` brought up to date (``args``: the
        packed levels); True when the coarsest level changed."""
        w = 2 * len(self.face_order)
        cells = np.fromiter(
            (v for b in boxes for s in b for v in (s.start, s.stop)), np.int64, len(boxes) * w
        ).reshape(-1, w)
        return self._update(*args[: 3 + len(self.face_order)], cells, box_overhead)


class CompiledPlane(_CompiledWhole):
    """All the kernels of the plane compiled (:mod:`evade.solver.nb_plane`), the whole
    V-cycle and each CG iteration in one call."""

    face_order = (1, 0)  # wx, wy

    def __init__(self):
        super().__init__()
        self._nb2 = nb = compiled.kernels(_MODULES[2])
        #: ``vcycle(*packed, lower, nu, r, z)`` and ``pcg_iterate(*packed, lower, nu, b, x, r,
        #: p, z, Ap, state, tol, bn, count)``: the compiled cycle and CG iterations
        self.vcycle = nb.nb_vcycle
        self.pcg_iterate = nb.nb_pcg_iterate
        self._update = nb.nb_update_levels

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

    def dense_into(self, st: Stencil, A: np.ndarray) -> bool:
        """The level's dense matrix over ``A`` in place (:func:`~.nb_plane.nb_dense_matrix`);
        True when any entry changed."""
        return self._nb2.nb_dense_matrix(st.diag, st.wx, st.wy, A)

    def coarsen_box(self, f: Stencil, c: Stencil, box: Box) -> None:
        """In place, no sub-arrays."""
        (j0, j1), (i0, i1) = box
        self._nb2.nb_coarsen_box(
            f.diag, f.wx, f.wy, f.active, c.diag, c.wx, c.wy, c.active, j0, j1, i0, i1
        )

    def start(self, x, b, fine: Stencil, r) -> tuple[float, float]:
        """``r ← b − A x`` on the fine level; returns ``(bᵀb, rᵀr)``."""
        return self._nb2.nb_start(x, b, fine.diag, fine.faces[1], fine.faces[0], fine.active, r)


class CompiledSpace(_CompiledWhole):
    """All the kernels of space compiled (:mod:`evade.solver.nb_space`), the whole V-cycle
    and each CG iteration in one call (the coarsest level solved by LAPACK, as the NumPy
    reference does)."""

    face_order = (0, 1, 2)  # az, ay, ax

    def __init__(self):
        super().__init__()
        self._nb3 = nb = compiled.kernels(_MODULES[3])
        #: the compiled cycle and CG iterations (as :class:`CompiledPlane`'s)
        self.vcycle = nb.nb_vcycle3
        self.pcg_iterate = nb.nb_pcg_iterate3
        self._update = nb.nb_update_levels3

    def residual(self, st: Stencil, x, b, r) -> None:
        return self._nb3.nb_residual3(x, b, st.diag, *st.faces, r, _row(st))

    def rbgs(self, st: Stencil, x, b, color: int) -> None:
        return self._nb3.nb_rbgs3(x, b, st.diag, *st.faces, color, _row(st))

    def restrict(self, r, rc) -> None:
        return self._nb3.nb_restrict3(r, rc)

    def prolong_add(self, x, ec, active) -> None:
        return self._nb3.nb_prolong_add3(x, ec, active)

    def coarsen(self, f: Stencil, c: Stencil) -> None:
        """The whole level, by the box kernel (array-equal to the NumPy reference's)."""
        self._nb3.nb_coarsen3(f.diag, *f.faces, f.active, c.diag, *c.faces, c.active)

    def matvec_dot(self, st: Stencil, p, Ap) -> float:
        return self._nb3.nb_matvec_dot3(p, st.diag, *st.faces, Ap, _row(st))

    def coarsen_box(self, f: Stencil, c: Stencil, box: Box) -> None:
        """In place, from the fine level."""
        self._nb3.nb_coarsen_box3(
            f.diag, *f.faces, f.active, c.diag, *c.faces, c.active,
            np.array([v for lohi in box for v in lohi], dtype=np.int64),
        )  # fmt: skip

    def start(self, x, b, fine: Stencil, r) -> tuple[float, float]:
        """``x`` zeroed in unused cells, ``r ← b − A x`` on the fine level; returns ``(bᵀb,
        rᵀr)`` (the reference CG's kernels one after the other)."""
        return self._nb3.nb_start3(x, b, fine.diag, *fine.faces, fine.active, r, _row(fine))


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
