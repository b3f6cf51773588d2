"""Geometry: shapes and the world (the room minus its obstacles); the bottom of the layers."""

from .formation import TeamShape, team_shape
from .occupancy import OccupancyGrid, load_map
from .shapes import Circle, Polygon, Rectangle, Shape, as_points
from .solids import Box, Cylinder, Sphere
from .world import World

__all__ = [
    "Box",
    "Circle",
    "Cylinder",
    "OccupancyGrid",
    "Polygon",
    "Rectangle",
    "Shape",
    "Sphere",
    "TeamShape",
    "World",
    "as_points",
    "load_map",
    "team_shape",
]
