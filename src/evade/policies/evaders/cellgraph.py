"""The field grid as a graph of cells: basins, passes and paths for the Poisson evader.

The same code serves planar and spatial fields: the dimension d (2 or 3) is data. A cell's
neighbours are the offsets in {−1, 0, 1}^d (8 in the plane, 26 in space); the passes
between basins use the 2d face neighbours only, the paths all 3^d − 1 with their Euclidean
step lengths (1, √2, √3).
"""

from __future__ import annotations

import heapq
import itertools
import math
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ...core.compiled import HAVE_NUMBA
from ...core.errors import EvadeError
from ...core.numeric import parabola_offset

__all__ = ["CellGraph", "lookahead_point"]


def _offsets(dim: int) -> np.ndarray:
    """All of {−1, 0, 1}^dim in array-axis order, the zero offset first, then in
    lexicographic order (in 2-D: (0, 0), (−1, −1), (−1, 0), (−1, 1), (0, −1), …)."""
    cube = sorted(itertools.product((-1, 0, 1), repeat=dim), key=any)  # stable: zero first
    return np.array(cube, dtype=np.int64)


def _half_offsets(dim: int) -> list[tuple[int, ...]]:
    """One offset of each ± pair (its first nonzero entry positive), each edge once.

    Ordered by the number of axes moved along, then with steps along the later (faster)
    array axes first: in 2-D (0, 1), (1, 0), (1, 1), (1, −1); in 3-D the face offsets are
    (0, 0, 1), (0, 1, 0), (1, 0, 0), i.e. the cell steps 1, nx, nx·ny.
    """
    half = [o for o in itertools.product((-1, 0, 1), repeat=dim) if any(o)]
    half = [o for o in half if next(v for v in o if v) > 0]
    return sorted(half, key=lambda o: (sum(map(abs, o)), tuple(-v for v in o[::-1])))


class CellGraph:
    """The field grid as a graph of cells for the equilibrium mode, in 2-D or 3-D.

    Cells are numbered row-major over the field's array shape, ``(ny, nx)`` in the plane and
    ``(nz, ny, nx)`` in space, so that cell ``k``'s centre is ``centres[k]`` (x, y[, z]).

    Parameters
    ----------
    field : PoissonField or PoissonField3D
        Supplies ``h``, ``origin``, ``xc``, ``yc`` (``zc``) and ``shape``.

    Attributes
    ----------
    dim : int
        2 or 3.
    shape : tuple of int
        The field's array shape.
    centres : ndarray (n, dim)
        Cell centres, in cell order.
    offsets : ndarray (3**dim, dim)
        Neighbour offsets in array-axis order, the zero offset first.
    """

    #: use the compiled kernels (False: the NumPy reference path)
    use_numba = HAVE_NUMBA

    def __init__(self, field):
        self.field = field
        self.h = float(field.h)
        shape = tuple(int(n) for n in field.shape)
        if len(shape) not in (2, 3):
            raise EvadeError(f"CellGraph: a 2-D or 3-D field is needed, got shape {shape}")
        self.dim = d = len(shape)
        self.shape = shape
        self.size = math.prod(shape)
        self.ny, self.nx = shape[-2:]
        self.nz = shape[0] if d == 3 else 1
        self._counts = shape[::-1]  # cells along x, y(, z)
        self._origin = tuple(float(v) for v in field.origin[:d])
        self._strides = np.array([math.prod(shape[a + 1 :]) for a in range(d)], dtype=np.int64)
        axes = (field.xc, field.yc, getattr(field, "zc", None))[:d]
        grids = np.meshgrid(*axes[::-1], indexing="ij")  # array order: (z,) y, x
        self.centres = np.stack(grids[::-1], axis=-1).reshape(-1, d)
        self.offsets = _offsets(d)

    # -- the NumPy reference path's tables (built on first use) --------------------------

    @cached_property
    def _index(self) -> np.ndarray:
        """The array index of every cell, shape (dim, n)."""
        return np.indices(self.shape).reshape(self.dim, -1)

    @cached_property
    def _nbr(self) -> np.ndarray:
        """Every cell's neighbours at ``offsets`` (indices clamped to the grid), (3**d, n)."""
        hi = np.array(self.shape)[:, None] - 1
        return np.stack(
            [np.clip(self._index + o[:, None], 0, hi).T @ self._strides for o in self.offsets]
        )

    def _edges(self, faces: bool):
        """Each edge once as ``(a, b, length)``, grouped by offset (see :func:`_half_offsets`),
        each group in increasing ``a``; ``faces``: the 2·dim face neighbours only."""
        idx, hi = self._index, np.array(self.shape)[:, None]
        flat = np.arange(self.size)
        A, B, W = [], [], []
        for o in _half_offsets(self.dim):
            if faces and sum(map(abs, o)) != 1:
                continue
            nxt = idx + np.array(o)[:, None]
            ok = np.all((nxt >= 0) & (nxt < hi), axis=0)
            a = flat[ok]
            A.append(a)
            B.append(a + int(np.dot(o, self._strides)))
            W.append(np.full(a.size, math.sqrt(sum(v * v for v in o))))
        return np.concatenate(A), np.concatenate(B), np.concatenate(W)

    @cached_property
    def _face_edges(self):
        """The face-neighbour edges ``(a, b)`` (4 in the plane, 6 in space per cell)."""
        return self._edges(True)[:2]

    @cached_property
    def _all_edges(self):
        """All neighbour edges with their lengths ``(a, b, w)`` (8 or 26 per cell)."""
        return self._edges(False)

    # -- cells of points -----------------------------------------------------------------

    def cell(self, p) -> int:
        """Row-major index of the cell holding the point ``p`` (clamped to the grid)."""
        f = self.field
        k = 0
        for c in range(self.dim - 1, -1, -1):  # the slowest array axis first
            n = self._counts[c]
            k = k * n + min(max(math.floor((p[c] - f.origin[c]) / f.h), 0), n - 1)
        return int(k)

    def cells_of(self, P: np.ndarray) -> np.ndarray:
        """Row-major indices of the cells holding the points ``P`` (m, dim)."""
        f = self.field
        k = np.zeros(len(P), dtype=int)
        for c in range(self.dim - 1, -1, -1):
            n = self._counts[c]
            k = k * n + np.clip(np.floor((P[:, c] - f.origin[c]) / f.h).astype(int), 0, n - 1)
        return k

    def touching(self, P: np.ndarray, radius: float) -> np.ndarray:
        """Flat mask (in cell order) of the cells that a ball (disc) of ``radius`` round any
        point of ``P`` (m, dim) meets: the distance from its centre to the cell's box is
        below ``radius``."""
        f = self.field
        mask = np.zeros(self.shape, dtype=bool)
        axes = [
            np.asarray(a, dtype=float) for a in (f.xc, f.yc, getattr(f, "zc", None))[: self.dim]
        ]
        half = 0.5 * self.h
        for p in np.asarray(P, dtype=float).reshape(-1, self.dim):
            gaps, sel = [], []
            for c in range(self.dim):
                g = np.maximum(np.abs(axes[c] - p[c]) - half, 0.0)
                idx = np.flatnonzero(g < radius)
                if idx.size == 0:
                    break
                gaps.append(g[idx] ** 2)
                sel.append(idx)
            else:
                # array axes run (z,) y, x: the coordinate axes reversed
                d2 = sum(np.ix_(*gaps[::-1]))
                mask[np.ix_(*sel[::-1])] |= d2 < radius**2
        return mask.ravel()

    def _block(self, k: int) -> np.ndarray:
        """Cell ``k`` and its neighbours at ``offsets`` (clamped), as ``_nbr[:, k]``."""
        i = np.array(np.unravel_index(int(k), self.shape))
        nb = np.clip(i[None, :] + self.offsets, 0, np.array(self.shape) - 1)
        return nb @ self._strides

    # -- the graph operations ------------------------------------------------------------

    def farthest_visible(self, pts: np.ndarray, x: np.ndarray, allowed: np.ndarray) -> int:
        """The last index k with the segment from ``x`` to ``pts[k]`` in ``allowed`` cells.

        The segments are sampled every half cell; 0 if no point but the first is in sight.
        Compiled when ``use_numba``; the NumPy code below is its reference.
        """
        if self.use_numba:
            from .graphkernels import nb_farthest_visible, nb_farthest_visible3

            f = self.field
            pts = np.ascontiguousarray(pts, dtype=float)
            x = np.ascontiguousarray(x, dtype=float)
            allowed = np.ascontiguousarray(allowed, dtype=bool)
            if self.dim == 2:
                k = nb_farthest_visible(
                    pts, x, allowed, float(f.origin[0]), float(f.origin[1]), self.h,
                    self.ny, self.nx,
                )  # fmt: skip
            else:
                k = nb_farthest_visible3(
                    pts, x, allowed, np.array(self._origin), self.h, self.nz, self.ny, self.nx
                )
            return int(k)
        d = float(np.max(np.linalg.norm(pts - x, axis=1)))
        m = max(2, math.ceil(d / (0.5 * self.h)))
        t = np.arange(1, m + 1) / m
        S = x[None, None, :] + t[None, :, None] * (pts[:, None, :] - x[None, None, :])
        ok = allowed[self.cells_of(S.reshape(-1, self.dim))].reshape(len(pts), m).all(axis=1)
        seen = np.flatnonzero(ok)
        return int(seen[-1]) if seen.size else 0

    def ascent(self, up: np.ndarray, start: int, n: int) -> np.ndarray:
        """``start`` and up to ``n`` cells of steepest ascent after it."""
        if self.use_numba:
            from .graphkernels import nb_ascent

            return nb_ascent(np.ascontiguousarray(up, dtype=np.int64), int(start), int(n))
        chain = [int(start)]
        for _ in range(n):
            nxt = int(up[chain[-1]])
            if nxt == chain[-1]:
                break
            chain.append(nxt)
        return np.array(chain)

    def evader_cell(self, x, Vf) -> int | None:
        """The evader's cell, or the highest free cell around it when its centre is not free."""
        k = self.cell(x)
        if np.isfinite(Vf[k]):
            return k
        block = self._block(k)
        best = int(block[np.argmax(Vf[block])])
        return best if np.isfinite(Vf[best]) else None

    def basins(self, Vf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Steepest ascent over all neighbours: the uphill neighbour and the maximum reached.

        ``Vf`` (flat, in cell order) is −inf off the free cells, which are their own maxima
        (never used). Each cell's uphill cell is the highest of itself and its 3^d − 1
        neighbours. Cells are ordered by ``(V, index)``: among equally high cells the one
        with the larger index is higher, so exact ties (symmetric scenes make them:
        mirror-image cells get the very same V) do not split a top into several one-cell
        basins. Compiled when Numba is there (``use_numba``); the NumPy code below is its
        reference.

        Returns
        -------
        up, roots : ndarray of int64 (n,)
            The uphill cell and the local maximum climbed to, per cell.
        """
        if self.use_numba:
            from .graphkernels import nb_basins, nb_basins3

            up = np.empty(Vf.size, dtype=np.int64)
            roots = np.empty(Vf.size, dtype=np.int64)
            Vc = np.ascontiguousarray(Vf, dtype=float)
            if self.dim == 2:
                nb_basins(Vc, self.ny, self.nx, up, roots)
            else:
                nb_basins3(Vc, self.nz, self.ny, self.nx, up, roots)
            return up, roots
        vals = Vf[self._nbr]
        top = vals.max(axis=0)
        best = np.where(vals == top, self._nbr, -1).max(axis=0)  # the largest index of the top
        up = np.where(np.isfinite(top), best, np.arange(Vf.size))
        roots = up
        for _ in range(64):  # pointer jumping: doubles the followed length each time
            nxt = roots[roots]
            if np.array_equal(nxt, roots):
                break
            roots = nxt
        return up, roots

    def exits(self, Vf, roots, own: int, goal: int):
        """The ways out of basin ``own`` toward basin ``goal``: every edge that leaves it.

        Returns ``(value, inner, outer)`` arrays over the face-neighbour edges from a cell of
        ``own`` (``inner``) to a cell of another basin (``outer``), with ``value`` the smallest
        V on the widest route through that edge: the lower of the edge's weight
        ``min(V_a, V_b)`` and of the widest (bottleneck) path on from the other basin to
        ``goal`` that does not come back through ``own``. On that path basins are joined by
        their pass, the highest edge between them. Edges that do not lead to ``goal`` are
        left out; the arrays are empty when none does. The edges come in the order of
        ``_face_edges`` (by axis, the x steps first, each axis in cell order), those with
        their first cell in ``own`` first.
        Compiled when ``use_numba``; the NumPy code below is its reference.
        """
        if self.use_numba:
            from .graphkernels import nb_exits, nb_exits3

            Vc = np.ascontiguousarray(Vf, dtype=float)
            rc = np.ascontiguousarray(roots, dtype=np.int64)
            if self.dim == 2:
                return nb_exits(Vc, rc, self.ny, self.nx, int(own), int(goal))
            return nb_exits3(Vc, rc, self.nz, self.ny, self.nx, int(own), int(goal))
        a, b = self._face_edges
        ok = np.isfinite(Vf[a]) & np.isfinite(Vf[b]) & (roots[a] != roots[b])
        a, b = a[ok], b[ok]
        w = np.minimum(Vf[a], Vf[b])
        ra, rb = roots[a], roots[b]
        order = np.argsort(-w, kind="stable")
        key = np.minimum(ra, rb).astype(np.int64) * Vf.size + np.maximum(ra, rb)
        _, first = np.unique(key[order], return_index=True)
        sel = order[first]  # the pass between each pair of neighbouring basins
        adj: dict[int, list[tuple[int, float]]] = {}
        for u, v, ww in zip(ra[sel].tolist(), rb[sel].tolist(), w[sel].tolist(), strict=True):
            adj.setdefault(u, []).append((v, ww))
            adj.setdefault(v, []).append((u, ww))
        # widest-path (bottleneck) Dijkstra from the goal on the basin graph without `own`
        best = {goal: math.inf}
        heap = [(-math.inf, goal)]
        while heap:
            nb, u = heapq.heappop(heap)
            if -nb < best[u]:
                continue
            for v, ww in adj.get(u, ()):
                bw = min(-nb, ww)
                if v != own and bw > best.get(v, -math.inf):
                    best[v] = bw
                    heapq.heappush(heap, (-bw, v))
        # orient the edges of `own` from inside to outside
        inner = np.concatenate([a[ra == own], b[rb == own]])
        outer = np.concatenate([b[ra == own], a[rb == own]])
        we = np.concatenate([w[ra == own], w[rb == own]])
        onward = np.array([best.get(int(r), -math.inf) for r in roots[outer].tolist()])
        value = np.minimum(we, onward)
        keep = np.isfinite(value)
        return value[keep], inner[keep], outer[keep]

    def geodesic(self, Vf, region, start: int, goal: int, level: float) -> np.ndarray | None:
        """Shortest path of cells from ``start`` to ``goal`` within ``region`` where
        ``V ≥ level`` (``start`` and ``goal`` always allowed); None if there is none.

        Steps go to any of the 3^d − 1 neighbours at their Euclidean length (1, √2, √3).
        Compiled when ``use_numba``: a path of the same length as the SciPy reference below,
        though not always the same one where several are equally short.
        """
        if self.use_numba:
            from .graphkernels import nb_geodesic, nb_geodesic3

            Vc = np.ascontiguousarray(Vf, dtype=float)
            rc = np.ascontiguousarray(region, dtype=bool)
            if self.dim == 2:
                path = nb_geodesic(Vc, rc, float(level), int(start), int(goal), self.ny, self.nx)
            else:
                path = nb_geodesic3(
                    Vc, rc, float(level), int(start), int(goal), self.nz, self.ny, self.nx
                )
            return path if path.size else None
        sel = region & (Vf >= level)
        sel[start] = sel[goal] = True
        ids = np.flatnonzero(sel)
        local = np.full(Vf.size, -1)
        local[ids] = np.arange(ids.size)
        a, b, w = self._all_edges
        ok = sel[a] & sel[b]
        m = ids.size
        G = sp.csr_matrix((w[ok], (local[a[ok]], local[b[ok]])), shape=(m, m))
        _, pred = dijkstra(G, directed=False, indices=local[goal], return_predecessors=True)
        path = [int(local[start])]
        while path[-1] != local[goal]:
            k = int(pred[path[-1]])
            if k < 0:
                return None
            path.append(k)
        return ids[np.array(path)]

    def refine_max(self, Vf: np.ndarray, k: int) -> np.ndarray:
        """Cell ``k``'s centre moved, along each axis, to the vertex of the parabola through
        it and its two neighbours on that axis (no move where one is missing or −inf)."""
        V = Vf.reshape(self.shape)
        idx = np.unravel_index(int(k), self.shape)
        p = self.centres[int(k)].astype(float)
        c = V[idx]
        for axis in range(self.dim):  # coordinate axis; array axis dim − 1 − axis
            a = self.dim - 1 - axis
            lo, hi = list(idx), list(idx)
            lo[a] -= 1
            hi[a] += 1
            vlo = V[tuple(lo)] if idx[a] > 0 else -np.inf
            vhi = V[tuple(hi)] if idx[a] + 1 < self.shape[a] else -np.inf
            p[axis] += self.field.h * parabola_offset(vlo, c, vhi)
        return p


def lookahead_point(pts: np.ndarray, x: np.ndarray, radius: float) -> np.ndarray:
    """Where the polyline ``pts`` first leaves the ball of ``radius`` around ``x``.

    The polyline's end if it never does; in any dimension.
    """
    d = np.linalg.norm(pts - x, axis=1)
    out = np.flatnonzero(d > radius)
    if len(out) == 0:
        return pts[-1]
    k = int(out[0])
    if k == 0:
        return pts[0]
    p, q = pts[k - 1], pts[k]
    # |p + t (q − p) − x| = radius with t in [0, 1]
    u, w = q - p, p - x
    A, B, C = float(u @ u), float(w @ u), float(w @ w) - radius**2
    t = (-B + math.sqrt(max(B * B - A * C, 0.0))) / A if A > 0 else 1.0
    return p + min(max(t, 0.0), 1.0) * u
