"""Range readings: how far a ray from a point of the free space runs before it meets a wall.

Every built-in shape is intersected in closed form (circles and spheres by their quadratic,
rectangles and boxes by slabs, polygons edge by edge, vertical cylinders as a disc times a
slab); an occupancy grid, and any shape of a user's own, is sphere-traced on its signed
distance (each step advances by the distance to the nearest wall, which never crosses one).
The reading of a ray is the smallest over the room's wall and every obstacle, capped at
``max_range``. The RL environments (:mod:`evade.envs`) observe these ranges.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..core.compiled import HAVE_NUMBA, kernels
from .shapes import Circle, Polygon, Rectangle, Shape
from .solids import Box, Cylinder, Sphere
from .world import World

__all__ = ["RayCaster", "cast_rays", "ray_directions"]

#: sphere tracing stops where the distance left is below this fraction of the room's size
_TRACE_TOL = 1e-4
_TRACE_STEPS = 96


def ray_directions(dim: int, count: int) -> np.ndarray:
    """``count`` fixed unit directions: evenly spaced angles from +x in the plane (d = 2);
    in space (d = 3) a Fibonacci lattice on the sphere, nearly uniform for any count.

    Examples
    --------
    >>> ray_directions(2, 4).round(12).tolist()
    [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [-0.0, -1.0]]
    >>> ray_directions(3, 14).shape
    (14, 3)
    """
    if dim == 2:
        a = 2.0 * np.pi * np.arange(count) / count
        return np.column_stack([np.cos(a), np.sin(a)])
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = np.pi * (1.0 + 5.0**0.5) * k
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


class RayCaster:
    """Range readings in one world along fixed directions, set up once.

    Parameters
    ----------
    world : World
    directions : array (k, d)
        Unit directions (:func:`ray_directions` gives evenly spread ones).
    max_range : float, optional
        The cap of every reading; default the room's diagonal.
    use_numba : bool, optional
        Use the compiled kernels (:mod:`.raykernel`; default when Numba is installed). The
        NumPy path computes the same closed forms (tested equal).

    Examples
    --------
    >>> from evade import Circle, World
    >>> rc = RayCaster(World(obstacles=[Circle((7.0, 5.0), 1.0)]), [[1, 0], [-1, 0], [0, 1]])
    >>> rc([[5.0, 5.0]]).tolist()
    [[1.0, 5.0, 5.0]]
    """

    def __init__(self, world: World, directions, max_range: float | None = None,
                 use_numba: bool | None = None):  # fmt: skip
        self.world = world
        D = np.asarray(directions, dtype=float).reshape(-1, world.dim)
        D = D / np.linalg.norm(D, axis=1, keepdims=True)
        self.directions = D
        self.max_range = float(world.size if max_range is None else max_range)
        self.use_numba = HAVE_NUMBA if use_numba is None else bool(use_numba) and HAVE_NUMBA
        d = world.dim
        b = world.boundary
        self._room = (type(b), b)
        circ = [o for o in world.obstacles if type(o) in (Circle, Sphere)]
        self._balls = (
            np.array([o.center for o in circ], dtype=float).reshape(-1, d),
            np.array([o.radius for o in circ], dtype=float),
        )
        box = [o for o in world.obstacles if type(o) in (Rectangle, Box)]
        self._boxes = (
            np.array([o.bounds[:d] for o in box], dtype=float).reshape(-1, d),
            np.array([o.bounds[d:] for o in box], dtype=float).reshape(-1, d),
        )
        polys = [o for o in world.obstacles if type(o) is Polygon]
        if type(b) is Polygon:
            polys.append(b)
        A = [np.asarray(o.vertices, dtype=float) for o in polys]
        self._edges = (
            np.concatenate(A).reshape(-1, 2) if A else np.zeros((0, 2)),
            np.concatenate([np.roll(a, -1, axis=0) - a for a in A]).reshape(-1, 2)
            if A else np.zeros((0, 2)),
        )  # fmt: skip
        cyl = [o for o in world.obstacles if type(o) is Cylinder]
        self._cylinders = np.array(
            [(*o.center, o.radius, *o.z) for o in cyl], dtype=float
        ).reshape(-1, 5)
        known = (Circle, Sphere, Rectangle, Box, Polygon, Cylinder)
        self._other = [o for o in world.obstacles if type(o) not in known]
        g = world.grid
        self._grid = None if g is None else (np.ascontiguousarray(g.free), *g.origin,
                                             g.resolution)  # fmt: skip

    @cached_property
    def _packed(self) -> tuple:
        """The arguments of :func:`.raykernel.cast_all` but the origins."""
        kind, b = self._room
        d = self.world.dim
        code, lo, hi, c, r = 2, np.zeros(d), np.zeros(d), np.zeros(d), 0.0
        if kind in (Rectangle, Box):
            bb = np.asarray(b.bounds, dtype=float)
            code, lo, hi = 0, bb[:d].copy(), bb[d:].copy()
        elif kind in (Circle, Sphere):
            code, c, r = 1, np.asarray(b.center, dtype=float), float(b.radius)
        g = self._grid
        free, x0, y0, h = g if g is not None else (np.zeros((1, 1), dtype=bool), 0.0, 0.0, 1.0)
        return (
            self.directions, code, lo, hi, c, r, *self._balls, *self._boxes, *self._edges,
            self._cylinders, g is not None, free, float(x0), float(y0), float(h),
            self.max_range,
        )  # fmt: skip

    @property
    def packed(self) -> tuple | None:
        """The arguments of :func:`.raykernel.cast_all` after the origins, or None where it
        does not read every piece (shapes of a user's own, a room it has no closed form for)."""
        fallback = self._other or self._room[0] not in (Rectangle, Box, Circle, Sphere, Polygon)
        return None if fallback else self._packed

    def __call__(self, origins) -> np.ndarray:
        """Readings from each origin (n, d) of the free space along every direction: (n, k)."""
        O = np.asarray(origins, dtype=float).reshape(-1, self.world.dim)
        D = self.directions
        n, k = len(O), len(D)
        if self.use_numba:  # every closed-form piece in one compiled call
            best = kernels("evade.geometry.raykernel").cast_all(O, *self._packed)
            if self.packed is not None:
                return best.reshape(n, k)
        P = np.repeat(O, k, axis=0)
        U = np.tile(D, (n, 1))
        if self.use_numba:
            kind, b = self._room
            if kind not in (Rectangle, Box, Circle, Sphere, Polygon):
                _trace(lambda X: -b.signed_distance(X), P, U, best, _size(b))
        else:
            best = np.full(n * k, self.max_range)
            self._numpy(P, U, best)
        for shape in self._other:
            _trace(shape.signed_distance, P, U, best, _size(shape))
        return best.reshape(n, k)

    def _numpy(self, P, U, best) -> None:
        _room_exit(self._room[1], P, U, best)
        for shape in self.world.obstacles:
            if type(shape) not in (Circle, Sphere, Rectangle, Box, Polygon, Cylinder):
                continue
            _entry(shape, P, U, best)
        if self._grid is not None:
            _grid_walk(*self._grid, P, U, best)


def cast_rays(world: World, origins, directions, max_range: float) -> np.ndarray:
    """Distances from each origin along each direction to the first wall, at most ``max_range``.

    A one-off :class:`RayCaster` (set one up to read many times).

    Parameters
    ----------
    world : World
    origins : array (n, d)
        Points of the free space (the readings from a point inside a wall mean nothing).
    directions : array (k, d)
        Unit directions.
    max_range : float
        The cap of every reading (a ray that meets nothing closer reads it).

    Returns
    -------
    ndarray (n, k)

    Examples
    --------
    >>> from evade import Circle, World
    >>> w = World(obstacles=[Circle((7.0, 5.0), 1.0)])
    >>> cast_rays(w, [[5.0, 5.0]], [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]], 20.0).tolist()
    [[1.0, 5.0, 5.0]]
    """
    return RayCaster(world, directions, max_range)(origins)


# -- the room's wall: where the ray leaves it ------------------------------------------------


def _room_exit(shape: Shape, P, U, best) -> None:
    if type(shape) in (Rectangle, Box):
        lo, hi = np.array(shape.bounds[: P.shape[1]]), np.array(shape.bounds[P.shape[1] :])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(U > 0, (hi - P) / U, np.where(U < 0, (lo - P) / U, np.inf))
        np.minimum(best, np.maximum(t.min(axis=1), 0.0), out=best)
    elif type(shape) in (Circle, Sphere):
        b, c = _quadratic(shape, P, U)
        disc = np.maximum(b * b - c, 0.0)
        np.minimum(best, np.maximum(-b + np.sqrt(disc), 0.0), out=best)
    elif type(shape) is Polygon:
        np.minimum(best, _polygon_hit(shape, P, U), out=best)
    else:
        _trace(lambda X: -shape.signed_distance(X), P, U, best, _size(shape))


# -- obstacles: where the ray enters them ------------------------------------------------


def _entry(shape: Shape, P, U, best) -> None:
    if type(shape) in (Rectangle, Box):
        d = P.shape[1]
        lo, hi = np.array(shape.bounds[:d]), np.array(shape.bounds[d:])
        t_in, t_out = _slabs(P, U, lo, hi)
        hit = (t_out >= t_in) & (t_out > 0)
        np.minimum(best, np.where(hit, np.maximum(t_in, 0.0), np.inf), out=best)
    elif type(shape) in (Circle, Sphere):
        b, c = _quadratic(shape, P, U)
        disc = b * b - c
        root = -b - np.sqrt(np.maximum(disc, 0.0))
        hit = (disc >= 0) & (-b + np.sqrt(np.maximum(disc, 0.0)) > 0)
        np.minimum(best, np.where(hit, np.maximum(root, 0.0), np.inf), out=best)
    elif type(shape) is Polygon:
        np.minimum(best, _polygon_hit(shape, P, U), out=best)
    elif type(shape) is Cylinder:
        np.minimum(best, _cylinder_hit(shape, P, U), out=best)
    else:
        _trace(shape.signed_distance, P, U, best, _size(shape))


def _quadratic(shape, P, U):
    """|P + tU − c|² = r² as t² + 2bt + c = 0 (|U| = 1)."""
    R = P - np.asarray(shape.center, dtype=float)
    b = np.einsum("ij,ij->i", R, U)
    c = np.einsum("ij,ij->i", R, R) - float(shape.radius) ** 2
    return b, c


def _slabs(P, U, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (lo - P) / U
        b = (hi - P) / U
    t0 = np.minimum(a, b)
    t1 = np.maximum(a, b)
    # a ray parallel to a slab: inside it for every t, or never
    par = U == 0
    inside = (P >= lo) & (P <= hi)
    t0 = np.where(par, np.where(inside, -np.inf, np.inf), t0)
    t1 = np.where(par, np.where(inside, np.inf, -np.inf), t1)
    return t0.max(axis=1), t1.min(axis=1)


def _polygon_hit(shape: Polygon, P, U) -> np.ndarray:
    """The first positive crossing of any edge (entry into an obstacle, exit from a room)."""
    V = np.asarray(shape.vertices, dtype=float)
    A, E = V, np.roll(V, -1, axis=0) - V  # edges A + sE, s ∈ [0, 1]
    # P + tU = A + sE  →  t = cross(A − P, E)/cross(U, E), s = cross(A − P, U)/cross(U, E)
    W = A[None, :, :] - P[:, None, :]
    den = U[:, None, 0] * E[None, :, 1] - U[:, None, 1] * E[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (W[..., 0] * E[None, :, 1] - W[..., 1] * E[None, :, 0]) / den
        s = (W[..., 0] * U[:, None, 1] - W[..., 1] * U[:, None, 0]) / den
    ok = (den != 0) & (s >= 0) & (s <= 1) & (t >= 0)
    return np.where(ok, t, np.inf).min(axis=1)


def _cylinder_hit(shape: Cylinder, P, U) -> np.ndarray:
    """Entry into a vertical capped cylinder: the disc's interval times the height slab's."""
    cx, cy = shape.center
    R = P[:, :2] - np.array([cx, cy])
    Uxy = U[:, :2]
    a = np.einsum("ij,ij->i", Uxy, Uxy)
    b = np.einsum("ij,ij->i", R, Uxy)
    c = np.einsum("ij,ij->i", R, R) - float(shape.radius) ** 2
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        d0 = np.where(a > 0, (-b - sq) / a, np.where(c <= 0, -np.inf, np.inf))
        d1 = np.where(a > 0, (-b + sq) / a, np.where(c <= 0, np.inf, -np.inf))
    d0 = np.where((a > 0) & (disc < 0), np.inf, d0)
    d1 = np.where((a > 0) & (disc < 0), -np.inf, d1)
    z0, z1 = shape.z
    z0a, z1a = _slabs(P[:, 2:], U[:, 2:], np.array([z0]), np.array([z1]))
    t_in, t_out = np.maximum(d0, z0a), np.minimum(d1, z1a)
    hit = (t_out >= t_in) & (t_out > 0)
    return np.where(hit, np.maximum(t_in, 0.0), np.inf)


def _size(shape: Shape) -> float:
    b = np.asarray(shape.bounds, dtype=float)
    d = len(b) // 2
    return float(np.linalg.norm(b[d:] - b[:d]))


def _trace(sdf, P, U, best, size: float) -> None:
    """Sphere tracing on ``sdf`` (positive in the way): advance each ray by the distance to
    the nearest wall until it is within a small tolerance of one, or past its best so far.

    A reading never passes a wall when ``sdf`` is a true distance (or a lower bound on one);
    it stops within ``_TRACE_TOL·size`` short of the wall it meets, and a ray that nearly
    grazes a shape can use up its ``_TRACE_STEPS`` steps and read shorter still.
    """
    tol = _TRACE_TOL * max(size, 1e-12)
    t = np.zeros(len(P))
    live = np.arange(len(P))
    for _ in range(_TRACE_STEPS):
        if not len(live):
            break
        d = sdf(P[live] + t[live, None] * U[live])
        done = d <= tol
        hit = live[done]
        best[hit] = np.minimum(best[hit], np.maximum(t[hit], 0.0))
        step = np.maximum(d[~done], tol)
        live = live[~done]
        t[live] += step
        live = live[t[live] < best[live]]
    # rays still tracing after the last step read what they reached (never past a wall)
    best[live] = np.minimum(best[live], t[live])


def _grid_walk(free, x0, y0, h, P, U, best) -> None:
    """The pixel walk of :func:`.raykernel.grid`, every ray at once (NumPy)."""
    rows, cols = free.shape
    u = (P[:, 0] - x0) / h
    v = (P[:, 1] - y0) / h
    du, dv = U[:, 0], U[:, 1]
    j = np.floor(u).astype(np.int64)
    i = np.floor(v).astype(np.int64)
    sj = np.where(du > 0, 1, -1)
    si = np.where(dv > 0, 1, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tj = np.where(du != 0, (j + (du > 0) - u) / du, np.inf)
        ti = np.where(dv != 0, (i + (dv > 0) - v) / dv, np.inf)
        dtj = np.where(du != 0, np.abs(1.0 / du), np.inf)
        dti = np.where(dv != 0, np.abs(1.0 / dv), np.inf)
    t = np.zeros(len(P))
    live = np.arange(len(P))
    limit = best / h
    while len(live):
        ii, jj = i[live], j[live]
        off = (ii < 0) | (ii >= rows) | (jj < 0) | (jj >= cols)
        blocked = off.copy()
        blocked[~off] = ~free[ii[~off], jj[~off]]
        hit = live[blocked]
        best[hit] = np.minimum(best[hit], np.maximum(t[hit], 0.0) * h)
        live = live[~blocked]
        go_j = tj[live] < ti[live]
        a, b = live[go_j], live[~go_j]
        t[a] = tj[a]
        tj[a] += dtj[a]
        j[a] += sj[a]
        t[b] = ti[b]
        ti[b] += dti[b]
        i[b] += si[b]
        live = live[t[live] < limit[live]]
