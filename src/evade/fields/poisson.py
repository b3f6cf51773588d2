"""The evasion field (docs/model.md §2) on cut cells (§4), in 2-D and 3-D.

A field object owns the grid and the static geometry (walls and obstacles, set up once);
``solve`` takes the moving parts (pursuer discs, or balls in 3-D) and returns a small
:class:`FieldSolution`. What differs by dimension (the cut-cell measures and the box
updates, the sampling) is chosen once per field from a table
(:mod:`evade.discretization.dims`, :mod:`evade.fields.sampling`).
"""

from __future__ import annotations

import copy
import math
from collections import OrderedDict

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..discretization.assembly import Discs, check_radii
from ..discretization.dims import field_dimension
from ..discretization.stencil import Stencil, stencil_components, stencil_matrix
from ..geometry import World, as_points
from ..solver import MultilevelSolver, direct_solve, multilevel_solver
from .base import AccuracyMonitor, CutCellField, pursuer_array
from .config import Accuracy, FieldConfig
from .sampling import sampler
from .solution import FieldSolution

__all__ = ["PoissonField"]


#: how many static set-ups :meth:`PoissonField.shared` keeps
SHARED_CACHE = 4
_SHARED: OrderedDict = OrderedDict()


class PoissonField(CutCellField):
    """The evasion field: ∇²V = −C in Ω', ∂V/∂n + qV = g on every boundary (docs/model.md §2).

    Set up once for a world (grid, obstacle geometry), planar or spatial; :meth:`solve` for
    the pursuers of the moment. ``V`` has its maximum inside and its minimum on the
    boundary; the evader climbs ∇V. The same calls serve both dimensions: points and
    pursuers are (n, d) arrays, ``equilibrium()`` a d-vector.

    Parameters
    ----------
    world : World
        A planar or a 3-D world.
    cells : int, optional
        Cells along the room's longest side (square or cubic cells of size ``h``); default
        128 in 2-D, 32 in 3-D.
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

    The same calls in a 3-D world:

    >>> from evade import Sphere
    >>> field = PoissonField(World(boundary=Sphere((0, 0, 0), 1.0)), cells=12)
    >>> sol = field.solve()
    >>> sol.V.shape, [round(float(c), 1) + 0.0 for c in sol.equilibrium()]
    ((12, 12, 12), [0.0, 0.0, 0.0])
    """

    def __init__(
        self,
        world: World,
        cells: int | None = None,
        C: float = 1.0,
        q: float = 1.0,
        g: float = 1.0,
        pursuer_q: float | None = None,
        pursuer_g: float | None = None,
    ):
        if cells is None and isinstance(world, World):
            cells = field_dimension(world.dim).CELLS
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
        self._sampler = sampler(self.dim)
        ws = self._dim.static(self)
        # the planar box updates put the walls' values back from a pristine copy of the static
        # system; the spatial ones re-assemble from the walls' level set and need none
        self._static_ws = ws if self._dim.RESTORES else None
        self._ws = ws.copy() if self._dim.RESTORES else ws
        # what is computed once from the walls alone, shared with the replicas
        self._walls: dict = {}
        self._reset()

    def _reset(self) -> None:
        # the multigrid set-up on the workspace's arrays and the boxes changed since its last
        # update (collected once there is a hierarchy), the boxes changed since the last
        # solve (what its warm start repairs) and the solves so far (a solution knows its)
        self._solver: MultilevelSolver | None = None
        self._pending: list | None = None
        self._changed: list = []
        self._serial = 0
        self._origin = None  # the field a fork continues (its solutions warm-start this one)
        self._fork_serial = -1  # the origin's solves when the fork was made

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
        kept). It solves exactly as a fresh :meth:`from_config` field; the Poisson evader
        takes its field from here, so that the episodes of a tournament or of a batched RL
        environment set the walls up once.

        Examples
        --------
        >>> from evade import FieldConfig, PoissonField, World
        >>> a = PoissonField.shared(World(), FieldConfig(cells=32))
        >>> b = PoissonField.shared(World(), FieldConfig(cells=32))
        >>> a is b, a.static_workspace is b.static_workspace, a.static is b.static
        (False, True, True)
        """
        key = (world, config)
        base = _SHARED.pop(key, None)
        if base is None:
            base = cls.from_config(world, config)
        _SHARED[key] = base  # the most recent last
        while len(_SHARED) > SHARED_CACHE:
            _SHARED.pop(next(iter(_SHARED)))
        return base.replica()

    @property
    def static_workspace(self):
        """The walls' and obstacles' system with no discs, which the box updates restore
        from (shared by replicas; read only). None where the dimension's updates re-assemble
        from the walls' level set instead (3-D)."""
        return self._static_ws

    def components(self) -> np.ndarray:
        """The connected components of the free space as the walls and obstacles leave it
        on this grid (no discs): a label 0, 1, … per cell (array order), −1 where a cell has
        no free area. Cells with different labels never exchange a flux: V in one
        component does not depend on the pursuers in another (a wall thinner than a cell
        separates too, docs/model.md §4). Computed once, shared with the replicas.

        Examples
        --------
        >>> from evade import PoissonField, Rectangle, World
        >>> rooms = World(boundary=Rectangle((0, 0), (10, 10)),
        ...               obstacles=[Rectangle((5.02, 0), (5.12, 10))])
        >>> int(PoissonField(rooms, cells=64).components().max()) + 1  # two rooms
        2
        """
        got = self._walls.get("components")
        if got is None:
            st = (
                self._static_ws.st
                if self._static_ws is not None
                else self._dim.rebuild(self, [])[0]
            )
            got = self._walls["components"] = stencil_components(st)
        return got

    def replica(self) -> PoissonField:
        """A field of the same world, grid and BVP that shares this one's static set-up
        (geometry of walls and obstacles) but solves on its own: its own system, hierarchy
        and warm starts (what :class:`~evade.fields.batch.FieldBatch` is made of)."""
        twin = copy.copy(self)
        twin._ws = self._ws.copy()
        # the next update puts the walls' rows back in the boxes the discs held here
        twin._ws.boxes = list(self._ws.boxes)
        twin._reset()
        return twin

    def fork(self) -> PoissonField:
        """A field that goes on from this one's present state on its own: the same system
        and boxes, the same record of what changed since the last solve, and this field's
        solutions warm-start it as they would this one, so its next solve gives the numbers
        this field's next solve would; solving it leaves this field as it is (what a
        policy's look ahead uses). It sets up its own hierarchy on its first solve, which
        equals the updated one.

        Examples
        --------
        >>> import numpy as np
        >>> from evade import PoissonField, World
        >>> field = PoissonField(World(), cells=32)
        >>> prev = field.solve([(2.0, 2.0)], 0.5)
        >>> a = field.fork().solve([(2.5, 2.0)], 0.5, x0=prev, tol=1e-3)
        >>> b = field.solve([(2.5, 2.0)], 0.5, x0=prev, tol=1e-3)
        >>> bool(np.array_equal(a.V, b.V, equal_nan=True))
        True
        """
        twin = copy.copy(self)
        twin._ws = self._ws.copy()
        twin._ws.boxes = list(self._ws.boxes)
        twin._solver = None
        twin._pending = None
        twin._changed = list(self._changed)
        twin._origin = self if self._origin is None else self._origin
        # the origin's solutions up to now warm-start it as they would the origin; those the
        # origin makes later belong to another state of its workspace
        twin._fork_serial = self._serial
        return twin

    def _owns(self, sol) -> bool:
        """Whether ``sol`` is a solution of this field (or of the field it forks)."""
        if not isinstance(sol, FieldSolution):
            return False
        if sol.field is self:
            return True
        return (
            self._origin is not None
            and sol.field is self._origin
            and getattr(sol, "serial", None) is not None
            and sol.serial <= self._fork_serial
        )

    def changed_boxes(self) -> list[tuple[slice, ...]]:
        """The cell boxes re-assembled since the last solve (one slice per array axis)."""
        return list(self._changed)

    def warm_start(self, prev: FieldSolution, st) -> np.ndarray:
        """The start of the next solve from ``prev``, a solution of this field: its V
        extrapolated in time (``2·V − V_prior`` where :attr:`extrapolate` is on and ``prev``
        was itself warm-started), the cells a disc has just uncovered filled by extrapolation
        in space from known cells a few layers away, 0 in cells without free area.

        ``st`` is the new system's :class:`Stencil` (or its active cells, a bool array).
        Only the boxes round the discs are repaired; how is the dimension's
        (:mod:`evade.fields.sampling`).
        """
        active = st.active > 0 if isinstance(st, Stencil) else np.asarray(st, dtype=bool)
        return self._sampler.warm_start(
            self, prev, active, self._ws.boxes, self._changed, self._serial
        )

    def system(self, pursuers=(), radius=None, *, rebuild: bool = False):
        """The discrete system ``(A, b)`` for these pursuers: a CSR matrix and a vector.

        Reference solvers and benchmarks use it to solve the very same system as
        :meth:`solve`; cells are numbered in array order (``k = j·nx + i`` in 2-D). The
        workspace's system, brought up to date box by box; ``rebuild=True`` assembles the
        whole grid at once instead (the reference the box updates are tested against).
        """
        st, b, *_ = self.assemble(pursuers, radius, rebuild=rebuild)
        return stencil_matrix(st), b.ravel().copy()

    def assemble(self, pursuers=(), radius=None, *, rebuild: bool = False):
        """The system's parts for these pursuers: ``(stencil, rhs, measure, phi_centres)``
        (``measure``: each cell's free area, or volume in 3-D).

        By default the incremental path of :meth:`solve` (walls set up once, boxes around
        the discs updated; the arrays are the workspace's and change with the next call);
        ``rebuild=True`` assembles everything from scratch over the whole grid, the
        reference the incremental path must equal.
        """
        groups = self._groups(pursuers, radius)
        if rebuild:
            return self._dim.rebuild(self, groups)
        self._update(groups)
        ws = self._ws
        return ws.st, ws.b, ws.measure, ws.phi_c

    def _update(self, groups: list[Discs]) -> None:
        """Bring the workspace to these discs: only the boxes round the discs of the last
        update and of this one change (walls and obstacles were set up once)."""
        changed = self._dim.update(self, self._ws, self._static_ws, groups)
        if self._pending is not None:
            self._pending += changed
        self._changed += changed

    def _groups(self, pursuers, radius) -> list[Discs]:
        P = pursuer_array(pursuers, self.dim)
        if len(P) == 0:
            return []
        if np.ndim(radius) == 0:
            r = self._check_radius(radius, "pursuers.radius")
            return [Discs(P, r, "pursuers", dim=self.dim)]
        r = np.asarray(radius, dtype=float)
        if r.shape != (len(P),):
            raise EvadeError(
                f"pursuers.radius: expected a number or {len(P)} radii (one per disc), "
                f"got shape {r.shape}"
            )
        radii = check_radii(r, self.world.size, self.cells)
        return [Discs(P, radii, "pursuers", dim=self.dim)]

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
        """Solve for pursuers at ``pursuers`` (L, d), each a disc (ball) of radius ``radius``.

        ``radius`` is one number for every disc, or an array of L radii, one per disc (a
        common value given either way gives the same system).

        ``x0`` (a previous solution of this field or a cell array) is a warm start for the
        multigrid. It stops at the relative residual ``tol``, or, with ``accuracy`` (an
        :class:`Accuracy`), as soon as the direction of ∇V at ``points`` (m, d) and the
        equilibrium N are within it (the control loop's rule; ``tol`` still stops it if it
        comes first). ``method="direct"`` solves by sparse LU (the reference).
        """
        tol = float(tol)
        if not (math.isfinite(tol) and 0 < tol < 1):
            raise EvadeError(f"tol: must be a number in (0, 1), got {tol!r}")
        if method not in ("multigrid", "direct"):
            raise EvadeError(f"method: unknown solver {method!r} (known: multigrid, direct)")
        if accuracy is not None and not isinstance(accuracy, Accuracy):
            raise EvadeError(f"accuracy: expected an Accuracy, got {accuracy!r}")
        P = None if points is None else as_points(points, self.dim)
        start = None
        if x0 is not None and not isinstance(x0, FieldSolution):
            start = np.asarray(x0, dtype=float)
            if start.shape != self.shape or not np.all(np.isfinite(start)):
                raise EvadeError(f"x0: expected finite cell values of shape {self.shape}")
        groups = self._groups(pursuers, radius)
        self._update(groups)
        ws = self._ws
        own = self._owns(x0)
        prior = x0.V if own else None
        active = ws.st.active > 0
        # the candidates for N, for the accuracy rule and a solution that keeps its masks
        need = accuracy is not None or not self._sampler.fractions
        free = active & (ws.phi_c < 0) if need else None
        if method == "direct":
            out = direct_solve(ws.st, ws.b, tol=tol)
        else:
            solver = self._hierarchy()
            if own:
                start = self.warm_start(x0, active)
            monitor = None
            if accuracy is not None:
                monitor = AccuracyMonitor(self, active, free, P, accuracy)
            out = solver.solve(
                ws.b, start, tol=tol, maxiter=self.maxiter, monitor=monitor, overwrite_x0=own
            )
        self._changed = []
        self._serial += 1
        sol = FieldSolution(self, out.x, ws.measure, ws.phi_c, groups, out.residuals,
                            out.iterations, method, prior,
                            masks=None if free is None else (active, free))  # fmt: skip
        sol.serial = self._serial
        return sol

    @property
    def hierarchy(self) -> MultilevelSolver | None:
        """The multigrid set-up of the last multigrid solve (None before the first)."""
        return self._solver

    def _hierarchy(self) -> MultilevelSolver:
        """The multigrid hierarchy of the workspace's system, set up once and then updated
        above the boxes the moving discs changed (not rebuilt)."""
        if self._solver is None or self._solver.use_numba != self.use_numba:
            self._solver = multilevel_solver(self._ws.st, use_numba=self.use_numba)
        elif self._pending:
            self._solver.update(self._pending)
        self._pending = []
        return self._solver
