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

The signed distance is that of the union of the blocked pixels, taken as closed squares (with
a ring of blocked pixels around the map, so that the outside is blocked): in a free pixel it is
minus the Euclidean distance to the nearest blocked square, in a blocked pixel (or off the map)
plus the distance to the nearest free square. Its zero level is exactly the pixel edges between
free and blocked cells; cells that touch only at a corner leave a gap of zero width there, as
the squares themselves do.

It is found by columns. For each column of the padded grid the nearest target pixel (blocked
for a free point, free otherwise) at or above and at or below each row is tabulated, so the
distance to one column's target squares is two lookups; the nearest square lies in a column
nearer (in x) than any upper bound on the distance, and the bound used, from the Euclidean
distance transform of the pixel centres, is within 1.21 pixels of the distance
(``r + |p - c| - 1/2`` for the centre ``c`` of the point's pixel, ``r`` its transform), so about
``2 d + 3`` columns are searched at distance ``d`` pixels, at most :data:`WINDOW` either side.
Wherever the distance is below ``WINDOW`` pixels (64: 3.2 m on a 5 cm map) the value is exact
(to round-off), continuous and 1-Lipschitz, whatever the map. Farther from every wall it is a
lower bound, ``max(WINDOW, L)`` pixels with ``L`` a bilinear lower bound from the transform,
within 1.62 pixels (``3 / sqrt 2 - 1 / 2``) of the exact distance, continuous and at most
sqrt(2)-Lipschitz; where ``WINDOW`` is the larger it is flat (in a band at most 1.62 pixels
wide, about ``WINDOW`` pixels from the walls), with a zero gradient.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..core.compiled import HAVE_NUMBA
from ..core.errors import EvadeError
from ..core.validate import number, sequence, show, string, type_name
from .mapfile import _REQUIRED, FREE, MAP_KEYS, MAP_MODES, _flag, _read_image, _thresh, map_cells
from .mapfile import MAP_BYTES_PER_PIXEL as MAP_BYTES_PER_PIXEL
from .mapfile import OCCUPIED as OCCUPIED
from .mapfile import UNKNOWN as UNKNOWN
from .shapes import Rectangle, as_points

__all__ = ["MAP_KEYS", "MAP_MODES", "WINDOW", "OccupancyGrid", "load_map", "map_cells"]


#: The most columns, either side of a point's, that the exact distance search looks at: the
#: distance is exact wherever it is below this many pixels (see the module's docstring).
WINDOW = 64
_CHUNK = 1 << 18  # window entries per block of the search (bounds its temporary arrays)
_SQRT_HALF = math.sqrt(0.5)
_LEVELS = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64)


def _groups(window: np.ndarray):
    """(K, indices) groups of the points, each searched with the window K >= theirs.

    Few points go in one group; many in groups by the levels of ``_LEVELS``, so that no
    point searches more than about 1.3 times the columns it needs.
    """
    if len(window) <= 64:
        yield int(window.max(initial=1)), np.arange(len(window))
        return
    level = np.searchsorted(_LEVELS, window)
    order = np.argsort(level, kind="stable")
    cuts = np.searchsorted(level[order], np.arange(len(_LEVELS) + 1))
    for k in range(len(_LEVELS)):
        if cuts[k + 1] > cuts[k]:
            yield _LEVELS[k], order[cuts[k] : cuts[k + 1]]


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

    #: Whether the distance search is compiled (when Numba, the ``fast`` extra, is there).
    use_numba = True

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
        # the distance tables are rebuilt on demand rather than shipped to workers
        return {k: v for k, v in self.__dict__.items() if k not in ("_tables", "_key")}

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

    @property
    def free_rectangle(self) -> Rectangle:
        """The smallest rectangle of whole pixels around the free cells, one pixel wider on
        each side (within the map): the room of a map world. Everything outside it is blocked
        anyway, so the free space is the same as in the whole map's rectangle, but the field's
        grid covers only the known part (a SLAM map is mostly unknown space round a room)."""
        f = self.free
        rows, cols = self.shape
        r = np.flatnonzero(f.any(axis=1))
        c = np.flatnonzero(f.any(axis=0))
        if not len(r):
            return self.rectangle
        i0, i1 = max(int(r[0]) - 1, 0), min(int(r[-1]) + 2, rows)
        j0, j1 = max(int(c[0]) - 1, 0), min(int(c[-1]) + 2, cols)
        x0, y0 = self.origin
        h = self.resolution
        return Rectangle((x0 + j0 * h, y0 + i0 * h), (x0 + j1 * h, y0 + i1 * h))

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
    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The padded free mask, the per-column nearest target rows, and the lower bounds.

        On the grid padded with a ring of blocked pixels (padded pixel ``(r, c)`` is map pixel
        ``(r - 1, c - 1)``): ``up[k, r, c]`` is the lowest row at or above ``r`` whose pixel in
        column ``c`` is a target (``k`` 0: the blocked pixels, the targets of a free point;
        1: the free ones), ``dn[k, r, c]`` the highest at or below, with a far-off row where
        there is none. ``lb[r, c]`` is a lower bound on the distance from the pixel's centre to
        the squares of the other kind, in pixels, negative for a free pixel: the distance
        between centres from the Euclidean distance transform less half a diagonal.
        """
        from scipy import ndimage

        free = np.pad(self.free, 1, constant_values=False)  # the outside is blocked
        if not free.any():
            raise EvadeError("world.map: the map has no free cell")
        R, C = free.shape
        small = max(R, C) < 8000
        dtype = np.int16 if small else np.int32
        far = 30000 if small else 2**30  # a row so far off that its distance never counts
        rows = np.arange(R, dtype=dtype)[:, None]
        up = np.empty((2, R, C), dtype=dtype)
        dn = np.empty((2, R, C), dtype=dtype)
        for k, target in enumerate((~free, free)):
            dn[k] = np.maximum.accumulate(np.where(target, rows, -far).astype(dtype), axis=0)
            top = np.where(target, rows, far).astype(dtype)[::-1]
            up[k] = np.minimum.accumulate(top, axis=0)[::-1]
        to_blocked = ndimage.distance_transform_edt(free)
        to_free = ndimage.distance_transform_edt(~free)
        lb = np.where(free, _SQRT_HALF - to_blocked, to_free - _SQRT_HALF)
        for a in (free, up, dn, lb):
            a.flags.writeable = False
        return free, up, dn, lb

    def _columns(self, u, v, kind, K):
        """Distance (pixels) to the target squares of the columns within ``K`` of the point's.

        ``u``, ``v``: padded pixel coordinates (padded pixel ``(r, c)`` is ``[c, c + 1) x
        [r, r + 1)``); ``kind``: 0 for a free point (targets blocked), 1 otherwise. Returns
        the distance and the nearest point, in padded pixel coordinates.
        """
        _, up, dn, _ = self._tables
        R, C = up.shape[1:]
        j = np.floor(u).astype(np.intp)
        i = np.clip(np.floor(v), 0, R - 1).astype(np.intp)
        cols = j[:, None] + np.arange(-K, K + 1)
        valid = (cols >= 0) & (cols < C)
        np.clip(cols, 0, C - 1, out=cols)
        uu, vv = u[:, None], v[:, None]
        dx = np.maximum(np.maximum(cols - uu, uu - (cols + 1)), 0.0)
        flat = (kind * R + i)[:, None] * C + cols
        above = up.ravel().take(flat)
        below = dn.ravel().take(flat)
        dy_up = np.maximum(np.maximum(above - vv, vv - (above + 1.0)), 0.0)
        dy_dn = np.maximum(np.maximum(below - vv, vv - (below + 1.0)), 0.0)
        d2 = dx * dx + np.minimum(dy_up, dy_dn) ** 2
        d2[~valid] = np.inf
        best = np.argmin(d2, axis=1)
        n = np.arange(len(u))
        d = np.sqrt(d2[n, best])
        col = cols[n, best]
        row = np.where(dy_up[n, best] <= dy_dn[n, best], above[n, best], below[n, best])
        near = np.column_stack([np.clip(u, col, col + 1.0), np.clip(v, row, row + 1.0)])
        return d, near, np.column_stack([col + 0.5, row + 0.5])

    def _lower(self, u, v, kind):
        """The continuous far-field lower bound (pixels) on the distance, and its gradient."""
        _, _, _, lb = self._tables
        R, C = lb.shape
        # lattice coordinates: lb[a, b] sits at the padded pixel centre (b + 0.5, a + 0.5)
        b, a = u - 0.5, v - 0.5
        bc, ac = np.clip(b, 0.0, C - 1.0), np.clip(a, 0.0, R - 1.0)
        ib = np.minimum(np.floor(bc), C - 2).astype(np.intp)
        ia = np.minimum(np.floor(ac), R - 2).astype(np.intp)
        t, s = bc - ib, ac - ia
        sign = np.where(kind == 0, -1.0, 1.0)  # the corners of the other kind count 0

        def corner(da, db):
            return np.maximum(sign * lb[ia + da, ib + db], 0.0)

        f00, f01, f10, f11 = corner(0, 0), corner(0, 1), corner(1, 0), corner(1, 1)
        m = (f00 * (1 - t) + f01 * t) * (1 - s) + (f10 * (1 - t) + f11 * t) * s - _SQRT_HALF
        gx = (f01 - f00) * (1 - s) + (f11 - f10) * s
        gy = (f10 - f00) * (1 - t) + (f11 - f01) * t
        # off the lattice (blocked side only): every free square is in the lattice's box, so
        # the distance is at least hypot(distance to the box, the bound at the box)
        eu, ev = b - bc, a - ac
        off = (eu != 0) | (ev != 0)
        if off.any():
            mp = np.maximum(m, 0.0)
            ext = np.sqrt(eu * eu + ev * ev + mp * mp)
            r = np.where(off, ext, 1.0)
            gx = np.where(off, np.where(eu != 0, eu, mp * gx) / r, gx)
            gy = np.where(off, np.where(ev != 0, ev, mp * gy) / r, gy)
            m = np.where(off, ext, m)
        return m, np.column_stack([gx, gy])

    def _nearest(self, u, v, kind, window):
        """Distance (pixels), nearest point and its square's centre, each point's window.

        Compiled when ``use_numba`` (one loop over the points); the NumPy code below, which
        searches groups of points with a common window at least theirs, is its reference.
        """
        if self.use_numba and HAVE_NUMBA:
            _, up, dn, _ = self._tables
            n = len(u)
            d, near, centre = np.empty(n), np.empty((n, 2)), np.empty((n, 2))
            _kernel()(u, v, kind, window, up, dn, d, near, centre)
            return d, near, centre
        d, near, centre = np.empty(len(u)), np.empty((len(u), 2)), np.empty((len(u), 2))
        for K, todo in _groups(window):
            step = max(1, _CHUNK // (2 * K + 1))
            for lo in range(0, len(todo), step):
                part = todo[lo : lo + step]
                d[part], near[part], centre[part] = self._columns(u[part], v[part], kind[part], K)
        return d, near, centre

    def _solve(self, points, want_gradient: bool):
        """Signed distance (pixels) and, if asked, its gradient at ``points``."""
        P = as_points(points, 2)
        if not np.all(np.isfinite(P)):
            raise ValueError("points must be finite")
        free, _, _, _ = self._tables
        R, C = free.shape
        x0, y0 = self.origin
        u = (P[:, 0] - x0) / self.resolution + 1.0
        v = (P[:, 1] - y0) / self.resolution + 1.0
        with np.errstate(invalid="ignore"):
            j, i = np.floor(u), np.floor(v)
        on = (i >= 0) & (i < R) & (j >= 0) & (j < C)
        kind = np.ones(len(P), dtype=np.intp)
        kind[on] = np.where(free[i[on].astype(np.intp), j[on].astype(np.intp)], 0, 1)
        sign = np.where(kind == 0, -1.0, 1.0)
        # an upper bound on the distance (pixels): to the square of the nearest centre of the
        # other kind from the centre of the pixel holding the point (or nearest it, off the map)
        _, _, _, lb = self._tables
        ic = np.clip(i, 0, R - 1).astype(np.intp)
        jc = np.clip(j, 0, C - 1).astype(np.intp)
        upper = np.abs(lb[ic, jc]) + _SQRT_HALF - 0.5 + np.hypot(u - jc - 0.5, v - ic - 0.5)
        # the columns to search: those nearer than the bound, at most WINDOW either side
        window = np.minimum(np.ceil(upper), WINDOW).astype(np.intp)
        d, near, centre = self._nearest(u, v, kind, window)
        capped = d >= WINDOW
        dist = np.minimum(d, WINDOW)
        grad = None
        if want_gradient:
            q = np.column_stack([u, v])
            e = q - near
            r = np.hypot(e[:, 0], e[:, 1])
            # on the zero level: the normal of the square's nearest side (or its corner)
            w = centre - q
            top = np.abs(w).max(axis=1, keepdims=True)
            w = np.where(np.abs(w) >= top - 1e-9, np.sign(w), 0.0)
            w = -w / np.linalg.norm(w, axis=1, keepdims=True)
            grad = np.where((r > 0)[:, None], e / np.where(r > 0, r, 1.0)[:, None], w)
            grad[capped] = 0.0  # flat at WINDOW pixels, unless the bound L is higher
        rest = np.flatnonzero(capped)
        if len(rest):
            m, gm = self._lower(u[rest], v[rest], kind[rest])
            higher = m > dist[rest]
            dist[rest] = np.maximum(dist[rest], m)
            if want_gradient:
                grad[rest[higher]] = gm[higher]
        dist *= sign
        if want_gradient:
            grad *= sign[:, None]
        return dist, grad

    def signed_distance(self, points) -> np.ndarray:
        """Signed distance to the blocked cells (closed squares): negative in the free cells.

        In a free cell, minus the Euclidean distance to the nearest blocked square (the
        outside of the map is blocked); elsewhere, the distance to the nearest free square.
        Exact wherever it is below :data:`WINDOW` pixels in magnitude; farther off, a
        continuous lower bound on the magnitude within 1.62 pixels of it (see the module's
        docstring). Off the map it grows with the distance from the map.

        Parameters
        ----------
        points : array of float, shape (n, 2)

        Returns
        -------
        ndarray of float, shape (n,)
        """
        return self.resolution * self._solve(points, False)[0]

    def gradient(self, points) -> np.ndarray:
        """The gradient of :meth:`signed_distance`, shape (n, 2).

        Where the distance is exact, the unit vector from the nearest point of the nearest
        square (away from it in the obstacles, towards it in the free space); on the zero
        level, the outward normal of the nearest square's side, or the diagonal at its corner.
        Where several squares are equally near, that of the leftmost one (in a column, the
        one above). Far from every wall, the gradient of the bound (zero where that is flat).

        Parameters
        ----------
        points : array of float, shape (n, 2)

        Returns
        -------
        ndarray of float, shape (n, 2)
        """
        return self._solve(points, True)[1]


def _search(u, v, kind, window, up, dn, d, near, centre):  # pragma: no cover - compiled
    """The column search of ``OccupancyGrid._columns``, one point at a time (for Numba)."""
    R, C = up.shape[1], up.shape[2]
    for p in range(len(u)):
        x, y, k, K = u[p], v[p], kind[p], window[p]
        j = math.floor(x)
        i = min(max(math.floor(y), 0), R - 1)
        best, bc, br = math.inf, 0, 0
        for c in range(j - K, j + K + 1):
            if c < 0 or c >= C:
                continue
            dx = max(max(c - x, x - (c + 1)), 0.0)
            a, b = up[k, i, c], dn[k, i, c]
            dy_up = max(max(a - y, y - (a + 1.0)), 0.0)
            dy_dn = max(max(b - y, y - (b + 1.0)), 0.0)
            dy, row = (dy_up, a) if dy_up <= dy_dn else (dy_dn, b)
            d2 = dx * dx + dy * dy
            if d2 < best:
                best, bc, br = d2, c, row
        d[p] = math.sqrt(best)
        near[p, 0] = min(max(x, bc), bc + 1.0)
        near[p, 1] = min(max(y, br), br + 1.0)
        centre[p, 0] = bc + 0.5
        centre[p, 1] = br + 0.5


_compiled = []


def _kernel():
    """``_search`` compiled (once, cached on disk)."""
    if not _compiled:
        import numba as nb

        _compiled.append(nb.njit(cache=True, nogil=True)(_search))
    return _compiled[0]


# -- reading map_server's files ----------------------------------------------------------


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
