"""The evasion field in a 3-D workspace (issue 9): the cut cells of
:mod:`evade.discretization.cutcell3d` and the same multigrid-CG, set up once and updated.

``PoissonField(world, cells=n)`` on a 3-D world builds a :class:`PoissonField3D`; its
``solve(pursuers=(L, 3), radius=δ)`` returns a :class:`FieldSolution3D` with the 2-D
solution's ``value``, ``gradient``, ``inside``, ``equilibrium()`` (a 3-vector),
``residual_history`` and ``iterations``.

Set up once, solve many times: the walls' system and the multigrid hierarchy are built at the
first solve; each later solve re-assembles only the blocks of cells around the pursuer balls
(where they are now and where they were), brings the coarse levels up to date above those
blocks, and starts from the last solution extrapolated in time, stopping by the
:class:`~evade.Accuracy` rule when one is given (docs/model.md §4).
"""

from __future__ import annotations

import math

import numpy as np

from ..core import validate
from ..core.compiled import HAVE_NUMBA
from ..core.errors import EvadeError
from ..discretization.assembly import Workspace
from ..discretization.dims import field_dimension
from ..discretization.discs import Balls
from ..discretization.grid import Grid, check_resolved, sample_grid
from ..discretization.spatial import BALL_MARGIN as _BALL_MARGIN
from ..discretization.spatial import Block
from ..geometry import World, as_points
from ..solver import direct_solve, multilevel_solver
from .base import AccuracyMonitor, extrapolated
from .config import Accuracy
from .sampling import SPACE, WARM_LAYERS, extend_nd
from .solution import FieldSolution

__all__ = ["Balls", "FieldSolution3D", "PoissonField3D", "pursuer_balls", "sample_grid"]


def pursuer_balls(pursuers, radius, size: float, cells: int) -> Balls | None:
    """The pursuers' balls checked at the boundary: positions ``(L, 3)`` (or one point),
    finite; ``radius`` positive and resolved by a grid of ``cells`` over ``size``. None when
    there are no pursuers."""
    P = np.asarray(pursuers if pursuers is not None else [], dtype=float)
    if P.size == 0:
        return None
    P = P.reshape(-1, 3) if P.ndim == 1 and P.size == 3 else P
    if P.ndim != 2 or P.shape[1] != 3:
        raise EvadeError(f"pursuers: expected an (L, 3) array of positions, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise EvadeError("pursuers: positions must be finite")
    r = validate.number(radius, "pursuers.radius", positive=True)
    return Balls(P, check_resolved(r, size, cells, "pursuers.radius"))


class PoissonField3D(Grid):
    """The evasion field of docs/model.md §2 on a 3-D world (see :mod:`.poisson3d`).

    Parameters are those of :class:`~evade.PoissonField`; ``cells`` counts cells along the
    room's longest side.

    Examples
    --------
    >>> from evade import PoissonField, Sphere, World
    >>> field = PoissonField(World(boundary=Sphere((0, 0, 0), 1.0)), cells=12)
    >>> sol = field.solve()
    >>> sol.V.shape, [round(float(c), 1) + 0.0 for c in sol.equilibrium()]
    ((12, 12, 12), [0.0, 0.0, 0.0])
    """

    dim = 3
    #: iteration cap of the multigrid-CG solver (it raises past it)
    maxiter = 100
    #: the compiled 3-D smoother, residual and transfers (False: the NumPy reference kernels)
    use_numba = HAVE_NUMBA
    #: warm starts extrapolate linearly in time from the last two solutions
    extrapolate = True

    def __init__(
        self, world: World, cells=32, C=1.0, q=1.0, g=1.0, pursuer_q=None, pursuer_g=None
    ):
        if not isinstance(world, World) or world.dim != 3:
            raise EvadeError("world: PoissonField3D needs a 3-D evade.World")
        self.cells = validate.integer(cells, "field.cells", minimum=4)
        self.C = validate.number(C, "field.C", positive=True)
        self.q = validate.number(q, "field.q", positive=True)
        self.g = validate.number(g, "field.g", nonnegative=True)
        self.pursuer_q = self.q if pursuer_q is None else validate.number(
            pursuer_q, "field.pursuer_q", positive=True
        )  # fmt: skip
        self.pursuer_g = self.g if pursuer_g is None else validate.number(
            pursuer_g, "field.pursuer_g", nonnegative=True
        )  # fmt: skip
        Grid.__init__(self, world, self.cells)
        self.phi_nodes = self.sample(world.signed_distance, "nodes")
        self.phi_centres = self.sample(world.signed_distance, "centres")
        self._dim = field_dimension(3)
        self._ws = None
        self._solver = None
        self._pending: list[Block] = []
        self._changed: list[Block] = []
        self._serial = 0  # solves so far (a solution knows its number)

    @classmethod
    def from_config(cls, world: World, config) -> PoissonField3D:
        return cls(world, cells=config.cells, C=config.C, q=config.q, g=config.g,
                   pursuer_q=config.pursuer_q, pursuer_g=config.pursuer_g)  # fmt: skip

    def replica(self) -> PoissonField3D:
        """A field on the same grid with its own set-up (for solving in parallel)."""
        return PoissonField3D(self.world, self.cells, self.C, self.q, self.g,
                              self.pursuer_q, self.pursuer_g)  # fmt: skip

    def _balls(self, pursuers, radius) -> Balls | None:
        return pursuer_balls(pursuers, radius, self.world.size, self.cells)

    # -- the system, set up once and updated around the balls --------------------------

    def _workspace(self) -> Workspace:
        if self._ws is None:
            self._ws = self._dim.static(self)
        return self._ws

    def _ball_block(self, c: np.ndarray, r: float) -> Block:
        """The cells whose nodes a ball at ``c`` can move, with the margin (clipped)."""
        return self.ball_block(c, r, _BALL_MARGIN)

    def _update(self, balls: Balls | None) -> list[Block]:
        """Bring the workspace to these balls: re-assemble the blocks around them, now and
        before (which restores the walls' rows where a ball has left). Returns the blocks."""
        todo = self._dim.update(self, self._workspace(), None, balls)
        self._pending.extend(todo)
        self._changed.extend(todo)  # since the last solve (what its warm start must repair)
        return todo

    def _reference_system(self, pursuers=(), radius=None):
        """The whole system assembled at once (what the block updates must reproduce)."""
        return self._dim.rebuild(self, self._balls(pursuers, radius))

    def system(self, pursuers=(), radius=None, *, rebuild: bool = False):
        """The discrete system ``(A, b)`` for these pursuers (CSR matrix, vector).

        The workspace's, brought up to date block by block; ``rebuild=True`` assembles the
        whole grid at once instead (the reference the block updates are tested against).
        """
        from ..discretization.stencil import stencil_matrix

        if rebuild:
            st, b, _ = self._reference_system(pursuers, radius)
            return stencil_matrix(st), b.ravel()
        self._update(self._balls(pursuers, radius))
        ws = self._ws
        return stencil_matrix(ws.st), ws.b.ravel().copy()

    def changed_boxes(self) -> list[tuple[slice, slice, slice]]:
        """The cell blocks re-assembled since the last solve (one slice per array axis)."""
        return [tuple(slice(lo, hi) for lo, hi in blk) for blk in self._changed]

    @property
    def hierarchy(self):
        """The multigrid set-up (None before the first multigrid solve)."""
        return self._solver

    def _hierarchy(self):
        """Set up once, then updated above the blocks the balls changed (not rebuilt)."""
        ws = self._ws
        if self._solver is None or self._solver.use_numba != self.use_numba:
            self._solver = multilevel_solver(ws.st, use_numba=self.use_numba)
        elif self._pending:
            self._solver.update([tuple(slice(lo, hi) for lo, hi in b) for b in self._pending])
        self._pending = []
        return self._solver

    # -- solving ---------------------------------------------------------------------------

    def warm_start(self, prev: FieldSolution3D, active: np.ndarray) -> np.ndarray:
        """The previous V extrapolated in time (``2·V − V_prior`` where :attr:`extrapolate`
        and ``prev`` was itself warm-started), the cells a ball has just uncovered filled by
        extrapolation in space and those it has just covered set to 0 (only the changed
        blocks can hold either; the compiled fill stops extending as soon as it has reached
        every uncovered cell, which gives them the same values)."""
        if prev.serial != self._serial:
            # not the last solution: the blocks changed since are not known, repair all
            return np.where(active, prev.extended_values(), 0.0)
        if self.extrapolate and prev.prior is not None:
            x = extrapolated(prev.V, prev.prior, self.use_numba)
        else:
            x = np.where(prev.active, prev.V, 0.0)
        m = WARM_LAYERS
        if self.use_numba:
            from .nb_space import nb_fill_uncovered3

            if self._changed:
                blocks = np.array([[v for lohi in b for v in lohi] for b in self._changed])
                nb_fill_uncovered3(x, prev.V, active, prev.active, blocks, m)
            return x
        for (k0, k1), (j0, j1), (i0, i1) in self._changed:
            blk = (slice(k0, k1), slice(j0, j1), slice(i0, i1))
            now, before = active[blk], prev.active[blk]
            x[blk] = np.where(now, x[blk], 0.0)
            new = now & ~before
            if np.any(new):
                w = (slice(max(k0 - m, 0), k1 + m), slice(max(j0 - m, 0), j1 + m),
                     slice(max(i0 - m, 0), i1 + m))  # fmt: skip
                E = extend_nd(prev.V[w], m)
                inner = tuple(
                    slice(b.start - a.start, b.stop - a.start) for a, b in zip(w, blk, strict=True)
                )
                x[blk] = np.where(new, E[inner], x[blk])
        return x

    def solve(
        self,
        pursuers=(),
        radius=None,
        *,
        x0=None,
        tol: float = 1e-8,
        method: str = "multigrid",
        accuracy: Accuracy | None = None,
        points=None,
    ) -> FieldSolution3D:
        """Solve for pursuer balls at ``pursuers`` (L, 3) of radius ``radius``.

        ``x0`` (a previous solution of this field or a cell array) warm-starts the multigrid.
        It stops at the relative residual ``tol``, or, with ``accuracy`` (an
        :class:`~evade.Accuracy`), as soon as the direction of ∇V at ``points`` (m, 3) and
        the equilibrium N are within it (``tol`` still stops it if it comes first).
        """
        tol = float(tol)
        if not (math.isfinite(tol) and 0 < tol < 1):
            raise EvadeError(f"tol: must be a number in (0, 1), got {tol!r}")
        if method not in ("multigrid", "direct"):
            raise EvadeError(f"method: unknown solver {method!r} (known: multigrid, direct)")
        if accuracy is not None and not isinstance(accuracy, Accuracy):
            raise EvadeError(f"accuracy: expected an Accuracy, got {accuracy!r}")
        P = None if points is None else as_points(points, 3)
        start = None
        if x0 is not None and not isinstance(x0, FieldSolution3D):
            start = np.asarray(x0, dtype=float)
            if start.shape != self.shape or not np.all(np.isfinite(start)):
                raise EvadeError(f"x0: expected finite cell values of shape {self.shape}")
            start = start.copy()
        balls = self._balls(pursuers, radius)
        self._update(balls)
        ws = self._ws
        active = ws.measure > 0.0
        free = active & (ws.phi_c < 0.0)
        prior = None
        if method == "direct":
            out = direct_solve(ws.st, ws.b, tol=tol)
        else:
            if isinstance(x0, FieldSolution3D) and x0.field is self:
                start = self.warm_start(x0, active)
                prior = x0.V
            monitor = None
            if accuracy is not None:
                look = SPACE.look(self, active, free, P)
                monitor = AccuracyMonitor(self, active, free, P, accuracy, look=look)
            out = self._hierarchy().solve(
                ws.b, start, tol=tol, maxiter=self.maxiter, monitor=monitor,
                overwrite_x0=start is not None,
            )  # fmt: skip
        self._changed = []
        self._serial += 1
        sol = FieldSolution3D(self, out.x, active, free, balls, out.residuals,
                              out.iterations, method, prior)  # fmt: skip
        sol.serial = self._serial
        return sol


class FieldSolution3D(FieldSolution):
    """One solved 3-D field: a :class:`~evade.fields.solution.FieldSolution` (trilinear V
    and ∇V, the equilibrium, diagnostics) with the 3-D constructor.

    ``V`` (nz, ny, nx) is NaN in cells with no free volume; ``free`` marks the cells whose
    centre is in the free region (the candidates for N); ``prior`` is the V this solve was
    warm-started from (None if it was not).
    """

    def __init__(self, owner, V, active, free, balls, residuals, iterations, method, prior=None):
        self._init_masks(owner, V, active, free, balls, residuals, iterations, method, prior)
