"""The evasion field (MODEL.md §2) and the harmonic baseline (§5) on cut cells (§4).

A field object owns the grid and the static geometry (walls and obstacles, set up once);
``solve`` takes the moving parts (pursuer discs, a target) and returns a small
:class:`FieldSolution`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ._config import FieldConfig
from ._cutcell import CutGeometry, corners, edge_fraction, interface_length, polygon_measures
from ._errors import EvadeError, SolverError
from ._geometry import World, _as_points
from ._multigrid import HAVE_NUMBA, Stencil, mg_pcg

__all__ = ["FieldGrid", "FieldSolution", "HarmonicField", "PoissonField", "stencil_matrix"]

# a disc must be at least this many cells in radius to be resolved by the grid
MIN_RADIUS_CELLS = 1.5
# layers of cells outside the free region that get extrapolated values (for interpolation)
_EXTENSION_LAYERS = 3
# up to this many points, value/gradient work on windows of ±_WINDOW cells around each
# (wide enough that the extension and the differences inside match the whole-grid ones)
_LOCAL_POINTS = 16
# layers of extrapolation that fill the cells a moving disc uncovers, for a warm start
_WARM_LAYERS = 8
_WINDOW = 10


@dataclass(frozen=True)
class FieldGrid:
    """Cell-centre coordinates and values of a solved field, for plotting.

    ``V`` is NaN in cells with no free area; ``area_fraction`` is each cell's free fraction.
    """

    x: np.ndarray  # (nx,)
    y: np.ndarray  # (ny,)
    V: np.ndarray  # (ny, nx)
    area_fraction: np.ndarray  # (ny, nx)
    h: float

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the grid, as matplotlib's ``imshow`` wants it."""
        h2 = self.h / 2
        return (self.x[0] - h2, self.x[-1] + h2, self.y[0] - h2, self.y[-1] + h2)


class _Discs:
    """Moving discs of one boundary kind: centres (k, 2) and a common radius."""

    def __init__(self, centres, radius: float, name: str):
        self.centres = np.asarray(centres, dtype=float).reshape(-1, 2)
        self.radius = float(radius)
        self.name = name

    def phi(self, P: np.ndarray) -> np.ndarray:
        """Level set of the discs' outside: positive inside a disc, shape (n,)."""
        if len(self.centres) == 0:
            return np.full(len(P), -np.inf)
        d = np.hypot(
            P[:, None, 0] - self.centres[None, :, 0], P[:, None, 1] - self.centres[None, :, 1]
        )
        return self.radius - d.min(axis=1)


@dataclass
class _Workspace:
    """The arrays of one system, patched in place box by box (see ``PoissonField._system``)."""

    area: np.ndarray
    phi_c: np.ndarray
    diag: np.ndarray
    b: np.ndarray
    active: np.ndarray
    wx: np.ndarray
    wy: np.ndarray
    boxes: list = dataclasses.field(default_factory=list)

    def copy(self) -> _Workspace:
        return _Workspace(
            *(a.copy() for a in (self.area, self.phi_c, self.diag, self.b, self.active)),
            self.wx.copy(),
            self.wy.copy(),
        )


def _min_distance(X: np.ndarray, Y: np.ndarray, centres: np.ndarray) -> np.ndarray:
    d = np.full(X.shape, np.inf)
    for cx, cy in centres:
        d = np.minimum(d, np.hypot(X - cx, Y - cy))
    return d


class _CutCellField:
    """Grid, static geometry and the moving-disc update shared by both fields."""

    #: iteration cap of the multigrid-CG solver (it raises past it)
    maxiter = 100
    #: use the compiled kernels (False: the NumPy reference path)
    use_numba = HAVE_NUMBA

    def __init__(self, world: World, cells: int):
        if not isinstance(world, World):
            raise EvadeError(f"world: expected an evade.World, got {type(world).__name__}")
        if isinstance(cells, bool) or not isinstance(cells, (int, np.integer)) or cells < 4:
            raise EvadeError(f"field.cells: must be an integer ≥ 4, got {cells!r}")
        self.world = world
        self.cells = int(cells)
        x0, y0, x1, y1 = world.bounds
        h = max(x1 - x0, y1 - y0) / self.cells
        self.h = h
        self.nx = max(1, math.ceil((x1 - x0) / h - 1e-9))
        self.ny = max(1, math.ceil((y1 - y0) / h - 1e-9))
        self.origin = (x0, y0)
        self.xn = x0 + h * np.arange(self.nx + 1)
        self.yn = y0 + h * np.arange(self.ny + 1)
        self.xc = x0 + h * (np.arange(self.nx) + 0.5)
        self.yc = y0 + h * (np.arange(self.ny) + 0.5)
        XN, YN = np.meshgrid(self.xn, self.yn)
        self._node_points = np.column_stack([XN.ravel(), YN.ravel()])
        self.phi_nodes = world.signed_distance(self._node_points).reshape(XN.shape)
        XC, YC = np.meshgrid(self.xc, self.yc)
        self._centre_points = np.column_stack([XC.ravel(), YC.ravel()])
        self.phi_centres = world.signed_distance(self._centre_points).reshape(XC.shape)
        self.static = CutGeometry.from_nodes(self.phi_nodes, h)
        if not np.any(self.static.area > 0):
            raise EvadeError("world: the free space is empty on this grid")

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): cells along y and x."""
        return (self.ny, self.nx)

    def _check_radius(self, radius, what: str) -> float:
        r = float(radius)
        if not (math.isfinite(r) and r > 0):
            raise EvadeError(f"{what}: must be a positive number, got {radius!r}")
        if r < MIN_RADIUS_CELLS * self.h:
            need = math.ceil(MIN_RADIUS_CELLS * self.world.size / r)
            raise EvadeError(
                f"{what}: {r:g} is under {MIN_RADIUS_CELLS} cells of this grid "
                f"(h = {self.h:.4g}); use at least {need} cells or a larger radius"
            )
        return r

    def _node_box(self, centre, r: float, margin: int = 1) -> tuple[slice, slice]:
        """Node slices covering the disc plus ``margin`` nodes on every side."""
        x0, y0 = self.origin
        h = self.h
        i0 = max(0, math.floor((centre[0] - r - x0) / h) - margin)
        i1 = min(self.nx, math.ceil((centre[0] + r - x0) / h) + margin)
        j0 = max(0, math.floor((centre[1] - r - y0) / h) - margin)
        j1 = min(self.ny, math.ceil((centre[1] + r - y0) / h) + margin)
        return slice(j0, j1 + 1), slice(i0, i1 + 1)

    def geometry(self, groups: list[_Discs]):
        """Cut geometry with the discs removed, and each disc group's share of ``ℓ``.

        Returns ``(geo, phi_nodes, shares)`` with ``shares[name]`` the (ny, nx) boundary length
        belonging to that group; the rest of ``geo.ell`` belongs to the walls.
        """
        phi = self.phi_nodes.copy()
        touched = np.zeros(phi.shape, dtype=bool)
        group_phi = []
        for grp in groups:
            gphi = np.full(phi.shape, -np.inf)
            for c in grp.centres:
                sj, si = self._node_box(c, grp.radius)
                if sj.start >= sj.stop or si.start >= si.stop:
                    continue
                sub = self._node_points.reshape(self.ny + 1, self.nx + 1, 2)[sj, si]
                d = np.hypot(sub[..., 0] - c[0], sub[..., 1] - c[1])
                gphi[sj, si] = np.maximum(gphi[sj, si], grp.radius - d)
                touched[sj, si] = True
            phi = np.maximum(phi, gphi)
            group_phi.append(gphi)
        geo = self.static.copy()
        shares: dict[str, np.ndarray] = {}
        # cells with a touched corner
        tc = touched[:-1, :-1] | touched[1:, :-1] | touched[:-1, 1:] | touched[1:, 1:]
        jj, ii = np.nonzero(tc)
        if len(jj) == 0:
            return geo, phi, {g.name: np.zeros(self.shape) for g in groups}
        geo.update(phi, jj, ii)
        # split ℓ between the walls and each disc group by their own interface lengths
        own = [self.static.ell[jj, ii]]
        for gphi in group_phi:
            P = corners(np.where(np.isfinite(gphi), gphi, -1e300), jj, ii)
            own.append(interface_length(P, self.h))
        total = np.sum(own, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = [np.where(total > 0, o / total, 0.0) for o in own]
        ell = geo.ell[jj, ii]
        for grp, f in zip(groups, frac[1:], strict=True):
            share = np.zeros(self.shape)
            share[jj, ii] = ell * f
            shares[grp.name] = share
        return geo, phi, shares

    def _centre_phi(self, groups: list[_Discs]) -> np.ndarray:
        """Level set at the cell centres with the discs removed, shape (ny, nx)."""
        phi = self.phi_centres.copy()
        C = self._centre_points.reshape(self.ny, self.nx, 2)
        for grp in groups:
            for c in grp.centres:
                sj, si = self._node_box(c, grp.radius, margin=2)
                sj = slice(sj.start, sj.stop - 1)  # the cells inside the node box
                si = slice(si.start, si.stop - 1)
                sub = C[sj, si]
                # all of the group's discs, as the incremental update does
                d = _min_distance(sub[..., 0], sub[..., 1], grp.centres)
                phi[sj, si] = np.maximum(phi[sj, si], grp.radius - d)
        return phi

    def _robin_lengths(self, ell: np.ndarray, q: float, phi_c: np.ndarray) -> np.ndarray:
        """Boundary lengths corrected for the centre's offset from the wall.

        The Robin term wants V on the wall, but the unknown sits at the cell centre, a
        distance d = −φ(centre) inside. With V_Γ ≈ V_c + d ∂V/∂n and ∂V/∂n = g − qV_Γ the
        wall flux is ℓ (g − q V_c) / (1 + q d): the same symmetric system with ℓ scaled,
        second-order accurate instead of first. d is floored so that 1 + q d ≥ 1/2, which
        keeps the matrix positive definite when a centre lies outside the free region.
        """
        d = np.maximum(-phi_c, -0.5 / q)
        return ell / (1.0 + q * d)

    def _assemble(self, geo: CutGeometry, robin: np.ndarray, source: np.ndarray):
        """Stencil of ``Σ α (V_c − V_f) + robin·V_c`` and its right-hand side (ny, nx).

        Cells with no free area get identity rows (V = 0 there, never used).
        """
        active = geo.area > 0.0
        diag = np.where(active, geo.face_sum() + robin, 1.0)
        rhs = np.where(active, source, 0.0)
        return Stencil(diag, geo.ax, geo.ay, active.astype(np.uint8)), rhs

    def _solve_linear(self, st: Stencil, b: np.ndarray, method: str, tol: float, x0):
        tol = float(tol)
        if not (math.isfinite(tol) and 0 < tol < 1):
            raise EvadeError(f"tol: must be a number in (0, 1), got {tol!r}")
        if method == "direct":
            A = stencil_matrix(st)
            x = spla.spsolve(A.tocsc(), b.ravel())
            bn = float(np.linalg.norm(b)) or 1.0
            res = float(np.linalg.norm(b.ravel() - A @ x)) / bn
            if not np.all(np.isfinite(x)) or res > max(tol, 1e-10):
                raise SolverError(f"direct solve failed: relative residual {res:.3g}")
            return x.reshape(self.shape), [res], 1
        if method == "multigrid":
            if isinstance(x0, FieldSolution):
                x0 = self._warm_start(x0, st) if x0._owner is self else None
            elif x0 is not None:
                x0 = np.asarray(x0, dtype=float)
                if x0.shape != self.shape or not np.all(np.isfinite(x0)):
                    raise EvadeError(f"x0: expected finite cell values of shape {self.shape}")
            out = mg_pcg(st, b, x0, tol=tol, maxiter=self.maxiter, use_numba=self.use_numba)
            return out.x, out.residuals, out.iterations
        raise EvadeError(f"method: unknown solver {method!r} (known: multigrid, direct)")

    def _warm_start(self, prev: FieldSolution, st: Stencil) -> np.ndarray:
        """The previous V, with the cells a disc has just uncovered filled by extrapolation.

        Only the boxes around the discs can hold such cells, so only they are extended.
        """
        x = np.where(prev.active, prev.V, 0.0)
        boxes = getattr(getattr(self, "_ws", None), "boxes", None)
        if boxes is None:  # no incremental workspace: extend everywhere
            return np.where(st.active > 0, prev._Vext, 0.0)
        m = _WARM_LAYERS
        for cj, ci in boxes:
            wj = slice(max(cj.start - m, 0), min(cj.stop + m, self.ny))
            wi = slice(max(ci.start - m, 0), min(ci.stop + m, self.nx))
            new = (st.active[wj, wi] > 0) & ~prev.active[wj, wi]
            if np.any(new):
                E = _extend(prev.V[wj, wi], m)
                x[wj, wi] = np.where(new, E, x[wj, wi])
        return x


def stencil_matrix(st: Stencil) -> sp.csr_matrix:
    """The stencil as a sparse matrix (row-major cell order), for reference solvers."""
    ny, nx = st.shape
    east = np.zeros((ny, nx))
    east[:, :-1] = st.wx[:, 1:-1]
    off_x = -east.ravel()[:-1]
    off_y = -st.wy[1:-1, :].ravel()
    N = nx * ny
    return sp.diags(
        [st.diag.ravel(), off_x, off_x, off_y, off_y],
        [0, 1, -1, nx, -nx],
        shape=(N, N),
        format="csr",
    )


class FieldSolution:
    """One solved field: interpolation of V and ∇V, the equilibrium, diagnostics.

    Attributes
    ----------
    V : ndarray (ny, nx)
        Cell values, NaN where a cell has no free area.
    residual_history : list of float
        Relative residuals ``|b − A V| / |b|`` (one per iteration of an iterative solver).
    iterations : int
    method : str
    """

    def __init__(self, owner, V, area, phi_centres, groups, residuals, iterations, method):
        self._owner = owner
        active = area > 0.0
        self.V = np.where(active, V, np.nan)
        self.active = active
        self._area_fraction = (area / owner.h**2).astype(np.float32)
        # cells whose centre is in the free region: candidates for the equilibrium
        self._free_centre = active & (phi_centres < 0)
        self._groups = groups
        self.residual_history = list(residuals)
        self.iterations = int(iterations)
        self.method = method
        self._full = None  # extended V and its gradient on the whole grid, made on demand

    @property
    def residual(self) -> float:
        """Final relative residual."""
        return self.residual_history[-1]

    @property
    def grid(self) -> FieldGrid:
        o = self._owner
        frac = self._area_fraction.astype(float)
        return FieldGrid(o.xc.copy(), o.yc.copy(), self.V.copy(), frac, o.h)

    @property
    def _Vext(self) -> np.ndarray:
        return self._extended()[0]

    def _extended(self):
        if self._full is None:
            E = _extend(self.V, _EXTENSION_LAYERS)
            gy, gx = np.gradient(E, self._owner.h)
            self._full = (E, gx, gy)
        return self._full

    def _locate(self, P: np.ndarray):
        o = self._owner
        fx = np.clip((P[:, 0] - o.origin[0]) / o.h - 0.5, 0.0, o.nx - 1.0)
        fy = np.clip((P[:, 1] - o.origin[1]) / o.h - 0.5, 0.0, o.ny - 1.0)
        i0 = np.minimum(np.floor(fx).astype(int), max(o.nx - 2, 0))
        j0 = np.minimum(np.floor(fy).astype(int), max(o.ny - 2, 0))
        return i0, j0, fx - i0, fy - j0

    def _sample(self, points, which: tuple[int, ...]) -> list[np.ndarray]:
        """Bilinear samples of the extended V (0), ∂V/∂x (1) and ∂V/∂y (2) at points.

        A few points (the controller's case) are served from small windows around them, so
        a step costs O(1) instead of a pass over the grid; the result is the same.
        """
        P = _as_points(points)
        i0, j0, tx, ty = self._locate(P)
        o = self._owner
        if self._full is not None or len(P) > _LOCAL_POINTS:
            F = self._extended()
            return [_bilinear(F[w], j0, i0, tx, ty, o) for w in which]
        out = [np.empty(len(P)) for _ in which]
        W = _WINDOW
        for k in range(len(P)):
            ja, jb = max(j0[k] - W, 0), min(j0[k] + W + 2, o.ny)
            ia, ib = max(i0[k] - W, 0), min(i0[k] + W + 2, o.nx)
            E = _extend(self.V[ja:jb, ia:ib], _EXTENSION_LAYERS)
            fields = [E]
            if 1 in which or 2 in which:
                gy, gx = np.gradient(E, o.h) if min(E.shape) > 1 else (E * 0, E * 0)
                fields += [gx, gy]
            jj, ii = np.array([j0[k] - ja]), np.array([i0[k] - ia])
            for n, w in enumerate(which):
                out[n][k] = _bilinear(fields[w], jj, ii, tx[k : k + 1], ty[k : k + 1], o)[0]
        return out

    def value(self, points) -> np.ndarray:
        """V at ``points`` (n, 2), bilinear in the cell values."""
        return self._sample(points, (0,))[0]

    def gradient(self, points) -> np.ndarray:
        """∇V at ``points`` (n, 2): central differences, bilinearly interpolated.

        The interpolant is continuous in the point, so a heading taken from it does not jump
        at cell edges.
        """
        gx, gy = self._sample(points, (1, 2))
        return np.column_stack([gx, gy])

    def inside(self, points) -> np.ndarray:
        """Points in this solve's free region (outside obstacles and every disc)."""
        P = _as_points(points)
        phi = self._owner.world.signed_distance(P)
        for grp in self._groups:
            phi = np.maximum(phi, grp.phi(P))
        return phi < 0.0

    def equilibrium(self) -> np.ndarray:
        """The emergent equilibrium N: the maximum of V over the free region, shape (2,).

        The best cell is refined by a parabola through its neighbours in x and in y.
        """
        o = self._owner
        ok = self._free_centre
        if not np.any(ok):
            ok = self.active
        Vm = np.where(ok, self.V, -np.inf)
        j, i = np.unravel_index(int(np.argmax(Vm)), Vm.shape)
        x, y = o.xc[i], o.yc[j]
        dx = _vertex(Vm, j, i, axis=1)
        dy = _vertex(Vm, j, i, axis=0)
        return np.array([x + dx * o.h, y + dy * o.h])


def _bilinear(F, j0, i0, tx, ty, o) -> np.ndarray:
    j1 = np.minimum(j0 + 1, F.shape[0] - 1)
    i1 = np.minimum(i0 + 1, F.shape[1] - 1)
    return (
        F[j0, i0] * (1 - tx) * (1 - ty)
        + F[j0, i1] * tx * (1 - ty)
        + F[j1, i0] * (1 - tx) * ty
        + F[j1, i1] * tx * ty
    )


def _vertex(Vm: np.ndarray, j: int, i: int, axis: int) -> float:
    n = Vm.shape[axis]
    k = i if axis == 1 else j
    if k == 0 or k == n - 1:
        return 0.0
    if axis == 1:
        a, b, c = Vm[j, i - 1], Vm[j, i], Vm[j, i + 1]
    else:
        a, b, c = Vm[j - 1, i], Vm[j, i], Vm[j + 1, i]
    if not (np.isfinite(a) and np.isfinite(c)):
        return 0.0
    den = a - 2 * b + c
    if den >= 0:
        return 0.0
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))


def _extend(V: np.ndarray, layers: int, use_numba: bool = HAVE_NUMBA) -> np.ndarray:
    """Fill NaN cells near the data by linear extrapolation (constant where only one layer).

    Each missing cell next to known ones takes the mean, over its known neighbours n1, of
    2·V(n1) − V(n2) (n2 the next cell the same way) or of V(n1) where n2 is unknown.
    """
    if use_numba:
        from ._mgkernels import _nb_extend

        E = _nb_extend(np.ascontiguousarray(V, dtype=float), layers)
        if not np.isfinite(E).all():
            E[~np.isfinite(E)] = np.nanmin(V)
        return E
    E = V.copy()
    ny, nx = E.shape
    for _ in range(layers):
        known = np.isfinite(E)
        if known.all():
            break
        acc = np.zeros_like(E)
        cnt = np.zeros_like(E)
        P = np.pad(E, 2, constant_values=np.nan)
        for dj, di in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            v1 = P[2 + dj : 2 + dj + ny, 2 + di : 2 + di + nx]
            v2 = P[2 + 2 * dj : 2 + 2 * dj + ny, 2 + 2 * di : 2 + 2 * di + nx]
            lin = np.where(np.isfinite(v2), 2 * v1 - v2, v1)
            ok = np.isfinite(v1)
            acc += np.where(ok, lin, 0.0)
            cnt += ok
        new = ~known & (cnt > 0)
        E[new] = acc[new] / cnt[new]
    if not np.isfinite(E).all():
        E[~np.isfinite(E)] = np.nanmin(V)
    return E


def _positive(value, what: str, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise EvadeError(f"{what}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise EvadeError(f"{what}: must be a positive number, got {value!r}")
    return v


def _pursuer_array(pursuers) -> np.ndarray:
    P = np.asarray(pursuers if pursuers is not None else [], dtype=float)
    if P.size == 0:
        return np.zeros((0, 2))
    P = P.reshape(-1, 2) if P.ndim == 1 else P
    if P.ndim != 2 or P.shape[1] != 2:
        raise EvadeError(f"pursuers: expected an (L, 2) array of positions, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise EvadeError("pursuers: positions must be finite")
    return P


class PoissonField(_CutCellField):
    """The evasion field: ∇²V = −C in Ω', ∂V/∂n + qV = g on every boundary (MODEL.md §2).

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
        self.C = _positive(C, "field.C")
        self.q = _positive(q, "field.q")
        self.g = _positive(g, "field.g", allow_zero=True)
        self.pursuer_q = self.q if pursuer_q is None else _positive(pursuer_q, "field.pursuer_q")
        self.pursuer_g = (
            self.g if pursuer_g is None else _positive(pursuer_g, "field.pursuer_g", True)
        )
        st, b, area, _, phi_c = self._reference_system()
        self._static_ws = _Workspace(area, phi_c, st.diag, b, st.active, st.wx, st.wy)
        self._ws = self._static_ws.copy()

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

    def system(self, pursuers=(), radius: float | None = None):
        """The discrete system ``(A, b)`` for these pursuers: a CSR matrix and a vector.

        Reference solvers and benchmarks use it to solve the very same system as
        :meth:`solve`; cells are numbered row by row (``k = j·nx + i``).
        """
        st, b, *_ = self._system(pursuers, radius)
        return stencil_matrix(st), b.ravel()

    def _reference_system(self, pursuers=(), radius: float | None = None):
        """The system rebuilt from scratch over the whole grid (the incremental path's check)."""
        groups = self._groups(pursuers, radius)
        geo, _, shares = self.geometry(groups)
        phi_c = self._centre_phi(groups)
        ell_p = shares.get("pursuers", np.zeros(self.shape))
        ell_w = self._robin_lengths(geo.ell - ell_p, self.q, phi_c)
        ell_p = self._robin_lengths(ell_p, self.pursuer_q, phi_c)
        robin = self.q * ell_w + self.pursuer_q * ell_p
        source = self.C * geo.area + self.g * ell_w + self.pursuer_g * ell_p
        st, b = self._assemble(geo, robin, source)
        return st, b, geo.area, groups, phi_c

    def _system(self, pursuers=(), radius: float | None = None):
        """The system for these pursuers, updated in place from the previous one.

        Walls and obstacles were set up once; only the cells in boxes around the discs of
        the last solve (put back to the static values) and of this one (recomputed) change.
        The arrays returned are the workspace's and change with the next call.
        """
        groups = self._groups(pursuers, radius)
        ws = self._ws
        stat = self._static_ws
        for cj, ci in ws.boxes:
            for name in ("area", "phi_c", "diag", "b", "active"):
                getattr(ws, name)[cj, ci] = getattr(stat, name)[cj, ci]
            fx = slice(ci.start, ci.stop + 1)
            fy = slice(cj.start, cj.stop + 1)
            ws.wx[cj, fx] = stat.wx[cj, fx]
            ws.wy[fy, ci] = stat.wy[fy, ci]
        ws.boxes = []
        if groups:
            grp = groups[0]
            for c in grp.centres:
                self._update_box(ws, grp, c)
        st = Stencil(ws.diag, ws.wx, ws.wy, ws.active)
        return st, ws.b, ws.area, groups, ws.phi_c

    def _update_box(self, ws, grp: _Discs, centre) -> None:
        nj, ni = self._node_box(centre, grp.radius, margin=2)
        cj = slice(nj.start, nj.stop - 1)
        ci = slice(ni.start, ni.stop - 1)
        if cj.start >= cj.stop or ci.start >= ci.stop:
            return
        if self.use_numba:
            from ._boxkernel import update_box

            update_box(
                nj.start, nj.stop, ni.start, ni.stop, self.phi_nodes, self.phi_centres,
                self.static.ell, self.origin[0], self.origin[1], self.h, grp.centres,
                grp.radius, self.q, self.pursuer_q, self.C, self.g, self.pursuer_g,
                ws.area, ws.phi_c, ws.wx, ws.wy, ws.active, ws.diag, ws.b,
            )  # fmt: skip
            ws.boxes.append((cj, ci))
            return
        h, r = self.h, grp.radius
        # every disc counts inside the box, so overlapping boxes agree
        X, Y = np.meshgrid(self.xn[ni], self.yn[nj])
        dphi = r - _min_distance(X, Y, grp.centres)
        phi = np.maximum(self.phi_nodes[nj, ni], dphi)
        m, n = phi.shape[0] - 1, phi.shape[1] - 1
        jj, ii = np.divmod(np.arange(m * n), n)
        area, perim = polygon_measures(corners(phi, jj, ii), h)
        ax = edge_fraction(phi[:-1, :], phi[1:, :])
        ay = edge_fraction(phi[:, :-1], phi[:, 1:])
        if ni.start == 0:
            ax[:, 0] = 0.0
        if ni.stop == self.nx + 1:
            ax[:, -1] = 0.0
        if nj.start == 0:
            ay[0, :] = 0.0
        if nj.stop == self.ny + 1:
            ay[-1, :] = 0.0
        area = area.reshape(m, n)
        fsum = ax[:, :-1] + ax[:, 1:] + ay[:-1, :] + ay[1:, :]
        ell = np.maximum(perim.reshape(m, n) - h * fsum, 0.0)
        # split ℓ between walls and discs by their own interface lengths
        own_w = self.static.ell[cj, ci]
        own_d = interface_length(corners(dphi, jj, ii), h).reshape(m, n)
        tot = own_w + own_d
        with np.errstate(divide="ignore", invalid="ignore"):
            fd = np.where(tot > 0, own_d / tot, 0.0)
        XC, YC = np.meshgrid(self.xc[ci], self.yc[cj])
        phi_c = np.maximum(self.phi_centres[cj, ci], r - _min_distance(XC, YC, grp.centres))
        ell_p = self._robin_lengths(ell * fd, self.pursuer_q, phi_c)
        ell_w = self._robin_lengths(ell * (1.0 - fd), self.q, phi_c)
        active = area > 0.0
        ws.area[cj, ci] = area
        ws.phi_c[cj, ci] = phi_c
        ws.wx[cj, ni] = ax
        ws.wy[nj, ci] = ay
        ws.active[cj, ci] = active
        ws.diag[cj, ci] = np.where(active, fsum + self.q * ell_w + self.pursuer_q * ell_p, 1.0)
        src = self.C * area + self.g * ell_w + self.pursuer_g * ell_p
        ws.b[cj, ci] = np.where(active, src, 0.0)
        ws.boxes.append((cj, ci))

    def _groups(self, pursuers, radius) -> list[_Discs]:
        P = _pursuer_array(pursuers)
        if len(P) == 0:
            return []
        r = self._check_radius(radius, "pursuers.radius")
        return [_Discs(P, r, "pursuers")]

    def solve(
        self,
        pursuers=(),
        radius: float | None = None,
        *,
        x0: FieldSolution | np.ndarray | None = None,
        tol: float = 1e-8,
        method: str = "multigrid",
    ) -> FieldSolution:
        """Solve for pursuers at ``pursuers`` (L, 2), each a disc of radius ``radius`` (δ).

        ``x0`` (a previous solution or a cell array) is a warm start for iterative methods.
        """
        st, b, area, groups, phi_c = self._system(pursuers, radius)
        V, res, its = self._solve_linear(st, b, method, tol, x0)
        return FieldSolution(self, V, area, phi_c, groups, res, its, method)


class HarmonicField(_CutCellField):
    """The paper's eq. 2 baseline: ∇²V = 0, V = 1 on walls and pursuer circles, 0 at a target.

    Dirichlet values are imposed as the stiff Robin limit ``∂V/∂n + Q V = Q·value`` with
    ``Q = penalty / h``. The target is a small disc of radius ``target_radius`` (default
    ``1.5 h``). The evader descends ∇V.

    Examples
    --------
    >>> from evade import HarmonicField, World
    >>> hf = HarmonicField(World(), cells=32)
    >>> sol = hf.solve(pursuers=[(2.0, 8.0)], radius=0.5, target=(8.0, 2.0))
    >>> bool(sol.value([[7.0, 3.0]])[0] < sol.value([[3.0, 7.0]])[0])
    True
    """

    def __init__(self, world: World, cells: int = 128, penalty: float = 1e8):
        super().__init__(world, cells)
        self.Q = _positive(penalty, "penalty") / self.h

    def solve(
        self,
        pursuers=(),
        radius: float | None = None,
        target=None,
        *,
        target_radius: float | None = None,
        x0=None,
        tol: float = 1e-8,
        method: str = "direct",
    ) -> FieldSolution:
        """Solve with the pursuers' circles at V = 1 and the target disc at V = 0."""
        if target is None:
            raise EvadeError("target: the harmonic field needs a target [x, y]")
        T = _pursuer_array([target])
        tr = MIN_RADIUS_CELLS * self.h if target_radius is None else target_radius
        groups = [_Discs(T, self._check_radius(tr, "target_radius"), "target")]
        P = _pursuer_array(pursuers)
        if len(P):
            groups.insert(0, _Discs(P, self._check_radius(radius, "pursuers.radius"), "p"))
        geo, _, shares = self.geometry(groups)
        phi_c = self._centre_phi(groups)
        ell = self._robin_lengths(geo.ell, self.Q, phi_c)
        ell_t = self._robin_lengths(shares["target"], self.Q, phi_c)
        st, b = self._assemble(geo, self.Q * ell, self.Q * (ell - ell_t))
        V, res, its = self._solve_linear(st, b, method, tol, x0)
        return FieldSolution(
            self, V.reshape(self.shape), geo.area, phi_c, groups, res, its, method
        )
