r"""Geodesic (shortest free path) distance to a point of the free space.

Method
------
An exact grid search: Dijkstra's algorithm (SciPy's :func:`scipy.sparse.csgraph.dijkstra`)
over the graph of the free cell centres of a regular grid, each joined to its 8 neighbours in
the plane (26 in space). An edge is kept only when the segment between the two centres is
certainly free: the balls of radius :math:`-\phi` (the world's signed distance, an exact
clearance in the free space) round its ends and its midpoint cover it, so no edge ever
crosses a wall, however thin. Gaps narrower than about a cell are closed.

Why this and not fast marching (e.g. scikit-fmm): the search is exact on its graph, needs no
dependency beyond SciPy, and its predecessor tree gives a path that always reaches the
source (a descent of a first-order fast-marching field can stall at a wall corner, where the
discrete gradient points into the obstacle). Its price is the grid-direction bias of the
8-neighbour metric: a straight run between cell centres is overestimated by up to
:math:`\sqrt{4 - 2\sqrt 2} - 1 \approx 8.2\,\%` (at 22.5° to the axes). That bias is taken
out where it matters by *string pulling*: a query point is joined straight to the farthest
node along its shortest path that it sees, and a node that sees the source is joined
straight to it, so a path that bends round one corner is measured as its two straight
pieces (up to the half-cell clearance of the nodes near the corner).

The field is computed once per source cell (:meth:`GeodesicGrid.field` caches it), so a
pursuit that chases a moving evader solves one field per step at most, and each pursuer
descends it by walking its predecessor chain.
"""

from __future__ import annotations

import itertools
import math
from collections import OrderedDict

import numpy as np

from ..core.errors import EvadeError
from .world import World

__all__ = ["GeodesicField", "GeodesicGrid"]

# how many nodes along a shortest path a query looks at for the farthest visible one
_CHAIN = 256


def _half_offsets(d: int) -> list[tuple[int, ...]]:
    """The neighbour offsets in {-1, 0, 1}^d, one of each ± pair (lexicographically > 0)."""
    return [o for o in itertools.product((-1, 0, 1), repeat=d) if o > (0,) * d]


class GeodesicGrid:
    r"""The free-space graph of a world, for geodesic distances (module docstring: method).

    Parameters
    ----------
    world : World
        A planar or spatial world.
    cells : int, default 64
        Cells along the room's longest side (spacing ``h = world.size / cells``).
    cache : int, default 1
        How many searches :meth:`field` keeps, by source cell, the least recently used
        dropped first (a team that needs a field per pursuer keeps one per pursuer).

    Attributes
    ----------
    h : float
        The grid spacing.
    shape : tuple of int
        Cells along each axis.
    centres : ndarray (N, d)
        The cell centres, C order.
    free : ndarray (N,) of bool
        Centres in the open free space.

    Examples
    --------
    >>> import math
    >>> from evade import Rectangle, World
    >>> from evade.geometry.geodesic import GeodesicGrid
    >>> wall = Rectangle((4.9, 0.0), (5.1, 8.0))  # a wall from the floor to y = 8
    >>> g = GeodesicGrid(World(obstacles=[wall]), cells=50)
    >>> f = g.field([2.0, 2.0])
    >>> round(float(f.distance([[8.0, 2.0]])[0]), 1)  # round the wall's end at (5, 8)
    13.7
    >>> round(2 * math.hypot(3.0, 6.0), 1)  # exact; the path keeps half a cell off the end
    13.4
    """

    def __init__(self, world: World, cells: int = 64, cache: int = 1):
        cells = int(cells)
        if cells < 2:
            raise EvadeError(f"geodesic.cells: must be at least 2, got {cells}")
        self.cache_size = max(1, int(cache))
        from scipy.sparse import coo_matrix

        self.world = world
        d = self.dim = world.dim
        b = world.bounds
        self.lo = np.array(b[:d], dtype=float)
        extent = np.array(b[d:], dtype=float) - self.lo
        self.h = h = float(world.size) / cells
        self.shape = tuple(max(1, math.ceil(e / h - 1e-9)) for e in extent)
        axes = [self.lo[a] + (np.arange(n) + 0.5) * h for a, n in enumerate(self.shape)]
        mesh = np.meshgrid(*axes, indexing="ij")
        self.centres = np.stack([m.ravel() for m in mesh], axis=1)
        clear = -np.asarray(world.signed_distance(self.centres), dtype=float)
        self.free = clear > 0.0
        n = self.centres.shape[0]
        index = np.arange(n).reshape(self.shape)
        clear_g = clear.reshape(self.shape)
        rows, cols, weights = [], [], []
        for off in _half_offsets(d):
            src = tuple(
                slice(max(0, -o), n_a - max(0, o)) for o, n_a in zip(off, self.shape, strict=True)
            )
            dst = tuple(
                slice(max(0, o), n_a - max(0, -o)) for o, n_a in zip(off, self.shape, strict=True)
            )
            ia, ib = index[src].ravel(), index[dst].ravel()
            ca, cb = clear_g[src].ravel(), clear_g[dst].ravel()
            length = h * math.sqrt(sum(o * o for o in off))
            both = (ca > 0.0) & (cb > 0.0)
            ia, ib, ca, cb = ia[both], ib[both], ca[both], cb[both]
            mid = self.centres[ia] + 0.5 * h * np.asarray(off, dtype=float)
            cm = -np.asarray(world.signed_distance(mid), dtype=float)
            ok = (cm > 0.0) & (ca + cm >= 0.5 * length) & (cm + cb >= 0.5 * length)
            rows.append(ia[ok])
            cols.append(ib[ok])
            weights.append(np.full(int(ok.sum()), length))
        r, c, w = (np.concatenate(x) for x in (rows, cols, weights))
        # both directions, so that the directed search follows every edge either way
        self.graph = coo_matrix(
            (np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r]))),
            shape=(n, n),
        ).tocsr()
        self.spacing = min(0.5 * h, 0.45 * float(world.feature_size))
        self._cache: OrderedDict[int, GeodesicField] = OrderedDict()
        self._edges: tuple[np.ndarray, np.ndarray] | None = None

    def cell_of(self, points) -> np.ndarray:
        """The flat index of the cell holding each point (clipped to the grid)."""
        P = np.asarray(points, dtype=float).reshape(-1, self.dim)
        ijk = np.floor((P - self.lo) / self.h).astype(np.intp)
        ijk = np.clip(ijk, 0, np.asarray(self.shape) - 1)
        return np.ravel_multi_index(tuple(ijk.T), self.shape)

    def neighbourhood(self, point) -> np.ndarray:
        """The free cells of the 3^d block round ``point``'s cell that it sees."""
        p = np.asarray(point, dtype=float).reshape(self.dim)
        ijk = np.floor((p - self.lo) / self.h).astype(np.intp)
        around = np.array(list(itertools.product((-1, 0, 1), repeat=self.dim))) + ijk
        inside = np.all((around >= 0) & (around < np.asarray(self.shape)), axis=1)
        cand = np.ravel_multi_index(tuple(around[inside].T), self.shape)
        cand = cand[self.free[cand]]
        if cand.size == 0:
            return cand
        return cand[self.visible(np.broadcast_to(p, (cand.size, self.dim)), self.centres[cand])]

    def visible(self, A, B) -> np.ndarray:
        """Whether each segment from a row of ``A`` to the row of ``B`` stays in the open
        free space, sampled at a spacing below half a cell and below the thinnest obstacle."""
        A = np.asarray(A, dtype=float).reshape(-1, self.dim)
        B = np.asarray(B, dtype=float).reshape(-1, self.dim)
        if A.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        L = np.sqrt(np.add.reduce((B - A) ** 2, axis=1))
        m = max(2, math.ceil(float(L.max()) / self.spacing) + 1)
        t = np.linspace(0.0, 1.0, m)
        pts = A[:, None, :] + t[None, :, None] * (B - A)[:, None, :]
        phi = np.asarray(self.world.signed_distance(pts.reshape(-1, self.dim)), dtype=float)
        return np.all(phi.reshape(A.shape[0], m) < 0.0, axis=1)

    def field(self, source) -> GeodesicField:
        """The geodesic distance from ``source``, a point of the free space (cached by the
        source's cell: a new search only when the source moves to another cell; the last
        ``cache`` cells' searches are kept)."""
        s = np.asarray(source, dtype=float).reshape(self.dim)
        key = int(self.cell_of(s)[0])
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit.at(s)
        from scipy.sparse.csgraph import dijkstra

        starts = self.neighbourhood(s)
        if starts.size == 0:  # squeezed against a wall: the nearest free centre
            idx = np.flatnonzero(self.free)
            if idx.size == 0:
                raise EvadeError("geodesic: the world's grid has no free cell")
            starts = idx[[int(np.argmin(np.sum((self.centres[idx] - s) ** 2, axis=1)))]]
        d0 = np.sqrt(np.sum((self.centres[starts] - s) ** 2, axis=1))
        root = int(starts[int(np.argmin(d0))])
        dist, pred = dijkstra(self.graph, directed=True, indices=root, return_predecessors=True)
        f = GeodesicField(self, s, root, dist, pred)
        self._cache[key] = f
        while len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)
        return f

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """The graph's directed edges ``(a, b)``, both ways round: the pairs of free cells
        joined by a segment that clears the walls (for adjacency between regions)."""
        if self._edges is None:
            g = self.graph
            a = np.repeat(np.arange(g.shape[0], dtype=np.intp), np.diff(g.indptr))
            self._edges = (a, g.indices.astype(np.intp, copy=False))
        return self._edges


class GeodesicField:
    """The shortest free-path distance from one source (made by :meth:`GeodesicGrid.field`).

    Attributes
    ----------
    grid : GeodesicGrid
    source : ndarray (d,)
    root : int
        The source's node (the nearest free centre it sees).
    node_distance : ndarray (N,)
        The graph distance of every cell centre from ``root`` (inf where unreachable).
    predecessors : ndarray (N,)
        The next node toward ``root`` on a shortest path (negative at ``root`` and off it).

    Examples
    --------
    >>> from evade import World
    >>> from evade.geometry.geodesic import GeodesicGrid
    >>> f = GeodesicGrid(World(), cells=20).field([1.0, 1.0])
    >>> float(f.distance([[4.0, 5.0]])[0])  # an empty room: in sight, straight
    5.0
    """

    def __init__(self, grid, source, root, dist, pred):
        self.grid = grid
        self.source = np.asarray(source, dtype=float)
        self.root = int(root)
        self.node_distance = dist
        self.predecessors = pred
        self._root_offset = float(np.linalg.norm(grid.centres[root] - self.source))

    @property
    def source_distance(self) -> np.ndarray:
        """The distance of every cell centre from the source point: ``node_distance`` plus
        the straight step from the source to ``root`` (inf where unreachable)."""
        return self.node_distance + self._root_offset

    def at(self, source) -> GeodesicField:
        """The same search seen from another source point in the same cell."""
        if np.array_equal(source, self.source):
            return self
        return GeodesicField(self.grid, source, self.root, self.node_distance, self.predecessors)

    def chain(self, node: int, limit: int = _CHAIN) -> np.ndarray:
        """The nodes of the shortest path from ``node`` toward the source (``node`` first)."""
        out = [int(node)]
        pred = self.predecessors
        while len(out) < limit:
            nxt = int(pred[out[-1]])
            if nxt < 0:
                break
            out.append(nxt)
        return np.asarray(out, dtype=np.intp)

    def path(self, point, limit: int | None = None) -> np.ndarray:
        """A short free path from ``point`` to the source, its corners first to last.

        Straight to the source when ``point`` sees it; else along the shortest graph path
        (from the best free centre ``point`` sees), pulled taut: from each corner the path
        jumps to the last node of the visible run of nodes ahead (string pulling), until a
        corner sees the source. ``limit`` caps the nodes looked at (all by default); an
        unreachable source gives ``[point]``.
        """
        g = self.grid
        p = np.asarray(point, dtype=float).reshape(g.dim)
        if g.visible(p, self.source)[0]:
            return np.stack([p, self.source])
        near = g.neighbourhood(p)
        near = near[np.isfinite(self.node_distance[near])]
        if near.size == 0:
            return p[None, :].copy()
        cost = self.node_distance[near] + np.sqrt(np.sum((g.centres[near] - p) ** 2, axis=1))
        nodes = self.chain(int(near[int(np.argmin(cost))]), limit or g.centres.shape[0])
        W = g.centres[nodes]
        out, cur, i = [p], p, 0
        while i < len(nodes):
            seen = g.visible(np.broadcast_to(cur, W[i:].shape), W[i:])
            k = len(seen) if seen.all() else max(1, int(np.argmin(seen)))
            j = i + k - 1
            if np.sum((W[j] - cur) ** 2) <= (1e-9 * g.h) ** 2 and j + 1 < len(nodes):
                j += 1  # standing on the node: on to the next one (an edge, so in sight)
            cur, i = W[j], j + 1
            out.append(cur)
            if limit is not None and len(out) > 1 and i < len(nodes):
                return np.stack(out)  # the first corner is all a heading needs
            if g.visible(cur, self.source)[0]:
                break
        out.append(self.source)
        return np.stack(out)

    def waypoint(self, point) -> np.ndarray:
        """Where to head from ``point``: the first corner of its :meth:`path` (the source
        itself in sight), found from the first ``_CHAIN`` nodes of its graph path."""
        P = self.path(point, limit=_CHAIN)
        return P[1] if len(P) > 1 else self.source  # unreachable: straight at it

    def toward(self, point) -> np.ndarray:
        """Where the source heads to reach ``point``: the first corner of a short free path
        from the source to ``point`` (``point`` itself when in sight).

        The reverse of :meth:`waypoint`, from the same search: the shortest graph path from
        the best free centre near ``point`` back to the root, read from the root end and
        pulled taut from the source (the last of the first ``_CHAIN`` nodes that the source
        sees before one it does not). An unreachable ``point`` gives ``point``.
        """
        g = self.grid
        p = np.asarray(point, dtype=float).reshape(g.dim)
        if g.visible(self.source, p)[0]:
            return p
        near = g.neighbourhood(p)
        near = near[np.isfinite(self.node_distance[near])]
        if near.size == 0:
            return p
        cost = self.node_distance[near] + np.sqrt(np.sum((g.centres[near] - p) ** 2, axis=1))
        nodes = self.chain(int(near[int(np.argmin(cost))]), g.centres.shape[0])[::-1]
        W = g.centres[nodes[:_CHAIN]]
        seen = g.visible(np.broadcast_to(self.source, W.shape), W)
        j = len(seen) - 1 if seen.all() else max(1, int(np.argmin(seen))) - 1
        if np.sum((W[j] - self.source) ** 2) <= (1e-9 * g.h) ** 2:
            # on the node: on to the next one (an edge, so in sight), or the point itself
            return g.centres[nodes[j + 1]] if j + 1 < len(nodes) else p
        return W[j]

    def distance(self, points) -> np.ndarray:
        """The geodesic distance from each point to the source: its :meth:`path`'s length
        (inf where the source cannot be reached)."""
        P = np.asarray(points, dtype=float).reshape(-1, self.grid.dim)
        out = np.empty(len(P))
        for n, p in enumerate(P):
            path = self.path(p)
            out[n] = (
                np.sum(np.sqrt(np.sum(np.diff(path, axis=0) ** 2, axis=1)))
                if len(path) > 1 or np.array_equal(p, self.source)
                else math.inf
            )
        return out
