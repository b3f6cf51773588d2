"""A compiled, conservative test that points are well inside the free space (Numba, the
``fast`` extra), for :meth:`evade.World.surely_free`. Imported only when Numba is installed.

Each piece's signed distance is computed in closed form (room: rectangle, circle or polygon;
obstacles: circles, rectangles, polygons); a point passes when every piece is below the
level by more than a slack far above the round-off of either this code or NumPy's, so a pass
here implies that NumPy's ``signed_distance(P) > level`` is False as well.
"""

from __future__ import annotations

import math

import numba as nb

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _polygon_sd(x, y, V, k0, k1):
    """Signed distance to the polygon of vertices ``V[k0:k1]`` (negative inside)."""
    best = math.inf
    inside = False
    n = k1 - k0
    for e in range(n):
        ax, ay = V[k0 + e, 0], V[k0 + e, 1]
        bx, by = V[k0 + (e + 1) % n, 0], V[k0 + (e + 1) % n, 1]
        ex, ey = bx - ax, by - ay
        wx, wy = x - ax, y - ay
        ee = ex * ex + ey * ey
        t = (wx * ex + wy * ey) / ee if ee > 0.0 else 0.0
        t = min(max(t, 0.0), 1.0)
        dx, dy = wx - t * ex, wy - t * ey
        best = min(best, dx * dx + dy * dy)
        if (ay > y) != (by > y) and x < ax + (y - ay) * ex / ey:
            inside = not inside
    d = math.sqrt(best)
    return -d if inside else d


@_jit
def surely_free(P, level, slack, room_kind, room, room_poly, circles, rects, polys, offsets):
    """True if every row of ``P`` (n, 2) has each piece's signed distance below
    ``level − slack``: the room's (``room_kind`` 0 rectangle ``room = (cx, cy, hx, hy)``,
    1 circle ``(cx, cy, r)``, 2 polygon ``room_poly``) and minus each obstacle's."""
    lim = level - slack
    for i in range(P.shape[0]):
        x, y = P[i, 0], P[i, 1]
        if room_kind == 0:
            dx = abs(x - room[0]) - room[2]
            dy = abs(y - room[1]) - room[3]
            if max(dx, dy) >= lim:
                return False
        elif room_kind == 1:
            if math.sqrt((x - room[0]) ** 2 + (y - room[1]) ** 2) - room[2] >= lim:
                return False
        elif _polygon_sd(x, y, room_poly, 0, room_poly.shape[0]) >= lim:
            return False
        for k in range(circles.shape[0]):
            d = math.sqrt((x - circles[k, 0]) ** 2 + (y - circles[k, 1]) ** 2) - circles[k, 2]
            if -d >= lim:
                return False
        for k in range(rects.shape[0]):
            dx = abs(x - rects[k, 0]) - rects[k, 2]
            dy = abs(y - rects[k, 1]) - rects[k, 3]
            out = math.sqrt(max(dx, 0.0) ** 2 + max(dy, 0.0) ** 2) + min(max(dx, dy), 0.0)
            if -out >= lim:
                return False
        for k in range(offsets.shape[0] - 1):
            if -_polygon_sd(x, y, polys, offsets[k], offsets[k + 1]) >= lim:
                return False
    return True
