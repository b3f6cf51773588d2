"""The evasion field (docs/model.md §2) on cut cells (§4).

A field object owns the grid and the static geometry (walls and obstacles, set up once);
``solve`` takes the moving parts (pursuer discs) and returns a small :class:`FieldSolution`.
"""

from __future__ import annotations

import copy
import warnings
from collections import OrderedDict

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..discretization.assembly import Discs, check_radii
from ..discretization.dims import field_dimension
from ..discretization.stencil import Stencil, stencil_matrix
from ..geometry import World, as_points
from ..solver import MultilevelSolver, multilevel_solver
from .base import AccuracyMonitor, CutCellField, pursuer_array
from .config import Accuracy, FieldConfig
from .solution import FieldSolution

__all__ = ["PoissonField"]


#: how many static set-ups :meth:`PoissonField.shared` keeps
SHARED_CACHE = 4
_SHARED: OrderedDict = OrderedDict()


class PoissonField(CutCellField):
    """The evasion field: ∇²V = −C in Ω', ∂V/∂n + qV = g on every boundary (docs/model.md §2).

    Set up once for a world (grid, obstacle geometry); :meth:`solve` for the pursuers of the
    moment. ``V`` has its maximum inside and its minimum on the boundary; the evader climbs
    ∇V.

    Parameters
    ----------
    world : World
    cells : int
        Cells along the room's longer side (square cells of size ``h``).
    C, q, g : float
        Source, Robin coefficient and Robin data (all > 0) on walls and obstacles.
    pursuer_q, pursuer_g : float, optional
        Robin coefficient and data on the pursuer circles (default: ``q`` and ``g``).

    Examples
    --------
    >>> from evade import PoissonField, World
    >>> field = PoissonField(World(), cells=32)
    >>> sol = field.solve(pursuers=[(2.0, 2.0)], radius=0.5)
    >>> bool(sol.value([[7.0, 7.0]])[0] > sol.value([[2.6, 2.6]])[0])
    True
    """

    def __new__(cls, world=None, *args, **kwargs):
        # a 3-D world gets the 3-D field (same calls, same solution interface)
        if cls is PoissonField and isinstance(world, World) and world.dim == 3:
            from .poisson3d import PoissonField3D

            return PoissonField3D(world, *args, **kwargs)
        return super().__new__(cls)

    def __init__(
        self,
        world: World,
        cells: int = 128,
        C: float = 1.0,
        q: float = 1.0,
        g: float = 1.0,
        pursuer_q: float | None = None,
        pursuer_g: float | None = None,
    ):
        super().__init__(world, cells)
        self.C = validate.number(C, "field.C", positive=True)
        self.q = validate.number(q, "field.q", positive=True)
        self.g = validate.number(g, "field.g", nonnegative=True)
        self.pursuer_q = (
            self.q
            if pursuer_q is None
            else validate.number(pursuer_q, "field.pursuer_q", positive=True)
        )
        self.pursuer_g = (
            self.g
            if pursuer_g is None
            else validate.number(pursuer_g, "field.pursuer_g", nonnegative=True)
        )
        self._dim = field_dimension(world.dim)
        self._static_ws = self._dim.static(self)
        self._ws = self._static_ws.copy()
        # the multigrid set-up on the workspace's arrays, and the boxes changed since
        self._solver: MultilevelSolver | None = None
        self._pending: list | None = None  # (collected once there is a hierarchy)

    @classmethod
    def from_config(cls, world: World, config: FieldConfig) -> PoissonField:
        """Build from a :class:`FieldConfig`."""
        return cls(
            world,
            cells=config.cells,
            C=config.C,
            q=config.q,
            g=config.g,
            pursuer_q=config.pursuer_q,
            pursuer_g=config.pursuer_g,
        )

    @classmethod
    def shared(cls, world: World, config: FieldConfig) -> PoissonField:
        """A field of ``world`` and ``config`` whose static set-up (the walls' and obstacles'
        geometry and system) is computed once per process and shared: a :meth:`replica` of a
        cached field that never solves itself (the last :data:`SHARED_CACHE` set-ups are
        kept; in 3-D a fresh field). It solves exactly as a fresh :meth:`from_config` field;
        the Poisson evader takes its field from here, so that the episodes of a tournament or
        of a batched RL environment set the walls up once.

        Examples
        --------
        >>> from evade import FieldConfig, PoissonField, World
        >>> a = PoissonField.shared(World(), FieldConfig(cells=32))
        >>> b = PoissonField.shared(World(), FieldConfig(cells=32))
        >>> a is b, a.static is b.static
        (False, True)
        """
        if world.dim != 2:  # a 3-D field's replica is a fresh set-up: nothing to share
            return cls.from_config(world, config)
        key = (world, config)
        base = _SHARED.pop(key, None)
        if base is None:
            base = cls.from_config(world, config)
        _SHARED[key] = base  # the most recent last
        while len(_SHARED) > SHARED_CACHE:
            _SHARED.pop(next(iter(_SHARED)))
        return base.replica()

    def replica(self) -> PoissonField:
        """A field of the same world, grid and BVP that shares this one's static set-up
        (geometry of walls and obstacles) but solves on its own: its own system, hierarchy
        and warm starts (what :class:`~evade.fields.batch.FieldBatch` is made of)."""
        twin = copy.copy(self)
        twin._ws = self._static_ws.copy()
        twin._solver = None
        twin._pending = None
        return twin

    def changed_boxes(self) -> list[tuple[slice, slice]]:
        """The cell boxes around the discs of the last system update."""
        return self._ws.boxes

    def warm_start(self, prev: FieldSolution, st: Stencil) -> np.ndarray:
        """The base class's warm start, with 0 in any cell it leaves unknown (NaN).

        Extension in space fills the cells a disc uncovered from known cells a few layers
        away; a large disc (``reach``'s grown discs) can uncover cells farther from every
        cell free before, and a NaN start would break the solve. With plain discs no cell
        is ever left unknown and the start is the base class's, unchanged.
        """
        with warnings.catch_warnings():
            # NumPy's extension warns of a window with no known value (it gives NaN there)
            warnings.filterwarnings("ignore", "All-NaN slice", RuntimeWarning)
            x = super().warm_start(prev, st)
        bad = ~np.isfinite(x)
        if np.any(bad):
            x[bad] = 0.0
        return x

    def system(self, pursuers=(), radius: float | None = None):
        """The discrete system ``(A, b)`` for these pursuers: a CSR matrix and a vector.

        Reference solvers and benchmarks use it to solve the very same system as
        :meth:`solve`; cells are numbered row by row (``k = j·nx + i``).
        """
        st, b, *_ = self._system(pursuers, radius)
        return stencil_matrix(st), b.ravel()

    def assemble(self, pursuers=(), radius: float | None = None, *, rebuild: bool = False):
        """The system's parts for these pursuers: ``(stencil, rhs, area, phi_centres)``.

        By default the incremental path of :meth:`solve` (walls set up once, boxes around
        the discs updated; the arrays are the workspace's and change with the next call);
        ``rebuild=True`` assembles everything from scratch over the whole grid, the
        reference the incremental path must equal.
        """
        make = self._reference_system if rebuild else self._system
        st, b, area, _, phi_c = make(pursuers, radius)
        return st, b, area, phi_c

    def _reference_system(self, pursuers=(), radius: float | None = None):
        """The system rebuilt from scratch over the whole grid (the incremental path's check)."""
        groups = self._groups(pursuers, radius)
        st, b, area, phi_c = self._dim.rebuild(self, groups)
        return st, b, area, groups, phi_c

    def _system(self, pursuers=(), radius: float | None = None):
        """The system for these pursuers, updated in place from the previous one.

        Walls and obstacles were set up once; only the cells in boxes around the discs of
        the last solve (put back to the static values) and of this one (recomputed) change.
        The arrays returned are the workspace's and change with the next call.
        """
        groups = self._groups(pursuers, radius)
        ws = self._ws
        old = ws.boxes
        self._dim.update(self, ws, self._static_ws, groups)
        if self._pending is not None:
            self._pending += old + ws.boxes
        st = Stencil.planar(ws.diag, ws.wx, ws.wy, ws.active)
        return st, ws.b, ws.area, groups, ws.phi_c

    def _groups(self, pursuers, radius) -> list[Discs]:
        P = pursuer_array(pursuers)
        if len(P) == 0:
            return []
        if np.ndim(radius) == 0:
            r = self._check_radius(radius, "pursuers.radius")
            return [Discs(P, r, "pursuers")]
        r = np.asarray(radius, dtype=float)
        if r.shape != (len(P),):
            raise EvadeError(
                f"pursuers.radius: expected a number or {len(P)} radii (one per disc), "
                f"got shape {r.shape}"
            )
        return [Discs(P, check_radii(r, self.world.size, self.cells), "pursuers")]

    def solve(
        self,
        pursuers=(),
        radius: float | None = None,
        *,
        x0: FieldSolution | np.ndarray | None = None,
        tol: float = 1e-8,
        method: str = "multigrid",
        accuracy: Accuracy | None = None,
        points=None,
    ) -> FieldSolution:
        """Solve for pursuers at ``pursuers`` (L, 2), each a disc of radius ``radius`` (δ).

        ``radius`` is one number for every disc, or an array of L radii, one per disc (a
        common value given either way gives the same system).

        ``x0`` (a previous solution or a cell array) is a warm start for iterative methods.
        The multigrid stops at the relative residual ``tol``, or, with ``accuracy`` (an
        :class:`Accuracy`), as soon as the direction of ∇V at ``points`` (m, 2) and the
        equilibrium N are within it (the control loop's rule; ``tol`` still stops it if it
        comes first).
        """
        st, b, area, groups, phi_c = self._system(pursuers, radius)
        solver = monitor = None
        if method == "multigrid":
            solver = self._hierarchy(st)
            if accuracy is not None:
                if not isinstance(accuracy, Accuracy):
                    raise EvadeError(f"accuracy: expected an Accuracy, got {accuracy!r}")
                P = None if points is None else as_points(points)
                active = st.active > 0
                monitor = AccuracyMonitor(self, active, active & (phi_c < 0), P, accuracy)
        V, res, its = self._solve_linear(st, b, method, tol, x0, solver, monitor)
        prior = x0.V if isinstance(x0, FieldSolution) and x0.field is self else None
        return FieldSolution(self, V, area, phi_c, groups, res, its, method, prior)

    @property
    def hierarchy(self) -> MultilevelSolver | None:
        """The multigrid set-up of the last multigrid solve (None before the first)."""
        return self._solver

    def _hierarchy(self, st: Stencil) -> MultilevelSolver:
        """The multigrid hierarchy of the workspace's system, set up once and then updated
        above the boxes the moving discs changed (not rebuilt)."""
        if self._solver is None or self._solver.use_numba != self.use_numba:
            self._solver = multilevel_solver(st, use_numba=self.use_numba)
        else:
            self._solver.update(self._pending)
        self._pending = []
        return self._solver
