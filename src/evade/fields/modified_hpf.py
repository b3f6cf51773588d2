r"""The modified harmonic field of the paper's eqs. 4–6 (docs/model.md §5): no target.

With the target of eq. 2 removed, ``V ≡ 1`` and its gradient vanishes, but the *phase*
``G = ∇V/|∇V|`` of eq. 4 can still be posed. A unit field that is normal to a closed wall
cannot be divergence-free everywhere (its flux through the wall is the wall's length, not
0), so the divergence of the flow ``aG = −∇V`` is concentrated at one point, the sink ``N``:

.. math:: \nabla^2 V = 0 \ \text{in}\ \Omega\setminus\{N\},\quad V = 1 \ \text{on walls,
          obstacles and pursuer circles},\quad V(N) = 0,\qquad G = -\nabla V/|\nabla V|.

``N`` is not given: it is where a sink *sits still in the flow it makes*. A sink at ``y``
drifts with the regular (non-singular) part of its own field; it is at rest where that part
vanishes, the critical points of the Robin function, and the stable rest point is the
maximum of the *depth* ``D(y) = 𝒢(y, y)`` of the Dirichlet Green's function (the harmonic
centre: the largest conformal radius). On the grid ``D`` is the diagonal of ``A⁻¹``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse.linalg as spla

from ..core import validate
from ..core.errors import EvadeError, SolverError
from ..core.numeric import TINY, parabola_offset
from ..discretization.assembly import Discs
from ..discretization.stencil import stencil_matrix
from ..geometry import World, as_points
from .base import CutCellField, pursuer_array
from .solution import FieldSolution

__all__ = ["ModifiedHarmonicField", "ModifiedHarmonicSolution"]

# the coarse search samples the depth on a lattice of about this many points per side
_LATTICE = 8


class ModifiedHarmonicSolution(FieldSolution):
    """A solved modified harmonic field: ``V``, the unit field ``G`` and the sink ``N``.

    ``V`` is 1 on every boundary and 0 at ``N``; ``G = −∇V/|∇V|`` points from the
    boundaries into the free space and ends at ``N``.

    Attributes
    ----------
    depth : float
        ``D(N)``, the Green's function's depth at the sink (larger: farther from every
        boundary in the harmonic sense).
    evaluations : int
        How many depths ``D(y)`` the search for ``N`` computed.

    Examples
    --------
    >>> from evade import ModifiedHarmonicField, World
    >>> sol = ModifiedHarmonicField(World(), cells=32).solve()
    >>> sol.equilibrium().round(1).tolist()  # the middle of the empty 10 x 10 room
    [5.0, 5.0]
    >>> sol.direction([[1.0, 5.0]]).round(2).tolist()  # away from the left wall, toward N
    [[1.0, 0.0]]
    """

    def __init__(self, *args, N: np.ndarray, depth: float, evaluations: int, **kwargs):
        super().__init__(*args, **kwargs)
        self._N = np.asarray(N, dtype=float)
        self.depth = float(depth)
        self.evaluations = int(evaluations)

    def equilibrium(self) -> np.ndarray:
        """The emergent equilibrium N (the sink, the minimum of V), shape (2,)."""
        return self._N.copy()

    def direction(self, points) -> np.ndarray:
        """The unit field ``G = −∇V/|∇V|`` at ``points``, shape (n, 2) (0 where ∇V = 0)."""
        g = -self.gradient(as_points(points))
        n = np.linalg.norm(g, axis=1, keepdims=True)
        return np.where(n > TINY, g / np.maximum(n, TINY), 0.0)


class ModifiedHarmonicField(CutCellField):
    r"""The paper's modified harmonic field (eqs. 4–6): the unit field G with an emergent N.

    ``∇²V = 0`` with ``V = 1`` on walls, obstacles and pursuer circles (the stiff Robin
    limit, as :class:`~evade.HarmonicField`) and a point sink ``V(N) = 0`` whose place is
    part of the solution: the maximum over the free cells of the depth ``D(y) = (A⁻¹)_yy``
    of the discrete Green's function (the harmonic centre of the free space). ``D`` is
    searched on a coarse lattice, then by a pattern search down to one cell and a parabola
    in x and in y; the sink is then spread bilinearly over the four cells around ``N``.

    Parameters
    ----------
    world : World
        A 2-D world (3-D worlds are refused).
    cells : int
        Cells along the room's longer side.
    penalty : float
        The stiff-Robin factor: ``Q = penalty / h``.

    Examples
    --------
    >>> from evade import ModifiedHarmonicField, World
    >>> field = ModifiedHarmonicField(World(), cells=32)
    >>> sol = field.solve(pursuers=[(2.0, 5.0)], radius=0.5)
    >>> bool(sol.equilibrium()[0] > 5.0)  # N moves away from the pursuer
    True
    """

    def __init__(self, world: World, cells: int = 128, penalty: float = 1e8):
        if isinstance(world, World) and world.dim != 2:
            raise EvadeError(
                f"world: the modified harmonic field is planar only, got a {world.dim}-D world"
            )
        super().__init__(world, cells)
        self.Q = validate.number(penalty, "penalty", positive=True) / self.h

    def solve(self, pursuers=(), radius: float | None = None) -> ModifiedHarmonicSolution:
        """Solve for the pursuers' circles of ``radius``: find N, then V and G.

        Parameters
        ----------
        pursuers : array_like (L, 2)
        radius : float
            The circles' radius (required when there are pursuers).
        """
        P = pursuer_array(pursuers)
        groups = []
        if len(P):
            groups.append(Discs(P, self._check_radius(radius, "pursuers.radius"), "p"))
        geo, _, _ = self.geometry(groups)
        phi_c = self._centre_phi(groups)
        ell = self._robin_lengths(geo.ell, self.Q, phi_c)
        st, _ = self._assemble(geo, self.Q * ell, np.zeros(self.shape))
        free = (geo.area > 0) & (phi_c < 0)
        if not np.any(free):
            raise EvadeError("pursuers: the discs leave no free cell for the field")
        A = stencil_matrix(st).tocsc()
        lu = spla.splu(A)
        search = _DepthSearch(lu, free)
        j, i, D = search.run(phi_c)
        dx = parabola_offset(search.at(j, i - 1), D, search.at(j, i + 1))
        dy = parabola_offset(search.at(j - 1, i), D, search.at(j + 1, i))
        N = np.array([self.xc[i] + dx * self.h, self.yc[j] + dy * self.h])
        b = self._sink(N, geo.area > 0)
        W = lu.solve(b)
        res = float(np.linalg.norm(A @ W - b) / np.linalg.norm(b))
        depth = float(b @ W)
        if not (np.all(np.isfinite(W)) and res < 1e-8 and depth > 0):
            raise SolverError(f"modified harmonic field: solve failed (residual {res:.3g})")
        V = 1.0 - W.reshape(self.shape) / depth
        return ModifiedHarmonicSolution(
            self, V, geo.area, phi_c, groups, [res], 1, "direct",
            N=N, depth=depth, evaluations=search.count,
        )  # fmt: skip

    def _sink(self, N: np.ndarray, active: np.ndarray) -> np.ndarray:
        """A unit sink at ``N``, spread bilinearly over the (active) cells around it."""
        fx = (N[0] - self.origin[0]) / self.h - 0.5
        fy = (N[1] - self.origin[1]) / self.h - 0.5
        i0 = min(max(math.floor(fx), 0), max(self.nx - 2, 0))
        j0 = min(max(math.floor(fy), 0), max(self.ny - 2, 0))
        tx, ty = min(max(fx - i0, 0.0), 1.0), min(max(fy - j0, 0.0), 1.0)
        b = np.zeros(self.shape)
        for dj, di, w in ((0, 0, (1 - tx) * (1 - ty)), (0, 1, tx * (1 - ty)),
                          (1, 0, (1 - tx) * ty), (1, 1, tx * ty)):  # fmt: skip
            j, i = min(j0 + dj, self.ny - 1), min(i0 + di, self.nx - 1)
            if active[j, i]:
                b[j, i] += w
        if b.sum() <= 0:  # N's neighbours are all solid: put it in its own cell
            b[min(round(fy), self.ny - 1), min(round(fx), self.nx - 1)] = 1.0
        return (b / b.sum()).ravel()


class _DepthSearch:
    """The maximum of ``D(k) = (A⁻¹)_kk`` over the free cells, with the depths cached."""

    def __init__(self, lu, free: np.ndarray):
        self.lu = lu
        self.free = free
        self.ny, self.nx = free.shape
        self.D: dict[tuple[int, int], float] = {}

    @property
    def count(self) -> int:
        return len(self.D)

    def at(self, j: int, i: int) -> float:
        """The cached depth at cell (j, i); −inf off the grid or off the free cells."""
        return self.D.get((j, i), -math.inf)

    def _evaluate(self, cells) -> None:
        todo = [
            c for c in dict.fromkeys(cells)
            if c not in self.D and 0 <= c[0] < self.ny and 0 <= c[1] < self.nx
            and self.free[c]
        ]  # fmt: skip
        if not todo:
            return
        n = self.ny * self.nx
        B = np.zeros((n, len(todo)))
        flat = [j * self.nx + i for j, i in todo]
        B[flat, np.arange(len(todo))] = 1.0
        X = self.lu.solve(B)
        for k, c in enumerate(todo):
            self.D[c] = float(X[flat[k], k])

    def run(self, phi_c: np.ndarray) -> tuple[int, int, float]:
        s = max(1, math.ceil(max(self.ny, self.nx) / _LATTICE))
        jj = np.arange(s // 2, self.ny, s)
        ii = np.arange(s // 2, self.nx, s)
        start = [(int(j), int(i)) for j in jj for i in ii]
        # and the free cell farthest from every boundary, so that a narrow room is sampled
        k = int(np.argmin(np.where(self.free, phi_c, np.inf)))
        start.append(divmod(k, self.nx))
        self._evaluate(start)
        best = max(self.D, key=self.D.get)
        step = max(s // 2, 1)
        while True:
            j, i = best
            ring = [(j + a * step, i + c * step) for a in (-1, 0, 1) for c in (-1, 0, 1)]
            self._evaluate(ring)
            nxt = max(ring, key=lambda c: self.at(*c))
            if self.at(*nxt) > self.D[best]:
                best = nxt
                continue
            if step == 1:
                return best[0], best[1], self.D[best]
            step //= 2
