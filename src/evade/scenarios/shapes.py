"""Shapes in scenario files: ``{ circle = {...} }``, ``{ rectangle = [...] }``,
``{ polygon = [...] }`` and, in 3-D, ``{ box = [...] }``, ``{ sphere = {...} }``,
``{ cylinder = {...} }`` to :class:`~evade.Shape` and back."""

from __future__ import annotations

from ..core.errors import EvadeError
from ..core.validate import check_keys, number, point, sequence, table
from ..geometry import Box, Circle, Cylinder, Polygon, Rectangle, Shape, Sphere
from .schema import SHAPE_KINDS

__all__ = ["shape_from_dict", "shape_label", "shape_to_dict"]


def shape_from_dict(spec, where: str) -> Shape:
    """The shape of a one-key table; errors name ``where`` (e.g. ``world.obstacles[2]``)."""
    spec = table(spec, where)
    kinds = list(spec)
    if len(kinds) != 1 or kinds[0] not in SHAPE_KINDS:
        got = ", ".join(map(str, kinds)) or "none"
        raise EvadeError(
            f"{where}: expected exactly one of {', '.join(SHAPE_KINDS)}, got keys {got}"
        )
    kind = kinds[0]
    body = spec[kind]
    at = f"{where}.{kind}"
    try:
        if kind == "circle":
            body = table(body, at)
            check_keys(body, ("center", "radius"), at)
            for key in ("center", "radius"):
                if key not in body:
                    raise EvadeError(f"{at}.{key}: missing (a circle needs center and radius)")
            center = point(body["center"], f"{at}.center", dim=2)
            radius = number(body["radius"], f"{at}.radius", positive=True)
            return Circle(center, radius)
        if kind == "rectangle":
            corners = sequence(body, at)
            if len(corners) != 2:
                raise EvadeError(
                    f"{at}: expected two opposite corners [[x0, y0], [x1, y1]], "
                    f"got {len(corners)} items"
                )
            a = point(corners[0], f"{at}[0]", dim=2)
            b = point(corners[1], f"{at}[1]", dim=2)
            return Rectangle(a, b)
        if kind == "box":
            corners = sequence(body, at)
            if len(corners) != 2:
                raise EvadeError(
                    f"{at}: expected two opposite corners [[x0, y0, z0], [x1, y1, z1]], "
                    f"got {len(corners)} items"
                )
            return Box(point(corners[0], f"{at}[0]", dim=3), point(corners[1], f"{at}[1]", dim=3))
        if kind == "sphere":
            body = _keys(body, at, ("center", "radius"), "a sphere")
            return Sphere(
                point(body["center"], f"{at}.center", dim=3),
                number(body["radius"], f"{at}.radius", positive=True),
            )
        if kind == "cylinder":
            body = _keys(body, at, ("center", "radius", "z"), "a cylinder")
            return Cylinder(
                point(body["center"], f"{at}.center", dim=2),
                number(body["radius"], f"{at}.radius", positive=True),
                point(body["z"], f"{at}.z", dim=2),
            )
        verts = sequence(body, at)
        pts = tuple(point(v, f"{at}[{k}]", dim=2) for k, v in enumerate(verts))
        return Polygon(pts)
    except EvadeError as exc:
        msg = str(exc)
        if msg.startswith(where):
            raise
        head, sep, rest = msg.partition(": ")
        if sep and head.split(".")[0].split(" ")[0] == kind:
            msg = rest  # the geometry's own "rectangle: ..." prefix
        raise EvadeError(f"{at}: {msg}") from None


def _keys(body, at: str, keys: tuple[str, ...], what: str) -> dict:
    """``body`` as a table holding exactly ``keys``."""
    body = table(body, at)
    check_keys(body, keys, at)
    for key in keys:
        if key not in body:
            raise EvadeError(f"{at}.{key}: missing ({what} needs {', '.join(keys)})")
    return body


def shape_to_dict(shape: Shape) -> dict:
    """The one-key table of a shape; :func:`shape_from_dict` reads it back unchanged."""
    if isinstance(shape, Circle):
        return {"circle": {"center": list(shape.center), "radius": shape.radius}}
    if isinstance(shape, Rectangle):
        return {"rectangle": [list(shape.lower), list(shape.upper)]}
    if isinstance(shape, Polygon):
        return {"polygon": [list(v) for v in shape.vertices]}
    if isinstance(shape, Box):
        return {"box": [list(shape.lower), list(shape.upper)]}
    if isinstance(shape, Sphere):
        return {"sphere": {"center": list(shape.center), "radius": shape.radius}}
    if isinstance(shape, Cylinder):
        return {
            "cylinder": {"center": list(shape.center), "radius": shape.radius, "z": list(shape.z)}
        }
    raise EvadeError(f"world: cannot write shape {shape!r} to a scenario file")


def shape_label(shape: Shape) -> str:
    """``"circle"``, ``"rectangle"``, ``"polygon"``, ``"box"``, ... for messages."""
    return type(shape).__name__.lower()
