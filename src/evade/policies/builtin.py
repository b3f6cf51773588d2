"""Built-in evader and pursuer-team policies, registered by name (MODEL.md §6–§7).

Every policy is a class ``Policy(ctx, **options)`` with one method ``act(state)``: an evader
returns its velocity, shape (2,); a pursuer team returns one velocity per pursuer, shape
(L, 2). The simulator caps every velocity at the agent's maximum speed and keeps every move
out of the obstacles, so a policy only decides where it wants to go.

Evaders
-------
``poisson``
    Follows the equilibrium N(t) of the Poisson evasion field (paper eqs. 8–9, Fig. 7) along
    the widest path of the field (``mode="equilibrium"``), or climbs its gradient
    (``mode="gradient"``); a line search makes it settle at a maximum without chatter.
``harmonic``
    Descends the harmonic field of paper eq. 2 toward a fixed ``target``.
``random-walk``
    Independent uniform increments in x and y each step (paper Fig. 12).
``flee``
    Khatib-style artificial potential: repulsion from every pursuer and from nearby walls.
``straight``
    Constant velocity at a fixed ``heading``.

Pursuer teams
-------------
``pure-pursuit``
    Everybody heads straight at the evader.
``surround-block``
    The paper's cooperative surround-and-block law (eq. 10).
``voronoi``
    Voronoi-partition pursuit (Zhou et al., Automatica 2016).
"""

import heapq
import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ..core.errors import EvadeError
from ..fields import HarmonicField, PoissonField
from ..geometry import Circle, Polygon, Rectangle, World
from .base import PolicyContext, State
from .registry import register_evader, register_pursuer

__all__ = [
    "FleeEvader",
    "HarmonicEvader",
    "PoissonEvader",
    "PurePursuit",
    "RandomWalkEvader",
    "StraightEvader",
    "SurroundBlock",
    "VoronoiPursuit",
    "room_polygon",
    "voronoi_cell",
]

_TINY = 1e-12


def _unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` row-wise, zero where ``|v|`` vanishes."""
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > _TINY)


def _flee_nearest(x: np.ndarray, pursuers: np.ndarray, speed: float) -> np.ndarray:
    """Full speed straight away from the nearest pursuer (zero when there is none)."""
    if len(pursuers) == 0:
        return np.zeros(2)
    r = x - pursuers
    k = int(np.argmin(np.einsum("ij,ij->i", r, r)))
    return speed * _unit(r[k])


def _point_option(value, where: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=float).reshape(2)
    except (TypeError, ValueError):
        raise EvadeError(f"{where}: expected a point [x, y], got {value!r}") from None
    if not np.all(np.isfinite(p)):
        raise EvadeError(f"{where}: coordinates must be finite, got {value!r}")
    return p


def _nonnegative(value, where: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise EvadeError(f"{where}: expected a number, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise EvadeError(f"{where}: must be a non-negative number, got {value!r}")
    return v


def _line_search_step(sol, x: np.ndarray, d: np.ndarray, s: float, sign: float) -> float:
    """Step length along the unit heading ``d`` that stops at the extremum of ``sign·V``.

    ``D(s) = sign·∇V(x + s d)·d`` is the directional derivative along the heading. ``D(0) > 0``
    (the heading is the ascent direction of ``sign·V``); if ``D(s) < 0`` the extremum along the
    line lies within the step, and the secant root ``s·D(0)/(D(0) − D(s))`` is returned.
    """
    D0 = sign * float(sol.gradient(x)[0] @ d)
    if D0 <= 0.0:
        return 0.0
    x1 = x + s * d
    if not bool(sol.inside(x1)[0]):
        return s  # the simulator stops the move at the wall; beyond it V is extrapolated
    D1 = sign * float(sol.gradient(x1)[0] @ d)
    if D1 < 0.0:
        return s * D0 / (D0 - D1)
    return s


# --------------------------------------------------------------------------------------------
# evaders


@register_evader("poisson")
class PoissonEvader:
    r"""Follow the Poisson evasion field's equilibrium N(t) (paper Fig. 7), or climb ∇V.

    At every step the field of MODEL.md §2 is solved for the pursuers where they are now,

    .. math:: \nabla^2 V = -C \ \text{in}\ \Omega', \qquad
              \partial V/\partial n + qV = g \ \text{on}\ \partial\Omega',

    with :math:`\Omega'` the room minus the obstacles and the pursuer discs
    :math:`|x - x_{p_i}| < \delta` (``δ = pursuers.radius``). The field and its grid come from
    the scenario's ``[field]`` section and are set up once; each solve is warm-started from
    the previous one.

    ``mode="gradient"`` — pure ascent, :math:`\dot x = v_e\,\nabla V/|\nabla V|`. The step
    length :math:`s = v_e\,dt` is shortened near a maximum so that the evader does not
    overshoot and chatter: with :math:`D(\sigma) = \nabla V(x + \sigma d)\cdot d`, if
    :math:`D(s) < 0` the maximum of :math:`V` along the heading is inside the step and the
    step becomes the secant root :math:`s\,D(0)/(D(0) - D(s))`. Plain ascent stops at the
    *local* maximum of the basin it starts in, which may be a trap (inside a ring of
    pursuers, say) while the global maximum lies elsewhere.

    ``mode="equilibrium"`` (default) — track the global maximum N(t), the controller output
    of the paper's Fig. 7, along the path that stays as high in V as possible (the maximin
    or *widest* path: it maximises the smallest V along it, so it crosses the highest saddle,
    the widest gap between the pursuers, away from walls):

    1. The free cells (centre outside every obstacle and disc) are split into the basins of
       the local maxima of V by steepest ascent on the 8-neighbour grid.
    2. Target: the maximum tracked so far (the local maximum whose basin holds the last
       target's position; at the start N itself). It is replaced by N when N is higher by
       more than ``switch_margin·(max V − min V)`` over the free cells (hysteresis: two
       maxima of nearly equal height do not make the evader flip between them).
    3. If the evader's cell lies in the target's basin it climbs ∇V as in the gradient mode
       (with the secant step, so it settles at the maximum without chatter). Just past a
       pass, where the grid's basins and the continuous field's differ by a cell and ∇V may
       still point back, it follows the grid's steepest-ascent chain instead until ∇V agrees.
    4. Otherwise it leaves its basin through a pass on the maximin path to the target. The
       pass between two neighbouring basins is their highest common edge (4-neighbour,
       weight :math:`\min(V_a, V_b)`); a widest-path (bottleneck) search on the small graph
       of basins and passes rates every edge out of the evader's basin by the smallest V on
       the best route through it to the target. (Every maximin path of the cell grid
       crosses the same passes, since any cell climbs to its basin's maximum without going
       lower; this replaces a maximum spanning tree of the whole grid.) The evader takes the
       widest way out (ways within ``switch_margin`` of it count as equal, and the shortest
       of those is taken) and keeps it, followed as it moves with the pursuers, until
       another is wider by ``pass_margin·(max V − min V)`` or it closes.
    5. The path: the shortest 8-neighbour path of cells inside its basin from its cell to
       the pass that never goes below ``min(V(x), V(pass))``, continued through the pass and
       ``lookahead`` cells up the next basin. The evader heads at full speed for the
       farthest point of that path it sees along a straight segment over cells no lower than
       that level (so it moves at any angle, not along the grid's staircase).

    A path step that would end inside a pursuer's disc is halved (up to six times, then
    replaced by the gradient step). When the evader is not in the free region of the solve
    (inside a pursuer's disc) the field says nothing useful there, and it flees straight
    away from the nearest pursuer at full speed.

    Parameters
    ----------
    ctx : PolicyContext
    mode : {"equilibrium", "gradient"}, default "equilibrium"
        Track the global equilibrium N(t) along the maximin path, or climb ∇V only.
    line_search : bool, default True
        Shorten the gradient step at a maximum as above. ``False`` always moves at full speed
        (it chatters around the equilibrium, as a plain gradient follower does).
    lookahead : float, default 4.0
        In cells (≥ 1): how far the path goes on past the pass, the radius of the fallback
        look-ahead circle when no point of the path is in straight sight, and the distance
        from the target's maximum inside which the evader always climbs ∇V.
    switch_margin : float, default 0.05
        Hysteresis of the target: the fraction of the field's range ``max V − min V`` by which
        another maximum must be higher than the current target to replace it; also the
        tolerance within which two ways out count as equally wide.
    pass_margin : float, default 0.3
        Hysteresis of the way out: the fraction of the range by which another pass must be
        wider (on its best route to the target) than the one taken to replace it. The
        pursuers close the gap the evader runs for, so a small margin makes it turn back and
        forth inside the ring.

    Attributes
    ----------
    solution : FieldSolution or None
        The last field solved.
    equilibrium : ndarray (2,) or None
        Its global maximum, the paper's emergent equilibrium N(t).
    target : ndarray (2,) or None
        The maximum being tracked (equilibrium mode; it is N(t) unless the hysteresis keeps
        a maximum of nearly equal height).
    path : ndarray (m, 2) or None
        Cell centres of the last path followed toward a pass (None when the evader climbed
        ∇V in the target's basin).
    """

    _MODES = ("equilibrium", "gradient")

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        mode: str = "equilibrium",
        line_search: bool = True,
        lookahead: float = 4.0,
        switch_margin: float = 0.05,
        pass_margin: float = 0.3,
    ):
        if mode not in self._MODES:
            raise EvadeError(
                f"evader.mode: unknown mode {mode!r} (known: {', '.join(self._MODES)})"
            )
        self.ctx = ctx
        self.mode = mode
        self.line_search = bool(line_search)
        self.lookahead = _nonnegative(lookahead, "evader.lookahead")
        if self.lookahead < 1.0:
            raise EvadeError(f"evader.lookahead: must be at least 1 cell, got {lookahead!r}")
        self.switch_margin = _nonnegative(switch_margin, "evader.switch_margin")
        self.pass_margin = _nonnegative(pass_margin, "evader.pass_margin")
        self.field = PoissonField.from_config(ctx.world, ctx.field)
        self.solution = None
        self.equilibrium = None
        self.target = None
        self.path = None
        self._pass = None  # the pass the evader is heading for
        # a pass moves by about a step of the pursuers' per step: look for it that far
        self._keep_radius = max(3.0 * self.field.h, 3.0 * (ctx.speed + ctx.pursuer_speed) * ctx.dt)
        self._grid = None if mode == "gradient" else _CellGraph(self.field)

    def act(self, state: State) -> np.ndarray:
        ctx = self.ctx
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        sol = self.field.solve(pursuers=P, radius=ctx.pursuer_radius, x0=self.solution)
        self.solution = sol
        self.equilibrium = np.asarray(sol.equilibrium(), dtype=float)
        self.path = None
        if not bool(sol.inside(x)[0]):
            return _flee_nearest(x, P, ctx.speed)
        if self.mode == "equilibrium":
            v = self._track(sol, x)
            if v is not None:
                return v
        return self._ascent(sol, x)

    def _ascent(self, sol, x: np.ndarray) -> np.ndarray:
        """The gradient mode's step: up ∇V, secant-shortened at the maximum."""
        ctx = self.ctx
        g = sol.gradient(x)[0]
        if np.linalg.norm(g) <= _TINY:
            return np.zeros(2)
        d = _unit(g)
        s = ctx.speed * ctx.dt
        if self.line_search:
            s = _line_search_step(sol, x, d, s, sign=1.0)
        return (s / ctx.dt) * d

    def _track(self, sol, x: np.ndarray) -> np.ndarray | None:
        """The equilibrium mode's step, or None to take the gradient step instead."""
        G = self._grid
        free = getattr(sol, "_free_centre", None)
        if free is None:  # pragma: no cover - a FieldSolution without the mask
            free = sol.active & sol.inside(G.centres).reshape(sol.active.shape)
        if not np.any(free):
            return None
        Vf = np.where(free, sol.V, -np.inf).ravel()
        up, roots = G.basins(Vf)
        e = G.evader_cell(x, Vf)
        if e is None:
            return None
        top = int(np.argmax(Vf))
        cur = top
        if self.target is not None:
            k = G.cell(self.target)
            if np.isfinite(Vf[k]):
                cur = int(roots[k])
        span = Vf[top] - float(np.min(Vf[np.isfinite(Vf)]))
        if cur != top and Vf[top] - Vf[cur] > self.switch_margin * span:
            cur = top
        self.target = self.equilibrium.copy() if cur == top else G.refine_max(Vf, cur)
        own = int(roots[e])
        radius = self.lookahead * G.h
        if own == cur:
            # in the target's basin: climb ∇V, unless ∇V still points back over the pass
            # just crossed (the grid's basins and the continuous field's differ by a cell
            # there): then follow the grid's steepest-ascent chain, until near the maximum
            self._pass = None
            if np.linalg.norm(G.centres[cur] - x) <= radius:
                return None
            chain = G.ascent(up, e, math.ceil(self.lookahead) + 1)
            aim = _lookahead_point(G.centres[chain], x, radius)
            d = _unit(aim - x)
            if float(sol.gradient(x)[0] @ d) >= 0.0:
                return None
            self.path = G.centres[chain]
            return self._safe_step(sol, x, d)
        value, inner, outer = G.exits(Vf, roots, own, cur)
        if value.size == 0:
            return None
        widest = float(np.max(value))
        k = -1
        if self._pass is not None:
            # keep the pass taken so far unless the widest is wider by the margin
            near = np.flatnonzero(
                np.linalg.norm(G.centres[inner] - self._pass, axis=1) <= self._keep_radius
            )
            if near.size:
                kk = int(near[np.argmax(value[near])])
                if value[kk] >= widest - self.pass_margin * span:
                    k = kk
        if k < 0:
            # a new pass: the widest, near-ties (within switch_margin) by the shortest way
            good = np.flatnonzero(value >= widest - self.switch_margin * span)
            mid = 0.5 * (G.centres[inner[good]] + G.centres[outer[good]])
            length = np.linalg.norm(mid - x, axis=1) + np.linalg.norm(mid - self.target, axis=1)
            k = int(good[np.argmin(length)])
        s_in, s_out = int(inner[k]), int(outer[k])
        self._pass = 0.5 * (G.centres[s_in] + G.centres[s_out])
        cells = G.geodesic(Vf, roots == own, e, s_in, min(Vf[e], Vf[s_in]))
        if cells is None:
            return None
        pts = G.centres[
            np.concatenate([cells, G.ascent(up, s_out, math.ceil(self.lookahead) + 1)])
        ]
        self.path = pts
        # head for the farthest point of the path in straight sight, i.e. with the segment
        # to it in cells no lower than the path's level (any-angle: no grid staircase)
        level = min(Vf[e], Vf[s_in], Vf[s_out])
        k = G.farthest_visible(pts, x, Vf >= level)
        aim = pts[k] if k > 0 else _lookahead_point(pts, x, radius)
        return self._safe_step(sol, x, _unit(aim - x))

    def _safe_step(self, sol, x: np.ndarray, d: np.ndarray) -> np.ndarray | None:
        """Full speed along ``d``, the step halved while it would end in a pursuer's disc."""
        ctx = self.ctx
        if np.linalg.norm(d) <= _TINY:
            return None
        s = ctx.speed * ctx.dt
        for _ in range(7):
            if bool(np.all(sol.inside(np.array([x + 0.5 * s * d, x + s * d])))):
                return (s / ctx.dt) * d
            s *= 0.5
        return None


class _CellGraph:
    """The field grid as a graph of cells (numbered row by row) for the equilibrium mode."""

    _OFFSETS = ((0, 0), (-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))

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
        f = self.field
        i = int(np.clip(math.floor((p[0] - f.origin[0]) / f.h), 0, self.nx - 1))
        j = int(np.clip(math.floor((p[1] - f.origin[1]) / f.h), 0, self.ny - 1))
        return j * self.nx + i

    def cells_of(self, P: np.ndarray) -> np.ndarray:
        """Row-major indices of the cells holding the points ``P`` (n, 2)."""
        f = self.field
        i = np.clip(np.floor((P[:, 0] - f.origin[0]) / f.h).astype(int), 0, self.nx - 1)
        j = np.clip(np.floor((P[:, 1] - f.origin[1]) / f.h).astype(int), 0, self.ny - 1)
        return j * self.nx + i

    def farthest_visible(self, pts: np.ndarray, x: np.ndarray, allowed: np.ndarray) -> int:
        """The last index k with the segment from ``x`` to ``pts[k]`` in ``allowed`` cells.

        The segments are sampled every half cell; 0 if no point but the first is in sight.
        """
        d = float(np.max(np.linalg.norm(pts - x, axis=1)))
        m = max(2, math.ceil(d / (0.5 * self.h)))
        t = np.arange(1, m + 1) / m
        S = x[None, None, :] + t[None, :, None] * (pts[:, None, :] - x[None, None, :])
        ok = allowed[self.cells_of(S.reshape(-1, 2))].reshape(len(pts), m).all(axis=1)
        seen = np.flatnonzero(ok)
        return int(seen[-1]) if seen.size else 0

    @staticmethod
    def ascent(up: np.ndarray, start: int, n: int) -> np.ndarray:
        """``start`` and up to ``n`` cells of steepest ascent after it."""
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

        ``Vf`` is −inf off the free cells, which are their own maxima (never used). Ties go to
        the first of (itself, neighbours) in a fixed order, so plateaus end somewhere.
        """
        k = np.argmax(Vf[self._nbr], axis=0)  # 0 (itself) at a maximum
        up = self._nbr[k, np.arange(Vf.size)]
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
        """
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
        where ``V ≥ level``; None if there is none."""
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
            den = lo - 2.0 * c + hi
            if np.isfinite(den) and den < 0:
                p[axis] += f.h * float(np.clip(0.5 * (lo - hi) / den, -0.5, 0.5))
        return p


def _lookahead_point(pts: np.ndarray, x: np.ndarray, radius: float) -> np.ndarray:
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


@register_evader("harmonic")
class HarmonicEvader:
    r"""Descend the harmonic field of paper eq. 2 toward a fixed target.

    .. math:: \nabla^2 V = 0,\quad V = 1 \ \text{on walls, obstacles and pursuer circles},
              \quad V = 0 \ \text{at the target};\qquad \dot x = -v_e\,\nabla V/|\nabla V|.

    The field is re-solved each step for the current pursuers. The step is shortened near
    the target (the same secant line search as ``poisson``) and the evader stops on it. Inside a
    pursuer's disc it flees straight away from the nearest pursuer.

    Parameters
    ----------
    ctx : PolicyContext
    target : tuple of float (x, y)
        Where to go (required).
    """

    def __init__(self, ctx: PolicyContext, *, target: tuple[float, float] | None = None):
        if target is None:
            raise EvadeError("evader.target: the harmonic evader needs a target [x, y]")
        self.ctx = ctx
        self.target = _point_option(target, "evader.target")
        if not bool(ctx.world.contains(self.target)[0]):
            raise EvadeError(
                f"evader.target: {tuple(self.target.tolist())} is not in the free space"
            )
        self.field = HarmonicField(ctx.world, cells=ctx.field.cells)
        self.solution = None

    def act(self, state: State) -> np.ndarray:
        ctx = self.ctx
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        s = ctx.speed * ctx.dt
        to_target = self.target - x
        dist = float(np.linalg.norm(to_target))
        if dist <= max(s, 2.0 * self.field.h):
            # on the target disc the field is flat: step onto the target
            return to_target / max(ctx.dt, dist / ctx.speed) if dist > 0 else np.zeros(2)
        sol = self.field.solve(pursuers=P, radius=ctx.pursuer_radius, target=self.target)
        self.solution = sol
        if not bool(sol.inside(x)[0]):
            return _flee_nearest(x, P, ctx.speed)
        g = sol.gradient(x)[0]
        if np.linalg.norm(g) <= _TINY:
            return np.zeros(2)
        d = -_unit(g)
        s = _line_search_step(sol, x, d, s, sign=-1.0)
        return (s / ctx.dt) * d


@register_evader("random-walk")
class RandomWalkEvader:
    r"""Random walk (paper Fig. 12): independent uniform increments in x and y each step.

    .. math:: \dot x = (u_1, u_2), \qquad u_k \sim U(-a, a)\ \text{i.i.d.},
              \qquad a = v_e/\sqrt 2,

    so each step moves by :math:`\dot x\,dt` and :math:`|\dot x| \le v_e`: the speed cap is
    never hit and the increments stay exactly uniform. The draws use ``ctx.rng`` only, so a
    run is fixed by the scenario's seed.

    Parameters
    ----------
    ctx : PolicyContext
    """

    def __init__(self, ctx: PolicyContext):
        self.ctx = ctx
        self.amplitude = ctx.speed / math.sqrt(2.0)

    def act(self, state: State) -> np.ndarray:
        a = self.amplitude
        return self.ctx.rng.uniform(-a, a, size=2)


@register_evader("flee")
class FleeEvader:
    r"""Khatib-style artificial potential field: run from every pursuer and from the walls.

    .. math:: F = \sum_i \frac{x - x_{p_i}}{|x - x_{p_i}|^3}
              \;-\; w\,\Big(\frac1d - \frac1{d_0}\Big)\frac{n(x)}{d^2}\,[d < d_0],
              \qquad \dot x = v_e\,F/|F|,

    the first sum being unit vectors away from each pursuer weighted by :math:`1/D_i^2`, and
    the second Khatib's FIRAS obstacle term with :math:`d = -\phi(x)` the distance to the
    nearest wall or obstacle (``world.signed_distance``), :math:`n` the unit normal pointing
    out of the free space (``world.normal``) and :math:`d_0` the influence distance. It has
    local minima in clutter (MODEL.md §7): where :math:`F = 0` the evader stands still.

    Parameters
    ----------
    ctx : PolicyContext
    influence : float, default 1.0
        :math:`d_0`, the distance within which walls and obstacles repel (0 switches it off).
    wall_gain : float, default 1.0
        :math:`w`, the weight of the wall term relative to the pursuers'.
    """

    def __init__(self, ctx: PolicyContext, *, influence: float = 1.0, wall_gain: float = 1.0):
        self.ctx = ctx
        self.influence = _nonnegative(influence, "evader.influence")
        self.wall_gain = _nonnegative(wall_gain, "evader.wall_gain")

    def act(self, state: State) -> np.ndarray:
        ctx = self.ctx
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        F = np.zeros(2)
        if len(P):
            r = x - P
            d = np.linalg.norm(r, axis=1)
            ok = d > _TINY
            F += np.sum(r[ok] / d[ok, None] ** 3, axis=0)
        d0 = self.influence
        if d0 > 0 and self.wall_gain > 0:
            d = max(-float(ctx.world.signed_distance(x)[0]), 1e-9 * ctx.world.size)
            if d < d0:
                n = ctx.world.normal(x)[0]
                F -= self.wall_gain * (1.0 / d - 1.0 / d0) / d**2 * n
        if np.linalg.norm(F) <= _TINY:
            return np.zeros(2) if len(P) == 0 else _flee_nearest(x, P, ctx.speed)
        return ctx.speed * _unit(F)


@register_evader("straight")
class StraightEvader:
    r"""Constant velocity :math:`v_e(\cos\psi, \sin\psi)` at the heading ψ.

    Useful to test pursuit against the closed form of MODEL.md §8. At a wall the simulator
    makes it slide along it.

    Parameters
    ----------
    ctx : PolicyContext
    heading : float, default 0.0
        ψ in degrees, counter-clockwise from the +x axis.
    """

    def __init__(self, ctx: PolicyContext, *, heading: float = 0.0):
        self.ctx = ctx
        try:
            self.heading = float(heading)
        except (TypeError, ValueError):
            raise EvadeError(f"evader.heading: expected degrees, got {heading!r}") from None
        if not math.isfinite(self.heading):
            raise EvadeError(f"evader.heading: must be finite, got {heading!r}")
        psi = math.radians(self.heading)
        self.velocity = ctx.speed * np.array([math.cos(psi), math.sin(psi)])

    def act(self, state: State) -> np.ndarray:
        return self.velocity.copy()


# --------------------------------------------------------------------------------------------
# pursuer teams


@register_pursuer("pure-pursuit")
class PurePursuit:
    r"""Pure pursuit: :math:`\dot x_{p_i} = v_p\,(x - x_{p_i})/|x - x_{p_i}|`.

    Parameters
    ----------
    ctx : PolicyContext
    """

    def __init__(self, ctx: PolicyContext):
        self.ctx = ctx

    def act(self, state: State) -> np.ndarray:
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        return self.ctx.speed * _unit(np.asarray(state.evader, dtype=float) - P)


@register_pursuer("surround-block")
class SurroundBlock:
    r"""Cooperative surround and block (paper eq. 10, MODEL.md §6).

    In the polar frame centred on the evader, pursuer *i* at distance :math:`\rho_i` and angle
    :math:`\theta_i` (unit vectors :math:`e_{r,i}` away from the evader and
    :math:`e_{t,i}` toward increasing :math:`\theta_i`) moves by

    .. math:: \dot\rho_i = -c, \qquad
              \dot\theta_i = k\,\mathrm{sgn}(\dot x\cdot e_{t,i}),

    i.e. with the velocity relative to the evader
    :math:`w_i = -c\,e_{r,i} + \rho_i k\,\mathrm{sgn}(\dot x\cdot e_{t,i})\,e_{t,i}`. Since
    :math:`\dot x\cdot e_{t,i} = |\dot x|\sin(\varphi - \theta_i)`, with φ the evader's heading,
    every pursuer slides round the ring toward the side the evader runs to, and the ring
    closes. :math:`\dot x` is the evader's velocity over the last step (``state``). In
    discrete time the turn is limited so as not to pass the heading within one step,
    :math:`|\dot\theta_i| = \min(k, |\varphi - \theta_i|/dt)`, and sgn is 0 for
    :math:`|\sin(\varphi - \theta_i)| \le 10^{-9}` (so a pursuer dead ahead or behind stays
    there instead of chattering across the heading). With
    ``feedforward`` the pursuer adds :math:`\dot x` so that :math:`w_i` is its velocity in the
    evader's frame; the sum is scaled down to the pursuer's maximum speed :math:`v_p` if it
    exceeds it.

    Parameters
    ----------
    ctx : PolicyContext
    closing_speed : float, optional
        c, the radial closing speed (default: half the pursuer speed).
    turn_rate : float, default 0.5
        k, the angular speed round the evader in rad/s.
    feedforward : bool, default False
        Add the evader's last velocity to every pursuer's, so that eq. 10 holds in the
        evader's moving frame. Off by default, as MODEL.md §6 composes only the radial and
        tangential parts; with it on and equal speeds the ring ahead of a running evader
        closes at ``c`` whatever the evader does.
    """

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        closing_speed: float | None = None,
        turn_rate: float = 0.5,
        feedforward: bool = False,
    ):
        self.ctx = ctx
        self.closing_speed = (
            0.5 * ctx.speed
            if closing_speed is None
            else _nonnegative(closing_speed, "pursuers.closing_speed")
        )
        self.turn_rate = _nonnegative(turn_rate, "pursuers.turn_rate")
        self.feedforward = bool(feedforward)

    def act(self, state: State) -> np.ndarray:
        x = np.asarray(state.evader, dtype=float)
        xdot = np.asarray(state.evader_velocity, dtype=float).reshape(2)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        r = P - x
        rho = np.linalg.norm(r, axis=1)
        er = _unit(r)
        et = np.column_stack([-er[:, 1], er[:, 0]])
        speed_e = float(np.linalg.norm(xdot))
        sin_gap = et @ xdot  # |ẋ| sin(φ − θ_i)
        cos_gap = er @ xdot  # |ẋ| cos(φ − θ_i)
        side = np.where(np.abs(sin_gap) > 1e-9 * speed_e, np.sign(sin_gap), 0.0)
        # the discrete sgn: never turn past the heading within one step
        gap = np.abs(np.arctan2(sin_gap, cos_gap))
        omega = np.minimum(self.turn_rate, gap / self.ctx.dt)
        W = -self.closing_speed * er + (rho * omega * side)[:, None] * et
        if self.feedforward:
            W = W + xdot
        return _cap(W, self.ctx.speed)


def _cap(V: np.ndarray, vmax: float) -> np.ndarray:
    n = np.linalg.norm(V, axis=1, keepdims=True)
    scale = np.minimum(1.0, np.divide(vmax, n, out=np.ones_like(n), where=n > vmax))
    return V * scale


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
        if float(nrm @ nrm) <= _TINY:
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


@register_pursuer("voronoi")
class VoronoiPursuit:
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
        self.ctx = ctx
        self.min_edge = _nonnegative(min_edge, "pursuers.min_edge") * ctx.world.size
        if int(circle_sides) != circle_sides or circle_sides < 8:
            raise EvadeError(
                f"pursuers.circle_sides: must be an integer ≥ 8, got {circle_sides!r}"
            )
        self.room = room_polygon(ctx.world, int(circle_sides))
        self.targets = None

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
        return self.ctx.speed * _unit(T - P)
