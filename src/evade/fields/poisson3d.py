"""The evasion field in a 3-D workspace (issue 9): the cut cells of
:mod:`evade.discretization.cutcell3d` and the same multigrid-CG, warm-started.

``PoissonField(world, cells=n)`` on a 3-D world builds a :class:`PoissonField3D`; its
``solve(pursuers=(L, 3), radius=δ)`` returns a :class:`FieldSolution3D` with the 2-D
solution's ``value``, ``gradient``, ``inside``, ``equilibrium()`` (a 3-vector),
``residual_history`` and ``iterations``. This first 3-D version re-assembles the whole
system each solve (no incremental box update yet).
"""

from __future__ import annotations

import math

import numpy as np

from ..core import validate
from ..core.compiled import HAVE_NUMBA
from ..core.errors import EvadeError
from ..core.numeric import parabola_offset
from ..discretization.assembly import check_resolved
from ..discretization.cutcell3d import assemble_3d
from ..geometry import World, as_points
from ..solver import direct_solve, multilevel_solver
from .solution import extend_nd

__all__ = ["Balls", "FieldSolution3D", "PoissonField3D"]

# layers of blocked cells given extrapolated values (for interpolation), as in 2-D
_EXTENSION_LAYERS = 3


class Balls:
    """Pursuer balls: centres (k, 3) and a common radius."""

    def __init__(self, centres, radius: float):
        self.centres = np.asarray(centres, dtype=float).reshape(-1, 3)
        self.radius = float(radius)

    def phi(self, P: np.ndarray) -> np.ndarray:
        """Level set of the balls' outside: positive inside a ball, shape (n,)."""
        if len(self.centres) == 0:
            return np.full(len(P), -np.inf)
        d = np.linalg.norm(P[:, None, :] - self.centres[None, :, :], axis=2)
        return self.radius - d.min(axis=1)


class PoissonField3D:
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
    maxiter = 100
    #: the compiled 3-D smoother, residual and transfers (False: the NumPy reference kernels)
    use_numba = HAVE_NUMBA

    def __init__(
        self, world: World, cells=32, C=1.0, q=1.0, g=1.0, pursuer_q=None, pursuer_g=None
    ):
        if not isinstance(world, World) or world.dim != 3:
            raise EvadeError("world: PoissonField3D needs a 3-D evade.World")
        self.world = world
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
        b = world.bounds
        lo = np.array(b[:3])
        ext = np.array(b[3:]) - lo
        self.h = h = float(ext.max()) / self.cells
        self.nx, self.ny, self.nz = (max(1, math.ceil(e / h - 1e-9)) for e in ext)
        self.origin = tuple(float(v) for v in lo)
        self.shape = (self.nz, self.ny, self.nx)
        self.xc, self.yc, self.zc = (
            lo[a] + h * (np.arange(n) + 0.5) for a, n in enumerate((self.nx, self.ny, self.nz))
        )
        xn, yn, zn = (
            lo[a] + h * np.arange(n + 1) for a, n in enumerate((self.nx, self.ny, self.nz))
        )
        Z, Y, X = np.meshgrid(zn, yn, xn, indexing="ij")
        self._nodes = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
        Z, Y, X = np.meshgrid(self.zc, self.yc, self.xc, indexing="ij")
        self._centres = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
        node_shape = (self.nz + 1, self.ny + 1, self.nx + 1)
        self.phi_nodes = world.signed_distance(self._nodes).reshape(node_shape)
        self.phi_centres = world.signed_distance(self._centres).reshape(self.shape)
        self._solver = None

    @classmethod
    def from_config(cls, world: World, config) -> PoissonField3D:
        return cls(world, cells=config.cells, C=config.C, q=config.q, g=config.g,
                   pursuer_q=config.pursuer_q, pursuer_g=config.pursuer_g)  # fmt: skip

    def _balls(self, pursuers, radius) -> Balls | None:
        P = np.asarray(pursuers if pursuers is not None else [], dtype=float)
        if P.size == 0:
            return None
        P = P.reshape(-1, 3) if P.ndim == 1 and P.size == 3 else P
        if P.ndim != 2 or P.shape[1] != 3:
            raise EvadeError(f"pursuers: expected an (L, 3) array of positions, got {P.shape}")
        if not np.all(np.isfinite(P)):
            raise EvadeError("pursuers: positions must be finite")
        r = validate.number(radius, "pursuers.radius", positive=True)
        return Balls(P, check_resolved(r, self.world.size, self.cells, "pursuers.radius"))

    def _system(self, pursuers=(), radius=None):
        balls = self._balls(pursuers, radius)
        phin, phic = self.phi_nodes, self.phi_centres
        parts = ()
        if balls is not None:
            bn = balls.phi(self._nodes).reshape(phin.shape)
            phic = np.maximum(phic, balls.phi(self._centres).reshape(phic.shape))
            parts = ((phin, self.q, self.g), (bn, self.pursuer_q, self.pursuer_g))
            phin = np.maximum(phin, bn)
        st, b, geo = assemble_3d(phin, phic, self.h, self.C, self.q, self.g, parts=parts)
        return st, b, geo, balls, phic

    def system(self, pursuers=(), radius=None):
        """The discrete system ``(A, b)`` for these pursuers (CSR matrix, vector)."""
        from ..discretization.stencil import stencil_matrix

        st, b, *_ = self._system(pursuers, radius)
        return stencil_matrix(st), b.ravel()

    @property
    def hierarchy(self):
        """The multigrid set-up of the last multigrid solve (None before the first)."""
        return self._solver

    def solve(
        self,
        pursuers=(),
        radius=None,
        *,
        x0=None,
        tol: float = 1e-8,
        method: str = "multigrid",
        accuracy=None,
        points=None,
    ) -> FieldSolution3D:
        """Solve for pursuer balls at ``pursuers`` (L, 3) of radius ``radius``.

        ``x0`` (a previous solution of this field or a cell array) warm-starts the multigrid;
        ``accuracy`` and ``points`` are accepted for the 2-D interface and ignored (this
        version stops at ``tol``).
        """
        tol = float(tol)
        if not (math.isfinite(tol) and 0 < tol < 1):
            raise EvadeError(f"tol: must be a number in (0, 1), got {tol!r}")
        st, b, geo, balls, phic = self._system(pursuers, radius)
        if method == "direct":
            out = direct_solve(st, b, tol=tol)
        elif method == "multigrid":
            start = None
            if isinstance(x0, FieldSolution3D) and x0.field is self:
                start = np.where(st.active > 0, x0.extended_values(), 0.0)
            elif x0 is not None and not isinstance(x0, FieldSolution3D):
                start = np.asarray(x0, dtype=float)
                if start.shape != self.shape or not np.all(np.isfinite(start)):
                    raise EvadeError(f"x0: expected finite cell values of shape {self.shape}")
            self._solver = multilevel_solver(st, use_numba=self.use_numba)
            out = self._solver.solve(b, start, tol=tol, maxiter=self.maxiter)
        else:
            raise EvadeError(f"method: unknown solver {method!r} (known: multigrid, direct)")
        return FieldSolution3D(self, out.x, geo.volume, phic, balls, out.residuals,
                               out.iterations, method)  # fmt: skip


class FieldSolution3D:
    """One solved 3-D field: trilinear V and ∇V, the equilibrium, diagnostics.

    ``V`` (nz, ny, nx) is NaN in cells with no free volume; ``free`` marks the cells whose
    centre is in the free region (the candidates for N).
    """

    def __init__(self, owner, V, volume, phi_centres, balls, residuals, iterations, method):
        self._owner = owner
        self.active = volume > 0.0
        self.V = np.where(self.active, V, np.nan)
        self.free = self.active & (phi_centres < 0)
        self._balls = balls
        self.residual_history = list(residuals)
        self.iterations = int(iterations)
        self.method = method
        self.prior = None
        self._full = None

    @property
    def field(self):
        return self._owner

    @property
    def residual(self) -> float:
        return self.residual_history[-1]

    def extended_values(self) -> np.ndarray:
        """V on the whole grid, extrapolated a few cells past the free region's edge."""
        return self._extended()[0]

    def _extended(self):
        if self._full is None:
            E = extend_nd(self.V, _EXTENSION_LAYERS)
            gz, gy, gx = np.gradient(E, self._owner.h)
            self._full = (E, gx, gy, gz)
        return self._full

    def _trilinear(self, F: np.ndarray, P: np.ndarray) -> np.ndarray:
        o = self._owner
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
                    i = np.minimum(i0[:, 0] + dx, o.nx - 1)
                    j = np.minimum(i0[:, 1] + dy, o.ny - 1)
                    k = np.minimum(i0[:, 2] + dz, o.nz - 1)
                    out += w * F[k, j, i]
        return out

    def value(self, points) -> np.ndarray:
        """V at ``points`` (n, 3), trilinear in the cell values."""
        return self._trilinear(self._extended()[0], as_points(points, 3))

    def gradient(self, points) -> np.ndarray:
        """∇V at ``points`` (n, 3): central differences, trilinearly interpolated."""
        P = as_points(points, 3)
        _, gx, gy, gz = self._extended()
        return np.column_stack([self._trilinear(F, P) for F in (gx, gy, gz)])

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
        o = self._owner
        ok = self.free if np.any(self.free) else self.active
        Vm = np.where(ok, self.V, -np.inf)
        k, j, i = np.unravel_index(int(np.argmax(Vm)), Vm.shape)
        p = np.array([o.xc[i], o.yc[j], o.zc[k]])
        idx = [k, j, i]
        for axis, comp in ((2, 0), (1, 1), (0, 2)):  # array axis → coordinate
            m = idx[axis]
            if 0 < m < Vm.shape[axis] - 1:
                lo, hi = list(idx), list(idx)
                lo[axis] -= 1
                hi[axis] += 1
                p[comp] += o.h * parabola_offset(Vm[tuple(lo)], Vm[tuple(idx)], Vm[tuple(hi)])
        return p
