"""Built-in evader and pursuer-team policies, registered by name (MODEL.md §6–§7).

Every policy is a class ``Policy(ctx, **options)`` with one method ``act(state)``: an evader
returns its velocity, shape (2,); a pursuer team returns one velocity per pursuer, shape
(L, 2). The simulator caps every velocity at the agent's maximum speed and keeps every move
out of the obstacles, so a policy only decides where it wants to go.

Evaders
-------
``poisson``
    Climbs the gradient of the Poisson evasion field (paper eqs. 8–9), with a line search so
    that it settles at the field's equilibrium instead of chattering around it.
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

import math

import numpy as np

from ._errors import EvadeError
from ._field import HarmonicField, PoissonField
from ._geometry import Circle, Polygon, Rectangle, World
from ._registry import PolicyContext, State, register_evader, register_pursuer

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
    r"""Climb the Poisson evasion field: :math:`\dot x = v_e\,\nabla V/|\nabla V|`.

    At every step the field of MODEL.md §2 is solved for the pursuers where they are now,

    .. math:: \nabla^2 V = -C \ \text{in}\ \Omega', \qquad
              \partial V/\partial n + qV = g \ \text{on}\ \partial\Omega',

    with :math:`\Omega'` the room minus the obstacles and the pursuer discs
    :math:`|x - x_{p_i}| < \delta` (``δ = pursuers.radius``). The field and its grid come from
    the scenario's ``[field]`` section and are set up once; each solve is warm-started from
    the previous one.

    The heading is :math:`d = \nabla V/|\nabla V|` and the step length :math:`s = v_e\,dt`,
    shortened near the equilibrium so that the evader does not overshoot and chatter: with
    :math:`D(\sigma) = \nabla V(x + \sigma d)\cdot d`, if :math:`D(s) < 0` the maximum of
    :math:`V` along the heading is inside the step and the step becomes the secant root
    :math:`s\,D(0)/(D(0) - D(s))`. The velocity is :math:`(s/dt)\,d`.

    When the evader is not in the free region of the solve (inside a pursuer's disc) the
    field says nothing useful there, and the evader flees straight away from the nearest
    pursuer at full speed.

    Parameters
    ----------
    ctx : PolicyContext
    line_search : bool, default True
        Shorten the step at the equilibrium as above. ``False`` always moves at full speed
        (it chatters around the equilibrium, as a plain gradient follower does).

    Attributes
    ----------
    solution : FieldSolution or None
        The last field solved.
    equilibrium : ndarray (2,) or None
        Its maximum, the paper's emergent equilibrium N(t).
    """

    def __init__(self, ctx: PolicyContext, *, line_search: bool = True):
        self.ctx = ctx
        self.line_search = bool(line_search)
        self.field = PoissonField.from_config(ctx.world, ctx.field)
        self.solution = None
        self.equilibrium = None

    def act(self, state: State) -> np.ndarray:
        ctx = self.ctx
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, 2)
        sol = self.field.solve(pursuers=P, radius=ctx.pursuer_radius, x0=self.solution)
        self.solution = sol
        self.equilibrium = np.asarray(sol.equilibrium(), dtype=float)
        if not bool(sol.inside(x)[0]):
            return _flee_nearest(x, P, ctx.speed)
        g = sol.gradient(x)[0]
        if np.linalg.norm(g) <= _TINY:
            return np.zeros(2)
        d = _unit(g)
        s = ctx.speed * ctx.dt
        if self.line_search:
            s = _line_search_step(sol, x, d, s, sign=1.0)
        return (s / ctx.dt) * d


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
    feedforward : bool, default True
        Add the evader's last velocity to every pursuer's.
    """

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        closing_speed: float | None = None,
        turn_rate: float = 0.5,
        feedforward: bool = True,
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
