"""The workspace: a room (an outer boundary) minus obstacles; its signed distance is negative
in the free space."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.errors import EvadeError
from .shapes import Rectangle, Shape, as_points

__all__ = ["World"]


@dataclass(frozen=True)
class World:
    """The known, stationary workspace: a room (``boundary``) minus ``obstacles``.

    Parameters
    ----------
    boundary : Shape
        The outer wall: a :class:`Rectangle`, :class:`Circle` or :class:`Polygon`.
    obstacles : sequence of Shape
        Forbidden regions. They may overlap each other and the wall.

    Examples
    --------
    >>> from evade import Circle, World
    >>> w = World(obstacles=[Circle((5, 5), 1.0)])
    >>> w.contains([[1.0, 1.0], [5.0, 5.0], [11.0, 1.0]]).tolist()
    [True, False, False]
    >>> float(w.signed_distance([[5.0, 2.0]])[0])
    -2.0
    """

    boundary: Shape = field(default_factory=lambda: Rectangle((0.0, 0.0), (10.0, 10.0)))
    obstacles: tuple[Shape, ...] = ()

    def __post_init__(self):
        if not isinstance(self.boundary, Shape):
            raise EvadeError(f"world.boundary: expected a shape, got {self.boundary!r}")
        obs = tuple(self.obstacles)
        for k, o in enumerate(obs):
            if not isinstance(o, Shape):
                raise EvadeError(f"world.obstacles[{k}]: expected a shape, got {o!r}")
        object.__setattr__(self, "obstacles", obs)

    def signed_distance(self, points) -> np.ndarray:
        """Level set of the free space: negative inside it, zero on walls and obstacles.

        It is the maximum of the pieces' signed distances, exact near each piece and a lower
        bound on the distance to the free space elsewhere.
        """
        phi = self.boundary.signed_distance(points)
        for o in self.obstacles:
            phi = np.maximum(phi, -o.signed_distance(points))
        return phi

    def contains(self, points) -> np.ndarray:
        """True for points in the closed free workspace (walls included)."""
        return self.signed_distance(points) <= 0.0

    def normal(self, points, eps: float | None = None) -> np.ndarray:
        """Unit gradient of :meth:`signed_distance` (points out of the free space)."""
        P = as_points(points)
        eps = 1e-6 * self.size if eps is None else eps
        dx = np.array([eps, 0.0])
        dy = np.array([0.0, eps])
        g = np.column_stack(
            [
                self.signed_distance(P + dx) - self.signed_distance(P - dx),
                self.signed_distance(P + dy) - self.signed_distance(P - dy),
            ]
        )
        n = np.linalg.norm(g, axis=1, keepdims=True)
        return np.divide(g, n, out=np.zeros_like(g), where=n > 0)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the room."""
        return tuple(float(b) for b in self.boundary.bounds)

    @property
    def dim(self) -> int:
        """The dimension of the workspace (2 for the planar shapes)."""
        return len(self.bounds) // 2

    @property
    def size(self) -> float:
        """Length of the room's longer side."""
        x0, y0, x1, y1 = self.bounds
        return max(x1 - x0, y1 - y0)

    @property
    def feature_size(self) -> float:
        """Thinnest obstacle (or room) scale; moves are checked at a finer spacing."""
        return min([self.boundary.inradius, *(o.inradius for o in self.obstacles)])
