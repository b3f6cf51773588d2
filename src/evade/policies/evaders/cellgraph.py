"""The field grid as a graph of cells: basins, passes and paths for the Poisson evader."""

from __future__ import annotations

import heapq
import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ...core.compiled import HAVE_NUMBA
from ...core.numeric import parabola_offset

__all__ = ["CellGraph", "lookahead_point"]


class CellGraph:
    """The field grid as a graph of cells (numbered row by row) for the equilibrium mode."""

    _OFFSETS = ((0, 0), (-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
    #: use the compiled kernels (False: the NumPy reference path)
    use_numba = HAVE_NUMBA

    def __init__(self, field):
        self.field = field
        self.h = float(field.h)
        ny, nx = field.ny, field.nx
        self.ny, self.nx = ny, nx
        self.centres = np.stack(np.meshgrid(field.xc, field.yc), axis=-1).reshape(-1, 2)
        j, i = np.indices((ny, nx))
        off = np.array(self._OFFSETS)
        self._nbr = np.stack(
            [
                np.clip(j + dj, 0, ny - 1) * nx + np.clip(i + di, 0, nx - 1)
                for dj, di in self._OFFSETS
            ]
        ).reshape(len(off), -1)
        # edges: 4-neighbour (passes) and 8-neighbour with lengths (paths)
        a4, b4, a8, b8, w8 = [], [], [], [], []
        for dj, di in ((0, 1), (1, 0), (1, 1), (1, -1)):
            ok = (j + dj < ny) & (i + di >= 0) & (i + di < nx)
            a, b = (j * nx + i)[ok], ((j + dj) * nx + i + di)[ok]
            a8.append(a)
            b8.append(b)
            w8.append(np.full(a.size, math.hypot(dj, di)))
            if dj == 0 or di == 0:
                a4.append(a)
                b4.append(b)
        self._e4 = (np.concatenate(a4), np.concatenate(b4))
        self._e8 = (np.concatenate(a8), np.concatenate(b8), np.concatenate(w8))

    def cell(self, p) -> int:
        """Row-major index of the cell holding the point ``p`` (clamped to the grid)."""
        f = self.field
        i = min(max(math.floor((p[0] - f.origin[0]) / f.h), 0), self.nx - 1)
        j = min(max(math.floor((p[1] - f.origin[1]) / f.h), 0), self.ny - 1)
        return int(j * self.nx + i)

    def cells_of(self, P: np.ndarray) -> np.ndarray:
        """Row-major indices of the cells holding the points ``P`` (n, 2)."""
        f = self.field
        i = np.clip(np.floor((P[:, 0] - f.origin[0]) / f.h).astype(int), 0, self.nx - 1)
        j = np.clip(np.floor((P[:, 1] - f.origin[1]) / f.h).astype(int), 0, self.ny - 1)
        return j * self.nx + i

    def farthest_visible(self, pts: np.ndarray, x: np.ndarray, allowed: np.ndarray) -> int:
        """The last index k with the segment from ``x`` to ``pts[k]`` in ``allowed`` cells.

        The segments are sampled every half cell; 0 if no point but the first is in sight.
        Compiled when ``use_numba``; the NumPy code below is its reference.
        """
        if self.use_numba:
            from .graphkernels import nb_farthest_visible

            f = self.field
            k = nb_farthest_visible(
                np.ascontiguousarray(pts, dtype=float),
                np.ascontiguousarray(x, dtype=float),
                np.ascontiguousarray(allowed, dtype=bool),
                float(f.origin[0]), float(f.origin[1]), self.h, self.ny, self.nx,
            )  # fmt: skip
            return int(k)
        d = float(np.max(np.linalg.norm(pts - x, axis=1)))
        m = max(2, math.ceil(d / (0.5 * self.h)))
        t = np.arange(1, m + 1) / m
        S = x[None, None, :] + t[None, :, None] * (pts[:, None, :] - x[None, None, :])
        ok = allowed[self.cells_of(S.reshape(-1, 2))].reshape(len(pts), m).all(axis=1)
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
        block = self._nbr[:, k]
        best = int(block[np.argmax(Vf[block])])
        return best if np.isfinite(Vf[best]) else None

    def basins(self, Vf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Steepest 8-neighbour ascent: the uphill neighbour and the maximum reached, per cell.

        ``Vf`` is −inf off the free cells, which are their own maxima (never used). Cells are
        ordered by ``(V, index)``: among equally high cells the one with the larger index is
        higher, so exact ties (symmetric scenes make them: mirror-image cells get the very
        same V) do not split a top into several one-cell basins.
        Compiled when Numba is there (``use_numba``); the NumPy code below is its reference.
        """
        if self.use_numba:
            from .graphkernels import nb_basins

            up = np.empty(Vf.size, dtype=np.int64)
            roots = np.empty(Vf.size, dtype=np.int64)
            nb_basins(np.ascontiguousarray(Vf, dtype=float), self.ny, self.nx, up, roots)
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

        Returns ``(value, inner, outer)`` arrays over the 4-neighbour edges from a cell of
        ``own`` (``inner``) to a cell of another basin (``outer``), with ``value`` the smallest
        V on the widest route through that edge: the lower of the edge's weight
        ``min(V_a, V_b)`` and of the widest (bottleneck) path on from the other basin to
        ``goal`` that does not come back through ``own``. On that path basins are joined by
        their pass, the highest edge between them. Edges that do not lead to ``goal`` are
        left out; the arrays are empty when none does.
        Compiled when ``use_numba``; the NumPy code below is its reference.
        """
        if self.use_numba:
            from .graphkernels import nb_exits

            return nb_exits(
                np.ascontiguousarray(Vf, dtype=float),
                np.ascontiguousarray(roots, dtype=np.int64),
                self.ny, self.nx, int(own), int(goal),
            )  # fmt: skip
        a, b = self._e4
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
        """Shortest 8-neighbour path of cells from ``start`` to ``goal`` within ``region``
        where ``V ≥ level``; None if there is none.

        Compiled when ``use_numba``: a path of the same length as the SciPy reference below,
        though not always the same one where several are equally short.
        """
        if self.use_numba:
            from .graphkernels import nb_geodesic

            path = nb_geodesic(
                np.ascontiguousarray(Vf, dtype=float),
                np.ascontiguousarray(region, dtype=bool),
                float(level), int(start), int(goal), self.ny, self.nx,
            )  # fmt: skip
            return path if path.size else None
        sel = region & (Vf >= level)
        sel[start] = sel[goal] = True
        ids = np.flatnonzero(sel)
        local = np.full(Vf.size, -1)
        local[ids] = np.arange(ids.size)
        a, b, w = self._e8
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
        """Cell ``k``'s centre moved to the vertex of the parabolas through its neighbours."""
        f, nx, ny = self.field, self.nx, self.ny
        j, i = divmod(int(k), nx)
        V = Vf.reshape(ny, nx)
        p = np.array([f.xc[i], f.yc[j]], dtype=float)
        c = V[j, i]
        for axis, lo, hi in (
            (0, V[j, i - 1] if i > 0 else -np.inf, V[j, i + 1] if i + 1 < nx else -np.inf),
            (1, V[j - 1, i] if j > 0 else -np.inf, V[j + 1, i] if j + 1 < ny else -np.inf),
        ):
            p[axis] += f.h * parabola_offset(lo, c, hi)
        return p


def lookahead_point(pts: np.ndarray, x: np.ndarray, radius: float) -> np.ndarray:
    """Where the polyline ``pts`` first leaves the circle of ``radius`` around ``x``.

    The polyline's end if it never does.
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
