"""Geometry: shapes and the world (the room minus its obstacles); the bottom of the layers."""

from .shapes import Circle, Polygon, Rectangle, Shape, as_points
from .world import World

__all__ = ["Circle", "Polygon", "Rectangle", "Shape", "World", "as_points"]
