"""Voronoi-partition pursuit (Zhou et al. 2016) and its cell geometry."""

from __future__ import annotations

import numpy as np

from ...core import validate
from ...core.numeric import TINY, unit
from ...geometry import Circle, Polygon, Rectangle, World
from ..base import PolicyBase, PolicyContext, State
from ..common import planar_only

__all__ = ["VoronoiPursuit", "room_polygon", "voronoi_cell"]


def room_polygon(world: World, circle_sides: int = 64) -> np.ndarray:
    """The room's outline as a counter-clockwise polygon, shape (m, 2).

    A rectangle gives its corners, a polygon its vertices and a circle an inscribed regular
    ``circle_sides``-gon. Obstacles are ignored (Voronoi pursuit treats the room as open).
    """
    b = world.boundary
    if isinstance(b, Rectangle):
        (x0, y0), (x1, y1) = b.lower, b.upper
        V = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    elif isinstance(b, Circle):
        t = 2.0 * np.pi * np.arange(circle_sides) / circle_sides
        V = np.asarray(b.center) + b.radius * np.column_stack([np.cos(t), np.sin(t)])
    elif isinstance(b, Polygon):
        V = np.array(b.vertices, dtype=float)
    else:  # pragma: no cover - every Shape of the package is handled above
        x0, y0, x1, y1 = b.bounds
        V = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    area2 = np.sum(V[:, 0] * np.roll(V[:, 1], -1) - np.roll(V[:, 0], -1) * V[:, 1])
    return V if area2 > 0 else V[::-1].copy()


def voronoi_cell(room: np.ndarray, evader, pursuers) -> tuple[np.ndarray, np.ndarray]:
    r"""The evader's Voronoi cell among the pursuers, clipped to the room polygon.

    Sutherland–Hodgman clipping of ``room`` by each half-plane

    .. math:: |x - e| \le |x - p_i| \iff (p_i - e)\cdot x \le (|p_i|^2 - |e|^2)/2 .

    Returns
    -------
    vertices : ndarray (m, 2)
        The cell, in the room's orientation.
    labels : ndarray (m,) of int
        ``labels[k]`` says what carries the edge from ``vertices[k]`` to ``vertices[k+1]``:
        the index of the pursuer whose bisector it lies on, or −1 for the room's wall.
    """
    e = np.asarray(evader, dtype=float).reshape(2)
    P = np.asarray(pursuers, dtype=float).reshape(-1, 2)
    verts = [np.asarray(v, dtype=float) for v in np.asarray(room, dtype=float)]
    labels = [-1] * len(verts)
    for j, p in enumerate(P):
        nrm = p - e
        if float(nrm @ nrm) <= TINY:
            continue  # a pursuer on the evader: no bisector (capture is the simulator's job)
        c = 0.5 * (float(p @ p) - float(e @ e))
        out_v: list[np.ndarray] = []
        out_l: list[int] = []
        m = len(verts)
        for k in range(m):
            S, E, lab = verts[k], verts[(k + 1) % m], labels[k]
            fs = float(nrm @ S) - c
            fe = float(nrm @ E) - c
            if fs <= 0.0:
                out_v.append(S)
                out_l.append(lab)
                if fe > 0.0:
                    out_v.append(S + (fs / (fs - fe)) * (E - S))
                    out_l.append(j)
            elif fe <= 0.0:
                out_v.append(S + (fs / (fs - fe)) * (E - S))
                out_l.append(lab)
        verts, labels = out_v, out_l
        if not verts:
            break
    if not verts:
        return np.zeros((0, 2)), np.zeros(0, dtype=int)
    return np.array(verts), np.array(labels, dtype=int)


class VoronoiPursuit(PolicyBase):
    r"""Voronoi-partition pursuit (Zhou, Zhang, Ding, Huang, Stipanović & Tomlin 2016).

    The evader's Voronoi cell :math:`\mathcal V_e = \{x \in \Omega : |x - e| \le |x - p_i|\
    \forall i\}` is computed by clipping the room polygon (:func:`room_polygon`) with one
    half-plane per pursuer (:func:`voronoi_cell`). A pursuer whose bisector carries an edge of
    the cell longer than ``min_edge`` (times the room size) heads at full speed for that
    edge's midpoint :math:`m_i`, which shrinks the cell fastest; every other pursuer heads for
    the evader:

    .. math:: \dot x_{p_i} = v_p\,\frac{m_i - x_{p_i}}{|m_i - x_{p_i}|}\ \text{(neighbours)},
              \qquad
              \dot x_{p_i} = v_p\,\frac{x - x_{p_i}}{|x - x_{p_i}|}\ \text{(others)}.

    In a bounded convex room with equal speeds the cell's area decreases and the evader is
    caught. Obstacles are ignored by the partition (the simulator slides pursuers along them).

    Parameters
    ----------
    ctx : PolicyContext
    min_edge : float, default 1e-6
        Shared edges shorter than this fraction of the room size count as no edge.
    circle_sides : int, default 64
        Sides of the polygon that stands for a round room.
    """

    def __init__(self, ctx: PolicyContext, *, min_edge: float = 1e-6, circle_sides: int = 64):
        planar_only(ctx, "pursuers.policy", "voronoi")
        self.ctx = ctx
        self.min_edge = (
            validate.number(min_edge, "pursuers.min_edge", nonnegative=True) * ctx.world.size
        )
        sides = validate.integer(circle_sides, "pursuers.circle_sides", minimum=8)
        self.room = room_polygon(ctx.world, sides)
        self.targets = None

    def info(self) -> dict:
        """``targets``: the point each pursuer headed for at the last step, shape (L, 2)."""
        return {"targets": self.targets}

    def act(self, state: State) -> np.ndarray:
        x = np.asarray(state.evader, dtype=float).reshape(2)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        T = np.repeat(x[None, :], len(P), axis=0)
        verts, labels = voronoi_cell(self.room, x, P)
        if len(verts):
            nxt = np.roll(verts, -1, axis=0)
            lengths = np.linalg.norm(nxt - verts, axis=1)
            best = np.zeros(len(P))
            for k, lab in enumerate(labels):
                if lab >= 0 and lengths[k] > max(self.min_edge, best[lab]):
                    best[lab] = lengths[k]
                    T[lab] = 0.5 * (verts[k] + nxt[k])
        self.targets = T
        return self.ctx.speed * unit(T - P)
