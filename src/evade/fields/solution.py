"""A solved field: values, gradients, the equilibrium N and the grid for plots."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.compiled import HAVE_NUMBA
from ..core.numeric import parabola_offset
from ..geometry import as_points

__all__ = [
    "FieldGrid",
    "FieldSolution",
    "equilibrium_of",
    "extend",
    "extend_nd",
    "window_samples",
]

# layers of cells outside the free region that get extrapolated values (for interpolation)
_EXTENSION_LAYERS = 3
# up to this many points, value/gradient work on windows of ±_WINDOW cells around each
# (wide enough that the extension and the differences inside match the whole-grid ones)
_LOCAL_POINTS = 16
_WINDOW = 10
_NO_MASK = np.zeros((1, 1), dtype=bool)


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

    Examples
    --------
    >>> from evade import PoissonField, World
    >>> sol = PoissonField(World(), cells=32).solve()
    >>> sol.V.shape, bool(sol.residual < 1e-6)
    ((32, 32), True)
    >>> sol.equilibrium().round(1).tolist()  # the middle of the empty 10 x 10 room
    [5.0, 5.0]
    >>> bool(sol.value([[5.0, 5.0]])[0] > sol.value([[1.0, 1.0]])[0])
    True
    """

    def __init__(
        self, owner, V, area, phi_centres, groups, residuals, iterations, method, prior=None
    ):
        self._owner = owner
        #: V of the solution this one was warm-started from (None: not warm-started); the
        #: next warm start extrapolates from the two
        self.prior = prior
        if getattr(owner, "use_numba", False) and V.ndim == 2:
            from .nb_plane import nb_solution_arrays

            self.V = np.empty(V.shape)
            self.active = np.empty(V.shape, dtype=bool)
            self._area_fraction = np.empty(V.shape, dtype=np.float32)
            self._free = np.empty(V.shape, dtype=bool)
            nb_solution_arrays(
                np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(area),
                np.ascontiguousarray(phi_centres), 1.0 / owner.h**2, self.V, self.active,
                self._area_fraction, self._free,
            )  # fmt: skip
        else:
            active = area > 0.0
            self.V = np.where(active, V, np.nan)
            self.active = active
            self._area_fraction = (area / owner.h**2).astype(np.float32)
            # cells whose centre is in the free region: candidates for the equilibrium
            self._free = active & (phi_centres < 0)
        self._groups = groups
        self.residual_history = list(residuals)
        self.iterations = int(iterations)
        self.method = method
        self._full = None  # extended V and its gradient on the whole grid, made on demand

    @property
    def free(self) -> np.ndarray:
        """(ny, nx) bool: the cells whose centre lies in this solve's free region (outside
        every obstacle and disc); the candidates for the equilibrium N."""
        return self._free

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
    def field(self):
        """The field object that solved this (its grid: ``h``, ``xc``, ``yc``, ``shape``)."""
        return self._owner

    def extended_values(self) -> np.ndarray:
        """V on the whole grid, extrapolated a few cells past the free region's edge."""
        return self._extended()[0]

    def _extended(self):
        if self._full is None:
            E = extend(self.V, _EXTENSION_LAYERS)
            gy, gx = np.gradient(E, self._owner.h)
            self._full = (E, gx, gy)
        return self._full

    def _sample(self, points, which: tuple[int, ...]) -> list[np.ndarray]:
        """Bilinear samples of the extended V (0), ∂V/∂x (1) and ∂V/∂y (2) at points.

        A few points (the controller's case) are served from small windows around them, so
        a step costs O(1) instead of a pass over the grid; the result is the same.
        """
        P = as_points(points)
        if self._full is not None or len(P) > _LOCAL_POINTS:
            i0, j0, tx, ty = _locate(self._owner, P)
            F = self._extended()
            return [_bilinear(F[w], j0, i0, tx, ty, self._owner) for w in which]
        return window_samples(self._owner, self.V, None, P, which)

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
        P = as_points(points)
        phi = self._owner.world.signed_distance(P)
        for grp in self._groups:
            phi = np.maximum(phi, grp.phi(P))
        return phi < 0.0

    def equilibrium(self) -> np.ndarray:
        """The emergent equilibrium N: the maximum of V over the free region, shape (2,).

        The best cell is refined by a parabola through its neighbours in x and in y.
        """
        o = self._owner
        ok = self._free
        if not np.any(ok):
            ok = self.active
        return equilibrium_of(o, self.V, ok)[1]


def _locate(o, P: np.ndarray):
    fx = np.clip((P[:, 0] - o.origin[0]) / o.h - 0.5, 0.0, o.nx - 1.0)
    fy = np.clip((P[:, 1] - o.origin[1]) / o.h - 0.5, 0.0, o.ny - 1.0)
    i0 = np.minimum(np.floor(fx).astype(int), max(o.nx - 2, 0))
    j0 = np.minimum(np.floor(fy).astype(int), max(o.ny - 2, 0))
    return i0, j0, fx - i0, fy - j0


def window_samples(
    o, V, active, P: np.ndarray, which: tuple[int, ...], use_numba: bool = HAVE_NUMBA
) -> list[np.ndarray]:
    """Bilinear samples of the extended V (0), ∂V/∂x (1) and ∂V/∂y (2) at the points ``P``,
    each from a window of ±``_WINDOW`` cells around it (the same numbers as the whole-grid
    extension gives, at O(1) cost per point).

    ``V`` holds the cell values of grid ``o``; with ``active`` given, cells where it is False
    count as unknown (else ``V`` is NaN there already).
    """
    if use_numba:
        from .nb_plane import nb_window_sample_at

        res = np.empty((len(P), 3))
        use = active is not None
        act = active if use else _NO_MASK
        x0, y0 = o.origin
        nb_window_sample_at(
            V, act, use, float(o.h), float(x0), float(y0), np.ascontiguousarray(P, dtype=float),
            _WINDOW, _EXTENSION_LAYERS, res,
        )  # fmt: skip
        return [res[:, w] for w in which]
    i0, j0, tx, ty = _locate(o, P)
    out = [np.empty(len(P)) for _ in which]
    W = _WINDOW
    for k in range(len(P)):
        ja, jb = max(j0[k] - W, 0), min(j0[k] + W + 2, o.ny)
        ia, ib = max(i0[k] - W, 0), min(i0[k] + W + 2, o.nx)
        Vw = V[ja:jb, ia:ib]
        if active is not None:
            Vw = np.where(active[ja:jb, ia:ib], Vw, np.nan)
        E = extend(Vw, _EXTENSION_LAYERS)
        fields = [E]
        if 1 in which or 2 in which:
            gy, gx = np.gradient(E, o.h) if min(E.shape) > 1 else (E * 0, E * 0)
            fields += [gx, gy]
        jj, ii = np.array([j0[k] - ja]), np.array([i0[k] - ia])
        for n, w in enumerate(which):
            out[n][k] = _bilinear(fields[w], jj, ii, tx[k : k + 1], ty[k : k + 1], o)[0]
    return out


def equilibrium_of(
    o, V: np.ndarray, mask: np.ndarray, use_numba: bool = HAVE_NUMBA
) -> tuple[int, np.ndarray]:
    """The best cell of ``V`` among the ``mask`` cells (its flat index) and N there, refined
    by a parabola through its neighbours in x and in y (cells off the mask count as −inf)."""
    if use_numba:
        from .nb_plane import nb_equilibrium

        k, dx, dy = nb_equilibrium(V, mask)
        j, i = divmod(max(int(k), 0), V.shape[1])
        return int(k), np.array([o.xc[i] + dx * o.h, o.yc[j] + dy * o.h])
    k = int(np.argmax(np.where(mask, V, -np.inf)))
    ny, nx = V.shape
    j, i = divmod(max(k, 0), nx)
    win = V[max(j - 1, 0) : j + 2, max(i - 1, 0) : i + 2]
    Vm = np.where(mask[max(j - 1, 0) : j + 2, max(i - 1, 0) : i + 2], win, -np.inf)
    jj, ii = j - max(j - 1, 0), i - max(i - 1, 0)
    dx = _vertex(Vm, jj, ii, axis=1) if 0 < i < nx - 1 else 0.0
    dy = _vertex(Vm, jj, ii, axis=0) if 0 < j < ny - 1 else 0.0
    return k, np.array([o.xc[i] + dx * o.h, o.yc[j] + dy * o.h])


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
    """The parabola vertex's offset (in cells) from cell (j, i) along ``axis``."""
    n = Vm.shape[axis]
    k = i if axis == 1 else j
    if k == 0 or k == n - 1:
        return 0.0
    if axis == 1:
        return parabola_offset(Vm[j, i - 1], Vm[j, i], Vm[j, i + 1])
    return parabola_offset(Vm[j - 1, i], Vm[j, i], Vm[j + 1, i])


def extend(V: np.ndarray, layers: int, use_numba: bool = HAVE_NUMBA) -> np.ndarray:
    """Fill NaN cells near the data by linear extrapolation (constant where only one layer).

    Each missing cell next to known ones takes the mean, over its known neighbours n1, of
    2·V(n1) − V(n2) (n2 the next cell the same way) or of V(n1) where n2 is unknown.
    """
    if use_numba:
        from .nb_plane import nb_extend

        E = nb_extend(np.ascontiguousarray(V, dtype=float), layers)
        if not np.isfinite(E).all():
            E[~np.isfinite(E)] = np.nanmin(V)
        return E
    return extend_nd(V, layers)


def extend_nd(V: np.ndarray, layers: int) -> np.ndarray:
    """:func:`extend` in any dimension (the NumPy reference, also the 3-D field's).

    Each missing cell next to known ones takes the mean over its known axis neighbours n1
    (the last axis first, + then −) of ``2·V(n1) − V(n2)`` or ``V(n1)`` where n2 is unknown;
    cells still unknown at the end get the smallest value of ``V``.
    """
    E = np.array(V, dtype=float)
    for _ in range(layers):
        known = np.isfinite(E)
        if known.all():
            break
        P = np.pad(E, 2, constant_values=np.nan)
        acc = np.zeros_like(E)
        cnt = np.zeros_like(E)
        core = [slice(2, 2 + n) for n in E.shape]
        for a in reversed(range(E.ndim)):
            for step in (1, -1):
                sl1, sl2 = list(core), list(core)
                sl1[a] = slice(2 + step, 2 + step + E.shape[a])
                sl2[a] = slice(2 + 2 * step, 2 + 2 * step + E.shape[a])
                v1, v2 = P[tuple(sl1)], P[tuple(sl2)]
                lin = np.where(np.isfinite(v2), 2 * v1 - v2, v1)
                ok = np.isfinite(v1)
                acc += np.where(ok, lin, 0.0)
                cnt += ok
        new = ~known & (cnt > 0)
        E[new] = acc[new] / cnt[new]
    if not np.isfinite(E).all():
        E[~np.isfinite(E)] = np.nanmin(V)
    return E
