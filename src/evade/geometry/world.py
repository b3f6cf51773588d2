"""The workspace: a room (an outer boundary) minus obstacles; its signed distance is negative
in the free space."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..core.compiled import HAVE_NUMBA, kernels
from ..core.errors import EvadeError
from .occupancy import OccupancyGrid, load_map
from .shapes import Circle, Polygon, Rectangle, Shape, as_points
from .solids import Box, Sphere

# the built-in shapes: exact scalar distances (`_sd1`) and bounds known to enclose them
_BUILTIN = (Circle, Polygon, Rectangle)
# the slack, times (1 + the largest coordinate of any bound), of the bounding-box lower bound
# on a shape's computed signed distance: orders of magnitude above its round-off
_SLACK = 1e-9
# up to this many points, signed_distance takes the scalar path (one point at a time)
_FEW = 4

__all__ = ["World"]


def _name(shape: Shape) -> str:
    return type(shape).__name__.lower()


@dataclass(frozen=True)
class World:
    """The known, stationary workspace: a room (``boundary``) minus ``obstacles``.

    Parameters
    ----------
    boundary : Shape
        The outer wall: a :class:`Rectangle`, :class:`Circle` or :class:`Polygon`.
    obstacles : sequence of Shape
        Forbidden regions. They may overlap each other and the wall.
    grid : OccupancyGrid, optional
        An occupancy grid (a ROS map, see :meth:`from_map`): its cells that are not free, and
        everything outside it, are forbidden as well. Without a ``boundary`` the room is the
        rectangle round the grid's free cells, a pixel wider on each side
        (:attr:`OccupancyGrid.free_rectangle`): the same free space as the whole map, with the
        field's grid on the known part only.

    Examples
    --------
    >>> from evade import Circle, World
    >>> w = World(obstacles=[Circle((5, 5), 1.0)])
    >>> w.contains([[1.0, 1.0], [5.0, 5.0], [11.0, 1.0]]).tolist()
    [True, False, False]
    >>> float(w.signed_distance([[5.0, 2.0]])[0])
    -2.0
    """

    # None: the 10 x 10 room at the origin, or the grid's rectangle when there is a grid
    boundary: Shape = None  # type: ignore[assignment]
    obstacles: tuple[Shape, ...] = ()
    grid: OccupancyGrid | None = None

    def __post_init__(self):
        g = self.grid
        if g is not None and not isinstance(g, OccupancyGrid):
            raise EvadeError(f"world.map: expected an OccupancyGrid, got {g!r}")
        if self.boundary is None:
            room = g.free_rectangle if g is not None else Rectangle((0.0, 0.0), (10.0, 10.0))
            object.__setattr__(self, "boundary", room)
        b = self.boundary
        if not isinstance(b, Shape):
            raise EvadeError(f"world.boundary: expected a shape, got {b!r}")
        if b.dim == 3 and not isinstance(b, Box | Sphere):
            raise EvadeError(f"world.boundary: a 3-D room is a box or a sphere, got a {_name(b)}")
        obs = tuple(self.obstacles)
        for k, o in enumerate(obs):
            if not isinstance(o, Shape):
                raise EvadeError(f"world.obstacles[{k}]: expected a shape, got {o!r}")
            if o.dim != b.dim:
                raise EvadeError(
                    f"world.obstacles[{k}]: a {o.dim}-D {_name(o)} in a {b.dim}-D room "
                    f"(a {_name(b)}); 2-D and 3-D shapes do not mix"
                )
        object.__setattr__(self, "obstacles", obs)
        if g is not None and b.dim != 2:
            raise EvadeError(f"world.map: an occupancy grid is planar; the room is a {_name(b)}")

    @classmethod
    def from_map(cls, path, obstacles=()) -> World:
        """The world of a ROS map_server / nav2 map: its free cells, inside its rectangle.

        Parameters
        ----------
        path : str or Path
            The map's YAML file (keys ``image``, ``resolution``, ``origin``, ``negate``,
            ``occupied_thresh``, ``free_thresh`` and optionally ``mode``), read as map_server
            reads it (see :mod:`evade.geometry.occupancy`). Unknown cells are obstacles.
        obstacles : sequence of Shape, optional
            More obstacles on top of the map's.

        Raises
        ------
        EvadeError
            One line starting with ``world.map`` for a bad map.

        Examples
        --------
        >>> from evade import World
        >>> from evade.scenarios import builtin_dir
        >>> w = World.from_map(builtin_dir() / "maps" / "depot.yaml")
        >>> [round(v, 9) for v in w.bounds], w.grid.shape
        ([0.0, 0.0, 30.2, 15.35], (307, 604))
        >>> w.contains([[5.0, 5.0], [-1.0, 5.0]]).tolist()
        [True, False]
        """
        return cls(grid=load_map(path), obstacles=tuple(obstacles))

    def signed_distance(self, points) -> np.ndarray:
        """Level set of the free space: negative inside it, zero on walls and obstacles.

        It is the maximum of the pieces' signed distances, exact near each piece and a lower
        bound on the distance to the free space elsewhere.
        """
        if (
            type(points) is np.ndarray
            and points.ndim == 2
            and points.shape[1] == 2
            and len(points) <= _FEW
            and points.dtype == np.float64
            and self._fast_ok
            and np.isfinite(points).all()
        ):
            # a few points (a policy's queries): the scalar path, the same numbers to the bit
            return np.array([self._phi1(float(x), float(y)) for x, y in points])
        phi = self.boundary.signed_distance(points)
        for o in self.obstacles:
            phi = np.maximum(phi, -o.signed_distance(points))
        if self.grid is not None:
            phi = np.maximum(phi, self.grid.signed_distance(points))
        return phi

    def contains(self, points) -> np.ndarray:
        """True for points in the closed free workspace (walls included)."""
        return self.signed_distance(points) <= 0.0

    def normal(self, points, eps: float | None = None) -> np.ndarray:
        """Unit gradient of :meth:`signed_distance` (points out of the free space)."""
        d = self.dim
        P = as_points(points, d)
        eps = self._normal_eps if eps is None else eps
        cols = []
        for a in range(d):
            e = np.zeros(d)
            e[a] = eps
            cols.append(self.signed_distance(P + e) - self.signed_distance(P - e))
        g = np.column_stack(cols)
        n = np.linalg.norm(g, axis=1, keepdims=True)
        return np.divide(g, n, out=np.zeros_like(g), where=n > 0)

    # -- fast paths for one point and for threshold tests (the simulator's moves) ----------
    #
    # Each gives exactly (to the bit) what the public method gives, for worlds made of the
    # built-in shapes alone (``_fast_ok``). The saving is in skipping obstacles that cannot
    # matter: a built-in shape's computed signed distance is never below the Chebyshev
    # distance of the point to the shape's bounding box (negative inside the box) less a
    # slack far above round-off, so an obstacle whose bound keeps it below the running
    # maximum (or the level tested) leaves the result unchanged.

    @cached_property
    def _fast_ok(self) -> bool:
        """Whether the room and every obstacle are exactly built-in shapes (and no grid)."""
        return self.grid is None and all(
            type(s) in _BUILTIN for s in (self.boundary, *self.obstacles)
        )

    @cached_property
    def _normal_eps(self) -> float:
        """The default finite-difference step of :meth:`normal`."""
        return 1e-6 * self.size

    @cached_property
    def _boxes(self) -> tuple:
        """Per obstacle (shape, xmin, ymin, xmax, ymax); the boxes' corners as (k, 2)
        arrays; the slack of the lower bound."""
        rows = tuple((o, *(float(v) for v in o.bounds)) for o in self.obstacles)
        coords = [abs(float(v)) for v in self.boundary.bounds]
        coords += [abs(v) for r in rows for v in r[1:]]
        slack = _SLACK * (1.0 + max(coords))
        lo = np.array([r[1:3] for r in rows], dtype=float).reshape(-1, 2)
        hi = np.array([r[3:5] for r in rows], dtype=float).reshape(-1, 2)
        return rows, lo, hi, slack

    @cached_property
    def _clear_args(self):
        """The pieces as arrays for :func:`.clearkernel.surely_free` (None: not planar
        built-in shapes, or no Numba)."""
        if not (HAVE_NUMBA and self._fast_ok and self.dim == 2):
            return None
        b = self.boundary
        room_poly = np.zeros((0, 2))
        if type(b) is Rectangle:
            (cx, cy), (hx, hy) = b._centre_half_floats
            kind, room = 0, np.array([cx, cy, hx, hy])
        elif type(b) is Circle:
            kind, room = 1, np.array([*b.center, b.radius], dtype=float)
        else:
            kind, room = 2, np.zeros(4)
            room_poly = np.asarray(b.vertices, dtype=float).reshape(-1, 2)
        circ = [o for o in self.obstacles if type(o) is Circle]
        rect = [o for o in self.obstacles if type(o) is Rectangle]
        poly = [np.asarray(o.vertices, dtype=float) for o in self.obstacles if type(o) is Polygon]
        circles = np.array([(*o.center, o.radius) for o in circ], dtype=float).reshape(-1, 3)
        rects = np.array(
            [(*o._centre_half_floats[0], *o._centre_half_floats[1]) for o in rect], dtype=float
        ).reshape(-1, 4)
        polys = np.concatenate(poly).reshape(-1, 2) if poly else np.zeros((0, 2))
        offsets = np.cumsum([0] + [len(v) for v in poly]).astype(np.int64)
        slack = _SLACK * (1.0 + self.size + max(abs(float(v)) for v in self.bounds))
        return slack, kind, room, room_poly, circles, rects, polys, offsets

    @cached_property
    def _sdf_table(self) -> np.ndarray | None:
        """The world as one table for the compiled signed distance and normal
        (:mod:`.sdfkernel`, whose notes give the layout): the pieces, the room first, and
        the polygons' edges. None where the world is not planar built-in shapes, or a
        polygon has an edge of zero length (its NumPy distance is NaN: no closed form to
        match)."""
        if not (self._fast_ok and self.dim == 2):
            return None
        pieces = (self.boundary, *self.obstacles)
        k = len(pieces)
        head = np.zeros((k + 1, 9))
        head[0, :3] = (k, self._boxes[3], self._normal_eps)
        edges = []
        row = k + 1  # the first row of the next polygon's edges
        for i, s in enumerate(pieces, start=1):
            if i > 1:
                head[i, 5:] = [float(v) for v in s.bounds]
            if type(s) is Rectangle:
                (cx, cy), (hx, hy) = s._centre_half_floats
                head[i, :5] = (0.0, cx, cy, hx, hy)
            elif type(s) is Circle:
                head[i, :4] = (1.0, float(s.center[0]), float(s.center[1]), float(s.radius))
            else:
                A, B, E, EE = s._edges[:4]
                if not np.all(EE > 0.0):
                    return None
                head[i, :3] = (2.0, row, row + len(A))
                rows = np.zeros((len(A), 9))
                rows[:, :6] = np.column_stack((A, E, EE, B[:, 1]))
                edges.append(rows)
                row += len(A)
        return np.ascontiguousarray(np.concatenate([head, *edges]))

    def surely_free(self, P: np.ndarray, level: float) -> bool:
        """Whether ``signed_distance(P) > level`` is False for every row of ``P`` (n, 2) with
        a margin: each piece is below ``level`` by more than a slack far above round-off.

        A compiled closed-form test (:mod:`.clearkernel`) for planar worlds of built-in
        shapes; False (no claim) otherwise. The mover's fast path asks it first.
        """
        args = self._clear_args
        if args is None:
            return False
        surely_free = kernels("evade.geometry.clearkernel").surely_free
        slack, kind, room, room_poly, circles, rects, polys, offsets = args
        return bool(
            surely_free(P, level, slack, kind, room, room_poly, circles, rects, polys, offsets)
        )

    def _phi1(self, x: float, y: float) -> float:
        """``float(signed_distance([[x, y]])[0])`` at a finite point, bit for bit, on floats.

        :meth:`signed_distance` keeps, of equal values, the last in the pieces' order
        (``np.maximum`` returns its second argument on a tie, which shows in the sign of a
        zero); so does this: pieces whose bound keeps them strictly below the maximum are
        skipped, the others are compared in order. Needs ``_fast_ok``.
        """
        phi = self.boundary._sd1(x, y)
        rows, _, _, slack = self._boxes
        if not rows:
            return phi
        lbs = [max(x0 - x, x - x1, y0 - y, y - y1) - slack for _, x0, y0, x1, y1 in rows]
        # the obstacle that may be closest first, then every one its bound does not rule out
        first = min(range(len(rows)), key=lbs.__getitem__)
        if lbs[first] > -phi:
            return phi  # every obstacle stays below the room's value
        vals = [None] * len(rows)
        v = vals[first] = -rows[first][0]._sd1(x, y)
        top = max(phi, v)
        for k, row in enumerate(rows):
            if k != first and not lbs[k] > -top:
                v = vals[k] = -row[0]._sd1(x, y)
                top = max(top, v)
        for v in vals:
            if v is not None and v >= phi:
                phi = v
        return phi

    def _normal1(self, x: float, y: float) -> tuple[float, float]:
        """``normal([[x, y]])[0]`` as two floats, bit for bit. Needs ``_fast_ok``."""
        eps = self._normal_eps
        phi = self._phi1
        gx = phi(x + eps, y + 0.0) - phi(x - eps, y - 0.0)
        gy = phi(x + 0.0, y + eps) - phi(x - 0.0, y - eps)
        # np.linalg.norm along an axis of length 2 is sqrt(gx*gx + gy*gy), in this order
        n = math.sqrt(gx * gx + gy * gy)
        if n > 0:
            return gx / n, gy / n
        return 0.0, 0.0

    def _exceeds(self, P: np.ndarray, level: float) -> np.ndarray:
        """``signed_distance(P) > level`` for an (n, 2) array of finite floats.

        The maximum exceeds the level where any piece does: the room where its distance
        does, an obstacle where its distance is below ``-level``. Only the obstacles whose
        bounding box, widened by ``-level`` and the slack, holds a point are looked at.
        Needs ``_fast_ok``.
        """
        b = self.boundary
        if type(b) is Rectangle and level <= 0.0:
            hit = b._exceeds(P, level)
        else:
            hit = b.signed_distance(P) > level
        rows, lo, hi, slack = self._boxes
        if rows:
            w = slack - level
            Q = P[:, None, :]
            near = ((Q > lo - w) & (Q < hi + w)).all(axis=2).any(axis=0)
            for k, look in enumerate(near.tolist()):
                if look:
                    hit |= rows[k][0].signed_distance(P) < -level
        return hit

    @property
    def bounds(self) -> tuple[float, ...]:
        """(xmin, ymin, xmax, ymax) of the room; (xmin, ymin, zmin, xmax, ymax, zmax) in 3-D."""
        return tuple(float(b) for b in self.boundary.bounds)

    @property
    def dim(self) -> int:
        """The dimension of the workspace: 2 for the planar shapes, 3 for the solids."""
        return int(self.boundary.dim)

    @cached_property
    def size(self) -> float:
        """Length of the room's longest side."""
        b, d = self.bounds, self.dim
        return max(b[d + a] - b[a] for a in range(d))

    @property
    def feature_size(self) -> float:
        """Thinnest obstacle (or room) scale; moves are checked at a finer spacing."""
        sizes = [self.boundary.inradius, *(o.inradius for o in self.obstacles)]
        if self.grid is not None:
            sizes.append(self.grid.resolution)  # a wall may be one pixel thick
        return min(sizes)
