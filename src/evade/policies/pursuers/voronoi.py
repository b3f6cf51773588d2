"""Voronoi-partition pursuit (Zhou et al. 2016) and its cell geometry."""

from __future__ import annotations

import numpy as np

from ...core import validate
from ...core.errors import EvadeError
from ...core.numeric import TINY, unit
from ...geometry import Box, Circle, Polygon, Rectangle, World
from ..base import PolicyBase, PolicyContext, State
from .basic import check_metric, geodesic_grid_cells

__all__ = [
    "GeodesicVoronoi", "VoronoiPursuit", "geodesic_partition", "room_polygon", "voronoi_cell",
]  # fmt: skip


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


def geodesic_partition(evader_field, pursuer_fields) -> np.ndarray:
    """The geodesic Voronoi partition of a geodesic grid's cells.

    Each free cell reachable from a source goes to the source nearest to it along the
    free space (:attr:`~evade.geometry.geodesic.GeodesicField.source_distance`): to the
    evader when it is strictly nearer than every pursuer, else to the nearest pursuer (the
    lowest index on a tie).

    Parameters
    ----------
    evader_field : GeodesicField
        The search from the evader.
    pursuer_fields : sequence of GeodesicField
        One search from each pursuer, on the same grid.

    Returns
    -------
    ndarray (N,) of int
        Per cell of the grid: −1 for the evader's region, ``i`` for pursuer i's, −2 for a
        cell in a wall or reached by no source.
    """
    grid = evader_field.grid
    de = evader_field.source_distance
    labels = np.full(de.shape, -1, dtype=np.intp)
    if len(pursuer_fields):
        D = np.stack([f.source_distance for f in pursuer_fields])
        owner = np.argmin(D, axis=0)
        dp = np.take_along_axis(D, owner[None, :], axis=0)[0]
        labels = np.where(de < dp, -1, owner)
        reached = np.isfinite(np.minimum(de, dp))
    else:
        reached = np.isfinite(de)
    labels[~(reached & grid.free)] = -2
    return labels


def shared_boundaries(labels: np.ndarray, pursuer_fields) -> tuple[np.ndarray, list]:
    """Where each pursuer's region meets the evader's: its cells joined by an edge of the
    grid's graph (so never across a wall) to a cell of the evader's region.

    A pursuer's boundary may come in pieces (round an obstacle, or in a room that is not
    convex; pieces are connected by the graph's edges). The piece kept is the one nearest
    to the pursuer along the free space: heading for it keeps it the nearest, where the
    largest piece (the Euclidean rule's longest edge) can flip from step to step between
    two of about the same size on either side of an obstacle, and stall the pursuer.

    Parameters
    ----------
    labels : ndarray (N,) of int
        The partition, as :func:`geodesic_partition` gives it.
    pursuer_fields : sequence of GeodesicField
        The search from each pursuer.

    Returns
    -------
    centroids : ndarray (L, d)
        The mean of the centres of each pursuer's kept boundary cells (NaN for none).
    cells : list of ndarray
        Each pursuer's kept boundary cells (flat indices).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    count = len(pursuer_fields)
    grid = pursuer_fields[0].grid if count else None
    out = [np.zeros(0, dtype=np.intp) for _ in range(count)]
    if grid is None:
        return np.zeros((0, 0)), out
    C = np.full((count, grid.dim), np.nan)
    a, b = grid.edges()
    hit = (labels[a] == -1) & (labels[b] >= 0)
    cells = np.unique(b[hit])
    if cells.size == 0:
        return C, out
    owner = labels[cells]
    # the pieces: components of the graph among boundary cells of one owner
    sub = grid.graph[cells][:, cells].tocoo()
    same = owner[sub.row] == owner[sub.col]
    sub = coo_matrix((np.ones(int(same.sum())), (sub.row[same], sub.col[same])), sub.shape)
    _, piece = connected_components(sub, directed=False)
    for i in np.unique(owner):
        mine = cells[owner == i]
        pid = piece[owner == i]
        near = pid[int(np.argmin(pursuer_fields[i].source_distance[mine]))]
        keep = mine[pid == near]
        out[i] = keep
        C[i] = grid.centres[keep].mean(axis=0)
    return C, out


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

    With ``metric = "geodesic"`` the partition is by the distance along the free space
    instead, for rooms that are not convex and for clutter (in the plane or in space, any
    room): on the geodesic grid (:mod:`evade.geometry.geodesic`, one search from the evader
    and one from each pursuer per step, each kept while its source stays in its cell) the
    evader's region is the free cells strictly nearer to the evader than to every pursuer
    and the others go to their nearest pursuer (:func:`geodesic_partition`). A pursuer whose
    region has cells joined by a free grid edge to the evader's (its shared boundary,
    :func:`shared_boundaries`; of a boundary in pieces, the piece nearest to the pursuer)
    heads at full speed along its shortest free path toward that boundary's centroid (the
    boundary cell nearest to it when the centroid is not in that cell's free sight); every
    other pursuer follows its shortest free path to the evader.
    ``min_edge`` and ``circle_sides`` play no part there.

    Parameters
    ----------
    ctx : PolicyContext
    min_edge : float, default 1e-6
        Shared edges shorter than this fraction of the room size count as no edge.
    circle_sides : int, default 64
        Sides of the polygon that stands for a round room (8 to 4096).
    metric : {"euclidean", "geodesic"}, default "euclidean"
        The partition by the straight-line distance in the room polygon (obstacles ignored),
        or by the shortest free-path distance on the geodesic grid.
    geodesic_cells : int, optional
        Cells along the room's longest side of the geodesic grid (default: the field's
        ``cells``, or 64 without one; at most 48 in 3-D).
    """

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        min_edge: float = 1e-6,
        circle_sides: int = 64,
        metric: str = "euclidean",
        geodesic_cells: int | None = None,
    ):
        self.ctx = ctx
        self.min_edge = (
            validate.number(min_edge, "pursuers.min_edge", nonnegative=True) * ctx.world.size
        )
        sides = validate.integer(circle_sides, "pursuers.circle_sides", minimum=8, maximum=4096)
        self.metric = check_metric(metric)
        self.geodesic_cells = geodesic_grid_cells(ctx, geodesic_cells)
        self._grid = None  # built on the first geodesic step
        self.targets = None
        if self.metric == "geodesic":
            self.room = None
        elif ctx.world.dim == 3:
            b = ctx.world.boundary
            if not isinstance(b, Box):
                raise EvadeError("pursuers.policy: 'voronoi' in 3-D needs a box room")
            self.room = (np.array(b.lower), np.array(b.upper))
        else:
            self.room = room_polygon(ctx.world, sides)

    def info(self) -> dict:
        """``targets``: the point each pursuer headed for at the last step, shape (L, d)
        (geodesic: its boundary's centroid or the evader, not the corner on the way)."""
        return {"targets": self.targets}

    def act(self, state: State) -> np.ndarray:
        if self.metric == "geodesic":
            return self._act_geodesic(state)
        if self.ctx.world.dim == 3:
            return self._act_3d(state)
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

    def _act_geodesic(self, state: State) -> np.ndarray:
        """The rule on the geodesic partition (class docstring)."""
        d = self.ctx.world.dim
        x = np.asarray(state.evader, dtype=float).reshape(d)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, d)
        if self._grid is None:
            from ...geometry.geodesic import GeodesicGrid

            # a search per pursuer and the evader's, kept while they stay in their cells
            self._grid = GeodesicGrid(self.ctx.world, cells=self.geodesic_cells, cache=len(P) + 2)
        g = self._grid
        fe = g.field(x)
        fp = [g.field(p) for p in P]
        labels = geodesic_partition(fe, fp)
        C, cells = shared_boundaries(labels, fp)
        T = np.repeat(x[None, :], len(P), axis=0)
        W = np.empty_like(P)
        for i, p in enumerate(P):
            if len(cells[i]):
                c = C[i]
                own = cells[i]
                k = int(own[int(np.argmin(np.sum((g.centres[own] - c) ** 2, axis=1)))])
                if not g.visible(g.centres[k], c)[0]:
                    c = g.centres[k]  # the centroid off the free space: the nearest cell
                if float(np.sum((c - p) ** 2)) > TINY:
                    T[i] = c
                    W[i] = fp[i].toward(c)
                    continue
            W[i] = fe.waypoint(p)
        self.targets = T
        return self.ctx.speed * unit(W - P)

    def _act_3d(self, state: State) -> np.ndarray:
        """The same rule in a box room: the evader's Voronoi cell is the room cut by the
        bisector half-spaces; a neighbour heads for the centroid of the face it shares with
        the cell (faces of area at most ``min_edge²`` count as none), the others for the
        evader."""
        x = np.asarray(state.evader, dtype=float).reshape(3)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 3)
        T = np.repeat(x[None, :], len(P), axis=0)
        for i, (c, area) in voronoi_faces_3d(self.room, x, P).items():
            if area > self.min_edge**2:
                T[i] = c
        self.targets = T
        return self.ctx.speed * unit(T - P)


def voronoi_faces_3d(room, x: np.ndarray, P: np.ndarray) -> dict:
    """For the evader at ``x`` and pursuers ``P`` (L, 3) in the box ``room = (lower, upper)``:
    ``{i: (centroid, area)}`` of the face the evader's Voronoi cell shares with pursuer i.

    The cell is the intersection of the room's six half-spaces and, per pursuer, the
    half-space nearer to ``x`` than to ``P[i]`` (SciPy's ``HalfspaceIntersection`` with ``x``
    as the interior point); a face's vertices are those on its plane, ordered round their
    mean, and its centroid is the area-weighted one of the fan of triangles.
    """
    from scipy.spatial import HalfspaceIntersection

    lo, hi = room
    rows = []  # a·y + b ≤ 0
    for a in range(3):
        e = np.zeros(3)
        e[a] = 1.0
        rows.append(np.r_[e, -hi[a]])
        rows.append(np.r_[-e, lo[a]])
    owner = []
    for i, p in enumerate(P):
        n = p - x
        if np.linalg.norm(n) <= TINY:
            continue
        # |y − x| ≤ |y − p|  ⇔  (p − x)·y ≤ (|p|² − |x|²)/2
        rows.append(np.r_[n, -0.5 * (p @ p - x @ x)])
        owner.append(i)
    H = np.array(rows)
    try:
        V = HalfspaceIntersection(H, x).intersections
    except Exception:  # qhull: x on the cell's boundary (a pursuer on top of the evader)
        return {}
    out = {}
    scale = float(np.max(hi - lo))
    for k, i in enumerate(owner):
        row = H[6 + k]
        nrm = np.linalg.norm(row[:3])
        on = np.abs(V @ row[:3] + row[3]) <= 1e-9 * nrm * max(scale, 1.0)
        F = V[on]
        if len(F) < 3:
            continue
        u = row[:3] / nrm
        m = F.mean(axis=0)
        a1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        a1 /= np.linalg.norm(a1)
        a2 = np.cross(u, a1)
        ang = np.arctan2((F - m) @ a2, (F - m) @ a1)
        F = F[np.argsort(ang)]
        tri = np.cross(F - m, np.roll(F, -1, axis=0) - m) @ u * 0.5
        area = float(tri.sum())
        if area <= 0.0:
            continue
        cents = (m + F + np.roll(F, -1, axis=0)) / 3.0
        out[i] = ((tri[:, None] * cents).sum(axis=0) / area, area)
    return out


class GeodesicVoronoi(VoronoiPursuit):
    """``voronoi`` with ``metric = "geodesic"`` by default: the tournament's
    ``voronoi-geodesic`` (options as :class:`VoronoiPursuit`'s)."""

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        min_edge: float = 1e-6,
        circle_sides: int = 64,
        metric: str = "geodesic",
        geodesic_cells: int | None = None,
    ):
        super().__init__(ctx, min_edge=min_edge, circle_sides=circle_sides, metric=metric,
                         geodesic_cells=geodesic_cells)  # fmt: skip
