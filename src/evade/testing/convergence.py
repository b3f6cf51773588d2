r"""Closed-form solutions of the evasion field and the tools to measure convergence to them.

The field solves :math:`\nabla^2 V = -C` in the free region with the Robin condition
:math:`\partial V/\partial n + qV = g` on its boundary (docs/model.md §2–§3). A few regions
have closed forms, used by ``tests/test_field.py`` (which asserts orders) and
``benchmarks/convergence.py`` (which prints the table of docs/results.md):

- the **disc** :math:`r < R`: :math:`V = -Cr^2/4 + (g + CR/2)/q + CR^2/4`
  (:func:`disc_solution`), and its Dirichlet limit :math:`q \to \infty` with
  :math:`g/q = V_\Gamma` fixed, :math:`V = C(R^2 - r^2)/4 + V_\Gamma`
  (:func:`disc_dirichlet_solution`); the two differ by the constant :math:`CR/(2q)`;
- the **annulus** :math:`r_1 < r < r_2` (a pursuer's circle at the centre of a round room):
  :math:`V = -Cr^2/4 + A\ln r + B` (:func:`annulus_solution`);
- the **slab** :math:`0 < x < L` between two walls:
  :math:`V = -Cx^2/2 + CLx/2 + (g + CL/2)/q` (:func:`slab_solution`).

Every solution is a function ``exact(X, Y)`` of coordinate arrays (the meshgrid of cell
centres). Errors are measured over the cells whose centre lies in the free region
(:func:`free_cell_error`): centres outside it carry the extension of V that the scheme
needs, not a value of V. :func:`observed_order` fits the slope of log(error) against
log(h), and :func:`measure_convergence` runs one case over a list of grids.

Examples
--------
>>> from evade import Circle, PoissonField, World
>>> from evade.testing.convergence import disc_solution, free_cell_error, measure_convergence
>>> disc = World(boundary=Circle((0.0, 0.0), 1.0))
>>> def case(cells):
...     field = PoissonField(disc, cells=cells)
...     return field.h, free_cell_error(field, field.solve(), disc_solution(1.0))
>>> study = measure_convergence(case, [16, 32, 64])
>>> bool(study.order > 1.8)
True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Convergence",
    "annulus_coefficients",
    "annulus_solution",
    "disc_dirichlet_solution",
    "disc_gradient",
    "disc_solution",
    "free_cell_error",
    "free_cells",
    "measure_convergence",
    "observed_order",
    "slab_solution",
]

#: A closed-form solution: coordinate arrays in, values of V out (same shape).
Exact = Callable[[np.ndarray, np.ndarray], np.ndarray]

_NORMS = ("max", "mean", "rms")


def observed_order(hs: Sequence[float], errors: Sequence[float]) -> float:
    """The slope of log(error) against log(h), least squares over all grids.

    Parameters
    ----------
    hs : sequence of float
        Cell sizes, at least two distinct ones.
    errors : sequence of float
        The error on each grid (positive).

    Returns
    -------
    float
        p in ``error ≈ K·h**p``.

    Examples
    --------
    >>> round(observed_order([0.1, 0.05, 0.025], [3e-2, 7.5e-3, 1.875e-3]), 6)
    2.0
    """
    h = np.asarray(hs, dtype=float)
    e = np.asarray(errors, dtype=float)
    if h.shape != e.shape or h.ndim != 1 or len(h) < 2:
        raise ValueError(f"need matching 1-d sequences of ≥ 2 values, got {h.shape}, {e.shape}")
    if np.any(h <= 0) or np.any(e <= 0) or np.ptp(h) == 0:
        raise ValueError("cell sizes and errors must be positive and the cell sizes distinct")
    return float(np.polyfit(np.log(h), np.log(e), 1)[0])


def free_cells(field, solution, mask: Callable | None = None) -> np.ndarray:
    """(ny, nx) bool: the cells with free area whose centre lies in the free region.

    Parameters
    ----------
    field : PoissonField or HarmonicField
        The field (for its cell centres ``xc``, ``yc``).
    solution : FieldSolution
        A solve of ``field`` (its free region includes the pursuer discs of that solve).
    mask : callable(X, Y) -> bool array, optional
        Keep only the cells where it is true (a band away from the ends of a slab, say).

    Examples
    --------
    >>> from evade import Circle, PoissonField, World
    >>> f = PoissonField(World(boundary=Circle((0.0, 0.0), 1.0)), cells=16)
    >>> m = free_cells(f, f.solve())
    >>> m.shape, bool(m[8, 8]), bool(m[0, 0])
    ((16, 16), True, False)
    """
    X, Y = np.meshgrid(field.xc, field.yc)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    m = np.asarray(solution.active, dtype=bool) & solution.inside(pts).reshape(X.shape)
    if mask is not None:
        m &= np.asarray(mask(X, Y), dtype=bool)
    return m


def free_cell_error(
    field, solution, exact: Exact, mask: Callable | None = None, norm: str = "max"
) -> float:
    """The error of ``solution.V`` against ``exact`` over the free cells (:func:`free_cells`).

    Parameters
    ----------
    field : PoissonField or HarmonicField
    solution : FieldSolution
    exact : callable(X, Y) -> array
        The closed form at the cell centres.
    mask : callable(X, Y) -> bool array, optional
        Restrict the cells further.
    norm : {"max", "mean", "rms"}, default "max"
        The maximum, the mean or the root mean square of ``|V − exact|`` over those cells.

    Returns
    -------
    float

    Examples
    --------
    >>> from evade import Circle, PoissonField, World
    >>> f = PoissonField(World(boundary=Circle((0.0, 0.0), 1.0)), cells=32)
    >>> sol = f.solve()
    >>> bool(free_cell_error(f, sol, disc_solution(1.0)) < 1e-3)
    True
    >>> bool(free_cell_error(f, sol, disc_solution(1.0), norm="rms") < 1e-3)
    True
    """
    if norm not in _NORMS:
        raise ValueError(f"norm must be one of {', '.join(_NORMS)}, got {norm!r}")
    m = free_cells(field, solution, mask)
    if not np.any(m):
        raise ValueError("no free cell to measure the error on")
    X, Y = np.meshgrid(field.xc, field.yc)
    E = np.abs(np.asarray(solution.V) - exact(X, Y))[m]
    if norm == "max":
        return float(np.max(E))
    if norm == "mean":
        return float(np.mean(E))
    return float(np.sqrt(np.mean(E**2)))


def disc_solution(
    R: float, C: float = 1.0, q: float = 1.0, g: float = 1.0, center=(0.0, 0.0)
) -> Exact:
    r"""The field of the disc ``|x − center| < R``: :math:`V = -Cr^2/4 + (g + CR/2)/q + CR^2/4`.

    Examples
    --------
    >>> V = disc_solution(1.0)
    >>> float(V(0.0, 0.0)), float(V(1.0, 0.0))  # maximum at the centre; 1.5 on the wall
    (1.75, 1.5)
    """
    B = (g + C * R / 2) / q + C * R**2 / 4
    cx, cy = map(float, center)
    return lambda X, Y: -C * ((X - cx) ** 2 + (Y - cy) ** 2) / 4 + B


def disc_dirichlet_solution(
    R: float, C: float = 1.0, wall_value: float = 0.0, center=(0.0, 0.0)
) -> Exact:
    r"""The Dirichlet limit of :func:`disc_solution`: :math:`V = C(R^2 - r^2)/4 + V_\Gamma`.

    It is the limit :math:`q \to \infty` with ``g/q = wall_value`` fixed; for finite q the
    Robin solution exceeds it by the constant :math:`CR/(2q)` everywhere.

    Examples
    --------
    >>> robin = disc_solution(1.0, q=4.0, g=4.0)
    >>> dirichlet = disc_dirichlet_solution(1.0, wall_value=1.0)
    >>> float(robin(0.3, 0.2) - dirichlet(0.3, 0.2))  # C R / (2 q)
    0.125
    """
    cx, cy = map(float, center)
    return lambda X, Y: C * (R**2 - (X - cx) ** 2 - (Y - cy) ** 2) / 4 + wall_value


def disc_gradient(points, C: float = 1.0, center=(0.0, 0.0)) -> np.ndarray:
    r"""∇V of the disc's field at ``points`` (any q, g): :math:`-C (x - c)/2`, shape (n, 2).

    Examples
    --------
    >>> disc_gradient([[0.5, -0.2]]).tolist()
    [[-0.25, 0.1]]
    """
    P = np.asarray(points, dtype=float).reshape(-1, 2)
    return -C * (P - np.asarray(center, dtype=float)) / 2


def annulus_coefficients(
    r1: float, r2: float, C: float = 1.0, q: float = 1.0, g: float = 1.0
) -> tuple[float, float]:
    r"""``(A, B)`` of the annulus field :math:`V = -Cr^2/4 + A\ln r + B`, ``r1 < r < r2``.

    The Robin conditions hold on both circles, with the normal pointing out of the region:
    :math:`n = -e_r` at ``r1`` (the pursuer's circle) and :math:`n = +e_r` at ``r2``.

    Examples
    --------
    >>> A, B = annulus_coefficients(0.3, 1.0)
    >>> V = annulus_solution(0.3, 1.0)
    >>> dV = lambda r, e=1e-6: (float(V(r + e, 0.0)) - float(V(r - e, 0.0))) / (2 * e)
    >>> abs(-dV(0.3) + float(V(0.3, 0.0)) - 1.0) < 1e-8  # ∂V/∂n + qV = g at r1
    True
    """
    M = np.array([[-1 / r1 + q * np.log(r1), q], [1 / r2 + q * np.log(r2), q]])
    rhs = np.array([g - C * r1 / 2 + q * C * r1**2 / 4, g + C * r2 / 2 + q * C * r2**2 / 4])
    A, B = np.linalg.solve(M, rhs)
    return float(A), float(B)


def annulus_solution(
    r1: float, r2: float, C: float = 1.0, q: float = 1.0, g: float = 1.0, center=(0.0, 0.0)
) -> Exact:
    r"""The field of the annulus ``r1 < |x − center| < r2`` (:func:`annulus_coefficients`).

    Examples
    --------
    >>> V = annulus_solution(0.3, 1.0)
    >>> bool(V(0.6, 0.0) > V(0.3, 0.0) and V(0.6, 0.0) > V(1.0, 0.0))
    True
    """
    A, B = annulus_coefficients(r1, r2, C, q, g)
    cx, cy = map(float, center)

    def exact(X, Y):
        r = np.maximum(np.hypot(np.asarray(X) - cx, np.asarray(Y) - cy), 1e-12)
        return -C * r**2 / 4 + A * np.log(r) + B

    return exact


def slab_solution(L: float, C: float = 1.0, q: float = 1.0, g: float = 1.0) -> Exact:
    r"""The field between walls at ``x = 0`` and ``x = L``: :math:`-Cx^2/2 + CLx/2 + (g + CL/2)/q`.

    Examples
    --------
    >>> V = slab_solution(1.0, q=4.0)
    >>> float(V(0.0, 7.0)), float(V(0.5, 7.0))  # (g + CL/2)/q on the walls, max at L/2
    (0.375, 0.5)
    """
    wall = (g + C * L / 2) / q

    def exact(X, Y):
        X = np.asarray(X, dtype=float)
        return -C * X**2 / 2 + C * L * X / 2 + wall + 0.0 * np.asarray(Y, dtype=float)

    return exact


@dataclass(frozen=True)
class Convergence:
    """One case measured on several grids: cells, cell sizes, errors and the observed order.

    Examples
    --------
    >>> c = Convergence(grids=(16, 32), h=(0.1, 0.05), errors=(4e-3, 1e-3))
    >>> round(c.order, 6)
    2.0
    >>> c.table_row("disc")
    '| disc | 16, 32 | 4.00e-03, 1.00e-03 | 2.00 |'
    """

    grids: tuple[int, ...]
    h: tuple[float, ...]
    errors: tuple[float, ...]

    @property
    def order(self) -> float:
        """:func:`observed_order` over all the grids."""
        return observed_order(self.h, self.errors)

    def table_row(self, name: str) -> str:
        """A Markdown row ``| name | grids | errors | order |`` (the table of docs/results.md)."""
        grids = ", ".join(map(str, self.grids))
        errs = ", ".join(f"{e:.2e}" for e in self.errors)
        return f"| {name} | {grids} | {errs} | {self.order:.2f} |"


def measure_convergence(
    case: Callable[[int], tuple[float, float]], grids: Sequence[int]
) -> Convergence:
    """Run ``case(cells) -> (h, error)`` on every grid of ``grids``.

    Examples
    --------
    >>> c = measure_convergence(lambda n: (1.0 / n, 3.0 / n**2), [10, 20, 40])
    >>> round(c.order, 6), c.grids
    (2.0, (10, 20, 40))
    """
    hs, errs = [], []
    for cells in grids:
        h, e = case(int(cells))
        hs.append(float(h))
        errs.append(float(e))
    return Convergence(grids=tuple(int(c) for c in grids), h=tuple(hs), errors=tuple(errs))
