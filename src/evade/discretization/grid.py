"""The Cartesian grid of a field over a world, in 2-D or 3-D.

A :class:`Grid` holds the cell size, the cell counts, the origin and the node and centre
axes of the grid that a field lays over its world's bounding box (``cells`` along the longest
side), samples a level set at the nodes or the centres, and names the nodes (2-D) or the
cells (3-D) that a disc or a ball can change. The checks of a disc radius against the grid
live here too.
"""

from __future__ import annotations

import math

import numpy as np

from ..core import validate
from ..core.errors import EvadeError
from ..geometry import World

__all__ = [
    "MIN_RADIUS_CELLS",
    "Grid",
    "check_radii",
    "check_resolved",
    "sample_grid",
]

# a disc must be at least this many cells in radius to be resolved by the grid
MIN_RADIUS_CELLS = 1.5

Block = tuple[tuple[int, int], ...]  # (lo, hi) per array axis


def check_resolved(radius: float, size: float, cells: int, what: str = "pursuers.radius"):
    """``radius`` if a grid of ``cells`` cells along ``size`` resolves it (at least
    :data:`MIN_RADIUS_CELLS` cells), else an :class:`~evade.EvadeError` naming ``what``.

    The one check of the grid against the discs: scenario validation and every field use it.

    Examples
    --------
    >>> check_resolved(0.3, 10.0, 50)
    0.3
    """
    h = size / cells
    if radius < MIN_RADIUS_CELLS * h * (1 - 1e-12):
        need = math.ceil(MIN_RADIUS_CELLS * size / radius)
        raise EvadeError(
            f"{what}: {radius:g} is too small for the field grid (h = world size {size:g} / "
            f"field.cells {cells} = {h:.3g}; need radius >= {MIN_RADIUS_CELLS:g}·h = "
            f"{MIN_RADIUS_CELLS * h:.3g}); use field.cells >= {need} or a larger radius"
        )
    return radius


def check_radii(radii, size: float, cells: int, what: str = "pursuers.radius") -> np.ndarray:
    """:func:`check_resolved` for an array of radii, one disc each: a copy of ``radii`` if
    every one is finite and resolved, else the :class:`~evade.EvadeError` of the first
    bad one, named ``what[k]``. One array test per call (the solver's hot path); the
    per-radius checks run only to name a bad one.
    """
    r = np.array(radii, dtype=float)
    if np.isfinite(r).all() and (r >= MIN_RADIUS_CELLS * (size / cells) * (1 - 1e-12)).all():
        return r
    for k, v in enumerate(r):
        name = f"{what}[{k}]"
        check_resolved(validate.number(float(v), name, positive=True), size, cells, name)
    return r


def sample_grid(fn, x, y, z) -> np.ndarray:
    """``fn`` (points (n, 3) → values (n,)) at the grid points ``x × y × z``, as an array
    (len z, len y, len x), a z-layer at a time (no whole-grid coordinate array)."""
    out = np.empty((len(z), len(y), len(x)))
    Y, X = np.meshgrid(y, x, indexing="ij")
    P = np.empty((X.size, 3))
    P[:, 0], P[:, 1] = X.ravel(), Y.ravel()
    for k, zk in enumerate(z):
        P[:, 2] = zk
        out[k] = fn(P).reshape(len(y), len(x))
    return out


class Grid:
    """The grid of square (cubic) cells of side :attr:`h` over a 2-D or 3-D world.

    ``cells`` counts cells along the world's longest side. :attr:`shape` is in array order
    ((ny, nx) or (nz, ny, nx)); :attr:`nx`, :attr:`ny` (and :attr:`nz`) count the cells per
    axis; :attr:`xc`, :attr:`yc` (, :attr:`zc`) are the centre axes and :attr:`xn`,
    :attr:`yn` (, :attr:`zn`) the node axes, :attr:`node_axes` and :attr:`centre_axes` the
    tuples of them.

    Examples
    --------
    >>> from evade import Rectangle, World
    >>> g = Grid(World(boundary=Rectangle((0, 0), (4, 2))), cells=8)
    >>> g.shape, g.h, float(g.xc[0])
    ((4, 8), 0.5, 0.25)
    """

    def __init__(self, world: World, cells: int):
        if not isinstance(world, World):
            raise EvadeError(f"world: expected an evade.World, got {type(world).__name__}")
        cells = validate.integer(cells, "field.cells", minimum=4)
        self.world = world
        self.cells = int(cells)
        d = world.dim
        b = world.bounds  # lower corner, then upper corner
        lo, hi = b[:d], b[d:]
        self.h = h = max(u - v for u, v in zip(hi, lo, strict=True)) / self.cells
        n = [max(1, math.ceil((u - v) / h - 1e-9)) for u, v in zip(hi, lo, strict=True)]
        self.origin = tuple(float(v) for v in lo)
        #: the cells per axis, in array order ((ny, nx) or (nz, ny, nx))
        self.shape = tuple(reversed(n))
        #: the node and centre coordinates along each axis (x, y[, z])
        self.node_axes = tuple(v + h * np.arange(k + 1) for v, k in zip(lo, n, strict=True))
        self.centre_axes = tuple(v + h * (np.arange(k) + 0.5) for v, k in zip(lo, n, strict=True))
        for name, k, xn, xc in zip("xyz", n, self.node_axes, self.centre_axes, strict=False):
            setattr(self, f"n{name}", k)
            setattr(self, f"{name}n", xn)
            setattr(self, f"{name}c", xc)
        self._sample = _SAMPLERS[d].__get__(self)

    def points(self, at: str = "nodes") -> np.ndarray:
        """The planar grid's nodes or centres as points (n, 2), row by row (y, then x)."""
        X, Y = np.meshgrid(*self._axes(at))
        return np.column_stack([X.ravel(), Y.ravel()])

    def sample(self, fn, at: str = "nodes") -> np.ndarray:
        """``fn`` (points (n, d) → values (n,)) at the nodes or the centres (``at``), as an
        array in array order (one more point per axis at the nodes)."""
        return self._sample(fn, at)

    def _sample_plane(self, fn, at: str) -> np.ndarray:
        x, y = self._axes(at)
        return fn(self.points(at)).reshape(len(y), len(x))

    def _sample_space(self, fn, at: str) -> np.ndarray:
        # a z-layer at a time (no whole-grid coordinate array)
        return sample_grid(fn, *self._axes(at))

    def _axes(self, at: str) -> tuple[np.ndarray, ...]:
        if at == "nodes":
            return self.node_axes
        if at == "centres":
            return self.centre_axes
        raise EvadeError(f"at: expected 'nodes' or 'centres', got {at!r}")

    def node_box(self, centre, r: float, margin: int = 1) -> tuple[slice, slice]:
        """Node slices (2-D) covering the disc plus ``margin`` nodes on every side."""
        x0, y0 = self.origin
        h = self.h
        i0 = max(0, math.floor((centre[0] - r - x0) / h) - margin)
        i1 = min(self.nx, math.ceil((centre[0] + r - x0) / h) + margin)
        j0 = max(0, math.floor((centre[1] - r - y0) / h) - margin)
        j1 = min(self.ny, math.ceil((centre[1] + r - y0) / h) + margin)
        return slice(j0, j1 + 1), slice(i0, i1 + 1)

    def ball_block(self, c: np.ndarray, r: float, margin: int = 2) -> Block:
        """The cells (3-D) whose nodes a ball at ``c`` can move, ``margin`` cells past its
        surface (clipped): ((lo, hi) per array axis)."""
        reach = r + margin * self.h
        out = []
        for axis, n in zip(range(len(self.shape) - 1, -1, -1), self.shape, strict=True):
            lo = math.floor((c[axis] - reach - self.origin[axis]) / self.h)
            hi = math.floor((c[axis] + reach - self.origin[axis]) / self.h) + 1
            out.append((min(max(lo, 0), n), min(max(hi, 0), n)))
        return tuple(out)


# how each dimension samples a level set over the grid
_SAMPLERS = {2: Grid._sample_plane, 3: Grid._sample_space}
