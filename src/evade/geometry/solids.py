"""Shapes of the 3-D workspace: axis-aligned boxes, balls and vertical capped cylinders.

Each is a :class:`~evade.geometry.shapes.Shape` of dimension 3: ``signed_distance`` (exact,
negative inside), ``contains``, ``bounds`` as ``(xmin, ymin, zmin, xmax, ymax, zmax)`` and
``inradius``; points are (n, 3) arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import EvadeError
from ..core.validate import number, point
from .shapes import Shape, as_points

__all__ = ["Box", "Cylinder", "Sphere"]


@dataclass(frozen=True)
class Box(Shape):
    """An axis-aligned box given by two opposite corners ``(x, y, z)``.

    Examples
    --------
    >>> from evade import Box
    >>> Box((0, 0, 0), (2, 2, 1)).signed_distance([[1.0, 1.0, 0.5], [1.0, 1.0, 3.0]])
    array([-0.5,  2. ])
    """

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    dim = 3

    def __post_init__(self):
        a = point(self.lower, "box corner", dim=3)
        b = point(self.upper, "box corner", dim=3)
        lo = tuple(min(u, v) for u, v in zip(a, b, strict=True))
        hi = tuple(max(u, v) for u, v in zip(a, b, strict=True))
        if any(h - lo_ <= 0 for lo_, h in zip(lo, hi, strict=True)):
            raise EvadeError(f"box: corners {a} and {b} give a zero width, depth or height")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    def signed_distance(self, points) -> np.ndarray:
        P = as_points(points, 3)
        lo, hi = np.array(self.lower), np.array(self.upper)
        d = np.abs(P - 0.5 * (lo + hi)) - 0.5 * (hi - lo)
        outside = np.linalg.norm(np.maximum(d, 0.0), axis=1)
        inside = np.minimum(d.max(axis=1), 0.0)
        return outside + inside

    @property
    def bounds(self):
        return (*self.lower, *self.upper)

    @property
    def inradius(self) -> float:
        return 0.5 * min(h - lo for lo, h in zip(self.lower, self.upper, strict=True))


@dataclass(frozen=True)
class Sphere(Shape):
    """A ball ``|x − center| < radius``.

    Examples
    --------
    >>> from evade import Sphere
    >>> Sphere((0, 0, 0), 1.0).signed_distance([[0.0, 0.0, 3.0]])
    array([2.])
    """

    center: tuple[float, float, float]
    radius: float

    dim = 3

    def __post_init__(self):
        object.__setattr__(self, "center", point(self.center, "sphere.center", dim=3))
        object.__setattr__(self, "radius", number(self.radius, "sphere.radius", positive=True))

    def signed_distance(self, points) -> np.ndarray:
        P = as_points(points, 3)
        return np.linalg.norm(P - np.array(self.center), axis=1) - self.radius

    @property
    def bounds(self):
        c, r = self.center, self.radius
        return (c[0] - r, c[1] - r, c[2] - r, c[0] + r, c[1] + r, c[2] + r)

    @property
    def inradius(self) -> float:
        return self.radius


@dataclass(frozen=True)
class Cylinder(Shape):
    """A vertical capped cylinder: the disc of ``radius`` around ``center = (x, y)`` between
    the heights ``z = (z0, z1)``.

    Examples
    --------
    >>> from evade import Cylinder
    >>> c = Cylinder((0, 0), 1.0, (0, 4))
    >>> c.signed_distance([[0.0, 0.0, 2.0], [3.0, 0.0, 2.0], [0.0, 0.0, 6.0]]).tolist()
    [-1.0, 2.0, 2.0]
    """

    center: tuple[float, float]
    radius: float
    z: tuple[float, float]

    dim = 3

    def __post_init__(self):
        object.__setattr__(self, "center", point(self.center, "cylinder.center", dim=2))
        object.__setattr__(self, "radius", number(self.radius, "cylinder.radius", positive=True))
        z0, z1 = point(self.z, "cylinder.z", dim=2)
        if not z1 > z0:
            raise EvadeError(f"cylinder: z must be [bottom, top] with top > bottom, got {self.z}")
        object.__setattr__(self, "z", (z0, z1))

    def signed_distance(self, points) -> np.ndarray:
        P = as_points(points, 3)
        dr = np.hypot(P[:, 0] - self.center[0], P[:, 1] - self.center[1]) - self.radius
        z0, z1 = self.z
        dz = np.abs(P[:, 2] - 0.5 * (z0 + z1)) - 0.5 * (z1 - z0)
        outside = np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
        return outside + np.minimum(np.maximum(dr, dz), 0.0)

    @property
    def bounds(self):
        (cx, cy), r, (z0, z1) = self.center, self.radius, self.z
        return (cx - r, cy - r, z0, cx + r, cy + r, z1)

    @property
    def inradius(self) -> float:
        return min(self.radius, 0.5 * (self.z[1] - self.z[0]))
