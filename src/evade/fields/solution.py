"""A solved field: values, gradients, the equilibrium N and the grid for plots.

One :class:`FieldSolution` serves both dimensions; how it samples (bilinear or trilinear),
finds N and what the accuracy rule looks at come from its dimension's sampler in
:mod:`evade.fields.sampling`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import as_points
from .sampling import equilibrium_of, extend, extend_nd, sampler, window_samples

__all__ = [
    "FieldGrid",
    "FieldSolution",
    "equilibrium_of",
    "extend",
    "extend_nd",
    "window_samples",
]


@dataclass(frozen=True)
class FieldGrid:
    """Cell-centre coordinates and values of a solved field, for plotting.

    ``V`` is NaN in cells with no free area; ``area_fraction`` is each cell's free fraction
    (in 3-D: 1 where a cell has free volume, else 0). ``z`` is None in 2-D.
    """

    x: np.ndarray  # (nx,)
    y: np.ndarray  # (ny,)
    V: np.ndarray  # (ny, nx) or (nz, ny, nx)
    area_fraction: np.ndarray  # the shape of V
    h: float
    z: np.ndarray | None = None  # (nz,) in 3-D

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the grid, as matplotlib's ``imshow`` wants it."""
        h2 = self.h / 2
        return (self.x[0] - h2, self.x[-1] + h2, self.y[0] - h2, self.y[-1] + h2)


class FieldSolution:
    """One solved field: interpolation of V and ∇V, the equilibrium, diagnostics.

    Attributes
    ----------
    V : ndarray (ny, nx) or (nz, ny, nx)
        Cell values, NaN where a cell has no free area (volume).
    active : ndarray of bool
        The cells with free area (volume).
    prior : ndarray or None
        V of the solution this one was warm-started from (None: not warm-started).
    serial : int
        Which solve of its field made it (3-D fields count their solves).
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
        self,
        owner,
        V,
        area,
        phi_centres,
        groups,
        residuals,
        iterations,
        method,
        prior=None,
        *,
        masks=None,
    ):
        self._owner = owner
        #: V of the solution this one was warm-started from (None: not warm-started); the
        #: next warm start extrapolates from the two
        self.prior = prior
        if masks is not None and not sampler(V.ndim).fractions:
            # the solve's own masks (active, free); no free fractions are kept in 3-D
            self._init_masks(owner, V, *masks, groups, residuals, iterations, method, prior)
            return
        if getattr(owner, "use_numba", False):
            from .nb_plane import nb_solution_arrays

            self.V = np.empty(V.shape)
            self.active = np.empty(V.shape, dtype=bool)
            self._area_fraction = np.empty(V.shape, dtype=np.float32)
            self._free = np.empty(V.shape, dtype=bool)
            nb_solution_arrays(
                np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(area),
                np.ascontiguousarray(phi_centres), 1.0 / owner.h**V.ndim, self.V, self.active,
                self._area_fraction, self._free,
            )  # fmt: skip
        else:
            active = area > 0.0
            self.V = np.where(active, V, np.nan)
            self.active = active
            self._area_fraction = (area / owner.h**V.ndim).astype(np.float32)
            # cells whose centre is in the free region: candidates for the equilibrium
            self._free = active & (phi_centres < 0)
        self._finish(groups, residuals, iterations, method)

    @classmethod
    def from_masks(
        cls, owner, V, active, free, balls, residuals, iterations, method, prior=None
    ) -> FieldSolution:
        """A solution from its masks: ``active`` (cells with free volume) and ``free`` (cells
        whose centre is free); ``balls`` the pursuers' :class:`~evade.fields.poisson3d.Balls`
        or None. The 3-D field's constructor."""
        self = cls.__new__(cls)
        groups = [] if balls is None else [balls]
        FieldSolution._init_masks(self, owner, V, active, free, groups, residuals, iterations,
                                  method, prior)  # fmt: skip
        return self

    def _init_masks(self, owner, V, active, free, groups, residuals, iterations, method, prior):
        self._owner = owner
        self.active = active
        self.V = np.where(active, V, np.nan)
        self._free = free
        self._area_fraction = None
        self.prior = prior
        self._finish(groups, residuals, iterations, method)

    def _finish(self, groups, residuals, iterations, method):
        self._groups = groups
        self._sampler = sampler(self.V.ndim)
        self.residual_history = list(residuals)
        self.iterations = int(iterations)
        self.method = method
        self.serial = 0  # which solve of its field made it
        self._full = None  # extended V and its gradient on the whole grid, made on demand

    @property
    def free(self) -> np.ndarray:
        """bool, the shape of V: the cells whose centre lies in this solve's free region
        (outside every obstacle and disc); the candidates for the equilibrium N."""
        return self._free

    @free.setter
    def free(self, value: np.ndarray) -> None:
        self._free = value

    @property
    def residual(self) -> float:
        """Final relative residual."""
        return self.residual_history[-1]

    @property
    def grid(self) -> FieldGrid:
        o = self._owner
        if self._area_fraction is None:
            frac = self.active.astype(float)
        else:
            frac = self._area_fraction.astype(float)
        z = getattr(o, "zc", None)
        return FieldGrid(o.xc.copy(), o.yc.copy(), self.V.copy(), frac, o.h,
                         None if z is None else z.copy())  # fmt: skip

    @property
    def field(self):
        """The field object that solved this (its grid: ``h``, ``xc``, ``yc``, ``shape``)."""
        return self._owner

    def extended_values(self) -> np.ndarray:
        """V on the whole grid, extrapolated a few cells past the free region's edge."""
        return self._sampler.extended(self)[0]

    def value(self, points) -> np.ndarray:
        """V at ``points`` (n, d), d-linear in the cell values."""
        return self._sampler.value(self, as_points(points, self.V.ndim))

    def gradient(self, points) -> np.ndarray:
        """∇V at ``points`` (n, d): central differences, d-linearly interpolated.

        The interpolant is continuous in the point, so a heading taken from it does not jump
        at cell edges.
        """
        return self._sampler.gradient(self, as_points(points, self.V.ndim))

    def inside(self, points) -> np.ndarray:
        """Points in this solve's free region (outside obstacles and every disc)."""
        P = as_points(points, self.V.ndim)
        phi = self._owner.world.signed_distance(P)
        for grp in self._groups:
            phi = np.maximum(phi, grp.phi(P))
        return phi < 0.0

    def equilibrium(self, within: np.ndarray | None = None) -> np.ndarray:
        """The emergent equilibrium N: the maximum of V over the free region, shape (d,).

        ``within`` (bool, the shape of V) restricts it to those cells, e.g. the component
        of the free space an agent is in (:meth:`PoissonField.components`). The best cell
        is refined by a parabola through its neighbours along each axis.
        """
        ok = self._free if within is None else self._free & within
        if not np.any(ok):
            ok = self.active if within is None else self.active & within
        if not np.any(ok):
            ok = self.active
        return self._sampler.equilibrium(self, ok)
