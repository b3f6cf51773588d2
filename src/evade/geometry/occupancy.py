"""Occupancy grids: ROS map_server / nav2 maps (a YAML file and a PGM or PNG image) as worlds.

A map is read exactly as map_server reads it. Each pixel's value ``v`` is the mean of its
colour channels (with the alpha channel averaged in, in ``trinary`` mode); its occupancy is
``p = (255 - v) / 255`` (``v / 255`` with ``negate``). A pixel is occupied (100) when
``p > occupied_thresh``, free (0) when ``p < free_thresh``, and otherwise unknown (-1) in
``trinary`` mode, or, in ``scale`` mode, the value ``rint(100 (p - free) / (occ - free))``
(unknown where the pixel is not fully opaque). The image's top row is the map's largest y, and
``origin`` is the lower-left corner of the lower-left pixel. For navigation only the free
cells (value 0) are free: occupied, unknown and partly occupied cells are obstacles, and so is
everything outside the map.

The signed distance comes from the grid: the Euclidean distance transform of the free cells
(to the nearest non-free cell) and of the others (to the nearest free cell), both taken
between pixel centres and less half a pixel, so that the zero level runs along the pixel
edges between free and blocked cells. These values, one per pixel centre (with a ring of
blocked pixels around the map), are interpolated bilinearly: the distance is continuous in
the point, Lipschitz (at most sqrt(2) where the distance transform has a kink, 1 elsewhere),
and within half a pixel of the exact distance to the blocked squares (the error is largest on
the ridges of the distance, between pixel centres, and zero on a straight wall). Cells that
touch only at a corner leave a gap of zero width there, as the squares themselves do.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..core.errors import EvadeError
from ..core.validate import number, sequence, show, string, type_name
from .shapes import Rectangle, as_points

__all__ = ["MAP_KEYS", "MAP_MODES", "OccupancyGrid", "load_map", "map_cells"]

#: The keys of a map's YAML file; ``mode`` is optional (``trinary``).
MAP_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
#: The modes read (map_server's ``raw`` is refused: its values are not occupancies).
MAP_MODES = ("trinary", "scale")
_REQUIRED = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")

# map_server's cell values
FREE, OCCUPIED, UNKNOWN = 0, 100, -1


def map_cells(
    pixels: np.ndarray,
    *,
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.25,
    mode: str = "trinary",
) -> np.ndarray:
    """map_server's cell values of an 8-bit image, in the map's order (row 0 at the bottom).

    Parameters
    ----------
    pixels : ndarray of uint8, shape (rows, cols) or (rows, cols, channels)
        The image as read, top row first: grey (1 channel), grey and alpha (2), RGB (3) or
        RGBA (4).
    negate : bool, default False
        Dark pixels are free (``p = v / 255`` instead of ``(255 - v) / 255``).
    occupied_thresh, free_thresh : float
        ``p > occupied_thresh``: occupied (100); ``p < free_thresh``: free (0).
    mode : {"trinary", "scale"}
        Between the thresholds: unknown (-1), or in ``scale`` mode the linear value in 0..100
        (unknown where the alpha channel is not 255).

    Returns
    -------
    ndarray of int8, shape (rows, cols)

    Examples
    --------
    >>> import numpy as np
    >>> map_cells(np.array([[254, 205], [0, 254]], dtype=np.uint8), free_thresh=0.196).tolist()
    [[100, 0], [0, -1]]
    """
    a = np.asarray(pixels)
    if a.ndim == 2:
        a = a[:, :, None]
    channels = a.shape[2]
    has_alpha = channels in (2, 4)
    colour = a[:, :, : channels - 1] if has_alpha else a
    if mode == "trinary":
        value = a.astype(np.float64).sum(axis=2) / channels  # alpha averaged in
    else:
        value = colour.astype(np.float64).sum(axis=2) / colour.shape[2]
    if negate:
        value = 255.0 - value
    p = (255.0 - value) / 255.0
    out = np.full(p.shape, UNKNOWN, dtype=np.int8)
    if mode == "scale":
        ratio = (p - free_thresh) / (occupied_thresh - free_thresh)
        out[:] = np.rint(ratio * 100.0).clip(0, 100).astype(np.int8)
        if has_alpha:
            out[a[:, :, -1] != 255] = UNKNOWN
    out[p < free_thresh] = FREE
    out[p > occupied_thresh] = OCCUPIED
    return out[::-1].copy()


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """An occupancy grid: map_server's cell values over a rectangle of square pixels.

    Parameters
    ----------
    cells : array of int, shape (rows, cols)
        map_server's values (0 free, 100 occupied, -1 unknown, 1..99 partly occupied), row 0
        at the bottom (smallest y), column 0 on the left. Only the value 0 is free space.
    resolution : float
        The side of a pixel (metres per pixel, say).
    origin : (float, float)
        The lower-left corner of the lower-left pixel.
    source : str, optional
        The map's YAML file (absolute), if it was read from one; a scenario written back names
        it as ``world.map``.

    Examples
    --------
    >>> import numpy as np
    >>> from evade.geometry.occupancy import OccupancyGrid
    >>> g = OccupancyGrid(np.zeros((4, 6)), resolution=0.5, origin=(1.0, 2.0))
    >>> g.bounds, g.shape
    ((1.0, 2.0, 4.0, 4.0), (4, 6))
    >>> float(g.signed_distance([[1.25, 3.0]])[0])  # half a pixel from the left edge
    -0.25
    """

    cells: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    source: str | None = None

    def __post_init__(self):
        c = np.asarray(self.cells)
        if c.ndim != 2 or min(c.shape) < 1:
            raise EvadeError(f"world.map: expected a 2-D grid of cells, got shape {c.shape}")
        if not np.issubdtype(c.dtype, np.number) or not np.all(np.isfinite(c)):
            raise EvadeError("world.map: the cells must be finite numbers")
        c = np.array(c, dtype=np.int8)
        c.flags.writeable = False
        res = number(self.resolution, "world.map.resolution", positive=True)
        o = sequence(self.origin, "world.map.origin")
        if len(o) != 2:
            raise EvadeError(f"world.map.origin: expected [x, y], got {show(list(o))}")
        origin = tuple(number(v, f"world.map.origin[{k}]") for k, v in enumerate(o))
        if self.source is not None:
            string(self.source, "world.map")
        object.__setattr__(self, "cells", c)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", origin)

    # -- identity: two grids are equal when their cells, pixel size and place are ----------

    @cached_property
    def _key(self) -> tuple:
        digest = hashlib.sha256(self.cells.tobytes()).hexdigest()
        return (self.cells.shape, self.resolution, self.origin, digest)

    def __eq__(self, other) -> bool:
        if not isinstance(other, OccupancyGrid):
            return NotImplemented
        return self._key == other._key

    def __hash__(self) -> int:
        return hash(self._key)

    def __repr__(self) -> str:
        rows, cols = self.shape
        where = f", source={self.source!r}" if self.source is not None else ""
        return (
            f"OccupancyGrid({rows}x{cols} cells, resolution={self.resolution:g}, "
            f"origin={self.origin}{where})"
        )

    def __getstate__(self) -> dict:
        # the distance lattice is rebuilt on demand rather than shipped to workers
        return {k: v for k, v in self.__dict__.items() if k not in ("_lattice", "_key")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.cells.flags.writeable = False

    # -- geometry ------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the grid."""
        return (int(self.cells.shape[0]), int(self.cells.shape[1]))

    @property
    def free(self) -> np.ndarray:
        """True for the free cells (map_server's value 0), shape (rows, cols)."""
        return self.cells == FREE

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the map."""
        rows, cols = self.shape
        x0, y0 = self.origin
        return (x0, y0, x0 + cols * self.resolution, y0 + rows * self.resolution)

    @property
    def rectangle(self) -> Rectangle:
        """The map's extent as a :class:`Rectangle` (the room of a map world)."""
        x0, y0, x1, y1 = self.bounds
        return Rectangle((x0, y0), (x1, y1))

    def cell_of(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) indices of the cells holding ``points``; -1 for a point off the map."""
        P = as_points(points, 2)
        rows, cols = self.shape
        x0, y0 = self.origin
        with np.errstate(invalid="ignore"):
            j = np.floor((P[:, 0] - x0) / self.resolution)
            i = np.floor((P[:, 1] - y0) / self.resolution)
        off = ~((i >= 0) & (i < rows) & (j >= 0) & (j < cols))
        i = np.where(off, -1, i).astype(int)
        j = np.where(off, -1, j).astype(int)
        return i, j

    @cached_property
    def _lattice(self) -> np.ndarray:
        """Signed distances at the pixel centres, in pixels, with a blocked ring around."""
        from scipy import ndimage

        free = np.pad(self.free, 1, constant_values=False)  # the outside is blocked
        if not free.any():
            raise EvadeError("world.map: the map has no free cell")
        to_blocked = ndimage.distance_transform_edt(free)
        to_free = ndimage.distance_transform_edt(~free)
        L = np.where(free, 0.5 - to_blocked, to_free - 0.5)
        L.flags.writeable = False
        return L

    def _locate(self, points):
        """Lattice cell (a, b), offsets (s, t) in it, and the step (du, dv) beyond the lattice."""
        P = as_points(points, 2)
        if not np.all(np.isfinite(P)):
            raise ValueError("points must be finite")
        nr, nc = self._lattice.shape
        x0, y0 = self.origin
        # lattice coordinates: L[a, b] sits at (x0 + (b - 0.5) h, y0 + (a - 0.5) h)
        u = (P[:, 0] - x0) / self.resolution + 0.5
        v = (P[:, 1] - y0) / self.resolution + 0.5
        uc = np.clip(u, 0.0, nc - 1.0)
        vc = np.clip(v, 0.0, nr - 1.0)
        b = np.minimum(np.floor(uc), nc - 2).astype(np.intp)
        a = np.minimum(np.floor(vc), nr - 2).astype(np.intp)
        return a, b, vc - a, uc - b, u - uc, v - vc

    def signed_distance(self, points) -> np.ndarray:
        """Signed distance to the blocked cells: negative in the free cells.

        Bilinear in the pixel-centre values of the distance transforms; beyond the ring of
        blocked pixels around the map, the value at the nearest lattice point plus the
        distance to it.
        """
        L = self._lattice
        a, b, s, t, du, dv = self._locate(points)
        f00, f01 = L[a, b], L[a, b + 1]
        f10, f11 = L[a + 1, b], L[a + 1, b + 1]
        inner = (f00 * (1.0 - t) + f01 * t) * (1.0 - s) + (f10 * (1.0 - t) + f11 * t) * s
        return self.resolution * (inner + np.hypot(du, dv))

    def gradient(self, points) -> np.ndarray:
        """The gradient of :meth:`signed_distance`, shape (n, 2).

        On a line through pixel centres, where the bilinear pieces meet, it is the gradient
        of the piece above or to the right.
        """
        L = self._lattice
        a, b, s, t, du, dv = self._locate(points)
        f00, f01 = L[a, b], L[a, b + 1]
        f10, f11 = L[a + 1, b], L[a + 1, b + 1]
        gx = (f01 - f00) * (1.0 - s) + (f11 - f10) * s
        gy = (f10 - f00) * (1.0 - t) + (f11 - f01) * t
        r = np.where((du != 0) | (dv != 0), np.hypot(du, dv), 1.0)
        gx = np.where(du != 0, du / r, gx)
        gy = np.where(dv != 0, dv / r, gy)
        return np.column_stack([gx, gy])


# -- reading map_server's files ----------------------------------------------------------


def _flag(value, where: str) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    raise EvadeError(f"{where}: expected 0 or 1 (or true/false), got {show(value)}")


def _thresh(value, where: str) -> float:
    x = number(value, where)
    if not 0.0 <= x <= 1.0:
        raise EvadeError(f"{where}: must be in [0, 1], got {show(value)}")
    return x


def _read_image(path: Path) -> np.ndarray:
    """The image as uint8 (rows, cols[, channels]), top row first."""
    from PIL import Image, UnidentifiedImageError

    where = "world.map.image"
    if not path.is_file():
        raise EvadeError(f"{where}: no file {str(path)!r}")
    try:
        with Image.open(path) as im:
            im.load()
            kind = im.mode
            if kind == "1":
                im = im.convert("L")
            elif kind == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
            elif kind == "PA":
                im = im.convert("RGBA")
            elif kind not in ("L", "LA", "RGB", "RGBA"):
                raise EvadeError(
                    f"{where}: {path.name} is a {kind} image; expected 8-bit grey or colour "
                    "(PGM or PNG)"
                )
            pixels = np.array(im, dtype=np.uint8)
    except EvadeError:
        raise
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise EvadeError(f"{where}: cannot read {str(path)!r} as an image ({why})") from None
    return pixels


def load_map(path) -> OccupancyGrid:
    """Read a ROS map_server / nav2 map (its YAML file) as an :class:`OccupancyGrid`.

    Parameters
    ----------
    path : str or Path
        The YAML file. Its ``image`` is read relative to the YAML file's folder.

    Returns
    -------
    OccupancyGrid
        With ``source`` the YAML file's absolute path.

    Raises
    ------
    EvadeError
        One line starting with ``world.map`` (``world.map.resolution: must be positive...``)
        for a missing or unreadable file, a missing or unknown key, a bad value, an origin
        with a yaw, or the ``raw`` mode.

    Examples
    --------
    >>> from evade.geometry.occupancy import load_map
    >>> load_map("no-such-map.yaml")
    Traceback (most recent call last):
    ...
    evade.core.errors.EvadeError: world.map: no file 'no-such-map.yaml'
    """
    import yaml

    p = Path(path)
    if not p.is_file():
        raise EvadeError(f"world.map: no file {str(path)!r}")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        raise EvadeError(f"world.map: cannot read {str(path)!r} ({why})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        why = " ".join(str(exc).split())
        raise EvadeError(f"world.map: invalid YAML in {str(path)!r}: {why}") from None
    if not isinstance(doc, dict):
        raise EvadeError(
            f"world.map: {str(path)!r} is not a map file (expected a mapping of image, "
            f"resolution, origin, ...; got {type_name(doc)})"
        )
    for key in doc:
        if key not in MAP_KEYS:
            raise EvadeError(
                f"world.map.{key}: unknown key in {str(path)!r} (allowed: {', '.join(MAP_KEYS)})"
            )
    for key in _REQUIRED:
        if key not in doc:
            raise EvadeError(f"world.map.{key}: missing in {str(path)!r}")

    mode = string(doc.get("mode", "trinary"), "world.map.mode")
    if mode not in MAP_MODES:
        raise EvadeError(
            f"world.map.mode: {show(mode)} is not supported (one of "
            f"{', '.join(map(show, MAP_MODES))})"
        )
    resolution = number(doc["resolution"], "world.map.resolution", positive=True)
    origin = sequence(doc["origin"], "world.map.origin")
    if len(origin) != 3:
        raise EvadeError(f"world.map.origin: expected [x, y, yaw], got {show(origin)}")
    x0, y0, yaw = (number(v, f"world.map.origin[{k}]") for k, v in enumerate(origin))
    if yaw != 0.0:
        raise EvadeError(
            f"world.map.origin: a rotated map (yaw {yaw:g}) is not supported; the yaw must be 0"
        )
    negate = _flag(doc["negate"], "world.map.negate")
    occ = _thresh(doc["occupied_thresh"], "world.map.occupied_thresh")
    free = _thresh(doc["free_thresh"], "world.map.free_thresh")
    if not free < occ:
        raise EvadeError(
            f"world.map.free_thresh: must be below occupied_thresh = {occ:g}, got {free:g}"
        )
    image = Path(string(doc["image"], "world.map.image"))
    if not image.is_absolute():
        image = p.parent / image
    pixels = _read_image(image)
    cells = map_cells(pixels, negate=negate, occupied_thresh=occ, free_thresh=free, mode=mode)
    grid = OccupancyGrid(cells, resolution=resolution, origin=(x0, y0), source=str(p.resolve()))
    if not grid.free.any():
        raise EvadeError(f"world.map: {str(path)!r} has no free cell")
    if not math.isfinite(grid.bounds[2]) or not math.isfinite(grid.bounds[3]):
        raise EvadeError("world.map.resolution: the map's extent is not finite")
    return grid
