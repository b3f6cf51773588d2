"""Pursuer teams that head for the evader: pure pursuit, and the paper's surround-and-block."""

from __future__ import annotations

import math

import numpy as np

from ...core import validate
from ...core.errors import EvadeError
from ...core.numeric import TINY
from ..base import PolicyBase, PolicyContext, State

__all__ = ["GeodesicPurePursuit", "GeodesicSurroundBlock", "PurePursuit", "SurroundBlock"]


class PurePursuit(PolicyBase):
    r"""Pure pursuit: :math:`\dot x_{p_i} = v_p\,(x - x_{p_i})/|x - x_{p_i}|`.

    With ``metric = "geodesic"`` each pursuer follows the shortest free path to the evader
    instead (:mod:`evade.geometry.geodesic`: a Dijkstra search over the free cells from the
    evader's cell, once per step at most, pulled taut): at full speed toward the first
    corner of its path, straight at the evader when it sees it.

    Parameters
    ----------
    ctx : PolicyContext
    metric : {"euclidean", "geodesic"}, default "euclidean"
        Head straight for the evader, or along the shortest path in the free space.
    geodesic_cells : int, optional
        Cells along the room's longest side of the geodesic grid (default: the field's
        ``cells``, or 64 without one; at most 48 in 3-D). A grid whose estimated memory
        exceeds the memory bound (docs/bounds.md) is refused.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import FieldConfig, PolicyContext, Rectangle, State, World
    >>> from evade.policies.pursuers.basic import PurePursuit
    >>> world = World(obstacles=[Rectangle((4.0, 0.0), (6.0, 8.0))])
    >>> ctx = PolicyContext(world=world, speed=1.0, dt=0.05, rng=np.random.default_rng(0),
    ...                     field=FieldConfig(cells=40), pursuer_radius=0.5,
    ...                     capture_radius=0.15, evader_speed=1.0, pursuer_speed=1.0,
    ...                     team_size=1)
    >>> s = State(t=0.0, step=0, evader=np.array([8.0, 1.0]), evader_velocity=np.zeros(2),
    ...           pursuers=np.array([[2.0, 1.0]]), pursuer_velocities=np.zeros((1, 2)))
    >>> PurePursuit(ctx).act(s).round(2).tolist()  # into the wall
    [[1.0, 0.0]]
    >>> v = PurePursuit(ctx, metric="geodesic").act(s)  # up, round the wall's end
    >>> bool(v[0, 1] > 0.9), round(float(np.linalg.norm(v)), 6)
    (True, 1.0)
    """

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        metric: str = "euclidean",
        geodesic_cells: int | None = None,
    ):
        self.ctx = ctx
        self.metric = check_metric(metric)
        self.geodesic_cells = geodesic_grid_cells(ctx, geodesic_cells)
        self._grid = None  # built on the first geodesic step

    def act(self, state: State) -> np.ndarray:
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, self.ctx.world.dim)
        if self.metric == "geodesic":
            return self._act_geodesic(P, np.asarray(state.evader, dtype=float))
        r = np.asarray(state.evader, dtype=float) - P
        return self.ctx.speed * _unit(r, _row_norms(r)[:, None])

    @classmethod
    def act_batch(cls, teams, X: np.ndarray, V: np.ndarray) -> np.ndarray | None:
        """The velocities of many teams at once, (B, L, d), from every episode's positions
        and velocities ``X``, ``V`` (B, L + 1, d; the evader in row 0): each row the value
        :meth:`act` gives, to the bit. None (act one by one) unless every team is Euclidean.
        """
        if any(t.metric != "euclidean" for t in teams):
            return None
        speed = np.array([t.ctx.speed for t in teams], dtype=float)[:, None, None]
        R = X[:, :1, :] - X[:, 1:, :]
        n = np.sqrt(np.add.reduce(R * R, axis=2))[..., None]
        return speed * np.divide(R, n, out=np.zeros_like(R), where=n > TINY)

    def _act_geodesic(self, P: np.ndarray, x: np.ndarray) -> np.ndarray:
        if self._grid is None:
            from ...geometry.geodesic import GeodesicGrid

            self._grid = GeodesicGrid(self.ctx.world, cells=self.geodesic_cells)
        field = self._grid.field(x)
        targets = np.stack([field.waypoint(p) for p in P])
        r = targets - P
        return self.ctx.speed * _unit(r, _row_norms(r)[:, None])


class SurroundBlock(PolicyBase):
    r"""Cooperative surround and block (paper eq. 10, docs/model.md §6).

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
        evader's moving frame. Off by default, as docs/model.md §6 composes only the radial and
        tangential parts; with it on and equal speeds the ring ahead of a running evader
        closes at ``c`` whatever the evader does.
    metric : {"euclidean", "geodesic"}, default "euclidean"
        The closing part :math:`-c\,e_{r,i}` along the straight line to the evader, or
        :math:`c\,u_i` along the shortest free path to it, :math:`u_i` the unit vector toward
        the first corner of the pursuer's path (:mod:`evade.geometry.geodesic`, as
        ``pure-pursuit`` with ``metric = "geodesic"``; :math:`u_i = -e_{r,i}` in sight of the
        evader), so that the pursuers close in round the obstacles. The tangential
        (blocking) part is the same in both.
    geodesic_cells : int, optional
        Cells along the room's longest side of the geodesic grid (default: the field's
        ``cells``, or 64 without one; at most 48 in 3-D).

    Examples
    --------
    >>> import numpy as np
    >>> from evade import FieldConfig, PolicyContext, Rectangle, State, World
    >>> from evade.policies.pursuers.basic import SurroundBlock
    >>> world = World(obstacles=[Rectangle((4.9, 0.0), (5.1, 8.0))])
    >>> ctx = PolicyContext(world=world, speed=1.0, dt=0.05, rng=np.random.default_rng(0),
    ...                     field=FieldConfig(cells=40), pursuer_radius=0.5,
    ...                     capture_radius=0.15, evader_speed=1.0, pursuer_speed=1.0,
    ...                     team_size=1)
    >>> s = State(t=0.0, step=0, evader=np.array([8.0, 1.0]), evader_velocity=np.zeros(2),
    ...           pursuers=np.array([[2.0, 1.0]]), pursuer_velocities=np.zeros((1, 2)))
    >>> (SurroundBlock(ctx).act(s) + 0.0).round(2).tolist()  # closes in at c = 0.5, into the wall
    [[0.5, 0.0]]
    >>> v = SurroundBlock(ctx, metric="geodesic").act(s)  # up, round the wall's end
    >>> bool(v[0, 1] > 0.45), round(float(np.linalg.norm(v)), 6)
    (True, 0.5)
    """

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        closing_speed: float | None = None,
        turn_rate: float = 0.5,
        feedforward: bool = False,
        metric: str = "euclidean",
        geodesic_cells: int | None = None,
    ):
        self.ctx = ctx
        self.metric = check_metric(metric)
        self.geodesic_cells = geodesic_grid_cells(ctx, geodesic_cells)
        self._grid = None  # built on the first geodesic step
        self.closing_speed = (
            0.5 * ctx.speed
            if closing_speed is None
            else validate.number(closing_speed, "pursuers.closing_speed", nonnegative=True)
        )
        self.turn_rate = validate.number(turn_rate, "pursuers.turn_rate", nonnegative=True)
        self.feedforward = bool(feedforward)

    def act(self, state: State) -> np.ndarray:
        if self.ctx.world.dim == 3:
            return self._act_3d(state)
        xdot, rho, er = _polar(state, 2)
        et = np.empty_like(er)  # (−e_r,y, e_r,x), C-ordered as np.column_stack makes it
        et[:, 0] = -er[:, 1]
        et[:, 1] = er[:, 0]
        v = xdot.ravel(order="K")
        speed_e = math.sqrt(v.dot(v))  # np.linalg.norm's own formula for a vector
        sin_gap = et @ xdot  # |ẋ| sin(φ − θ_i)
        cos_gap = er @ xdot  # |ẋ| cos(φ − θ_i)
        side = np.where(np.abs(sin_gap) > 1e-9 * speed_e, np.sign(sin_gap), 0.0)
        # the discrete sgn: never turn past the heading within one step
        gap = np.abs(np.arctan2(sin_gap, cos_gap))
        omega = np.minimum(self.turn_rate, gap / self.ctx.dt)
        W = -self.closing_speed * self._closing(state, er) + (rho * omega * side)[:, None] * et
        if self.feedforward:
            W = W + xdot
        return _cap_speed(W, self.ctx.speed)

    def _act_3d(self, state: State) -> np.ndarray:
        r"""Eq. 10 on the sphere round the evader: close in along :math:`e_{r,i}` and turn
        toward the evader's heading, along the tangential part of its velocity,
        :math:`e_{t,i} = \dot x_t/|\dot x_t|` with :math:`\dot x_t = \dot x - (\dot x\cdot
        e_{r,i})e_{r,i}` (in the plane the two span; in 2-D this is
        :math:`\mathrm{sgn}(\dot x\cdot e_t)\,e_t`), at the rate
        :math:`\min(k, \gamma_i/dt)` with γ the angle from :math:`e_{r,i}` to the heading."""
        xdot, rho, er = _polar(state, 3)
        along = er @ xdot
        xt = xdot[None, :] - along[:, None] * er
        nt = _row_norms(xt)
        speed_e = float(np.linalg.norm(xdot))
        et = np.where((nt > 1e-9 * speed_e)[:, None], _unit(xt, nt[:, None]), 0.0)
        gap = np.arctan2(nt, along)
        omega = np.minimum(self.turn_rate, gap / self.ctx.dt)
        W = -self.closing_speed * self._closing(state, er) + (rho * omega)[:, None] * et
        if self.feedforward:
            W = W + xdot
        return _cap_speed(W, self.ctx.speed)

    def _closing(self, state: State, er: np.ndarray) -> np.ndarray:
        """The unit vectors the closing part runs against: ``e_r`` (Euclidean), or minus the
        direction to each pursuer's next corner of its shortest free path to the evader."""
        if self.metric != "geodesic":
            return er
        if self._grid is None:
            from ...geometry.geodesic import GeodesicGrid

            self._grid = GeodesicGrid(self.ctx.world, cells=self.geodesic_cells)
        d = self.ctx.world.dim
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, d)
        field = self._grid.field(np.asarray(state.evader, dtype=float).reshape(d))
        r = P - np.stack([field.waypoint(p) for p in P]).reshape(-1, d)
        return _unit(r, _row_norms(r)[:, None])


METRICS = ("euclidean", "geodesic")


def check_metric(metric) -> str:
    """``metric`` if it is one of :data:`METRICS`, else one clear line (``pursuers.metric``)."""
    if metric not in METRICS:
        raise EvadeError(
            f"pursuers.metric: unknown metric {metric!r} (known: {', '.join(METRICS)})"
        )
    return metric


def geodesic_grid_cells(ctx: PolicyContext, cells: int | None) -> int:
    """The geodesic grid's cells: ``cells`` checked, or by default the field's ``cells`` (64
    without a field), at most 48 in 3-D."""
    if cells is None:
        base = int(ctx.field.cells) if getattr(ctx, "field", None) is not None else 64
        return base if ctx.world.dim == 2 else min(base, 48)
    n = validate.integer(cells, "pursuers.geodesic_cells", minimum=2)
    d = ctx.world.dim
    # the grid's graph and its searches: about 550 bytes a cell measured in 2-D, 1500 in 3-D
    validate.check_memory(
        float(min(n, 10**30)) ** d * (1024 if d == 2 else 2048),
        "pursuers.geodesic_cells",
        f"a geodesic grid of {validate.show(n)}^{d} cells",
    )
    return n


def _polar(state: State, d: int):
    """The evader's velocity, and each pursuer's distance and unit vector from the evader."""
    x = np.asarray(state.evader, dtype=float)
    xdot = np.asarray(state.evader_velocity, dtype=float).reshape(d)
    r = np.asarray(state.pursuers, dtype=float).reshape(-1, d) - x
    rho = _row_norms(r)
    return xdot, rho, _unit(r, rho[:, None])


# The helpers below give the values of np.linalg.norm(·, axis=1), core.numeric.unit and
# core.numeric.cap_speed to the bit (the same operations), with fewer calls.


def _row_norms(V: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(V, axis=1)``: the square roots of the rows' sums of squares."""
    return np.sqrt(np.add.reduce(V * V, axis=1))


def _unit(V: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``unit(V)`` given the rows' norms ``n`` as a column: zero where ``n <= TINY``."""
    return np.divide(V, n, out=np.zeros_like(V), where=n > TINY)


def _cap_speed(W: np.ndarray, vmax: float) -> np.ndarray:
    """``cap_speed(W, vmax)`` of a new (L, 2) array (``W`` itself when no row is over)."""
    n = np.sqrt(np.add.reduce(W * W, axis=-1, keepdims=True))
    over = n > vmax
    if not over.any():
        return W  # W * 1.0 has the same values
    return W * np.divide(vmax, n, out=np.ones_like(n), where=over)


# -- the geodesic teams under their own names (a tournament names teams, not options) -----


class GeodesicPurePursuit(PurePursuit):
    """``pure-pursuit`` with ``metric = "geodesic"`` by default: the tournament's
    ``pure-pursuit-geodesic`` (options as :class:`PurePursuit`'s)."""

    def __init__(self, ctx: PolicyContext, *, metric: str = "geodesic",
                 geodesic_cells: int | None = None):  # fmt: skip
        super().__init__(ctx, metric=metric, geodesic_cells=geodesic_cells)


class GeodesicSurroundBlock(SurroundBlock):
    """``surround-block`` with ``metric = "geodesic"`` by default: the tournament's
    ``surround-block-geodesic`` (options as :class:`SurroundBlock`'s)."""

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        closing_speed: float | None = None,
        turn_rate: float = 0.5,
        feedforward: bool = False,
        metric: str = "geodesic",
        geodesic_cells: int | None = None,
    ):
        super().__init__(ctx, closing_speed=closing_speed, turn_rate=turn_rate,
                         feedforward=feedforward, metric=metric,
                         geodesic_cells=geodesic_cells)  # fmt: skip
