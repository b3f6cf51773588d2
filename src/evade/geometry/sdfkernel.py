"""The exact signed distance and normal of a planar world of built-in shapes, compiled (Numba,
the ``fast`` extra), for the mover's compiled wall trace. Imported only when Numba is
installed.

The world is encoded once as one table (:attr:`evade.World._sdf_table`, a float array of
9 columns; one array, so that the kernels pass it on without reference counting):

- row 0: the number of pieces ``k``, the slack of the bounding-box bounds, the normal's
  finite-difference step;
- rows 1 to ``k``: the pieces, the room first, then the obstacles in order: the kind
  (0 rectangle, 1 circle, 2 polygon), four numbers (a rectangle's centre and half sides, a
  circle's centre and radius, a polygon's first and past-the-last rows of edges), then the
  obstacle's bounding box (xmin, ymin, xmax, ymax);
- the polygons' edges: per edge A, E = B − A, E·E and B's y (the arrays of
  :attr:`evade.Polygon._edges`).

Each piece's distance is computed with the very floating-point operations of
:mod:`evade.geometry.shapes` (``np.hypot`` is the C library's ``hypot``, which Numba calls
too), and the pieces are combined as :meth:`evade.World.signed_distance` combines them (the
last of equal values wins, as ``np.maximum`` keeps its second argument on a tie): the values
are those of the NumPy code to the bit, zeros' signs included (tested).

Obstacles that cannot matter are skipped, as :meth:`evade.World._phi1` skips them: a built-in
shape's computed distance is never below the Chebyshev distance to its box less the slack.
"""

from __future__ import annotations

import math

import numba as nb

_jit = nb.njit(cache=True, nogil=True)
# the pieces, inlined into the signed distance (a call would count references to the table)
_inline = nb.njit(cache=True, nogil=True, inline="always")

#: the kinds of piece in the table
RECTANGLE, CIRCLE, POLYGON = 0.0, 1.0, 2.0
#: the table's columns
COLUMNS = 9


@_inline
def _polygon(x, y, W, e0, e1):
    """A polygon's signed distance, its edges the rows ``e0:e1`` of ``W``: the nearest point
    of each edge (Polygon.signed_distance's einsums are sums of two products, in this order),
    the sign by the even-odd crossing test."""
    best = math.inf
    inside = False
    for e in range(e0, e1):
        ax = W[e, 0]
        ay = W[e, 1]
        ex = W[e, 2]
        ey = W[e, 3]
        wx = x - ax
        wy = y - ay
        t = (wx * ex + wy * ey) / W[e, 4]
        t = min(max(t, 0.0), 1.0)
        qx = wx - t * ex
        qy = wy - t * ey
        best = min(best, qx * qx + qy * qy)
        if (ay > y) != (W[e, 5] > y) and x < ax + (y - ay) * ex / ey:
            inside = not inside
    d = math.sqrt(best)
    return -d if inside else d


@_inline
def piece(r, x, y, W):
    """The signed distance at ``(x, y)`` of the piece in row ``r`` of the table ``W``
    (negative inside the shape)."""
    kind = W[r, 0]
    if kind == RECTANGLE:
        dx = abs(x - W[r, 1]) - W[r, 3]
        dy = abs(y - W[r, 2]) - W[r, 4]
        # dx, dy are never −0.0 (|.| − h with h > 0): max and min pick NumPy's values
        if dx <= 0.0 and dy <= 0.0:
            return max(dx, dy)  # hypot(0, 0) + max(dx, dy), the same float
        return math.hypot(max(dx, 0.0), max(dy, 0.0)) + min(max(dx, dy), 0.0)
    if kind == CIRCLE:
        return math.hypot(x - W[r, 1], y - W[r, 2]) - W[r, 3]
    return _polygon(x, y, W, int(W[r, 1]), int(W[r, 2]))


@_inline
def _bound(r, x, y, W, slack):
    """A lower bound on the computed distance of the obstacle in row ``r``: the Chebyshev
    distance to its bounding box (negative inside) less the slack."""
    return max(max(W[r, 5] - x, x - W[r, 7]), max(W[r, 6] - y, y - W[r, 8])) - slack


@_jit
def phi(x, y, W):
    """:meth:`evade.World.signed_distance` at the finite point ``(x, y)``, to the bit.

    The obstacle whose box is nearest is computed first; then, in order, every obstacle
    whose bound does not keep it strictly below the largest value so far (one so kept can
    neither be the maximum nor tie with it, so skipping it changes nothing), each combined
    as ``np.maximum`` combines them (of equal values the later one).
    """
    k = int(W[0, 0])
    slack = W[0, 1]
    f = piece(1, x, y, W)
    if k == 1:
        return f
    first = 2
    lbf = _bound(2, x, y, W, slack)
    for r in range(3, k + 1):
        lb = _bound(r, x, y, W, slack)
        if lb < lbf:
            first, lbf = r, lb
    if lbf > -f:
        return f  # every obstacle stays below the room's value
    vf = -piece(first, x, y, W)
    top = max(f, vf)
    for r in range(2, k + 1):
        if r == first:
            v = vf
        elif _bound(r, x, y, W, slack) > -top:
            continue
        else:
            v = -piece(r, x, y, W)
            top = max(top, v)
        if v >= f:
            f = v
    return f


@_jit
def normal(x, y, W):
    """:meth:`evade.World.normal` at ``(x, y)`` (its default step), as two floats."""
    eps = W[0, 2]
    gx = phi(x + eps, y + 0.0, W) - phi(x - eps, y - 0.0, W)
    gy = phi(x + 0.0, y + eps, W) - phi(x - 0.0, y - eps, W)
    n = math.sqrt(gx * gx + gy * gy)
    if n > 0:
        return gx / n, gy / n
    return 0.0, 0.0


@_jit
def signed_distances(P, W, out):
    """:func:`phi` of every row of ``P`` (n, 2), into ``out`` (n,)."""
    for i in range(P.shape[0]):
        out[i] = phi(P[i, 0], P[i, 1], W)


@_jit
def normals(P, W, out):
    """:func:`normal` of every row of ``P`` (n, 2), into ``out`` (n, 2)."""
    for i in range(P.shape[0]):
        out[i, 0], out[i, 1] = normal(P[i, 0], P[i, 1], W)
