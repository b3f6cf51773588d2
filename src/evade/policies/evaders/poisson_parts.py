"""The parts the Poisson evader is made of (docs/model.md §7), and its options.

- :class:`PoissonOptions`: every option, in one validated, frozen dataclass.
- :class:`PursuerSpeeds`: the one speed model (``current``, ``max``, ``seen``, ``closing``)
  that every part needing the pursuers' speeds asks.
- :class:`DiscModel`: the discs the field is solved for: the pursuers' own (plain), moved on
  by ``lead``, grown by ``reach`` into the regions they reach first.
- :class:`ExitFilter`: which ways out of the evader's basin it may take: ``race`` closes
  those the pursuers get to first, ``no_return`` narrows the way back.
- :class:`TrappedRule`: the step where the field shows no way out.

The tracker itself (targets, passes, routes, the step) is
:class:`~evade.policies.evaders.poisson.PoissonEvader`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ...core import validate
from ...core.compiled import HAVE_NUMBA, kernels
from ...core.errors import EvadeError
from ...core.numeric import TINY
from ..base import PolicyContext, State
from ..common import flee_nearest
from .basic import FleeEvader

__all__ = [
    "SPEED_MODELS",
    "DiscModel",
    "ExitFilter",
    "PoissonOptions",
    "PursuerSpeeds",
    "TrappedRule",
]

#: the pursuers' speeds a part may use: each one's speed over the last step, the speed
#: limit, the fastest each has been seen to move so far, and the part of its last velocity
#: toward the point the part is about (the evader for ``reach``, a way out for ``race``)
SPEED_MODELS = ("current", "max", "seen", "closing")
_MODES = ("equilibrium", "gradient")
_TRAPPED = ("nearest", "flee")
# the compiled kernel's mode for each speed model (graphkernels.nb_reach_discs)
_REACH_MODE = {"max": 0, "current": 1, "closing": 2, "seen": 3}
# options of the equilibrium mode only: a gradient follower with any of them set is refused
_TRACKING_ONLY = ("lookahead", "switch_margin", "pass_margin", "target_margin", "race",
                  "no_return")  # fmt: skip


def _choice(value, allowed, where: str, *, none: bool = False, what: str = "value"):
    if (none and value is None) or value in allowed:
        return value
    raise EvadeError(f"{where}: unknown {what} {value!r} (known: {', '.join(allowed)})")


@dataclass(frozen=True)
class PoissonOptions:
    """The Poisson evader's options, checked when made (each documented on
    :class:`~evade.policies.evaders.poisson.PoissonEvader`).

    Every option means the same in a planar and a 3-D world, or is refused in 3-D with a
    message (:meth:`check`). ``reach_speed`` and ``race_speed`` default to the one speed
    model ``speeds``; ``target_margin`` to the dimension's hysteresis of the target (see
    :meth:`target_hysteresis`).

    Examples
    --------
    >>> from evade.policies.evaders.poisson_parts import PoissonOptions
    >>> o = PoissonOptions(reach=0.25, speeds="seen")
    >>> o.reach_speeds, o.race_speeds, o.lookahead
    ('seen', 'seen', 4.0)
    >>> try:
    ...     PoissonOptions(mode="gradient", no_return=0.1)
    ... except Exception as e:
    ...     print(str(e)[:52])
    evader.no_return: used only in mode "equilibrium" (t
    """

    mode: str = "equilibrium"
    line_search: bool = True
    lookahead: float = 4.0
    switch_margin: float = 0.05
    pass_margin: float = 0.3
    target_margin: float | None = None
    tol: float | None = None
    angle_tol: float = 0.05
    equilibrium_tol: float = 0.05
    lead: float = 0.0
    reach: float = 0.0
    speeds: str = "current"
    reach_speed: str | None = None
    race: float = 0.0
    race_speed: str | None = None
    no_return: float = 0.0
    trapped: str = "nearest"

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        _choice(self.mode, _MODES, "evader.mode", what="mode")
        put("line_search", bool(self.line_search))
        for name in ("lookahead", "switch_margin", "pass_margin", "lead", "reach", "race",
                     "no_return"):  # fmt: skip
            put(name, validate.number(getattr(self, name), f"evader.{name}", nonnegative=True))
        if self.target_margin is not None:
            put("target_margin", validate.number(
                self.target_margin, "evader.target_margin", nonnegative=True))  # fmt: skip
        if self.lookahead < 1.0:
            raise EvadeError(f"evader.lookahead: must be at least 1 cell, got {self.lookahead!r}")
        if self.tol is not None:
            tol = validate.number(self.tol, "evader.tol", positive=True)
            if tol >= 1:
                raise EvadeError(f"evader.tol: must be below 1, got {self.tol!r}")
            if tol < 1e-12:
                raise EvadeError(
                    f"evader.tol: must be at least 1e-12 (the solver cannot reach less in "
                    f"double precision), got {self.tol!r}"
                )
            put("tol", tol)
        put("angle_tol", validate.number(self.angle_tol, "evader.angle_tol", positive=True))
        put("equilibrium_tol", validate.number(
            self.equilibrium_tol, "evader.equilibrium_tol", positive=True))  # fmt: skip
        _choice(self.speeds, SPEED_MODELS, "evader.speeds")
        _choice(self.reach_speed, SPEED_MODELS, "evader.reach_speed", none=True)
        _choice(self.race_speed, SPEED_MODELS, "evader.race_speed", none=True)
        _choice(self.trapped, _TRAPPED, "evader.trapped")
        if self.mode == "gradient":
            for f in fields(self):
                if f.name in _TRACKING_ONLY and getattr(self, f.name) != f.default:
                    raise EvadeError(
                        f'evader.{f.name}: used only in mode "equilibrium" (the gradient '
                        f"mode climbs ∇V); leave it at its default {f.default!r}"
                    )

    @property
    def reach_speeds(self) -> str:
        """The speed model ``reach`` grows the discs with (``reach_speed``, else ``speeds``)."""
        return self.speeds if self.reach_speed is None else self.reach_speed

    @property
    def race_speeds(self) -> str:
        """The speed model ``race`` times the pursuers with (``race_speed``, else
        ``speeds``)."""
        return self.speeds if self.race_speed is None else self.race_speed

    @property
    def needs_seen(self) -> bool:
        """Whether a part's speed model is ``"seen"`` (the evader then tracks the fastest
        speeds from step to step)."""
        return "seen" in (self.reach_speeds, self.race_speeds)

    def target_hysteresis(self, dim: int) -> float:
        """The fraction of the field's range by which another maximum must be higher than
        the target to replace it: ``target_margin``, or where it is None the dimension's
        default, ``switch_margin`` in the plane and ``pass_margin`` in space (a shell of
        balls does not cut the evader off from a maximum beyond it: docs/model.md §7)."""
        if self.target_margin is not None:
            return self.target_margin
        return self.pass_margin if dim == 3 else self.switch_margin

    def check(self, ctx: PolicyContext) -> PoissonOptions:
        """These options checked against the world and grid of ``ctx`` (returns them)."""
        dim = int(ctx.world.dim)
        grid_cells = int(ctx.field.cells) ** dim
        if self.lookahead > grid_cells:  # an ascent never visits a cell twice
            raise EvadeError(
                f"evader.lookahead: must be at most the grid's {grid_cells} cells, got "
                f"{self.lookahead!r}"
            )
        if self.lead * float(ctx.pursuer_speed) > float(ctx.world.size):
            raise EvadeError(
                f"evader.lead: {self.lead:g} s at the pursuers' speed {ctx.pursuer_speed:g} is "
                f"farther than the room's size {ctx.world.size:g}"
            )
        if dim == 3 and self.race > 0.0:
            raise EvadeError(
                f"evader.race: the race to a way out is planar only, got a {dim}-D world (in "
                "space the evader takes one route, not a way out of its basin)"
            )
        if dim == 3 and self.no_return > 0.0:
            raise EvadeError(
                f"evader.no_return: the way back into a basin is planar only, got a {dim}-D "
                "world (in space the evader takes one route, not a way out of its basin)"
            )
        return self

    def changed(self) -> dict:
        """The options that differ from the defaults (what a scenario file would state)."""
        return {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if getattr(self, f.name) != f.default
        }


class PursuerSpeeds:
    """The one speed model: each pursuer's speed as a part asks for it (:data:`SPEED_MODELS`).

    It remembers the fastest speed each pursuer has been seen to move (:meth:`observe`),
    which the ``"seen"`` model uses; the others read the state alone.
    """

    def __init__(self, ctx: PolicyContext):
        self.limit = float(ctx.pursuer_speed)
        self._seen = None

    def fastest(self, state: State) -> np.ndarray:
        """Each pursuer's fastest speed so far, this state's included (L,); changes nothing."""
        d = np.asarray(state.evader, dtype=float).size
        V = np.asarray(state.pursuer_velocities, dtype=float).reshape(-1, d)
        now = np.linalg.norm(V, axis=1)
        if self._seen is not None and self._seen.shape == now.shape:
            now = np.maximum(self._seen, now)
        return now

    def observe(self, state: State) -> np.ndarray:
        """Take ``state``'s speeds into the fastest seen; returns them."""
        self._seen = self.fastest(state)
        return self._seen

    @property
    def seen(self) -> np.ndarray | None:
        """The fastest speeds observed so far (None before the first observation)."""
        return self._seen

    def toward(self, model: str, state: State, points, *, seen=None) -> np.ndarray:
        """Each pursuer's speed toward each of ``points`` (m, d) under ``model``: (m, L).
        Only ``"closing"`` depends on the point (the part of the last velocity toward it, 0
        when moving away); ``seen`` (L,) replaces the fastest speeds observed."""
        d = np.asarray(state.evader, dtype=float).size
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, d)
        Y = np.asarray(points, dtype=float).reshape(-1, d)
        V = np.asarray(state.pursuer_velocities, dtype=float).reshape(-1, d)
        if model == "max":
            s = np.full(len(P), self.limit)
        elif model == "current":
            s = np.linalg.norm(V, axis=1)
        elif model == "seen":
            s = self._seen if seen is None else np.asarray(seen, dtype=float)
            if s is None:
                s = self.fastest(state)
        else:  # "closing"
            off = Y[:, None, :] - P[None, :, :]
            dist = np.linalg.norm(off, axis=2)
            with np.errstate(divide="ignore", invalid="ignore"):
                u = np.where(dist[..., None] > TINY, off / dist[..., None], 0.0)
            return np.maximum(np.sum(u * V[None, :, :], axis=2), 0.0)
        return np.broadcast_to(s, (len(Y), len(P)))


class DiscModel:
    """The pursuers' discs (balls in 3-D) the field is solved for: plain, led, grown.

    ``lead`` moves each centre on along its velocity, clipped to the free space and kept off
    the evader; ``reach`` grows each disc into the region its pursuer reaches first (an
    Apollonius disc, or ball), with the speeds of the speed model ``options.reach_speeds``.
    Both off: the pursuers' own discs of radius δ, the paper's field.
    """

    def __init__(self, ctx: PolicyContext, options: PoissonOptions, h: float):
        self.ctx = ctx
        self.lead = options.lead
        self.reach = options.reach
        self.model = options.reach_speeds
        self.h = float(h)

    @property
    def plain(self) -> bool:
        """Whether the discs are the pursuers' own."""
        return self.lead == 0.0 and self.reach == 0.0

    def discs(self, state: State, speeds: PursuerSpeeds, *, seen=None):
        """``(centres (L, d), radius)`` for ``state``: ``radius`` one number for plain or led
        discs, one per disc when grown. ``seen`` (L,) replaces the fastest speeds observed."""
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, x.size)
        if self.lead > 0.0 and len(P):
            P = self.led(state)
        radius = self.ctx.pursuer_radius
        if self.reach > 0.0 and len(P):
            if self.model == "seen" and seen is None:
                seen = speeds.fastest(state)
            P, radius = self.grown(x, P, state.pursuer_velocities, speeds=seen)
        return P, radius

    def led(self, state: State) -> np.ndarray:
        """Each pursuer moved on by ``lead`` seconds at its velocity, clipped to the free
        space along the way and kept ``δ + 2h`` off the evader; shape (L, d)."""
        d = np.asarray(state.evader, dtype=float).size
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, d)
        V = np.asarray(state.pursuer_velocities, dtype=float).reshape(-1, d)
        step = self.lead * V
        out = P.copy()
        world = self.ctx.world
        # samples a quarter cell apart along each segment: the first one out of the free space
        # or too near the evader stops it
        n = max(1, math.ceil(float(np.max(np.linalg.norm(step, axis=1))) / (0.25 * self.h)))
        ts = np.linspace(0.0, 1.0, n + 1)[1:]
        floor = np.maximum(world.signed_distance(P), 0.0)
        x = np.asarray(state.evader, dtype=float)
        gap = np.minimum(np.linalg.norm(P - x, axis=1), self.ctx.pursuer_radius + 2.0 * self.h)
        for i in range(len(P)):
            if not np.any(step[i]):
                continue
            pts = P[i] + ts[:, None] * step[i]
            bad = np.flatnonzero(
                (world.signed_distance(pts) > floor[i])
                | (np.linalg.norm(pts - x, axis=1) < gap[i])
            )
            m = len(ts) if bad.size == 0 else int(bad[0])
            if m > 0:
                out[i] = pts[m - 1]
        return out

    def grown(self, evader, pursuers, velocities=None, *, speeds=None, compiled=None):
        """Centres (L, d) and radii (L,) of the discs grown by ``reach``: ``velocities``
        (L, d), the pursuers' last ones (models ``current`` and ``closing``), ``speeds``
        (L,), their fastest so far (model ``seen``; None: the norms of ``velocities``).
        ``compiled``: the Numba kernel (None: when Numba is installed) or the NumPy code;
        the same numbers."""
        x = np.asarray(evader, dtype=float).reshape(-1)
        d = x.size
        P = np.asarray(pursuers, dtype=float).reshape(-1, d)
        ctx = self.ctx
        delta = float(ctx.pursuer_radius)
        V = np.zeros_like(P) if velocities is None else np.asarray(velocities, dtype=float)
        V = np.ascontiguousarray(V.reshape(-1, d))
        S = np.zeros(len(P))
        if self.model == "seen":
            S = np.linalg.norm(V, axis=1) if speeds is None else np.asarray(speeds, float)
            S = np.ascontiguousarray(S.reshape(-1))
        if HAVE_NUMBA if compiled is None else compiled:
            return kernels("evade.policies.evaders.graphkernels").nb_reach_discs(
                x, P, V, S, _REACH_MODE[self.model], float(ctx.pursuer_speed), self.reach,
                float(ctx.speed), 2.0 * ctx.world.size, delta, 2.0 * self.h,
            )  # fmt: skip
        off = P - x
        D = np.linalg.norm(off, axis=1)
        moving = D > TINY
        u = np.zeros_like(P)
        u[moving] = off[moving] / D[moving, None]  # from the evader through the pursuer
        if self.model == "max":
            speed = np.full(len(P), float(ctx.pursuer_speed))
        elif self.model == "current":
            speed = np.linalg.norm(V, axis=1)
        elif self.model == "seen":
            speed = S
        else:  # the closing speed: the part of its velocity toward the evader
            speed = np.maximum(-np.sum(V * u, axis=1), 0.0)
        k = self.reach * speed / float(ctx.speed)
        cap = 2.0 * ctx.world.size
        slow = k < 1.0
        rho = np.full(len(P), cap)
        rho[slow] = np.minimum(k[slow] * D[slow] / (1.0 - k[slow] ** 2), cap)
        # how far the disc reaches from the pursuer toward the evader: to the meeting point
        # (grown by δ), never nearer the evader than 2h, never short of the plain disc
        near = np.maximum(delta, np.minimum(delta + k * D / (1.0 + k), D - 2.0 * self.h))
        rho = np.where(moving, rho, 0.0)
        near = np.where(moving, near, delta)
        R = rho + delta
        return P + (R - near)[:, None] * u, R


class ExitFilter:
    """Which ways out of its basin the evader may take (the planar ways out, docs/model.md
    §7): ``race`` closes every way out some pursuer reaches first (speeds of the speed model
    ``options.race_speeds``), ``no_return`` makes the way back into the basin just left
    narrower. It remembers the basin left (by its maximum) from step to step."""

    def __init__(self, ctx: PolicyContext, options: PoissonOptions):
        self.ctx = ctx
        self.race = options.race
        self.model = options.race_speeds
        self.no_return = options.no_return
        self._prev = None  # the evader's position at the last step looked at
        self._left = None  # the maximum of the basin just left

    def race_open(self, state: State, evader, points, speeds: PursuerSpeeds) -> np.ndarray:
        """Whether the evader wins the race to each of ``points`` (m, d) against the
        pursuers of ``state``: (m,) of bool. Reads ``state`` and the speed model only."""
        ctx = self.ctx
        x = np.asarray(evader, dtype=float).reshape(-1)
        Y = np.asarray(points, dtype=float).reshape(-1, x.size)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, x.size)
        if len(P) == 0:
            return np.ones(len(Y), dtype=bool)
        te = np.linalg.norm(Y - x, axis=1) / float(ctx.speed)
        dp = np.linalg.norm(Y[:, None, :] - P[None, :, :], axis=2)
        gap = np.maximum(dp - float(ctx.capture_radius), 0.0)
        if self.model == "max":
            tp = np.min(gap, axis=1) / max(float(ctx.pursuer_speed), TINY)
        else:  # each pursuer at its own speed; at rest (or moving away): never
            sp = speeds.toward(self.model, state, Y)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(sp > TINY, gap / np.maximum(sp, TINY), np.inf)
            t = np.where(gap <= 0.0, 0.0, t)
            tp = np.min(t, axis=1)
        return tp >= self.race * te

    def basin_left(self, G, x: np.ndarray, Vf, roots, own: int) -> tuple[int, bool]:
        """``no_return``: ``(root cell of the basin just left or −1, crossed now)``. A
        crossing is seen when the cell of the evader's last position looked at is in another
        basin than its cell now; that basin is then remembered by its maximum, followed
        from step to step, until the evader crosses into another or the two merge."""
        crossed = False
        if self._prev is not None:
            kp = G.cell(self._prev)
            if np.isfinite(Vf[kp]) and int(roots[kp]) != own:
                self._left = G.centres[int(roots[kp])].copy()
                crossed = True
        self._prev = x.copy()
        if self._left is None:
            return -1, crossed
        kl = G.cell(self._left)
        if not np.isfinite(Vf[kl]) or int(roots[kl]) == own:
            self._left = None
            return -1, crossed
        back = int(roots[kl])
        self._left = G.centres[back].copy()
        return back, crossed


class TrappedRule:
    """The step where the field shows no way out (inside a disc, or every way out closed by
    ``race``): ``"nearest"``, straight away from the nearest pursuer at full speed;
    ``"flee"``, the heading of the ``flee`` evader with its defaults."""

    def __init__(self, ctx: PolicyContext, kind: str):
        self.ctx = ctx
        self.kind = kind
        self._flee = FleeEvader(ctx) if kind == "flee" else None

    def step(self, state: State) -> np.ndarray:
        if self._flee is not None:
            return self._flee.act(state)
        x = np.asarray(state.evader, dtype=float)
        return flee_nearest(
            x, np.asarray(state.pursuers, float).reshape(-1, x.size), self.ctx.speed
        )
