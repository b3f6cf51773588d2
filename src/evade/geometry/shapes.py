"""Primitive shapes: signed distances (negative inside), membership, bounds, outlines."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..core.errors import EvadeError
from ..core.validate import number, point

__all__ = ["Circle", "Polygon", "Rectangle", "Shape", "as_points"]


def as_points(points, dim: int = 2) -> np.ndarray:
    """``points`` as an (n, dim) float array (one point may be given flat)."""
    P = np.asarray(points, dtype=float)
    if P.ndim == 1:
        P = P.reshape(1, dim)
    if P.ndim != 2 or P.shape[1] != dim:
        raise ValueError(f"points must have shape (n, {dim}), got {np.shape(points)}")
    return P


class Shape:
    """Base class of the primitive shapes (circle, axis-aligned rectangle, polygon).

    Examples
    --------
    >>> from evade import Circle, Polygon, Rectangle, Shape
    >>> tri = Polygon([(0, 0), (2, 0), (0, 2)])
    >>> shapes = [Circle((0, 0), 1.0), Rectangle((0, 0), (2, 1)), tri]
    >>> all(isinstance(s, Shape) for s in shapes)
    True
    >>> [bool(s.contains([[0.5, 0.5]])[0]) for s in shapes], shapes[0].bounds
    ([True, True, True], (-1.0, -1.0, 1.0, 1.0))
    """

    #: the dimension of the space the shape lives in (2: planar; the solids of
    #: :mod:`evade.geometry.solids` have 3)
    dim = 2

    def signed_distance(self, points) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def contains(self, points) -> np.ndarray:
        """Points strictly inside the shape."""
        return self.signed_distance(points) < 0.0

    def _sd1(self, x: float, y: float) -> float:
        """:meth:`signed_distance` of the one point ``(x, y)``, as a float.

        The built-in shapes compute it without arrays, with the very same floating-point
        operations as :meth:`signed_distance`, so that the value is the same to the bit.
        """
        return float(self.signed_distance(np.array([[x, y]]))[0])

    @property
    def bounds(self) -> tuple[float, ...]:  # pragma: no cover - abstract
        """(xmin, ymin, xmax, ymax), or (xmin, ymin, zmin, xmax, ymax, zmax) in 3-D."""
        raise NotImplementedError

    @property
    def inradius(self) -> float:  # pragma: no cover - abstract
        """A size scale of the thinnest part of the shape (used to sample moves)."""
        raise NotImplementedError

    def outline(self, n: int = 128) -> np.ndarray:  # pragma: no cover - abstract
        """Closed outline as an (m, 2) array, for plotting."""
        raise NotImplementedError


@dataclass(frozen=True)
class Circle(Shape):
    """A disc ``|x - center| < radius``.

    Examples
    --------
    >>> Circle((0, 0), 1.0).signed_distance([[2.0, 0.0]])
    array([1.])
    """

    center: tuple[float, float]
    radius: float

    def __post_init__(self):
        object.__setattr__(self, "center", point(self.center, "circle.center", dim=2))
        object.__setattr__(self, "radius", number(self.radius, "circle.radius", positive=True))

    def signed_distance(self, points) -> np.ndarray:
        P = as_points(points)
        return np.hypot(P[:, 0] - self.center[0], P[:, 1] - self.center[1]) - self.radius

    def _sd1(self, x: float, y: float) -> float:
        # np.hypot, not math.hypot: the two may differ in the last bit
        return float(_hypot(x - self.center[0], y - self.center[1]) - self.radius)

    @property
    def bounds(self):
        cx, cy = self.center
        r = self.radius
        return (cx - r, cy - r, cx + r, cy + r)

    @property
    def inradius(self) -> float:
        return self.radius

    def outline(self, n: int = 128) -> np.ndarray:
        t = np.linspace(0.0, 2.0 * np.pi, n + 1)
        return np.column_stack(
            [self.center[0] + self.radius * np.cos(t), self.center[1] + self.radius * np.sin(t)]
        )


@dataclass(frozen=True)
class Rectangle(Shape):
    """An axis-aligned rectangle given by two opposite corners.

    Examples
    --------
    >>> Rectangle((0, 0), (2, 1)).signed_distance([[1.0, 0.5], [3.0, 0.5]])
    array([-0.5,  1. ])
    """

    lower: tuple[float, float]
    upper: tuple[float, float]

    def __post_init__(self):
        a = point(self.lower, "rectangle corner", dim=2)
        b = point(self.upper, "rectangle corner", dim=2)
        lo = (min(a[0], b[0]), min(a[1], b[1]))
        hi = (max(a[0], b[0]), max(a[1], b[1]))
        if hi[0] - lo[0] <= 0 or hi[1] - lo[1] <= 0:
            raise EvadeError(f"rectangle: corners {a} and {b} give zero width or height")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @cached_property
    def _centre_half(self) -> tuple[np.ndarray, np.ndarray]:
        """The centre and the half sides, computed once (read-only arrays)."""
        (x0, y0), (x1, y1) = self.lower, self.upper
        c = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        half = np.array([(x1 - x0) / 2, (y1 - y0) / 2])
        c.flags.writeable = False
        half.flags.writeable = False
        return c, half

    def signed_distance(self, points) -> np.ndarray:
        P = as_points(points)
        c, half = self._centre_half
        d = np.abs(P - c) - half
        outside = np.hypot(np.maximum(d[:, 0], 0.0), np.maximum(d[:, 1], 0.0))
        inside = np.minimum(np.maximum(d[:, 0], d[:, 1]), 0.0)
        return outside + inside

    def _sd1(self, x: float, y: float) -> float:
        (cx, cy), (hx, hy) = self._centre_half_floats
        dx = abs(x - cx) - hx
        dy = abs(y - cy) - hy
        # as in signed_distance: dx, dy are never -0.0 (|.| - h with h > 0), so max and min
        # of Python floats pick the very values np.maximum and np.minimum pick
        outside = _hypot(max(dx, 0.0), max(dy, 0.0))
        inside = min(max(dx, dy), 0.0)
        return float(outside + inside)

    @cached_property
    def _centre_half_floats(self) -> tuple[tuple[float, float], tuple[float, float]]:
        c, half = self._centre_half
        return (float(c[0]), float(c[1])), (float(half[0]), float(half[1]))

    def _exceeds(self, P: np.ndarray, level: float) -> np.ndarray:
        """``signed_distance(P) > level`` for ``level <= 0``, in fewer operations.

        With ``d = |P - c| - half``: where both components are ``<= 0`` the distance is
        ``0.0 + max(d)``, which is ``max(d)``; elsewhere both the distance and ``max(d)`` are
        positive. Either way the comparison with a level ``<= 0`` has the same answer.
        """
        c, half = self._centre_half
        return (np.abs(P - c) - half).max(axis=1) > level

    @property
    def bounds(self):
        return (*self.lower, *self.upper)

    @property
    def inradius(self) -> float:
        return 0.5 * min(self.upper[0] - self.lower[0], self.upper[1] - self.lower[1])

    def outline(self, n: int = 128) -> np.ndarray:
        (x0, y0), (x1, y1) = self.lower, self.upper
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], dtype=float)


@dataclass(frozen=True)
class Polygon(Shape):
    """A simple polygon given by its vertices (either orientation, not closed).

    Examples
    --------
    >>> tri = Polygon([(0, 0), (2, 0), (0, 2)])
    >>> bool(tri.contains([[0.5, 0.5]])[0])
    True
    """

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self):
        try:
            verts = [point(v, "polygon vertex", dim=2) for v in self.vertices]
        except TypeError:
            msg = f"polygon: expected a list of [x, y] vertices, got {self.vertices!r}"
            raise EvadeError(msg) from None
        if len(verts) >= 2 and verts[0] == verts[-1]:
            verts = verts[:-1]  # accept an explicitly closed ring
        if len(verts) < 3:
            raise EvadeError(f"polygon: needs at least 3 vertices, got {len(verts)}")
        V = np.array(verts)
        area = 0.5 * np.sum(V[:, 0] * np.roll(V[:, 1], -1) - np.roll(V[:, 0], -1) * V[:, 1])
        if abs(area) <= 1e-12:
            raise EvadeError("polygon: vertices enclose zero area")
        if _self_intersects(V):
            raise EvadeError("polygon: edges cross each other; give a simple polygon")
        object.__setattr__(self, "vertices", tuple(verts))

    @property
    def _array(self) -> np.ndarray:
        return np.array(self.vertices, dtype=float)

    @cached_property
    def _edges(self) -> tuple[np.ndarray, ...]:
        """Per-polygon constants of :meth:`signed_distance`, computed once (read-only):
        the vertices A, the next vertices B, the edges E = B − A and E·E, then the same
        with a leading axis of length 1 (for broadcasting against the points)."""
        A = self._array
        B = np.roll(A, -1, axis=0)
        E = B - A  # (m, 2)
        EE = np.einsum("mk,mk->m", E, E)
        parts = (A, B, E, EE, A[None, :, :], E[None], A[None, :, 0], A[None, :, 1])
        parts += (B[None, :, 1], E[None, :, 0], E[None, :, 1])
        for a in parts:
            a.flags.writeable = False
        return parts

    def signed_distance(self, points) -> np.ndarray:
        P = as_points(points)
        _, _, E, EE, A3, E3, Ax, Ay, By, Ex, Ey = self._edges
        W = P[:, None, :] - A3  # (n, m, 2)
        t = np.clip(np.einsum("nmk,mk->nm", W, E) / EE, 0.0, 1.0)
        D = W - t[..., None] * E3
        dist = np.sqrt(np.min(np.einsum("nmk,nmk->nm", D, D), axis=1))
        # even-odd crossing test for the sign
        y = P[:, 1:2]
        cond = (Ay > y) != (By > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xcross = Ax + (y - Ay) * Ex / Ey
        inside = np.sum(cond & (P[:, 0:1] < xcross), axis=1) % 2 == 1
        return np.where(inside, -dist, dist)

    @property
    def bounds(self):
        A = self._array
        return (A[:, 0].min(), A[:, 1].min(), A[:, 0].max(), A[:, 1].max())

    @property
    def inradius(self) -> float:
        A = self._array
        B = np.roll(A, -1, axis=0)
        area = abs(0.5 * np.sum(A[:, 0] * B[:, 1] - B[:, 0] * A[:, 1]))
        return 2.0 * area / float(np.sum(np.hypot(*(B - A).T)))

    def outline(self, n: int = 128) -> np.ndarray:
        A = self._array
        return np.vstack([A, A[:1]])


def _hypot(a: float, b: float) -> float:
    """``np.hypot`` of two floats (a NumPy scalar), the function the array code uses."""
    return np.hypot(a, b)


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _self_intersects(V: np.ndarray) -> bool:
    m = len(V)
    for i in range(m):
        p1, p2 = V[i], V[(i + 1) % m]
        for j in range(i + 1, m):
            if j == i or (j + 1) % m == i or (i + 1) % m == j:
                continue  # adjacent edges share a vertex
            q1, q2 = V[j], V[(j + 1) % m]
            d1 = _cross(p2 - p1, q1 - p1)
            d2 = _cross(p2 - p1, q2 - p1)
            d3 = _cross(q2 - q1, p1 - q1)
            d4 = _cross(q2 - q1, p2 - q1)
            if d1 * d2 < 0 and d3 * d4 < 0:
                return True
    return False
