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
from ..core.numeric import parabola_offset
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
from .solution import extend_nd

__all__ = ["Balls", "FieldSolution3D", "PoissonField3D", "pursuer_balls", "sample_grid"]

# layers of blocked cells given extrapolated values (for interpolation), as in 2-D
_EXTENSION_LAYERS = 3
# value/gradient at a few points work on the block of cells around them, this many cells
# wider on every side (more than the 2·layers + 2 cells the extension and the central
# differences reach, so the block's numbers are the whole grid's)
_WINDOW = 10
# up to this many points are sampled straight from the cells when they can be
_QUICK_POINTS = 64
# layers of extrapolation that fill the cells a moving ball uncovers, for a warm start
_WARM_LAYERS = 8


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
        m = _WARM_LAYERS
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
                look = _Look(self, active, free, P)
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


def _window(o: PoissonField3D, P: np.ndarray, margin: int):
    """The block of cells (slices per array axis) around the points ``P`` (n, 3), ``margin``
    cells wider on every side, or None when it would be most of the grid."""
    f = (P - np.array(o.origin)) / o.h - 0.5
    n = np.array([o.nx, o.ny, o.nz])
    lo = np.maximum(np.floor(f.min(axis=0)).astype(int) - margin, 0)
    hi = np.minimum(np.floor(f.max(axis=0)).astype(int) + 2 + margin, n)
    if np.prod(hi - lo) * 2 > np.prod(n):
        return None
    return tuple(slice(int(lo[a]), int(hi[a])) for a in (2, 1, 0))


def _trilinear(o: PoissonField3D, F: np.ndarray, P: np.ndarray, at=(0, 0, 0)) -> np.ndarray:
    """Trilinear interpolation in the cell values ``F``, a block of the grid whose first
    cell is ``at`` (k, j, i); the block must hold every point's eight cells."""
    n = np.array([o.nx, o.ny, o.nz])
    f = np.clip((P - np.array(o.origin)) / o.h - 0.5, 0.0, n - 1.0)
    i0 = np.minimum(np.floor(f).astype(int), np.maximum(n - 2, 0))
    t = f - i0
    out = np.zeros(len(P))
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                w = (
                    (t[:, 0] if dx else 1 - t[:, 0])
                    * (t[:, 1] if dy else 1 - t[:, 1])
                    * (t[:, 2] if dz else 1 - t[:, 2])
                )
                i = np.minimum(i0[:, 0] + dx, o.nx - 1) - at[2]
                j = np.minimum(i0[:, 1] + dy, o.ny - 1) - at[1]
                k = np.minimum(i0[:, 2] + dz, o.nz - 1) - at[0]
                out += w * F[k, j, i]
    return out


def _extended(o: PoissonField3D, V: np.ndarray, window=None):
    """``(E, ∂x, ∂y, ∂z)``: ``V`` (NaN off the free cells) extended a few layers, and its
    central differences, on ``window`` (slices) or the whole grid."""
    W = V if window is None else V[window]
    if o.use_numba:
        from .nb_space import nb_extend3

        E = nb_extend3(np.ascontiguousarray(W), _EXTENSION_LAYERS)
        if np.isnan(E).any():
            E[np.isnan(E)] = np.nanmin(W)
    else:
        E = extend_nd(W, _EXTENSION_LAYERS)
    gz, gy, gx = (
        np.gradient(E, o.h, axis=a) if E.shape[a] >= 2 else np.zeros_like(E) for a in range(3)
    )
    return E, gx, gy, gz


def _equilibrium(o: PoissonField3D, V: np.ndarray, candidates: np.ndarray):
    """``(cell, N)``: the highest candidate cell and N refined by a parabola per axis."""
    if o.use_numba:
        from .nb_plane import nb_argmax_where

        flat = int(nb_argmax_where(V, candidates))
    else:
        flat = int(np.argmax(np.where(candidates, V, -np.inf)))
    # an empty mask (balls over every free cell) gives −1: the first cell, as in the plane
    k, j, i = np.unravel_index(max(flat, 0), V.shape)
    Vm = _Masked(V, candidates)
    p = np.array([o.xc[i], o.yc[j], o.zc[k]])
    idx = [k, j, i]
    for axis, comp in ((2, 0), (1, 1), (0, 2)):  # array axis → coordinate
        m = idx[axis]
        if 0 < m < Vm.shape[axis] - 1:
            lo, hi = list(idx), list(idx)
            lo[axis] -= 1
            hi[axis] += 1
            p[comp] += o.h * parabola_offset(Vm[tuple(lo)], Vm[tuple(idx)], Vm[tuple(hi)])
    return flat, p


def _quick_samples(o: PoissonField3D, V: np.ndarray, active: np.ndarray, P: np.ndarray):
    """``(V, ∇V)`` at a few points straight from the cells (compiled) when every point
    is well inside the free cells (no extension needed), else None."""
    if not o.use_numba or len(P) > _QUICK_POINTS:
        return None
    from .nb_space import nb_sample3

    val, grad, ok = np.empty(len(P)), np.empty((len(P), 3)), np.empty(len(P), dtype=bool)
    nb_sample3(V, active, np.array(o.origin), o.h, np.ascontiguousarray(P, dtype=float),
               val, grad, ok)  # fmt: skip
    return (val, grad) if ok.all() else None


class _Masked:
    """``V`` read as −inf off ``mask`` (for the few neighbours N's refinement looks at)."""

    def __init__(self, V, mask):
        self.V, self.mask, self.shape = V, mask, V.shape

    def __getitem__(self, idx):
        return float(self.V[idx]) if self.mask[idx] else -np.inf


class _Look:
    """What the accuracy rule looks at in a 3-D iterate: N's cell, N, ∇V at the points."""

    def __init__(self, field: PoissonField3D, active, free, points):
        self.field = field
        self.active = active
        self.candidates = free if np.any(free) else active
        self.points = points
        self.window = None if points is None or len(points) == 0 else _window(
            field, points, _WINDOW
        )  # fmt: skip

    def __call__(self, x: np.ndarray):
        o = self.field
        k, N = _equilibrium(o, x, self.candidates)
        if self.points is None or len(self.points) == 0:
            return k, N, None
        quick = _quick_samples(o, x, self.active, self.points)
        if quick is not None:
            return k, N, quick[1]
        w = self.window
        V = np.where(self.active, x, np.nan) if w is None else np.where(
            self.active[w], x[w], np.nan
        )  # fmt: skip
        _, gx, gy, gz = _extended(o, V)
        at = (0, 0, 0) if w is None else (w[0].start, w[1].start, w[2].start)
        return k, N, np.column_stack([_trilinear(o, F, self.points, at) for F in (gx, gy, gz)])


class FieldSolution3D:
    """One solved 3-D field: trilinear V and ∇V, the equilibrium, diagnostics.

    ``V`` (nz, ny, nx) is NaN in cells with no free volume; ``free`` marks the cells whose
    centre is in the free region (the candidates for N); ``prior`` is the V this solve was
    warm-started from (None if it was not).
    """

    def __init__(self, owner, V, active, free, balls, residuals, iterations, method, prior):
        self._owner = owner
        self.active = active
        self.V = np.where(active, V, np.nan)
        self.free = free
        self._balls = balls
        self.residual_history = list(residuals)
        self.iterations = int(iterations)
        self.method = method
        self.prior = prior
        self.serial = 0  # which solve of its field made it
        self._full = None

    @property
    def field(self):
        return self._owner

    @property
    def residual(self) -> float:
        return self.residual_history[-1]

    def extended_values(self) -> np.ndarray:
        """V on the whole grid, extrapolated a few cells past the free region's edge."""
        return self._extended_at(None)[0]

    def _extended_at(self, window):
        if window is not None:
            return _extended(self._owner, self.V, window)
        if self._full is None:
            self._full = _extended(self._owner, self.V)
        return self._full

    def _sample(self, P: np.ndarray, which) -> list[np.ndarray]:
        o = self._owner
        quick = _quick_samples(o, self.V, self.active, P)
        if quick is not None:
            return [quick[0]] if which == (0,) else [quick[1][:, a] for a in range(3)]
        w = None if self._full is not None else _window(o, P, _WINDOW)
        arrays = self._extended_at(w)
        at = (0, 0, 0) if w is None else (w[0].start, w[1].start, w[2].start)
        return [_trilinear(o, arrays[k], P, at) for k in which]

    def value(self, points) -> np.ndarray:
        """V at ``points`` (n, 3), trilinear in the cell values."""
        return self._sample(as_points(points, 3), (0,))[0]

    def gradient(self, points) -> np.ndarray:
        """∇V at ``points`` (n, 3): central differences, trilinearly interpolated."""
        return np.column_stack(self._sample(as_points(points, 3), (1, 2, 3)))

    def inside(self, points) -> np.ndarray:
        """Points in this solve's free region (outside obstacles and every ball)."""
        P = as_points(points, 3)
        phi = self._owner.world.signed_distance(P)
        if self._balls is not None:
            phi = np.maximum(phi, self._balls.phi(P))
        return phi < 0.0

    def equilibrium(self) -> np.ndarray:
        """The emergent equilibrium N: the maximum of V over the free cells, refined along
        each axis by the parabola through the best cell and its two neighbours."""
        ok = self.free if np.any(self.free) else self.active
        return _equilibrium(self._owner, self.V, ok)[1]
