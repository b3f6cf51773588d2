"""The Poisson evader: follows the evasion field's equilibrium N(t), or climbs ∇V."""

from __future__ import annotations

import inspect
import math
from types import MappingProxyType

import numpy as np

from ...core import validate
from ...core.compiled import HAVE_NUMBA, kernels
from ...core.errors import EvadeError
from ...core.numeric import TINY, unit
from ...fields import Accuracy, PoissonField
from ..base import PolicyBase, PolicyContext, State
from ..common import flee_nearest, line_search_step
from .basic import FleeEvader
from .cellgraph import CellGraph, lookahead_point

__all__ = ["STRONG_OPTIONS", "STRONG_REACH", "PoissonEvader", "StrongPoissonEvader"]

#: the ``reach`` chosen on the held-out scenes (docs/model.md §7): the strongest setting
#: there; not the default, which keeps the control loop's speed (the paper's plain field)
STRONG_REACH = 0.25

#: the strongest setting on the held-out scenes (docs/model.md §7), as evader options:
#: discs grown by :data:`STRONG_REACH` at the pursuers' current speeds, and the flee
#: evader's heading where the field shows no way out (``[evader]`` keys of a scenario)
STRONG_OPTIONS = MappingProxyType(
    {"reach": STRONG_REACH, "reach_speed": "current", "trapped": "flee"}
)

# the compiled kernel's mode for each ``reach_speed`` (graphkernels.nb_reach_discs)
_REACH_MODE = {"max": 0, "current": 1, "closing": 2, "seen": 1}  # "seen": speeds as |V|


class PoissonEvader(PolicyBase):
    r"""Follow the Poisson evasion field's equilibrium N(t) (paper Fig. 7), or climb ∇V.

    At every step the field of docs/model.md §2 is solved for the pursuers where they are now,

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
       the local maxima of V by steepest ascent over all neighbours of a cell (8 in the
       plane, 26 in a 3-D world).
    2. Target: the maximum tracked so far (the local maximum whose basin holds the last
       target's position; at the start N itself). It is replaced by N when N is higher by
       more than ``switch_margin·(max V − min V)`` over the free cells (hysteresis: two
       maxima of nearly equal height do not make the evader flip between them).
    3. If the evader's cell lies in the target's basin it climbs ∇V as in the gradient mode
       (with the secant step, so it settles at the maximum without chatter). Just past a
       pass, where the grid's basins and the continuous field's differ by a cell and ∇V may
       still point back, it follows the grid's steepest-ascent chain instead until ∇V agrees.
    4. Otherwise it leaves its basin through a pass on the maximin path to the target. The
       pass between two neighbouring basins is their highest common edge (between face
       neighbours: 4 per cell in the plane, 6 in space; weight :math:`\min(V_a, V_b)`); a
       widest-path (bottleneck) search on the small graph of basins and passes rates every
       edge out of the evader's basin by the smallest V on the best route through it to the
       target. (Every maximin path of the cell grid crosses the same passes, since any cell
       climbs to its basin's maximum without going lower; this replaces a maximum spanning
       tree of the whole grid.) The evader takes the widest way out (ways within
       ``switch_margin`` of it count as equal, and the shortest of those is taken) and keeps
       it, followed as it moves with the pursuers, until another is wider by
       ``pass_margin·(max V − min V)`` or it closes.
    5. The path: the shortest path of cells (steps to any neighbour, of length 1, √2 or
       √3) inside its basin from its cell to the pass that never goes below
       ``min(V(x), V(pass))``, continued through the pass and ``lookahead`` cells up the
       next basin. The evader heads at full speed for the farthest point of that path it
       sees along a straight segment over cells no lower than that level (so it moves at any
       angle, not along the grid's staircase).
    6. In a 3-D world the boundary of a basin is a surface, not a chain of isolated passes,
       and a shell of pursuer balls does not separate space as a ring of discs separates
       the plane: round an evader inside such a shell the boundary is nearly level (its
       best pass slides across it from step to step), the basin past a pass can wrap round
       the inner one with its maximum on the far side, and a maximum on the far side is
       reached straight back through the shell. So in 3-D, steps 3-5 become one route:
       the shortest path of cells from the evader's cell to the target's maximum over the
       cells no lower than ``w − switch_margin·(max V − min V)``, ``w = min(V(x), widest
       way out)`` the widest any path from the evader can be (every such path is as wide
       within the tie tolerance), avoiding the cells that a pursuer's ball touches (a
       straight segment between free cell centres can cut a ball). The route headed for
       is kept while it stays above ``w − pass_margin·(max V − min V)`` and is at most
       ``lookahead`` cells longer than the new one, and the target is replaced by N only
       when N is higher by ``pass_margin`` (not ``switch_margin``) of the range. The
       planar steps 3-5 apply where no such route is there.

    Both modes work in 2-D and 3-D worlds: the cell graph (:class:`.cellgraph.CellGraph`)
    takes the dimension from the field's grid, and in 3-D the pursuer discs are balls.

    A path step that would end inside a pursuer's disc is halved (up to six times, then
    replaced by the gradient step). When the evader is not in the free region of the solve
    (inside a pursuer's disc) the field says nothing useful there, and it flees straight
    away from the nearest pursuer at full speed (or as ``trapped`` says).

    Parameters
    ----------
    ctx : PolicyContext
    mode : {"equilibrium", "gradient"}, default "equilibrium"
        Track the global equilibrium N(t) along the maximin path, or climb ∇V only.
    line_search : bool, default True
        Shorten the gradient step at a maximum as above. ``False`` always moves at full speed
        (it chatters around the equilibrium, as a plain gradient follower does).
    lookahead : float, default 4.0
        In cells (≥ 1, at most the grid's cells): how far the path goes on past the pass,
        the radius of the fallback look-ahead circle when no point of the path is in
        straight sight, and the distance from the target's maximum inside which the evader
        always climbs ∇V.
    switch_margin : float, default 0.05
        Hysteresis of the target: the fraction of the field's range ``max V − min V`` by which
        another maximum must be higher than the current target to replace it; also the
        tolerance within which two ways out count as equally wide.
    pass_margin : float, default 0.3
        Hysteresis of the way out: the fraction of the range by which another pass must be
        wider (on its best route to the target) than the one taken to replace it. The
        pursuers close the gap the evader runs for, so a small margin makes it turn back and
        forth inside the ring.
    tol : float or None, default None
        How each step's solve stops. None: the accuracy rule (:class:`~evade.Accuracy`,
        docs/model.md §4): as soon as the direction of ∇V at the evader is within
        ``angle_tol`` degrees and N within ``equilibrium_tol`` cells (estimated errors). A
        number (from 1e-12 up to 1): at that relative residual instead (1e-8 is evade 0.1's
        rule).
    angle_tol, equilibrium_tol : float, default 0.05
        The accuracy rule's bounds (degrees, cells), ten times inside what the benchmarks
        check against the direct solve (0.5°, one cell).
    lead : float, default 0.0
        In seconds (≥ 0, at most the time the pursuers take to cross the room at full speed):
        solve the field for the pursuers where they will be ``lead``
        seconds ahead, :math:`x_{p_i} + \text{lead}\,\dot x_{p_i}` with the velocities of
        the state (``state.pursuer_velocities``, the last step's), instead of where they are.
        Each extrapolated centre is clipped to the free space along its segment from the
        pursuer: it stops (to a quarter cell) where the segment first leaves the free space
        (signed distance above 0, or above the pursuer's own where that is positive), so a
        pursuer running at a wall keeps its disc on this side of it. It also stops where
        its disc would come nearer the evader than ``δ + 2h`` (h the field's cell; or than
        the pursuer is now, if nearer), so the lead never puts the evader inside a disc.
        The evader's own escape when it is inside a disc (``flee_nearest``) still runs from
        the pursuers' real positions. 0 (the default) is the plain field, step for step the
        same.
    reach : float, default 0.0
        (≥ 0; planar worlds.) Grow each pursuer's disc into the region that pursuer reaches
        before the evader, as if it were ``reach`` times as fast as it is: with :math:`k =
        \text{reach}\cdot s_i/v_e` (:math:`s_i` the pursuer's speed, see ``reach_speed``)
        and :math:`D = |x_{p_i} - x|`, the points it reaches first form the Apollonius disc
        :math:`|y - x_{p_i}| < k\,|y - x|`, of radius :math:`\rho = kD/(1-k^2)`, centred
        :math:`k\rho` behind the pursuer (on its far side from the evader), whose near edge
        is the meeting point :math:`kD/(1+k)` from the pursuer. The field is solved with
        that disc grown by δ (so that it holds the pursuer's own disc): radius :math:`\rho
        + \delta`, :math:`\rho` capped at twice the room's size (at :math:`k = 1` the
        region reached first is the half-plane beyond the Voronoi bisector; beyond 1 the
        capped disc, its edge still at the meeting point, stands in for it). Its near side
        is kept at least ``2h`` from the evader (or where the plain disc's is, if that is
        nearer), so the evader is inside a grown disc only where it is inside the plain
        one. ``reach = 1`` makes the free region about the evader's dominance region less δ
        (its Voronoi cell at equal speeds); smaller values shrink the discs toward the
        plain ones. The escape step inside a disc is unchanged. 0 (the default) is the
        paper's plain field, step for step. The strongest setting on eleven held-out scenes
        (docs/model.md §7, :data:`STRONG_OPTIONS`) is ``reach = 0.25`` with ``reach_speed =
        "current"`` (:data:`STRONG_REACH`) and ``trapped = "flee"``: there, with 20 seeds,
        it lowered the captures from 304 to 184 of 880 and the cells where the evader did
        worse than ``flee`` from 8 to 0 of 44 (the grown discs alone: 221 and 5). It is
        not the default because it costs the control loop: the grown discs change with the
        pursuers' speeds, so a step's field moves more and its warm start is worse (two
        multigrid iterations instead of one at 1024², and about 9 % slower environment
        steps against pursuers that change speed every step).
    reach_speed : {"current", "max", "closing", "seen"}, default "current"
        The speed :math:`s_i` in ``reach``: each pursuer's speed over the last step
        (``state.pursuer_velocities``), the pursuers' speed limit (``pursuers.speed``), the
        part of its last velocity toward the evader (0 when it moves away), or the fastest
        it has been seen to move so far this episode (:meth:`fastest_seen`). A pursuer at
        rest keeps its plain disc with ``"current"`` and ``"closing"``; with ``"seen"`` one
        that came at full speed and now waits (at a doorway, say) keeps the disc of its
        full speed, while a team that has only ever moved slowly keeps small discs.
        ``"max"`` is the pessimistic bound: with it a ring that closes slowly (the
        README's, at 0.15 of the evader's speed, with a limit equal to the evader's) grows
        discs that shut every gap, and the evader is caught in it.
    race : float, default 0.0
        (≥ 0; planar worlds, equilibrium mode.) Leave the basin only by a way out the evader
        wins the race to: a way out (the midpoint :math:`y` of its edge, step 4) is closed
        when some pursuer could get within the capture radius :math:`r_c` of it before the
        evader gets there, with the pursuers' time scaled by ``race``,

        .. math:: \min_i\,\frac{|y - x_{p_i}| - r_c}{s_p} \;<\;
                  \text{race}\cdot\frac{|y - x|}{v_e}

        (:math:`s_p` = ``pursuers.speed``, straight-line distances: the pursuers' real
        positions, whatever ``lead`` or ``reach`` do to the field's discs). The widest way
        out is then chosen among the open ones; when every way out is closed the evader is
        trapped for now and flees the nearest pursuer at full speed (as the ``flee`` evader
        does), which puts off the capture, instead of running into a gap that closes before
        it gets there (in a ring of pursuers the dash for a gap is caught sooner than the
        evader that stays in the middle). Climbing ∇V in its own basin instead is no
        better: that basin's maximum may lie past a gap. ``race = 1``: the
        way out must be reached first; smaller values let the evader try gaps it would lose
        by a little, since the pursuers need not head for the gap. 0 (the default) is the
        plain rule, step for step the same.
    race_speed : {"max", "current", "seen"}, default "max"
        The pursuers' speed :math:`s_p` in ``race``: the speed limit (``pursuers.speed``),
        the pessimistic bound, each pursuer's own speed over the last step
        (``state.pursuer_velocities``; a pursuer at rest closes no way out), or the fastest
        each has been seen to move so far (:meth:`fastest_seen`; one waiting at rest after
        running still closes the ways out near it). The limit
        closes every gap a team *could* reach first, even one whose pursuers move slowly
        (the ring of the README's demo closes at 0.15 of the evader's speed, so ``"max"``
        keeps the evader inside it); ``"current"`` races the pursuers as they move.
    trapped : {"nearest", "flee"}, default "nearest"
        What the evader does where the field shows no way out: inside a pursuer's disc
        (grown discs by ``reach`` included), and when ``race`` closes every way out of its
        basin. ``"nearest"``: straight away from the nearest pursuer at full speed.
        ``"flee"``: the heading of the ``flee`` evader
        (:class:`~evade.policies.evaders.basic.FleeEvader` with its defaults: away from
        every pursuer, weighted by the inverse square of the distance, and from the walls),
        which in a closing ring keeps it near the middle, where the capture comes last (the
        nearest-pursuer step runs it from one pursuer toward the others).
    no_return : float, default 0.0
        (≥ 0; equilibrium mode, the planar ways out of step 4.) Hysteresis on the basin: once
        the evader has crossed from one basin into another, a way out back into the basin
        just left counts as narrower by ``no_return·(max V − min V)`` when the ways out are
        compared (also in the keep rule of step 4), and the pass kept on the way in is
        dropped at the crossing (seen from the new basin it is the way back). Without it, two
        near-tie ways out on either side of a pass make the evader flip across that pass at
        full speed: past it, the pass just crossed is the kept one and, among near ties, the
        shortest (the evader stands on it), so it goes back, and from there again. The basin
        left is remembered by its maximum (followed from step to step) until the evader
        crosses into another basin or that one merges with its own; ways into the target's
        basin are never penalised. 0 (the default) is the plain rule, step for step the same.

    Attributes
    ----------
    solution : FieldSolution or None
        The last field solved.
    discs : tuple or None
        ``(centres, radius)`` the last field was solved for: the pursuers' discs as the
        options made them (``lead`` moves the centres, ``reach`` grows them: then ``radius``
        holds one radius per disc), so that ``field.solve(*discs)`` solves the same system.
    equilibrium : ndarray (2,) or (3,), or None
        Its global maximum, the paper's emergent equilibrium N(t).
    target : ndarray (2,) or (3,), or None
        The maximum being tracked (equilibrium mode; it is N(t) unless the hysteresis keeps
        a maximum of nearly equal height).
    path : ndarray (m, 2) or (m, 3), or None
        Cell centres of the last path followed toward a pass (None when the evader climbed
        ∇V in the target's basin).
    """

    _MODES = ("equilibrium", "gradient")
    _REACH_SPEEDS = ("current", "max", "closing", "seen")
    _RACE_SPEEDS = ("max", "current", "seen")
    _TRAPPED = ("nearest", "flee")

    def __init__(
        self,
        ctx: PolicyContext,
        *,
        mode: str = "equilibrium",
        line_search: bool = True,
        lookahead: float = 4.0,
        switch_margin: float = 0.05,
        pass_margin: float = 0.3,
        tol: float | None = None,
        angle_tol: float = 0.05,
        equilibrium_tol: float = 0.05,
        lead: float = 0.0,
        reach: float = 0.0,
        reach_speed: str = "current",
        race: float = 0.0,
        race_speed: str = "max",
        no_return: float = 0.0,
        trapped: str = "nearest",
    ):
        if mode not in self._MODES:
            raise EvadeError(
                f"evader.mode: unknown mode {mode!r} (known: {', '.join(self._MODES)})"
            )
        self.ctx = ctx
        self.mode = mode
        self.line_search = bool(line_search)
        self.lookahead = validate.number(lookahead, "evader.lookahead", nonnegative=True)
        if self.lookahead < 1.0:
            raise EvadeError(f"evader.lookahead: must be at least 1 cell, got {lookahead!r}")
        grid_cells = int(ctx.field.cells) ** int(ctx.world.dim)
        if self.lookahead > grid_cells:  # an ascent never visits a cell twice
            raise EvadeError(
                f"evader.lookahead: must be at most the grid's {grid_cells} cells, got "
                f"{lookahead!r}"
            )
        self.switch_margin = validate.number(
            switch_margin, "evader.switch_margin", nonnegative=True
        )
        self.pass_margin = validate.number(pass_margin, "evader.pass_margin", nonnegative=True)
        self.tol = None if tol is None else validate.number(tol, "evader.tol", positive=True)
        if self.tol is not None and self.tol >= 1:
            raise EvadeError(f"evader.tol: must be below 1, got {tol!r}")
        if self.tol is not None and self.tol < 1e-12:
            raise EvadeError(
                f"evader.tol: must be at least 1e-12 (the solver cannot reach less in double "
                f"precision), got {tol!r}"
            )
        self.accuracy = Accuracy(
            angle=validate.number(angle_tol, "evader.angle_tol", positive=True),
            equilibrium=validate.number(equilibrium_tol, "evader.equilibrium_tol", positive=True),
        )
        self.lead = validate.number(lead, "evader.lead", nonnegative=True)
        if self.lead * float(ctx.pursuer_speed) > float(ctx.world.size):
            raise EvadeError(
                f"evader.lead: {self.lead:g} s at the pursuers' speed {ctx.pursuer_speed:g} is "
                f"farther than the room's size {ctx.world.size:g}"
            )
        self.reach = validate.number(reach, "evader.reach", nonnegative=True)
        if reach_speed not in self._REACH_SPEEDS:
            raise EvadeError(
                f"evader.reach_speed: unknown value {reach_speed!r} "
                f"(known: {', '.join(self._REACH_SPEEDS)})"
            )
        self.reach_speed = reach_speed
        if self.reach > 0.0 and ctx.world.dim != 2:
            raise EvadeError(
                f"evader.reach: grown discs are planar only, got a {ctx.world.dim}-D world"
            )
        self.race = validate.number(race, "evader.race", nonnegative=True)
        if self.race > 0.0 and ctx.world.dim != 2:
            raise EvadeError(
                f"evader.race: the race to a way out is planar only, got a {ctx.world.dim}-D world"
            )
        if race_speed not in self._RACE_SPEEDS:
            raise EvadeError(
                f"evader.race_speed: unknown value {race_speed!r} "
                f"(known: {', '.join(self._RACE_SPEEDS)})"
            )
        self.race_speed = race_speed
        self.no_return = validate.number(no_return, "evader.no_return", nonnegative=True)
        if trapped not in self._TRAPPED:
            raise EvadeError(
                f"evader.trapped: unknown value {trapped!r} (known: {', '.join(self._TRAPPED)})"
            )
        self.trapped = trapped
        # ``trapped="flee"``: the flee evader's heading, with its defaults
        self._flee = FleeEvader(ctx) if trapped == "flee" else None
        self._state = None  # the state of this step: the pursuers' real positions and
        # velocities (``race``, the trapped step), whatever the discs are
        self._seen = None  # each pursuer's fastest speed so far ("seen" speeds)
        # the walls' set-up shared with every other evader of this world and grid
        self.field = PoissonField.shared(ctx.world, ctx.field)
        self.solution = None
        self.discs = None
        self.equilibrium = None
        self.target = None
        self.path = None
        self._pass = None  # the pass the evader is heading for
        self._aim = None  # 3-D: the point of the route headed for
        self._P = None  # the pursuers' positions at this step
        self._span = 0.0  # max V − min V over the free cells at this step
        self._prev = None  # ``no_return``: the evader's position at the last step tracked
        self._left = None  # ``no_return``: the maximum of the basin just left
        # a pass moves by about a step of the pursuers' per step: look for it that far
        self._keep_radius = max(3.0 * self.field.h, 3.0 * (ctx.speed + ctx.pursuer_speed) * ctx.dt)
        self._grid = None if mode == "gradient" else CellGraph(self.field)
        # the free space's component the evader is in, (label, cells), the last one found;
        # and the cells of this step's (None: the walls leave one component)
        self._component = None
        self._one_component = None
        self._within = None

    def info(self) -> dict:
        """``equilibrium`` (N(t)), ``target``, ``path`` (None where not computed), ``solution``."""
        return {
            "equilibrium": self.equilibrium,
            "target": self.target,
            "path": self.path,
            "solution": self.solution,
        }

    def discs_for(self, state: State, *, seen=None) -> tuple[np.ndarray, float | np.ndarray]:
        """The pursuers' discs the field is solved for in ``state``: ``(centres, radius)``,
        moved by ``lead`` and grown by ``reach`` (then one radius per disc); the pursuers'
        own discs when both are off. ``field.solve(*discs_for(state))`` is the field this
        evader acts on (the plots draw it). ``seen`` (L,): the pursuers' fastest speeds so
        far, for ``reach_speed="seen"``; None: :meth:`fastest_seen` of ``state``."""
        x = np.asarray(state.evader, dtype=float)
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, x.size)
        if self.lead > 0.0 and len(P):
            P = self.led_pursuers(state)
        radius = self.ctx.pursuer_radius
        if self.reach > 0.0 and len(P):
            if self.reach_speed == "seen" and seen is None:
                seen = self.fastest_seen(state)
            P, radius = self.reach_discs(x, P, state.pursuer_velocities, speeds=seen)
        return P, radius

    def fastest_seen(self, state: State) -> np.ndarray:
        """Each pursuer's fastest speed seen so far this episode, this state's included: the
        largest norm of its velocity over the states :meth:`act` was given and ``state``
        (``state.pursuer_velocities``); shape (L,). The ``"seen"`` speed of ``reach_speed``
        and ``race_speed``."""
        d = np.asarray(state.evader, dtype=float).size
        V = np.asarray(state.pursuer_velocities, dtype=float).reshape(-1, d)
        now = np.linalg.norm(V, axis=1)
        if self._seen is not None and self._seen.shape == now.shape:
            now = np.maximum(self._seen, now)
        return now

    def act(self, state: State) -> np.ndarray:
        x = np.asarray(state.evader, dtype=float)
        if self.reach_speed == "seen" or self.race_speed == "seen":
            self._seen = self.fastest_seen(state)
        P, radius = self.discs_for(state, seen=self._seen)
        if self.tol is None:
            sol = self.field.solve(
                pursuers=P, radius=radius, x0=self.solution, tol=1e-8,
                accuracy=self.accuracy, points=x[None, :],
            )  # fmt: skip
        else:
            sol = self.field.solve(pursuers=P, radius=radius, x0=self.solution, tol=self.tol)
        self.solution = sol
        self.discs = (P, radius)
        self._P = P
        self._state = state
        self._within = self._reachable(x)
        self.equilibrium = np.asarray(sol.equilibrium(within=self._within), dtype=float)
        self.path = None
        if not bool(sol.inside(x)[0]):
            return self._trapped_step(state)
        if self.mode == "equilibrium":
            v = self._track(sol, x)
            if v is not None:
                return v
        return self._ascent(sol, x)

    def led_pursuers(self, state: State) -> np.ndarray:
        """The disc centres the field is solved for with ``lead > 0``: each pursuer moved on
        by ``lead`` seconds at its velocity, clipped to the free space along the way (see the
        class's ``lead``); shape (L, d)."""
        d = np.asarray(state.evader, dtype=float).size
        P = np.asarray(state.pursuers, dtype=float).reshape(-1, d)
        V = np.asarray(state.pursuer_velocities, dtype=float).reshape(-1, d)
        step = self.lead * V
        out = P.copy()
        world = self.ctx.world
        # samples a quarter cell apart along each segment: the first one out of the free space
        # or too near the evader stops it
        n = max(1, math.ceil(float(np.max(np.linalg.norm(step, axis=1))) / (0.25 * self.field.h)))
        ts = np.linspace(0.0, 1.0, n + 1)[1:]
        floor = np.maximum(world.signed_distance(P), 0.0)
        x = np.asarray(state.evader, dtype=float)
        gap = np.minimum(
            np.linalg.norm(P - x, axis=1), self.ctx.pursuer_radius + 2.0 * self.field.h
        )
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

    def reach_discs(
        self, evader, pursuers, velocities=None, *, speeds=None, compiled: bool | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The discs the field is solved for with ``reach > 0``: centres (L, 2) and radii
        (L,), each pursuer's disc grown into the region it reaches first (see the class's
        ``reach`` and ``reach_speed``; ``velocities`` (L, 2), the pursuers' last ones, are
        used with ``reach_speed="current"`` and ``"closing"``, ``speeds`` (L,), their fastest
        so far, with ``"seen"``: None takes the norms of ``velocities``). ``compiled``: the
        Numba kernel (None: when Numba is installed) or the NumPy code; the same numbers."""
        x = np.asarray(evader, dtype=float).reshape(2)
        P = np.asarray(pursuers, dtype=float).reshape(-1, 2)
        ctx = self.ctx
        delta = float(ctx.pursuer_radius)
        if self.reach_speed == "seen":
            if speeds is None:
                V = np.zeros_like(P) if velocities is None else np.asarray(velocities, float)
                speeds = np.linalg.norm(V.reshape(-1, 2), axis=1)
            # the speeds as velocities along x: "current" then takes their norms
            velocities = np.column_stack([np.asarray(speeds, dtype=float).reshape(-1),
                                          np.zeros(len(P))])  # fmt: skip
        if HAVE_NUMBA if compiled is None else compiled:
            V = np.zeros_like(P) if velocities is None else np.asarray(velocities, dtype=float)
            return kernels("evade.policies.evaders.graphkernels").nb_reach_discs(
                x, P, np.ascontiguousarray(V.reshape(-1, 2)), _REACH_MODE[self.reach_speed],
                float(ctx.pursuer_speed), self.reach, float(ctx.speed),
                2.0 * ctx.world.size, delta, 2.0 * self.field.h,
            )  # fmt: skip
        off = P - x
        D = np.linalg.norm(off, axis=1)
        moving = D > TINY
        u = np.zeros_like(P)
        u[moving] = off[moving] / D[moving, None]  # from the evader through the pursuer
        if self.reach_speed == "max":
            speed = np.full(len(P), float(ctx.pursuer_speed))
        else:
            V = np.zeros_like(P) if velocities is None else np.asarray(velocities, dtype=float)
            V = V.reshape(-1, 2)
            if self.reach_speed in ("current", "seen"):
                speed = np.linalg.norm(V, axis=1)
            else:  # the closing speed: the part of its velocity toward the evader
                speed = np.maximum(-np.sum(V * u, axis=1), 0.0)
        k = self.reach * speed / float(ctx.speed)
        cap = 2.0 * ctx.world.size
        slow = k < 1.0
        rho = np.full(len(P), cap)
        rho[slow] = np.minimum(k[slow] * D[slow] / (1.0 - k[slow] ** 2), cap)
        # how far the disc reaches from the pursuer toward the evader: to the meeting point
        # (grown by δ), never nearer the evader than 2h, never short of the plain disc
        near = np.maximum(delta, np.minimum(delta + k * D / (1.0 + k), D - 2.0 * self.field.h))
        rho = np.where(moving, rho, 0.0)
        near = np.where(moving, near, delta)
        R = rho + delta
        return P + (R - near)[:, None] * u, R

    def race_open(self, evader, points) -> np.ndarray:
        """Whether the evader wins the race (see the class's ``race``) to each of ``points``
        (m, 2) against the pursuers' real positions of this step; shape (m,) of bool."""
        ctx = self.ctx
        x = np.asarray(evader, dtype=float).reshape(-1)
        Y = np.asarray(points, dtype=float).reshape(-1, x.size)
        P = np.asarray(self._state.pursuers, dtype=float).reshape(-1, x.size)
        if len(P) == 0:
            return np.ones(len(Y), dtype=bool)
        te = np.linalg.norm(Y - x, axis=1) / float(ctx.speed)
        dp = np.linalg.norm(Y[:, None, :] - P[None, :, :], axis=2)
        gap = np.maximum(dp - float(ctx.capture_radius), 0.0)
        if self.race_speed == "max":
            tp = np.min(gap, axis=1) / max(float(ctx.pursuer_speed), TINY)
        else:  # each pursuer at its own speed (last step's, or fastest so far); at rest: never
            if self.race_speed == "seen":
                sp = self._seen
            else:
                V = np.asarray(self._state.pursuer_velocities, dtype=float)
                sp = np.linalg.norm(V.reshape(-1, x.size), axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(sp[None, :] > TINY, gap / np.maximum(sp[None, :], TINY), np.inf)
            t = np.where(gap <= 0.0, 0.0, t)
            tp = np.min(t, axis=1)
        return tp >= self.race * te

    def _trapped_step(self, state: State) -> np.ndarray:
        """The step with no way out (inside a disc, or every way closed by ``race``): straight
        away from the nearest pursuer, or the flee evader's heading (``trapped="flee"``)."""
        if self._flee is not None:
            return self._flee.act(state)
        x = np.asarray(state.evader, dtype=float)
        return flee_nearest(
            x, np.asarray(state.pursuers, float).reshape(-1, x.size), self.ctx.speed
        )

    def _ascent(self, sol, x: np.ndarray) -> np.ndarray:
        """The gradient mode's step: up ∇V, secant-shortened at the maximum."""
        ctx = self.ctx
        g = sol.gradient(x)[0]
        if np.linalg.norm(g) <= TINY:
            return np.zeros(x.size)
        d = unit(g)
        s = ctx.speed * ctx.dt
        if self.line_search:
            s = line_search_step(sol, x, d, s, sign=1.0)
        return (s / ctx.dt) * d

    def _reachable(self, x: np.ndarray) -> np.ndarray | None:
        """The cells of the component of the free space the evader is in (walls, obstacles
        and walls thinner than a cell part the components: :meth:`PoissonField.components`),
        or None where the walls leave one component. N and the tracked maxima are sought
        there: a maximum in another room is one the evader cannot reach."""
        if self._one_component is None:
            self._one_component = bool(self.field.components().max() <= 0)
        if self._one_component:
            return None
        f = self.field
        labels = f.components()
        n = labels.shape[::-1]  # cells along x, y(, z)
        at = tuple(
            min(max(math.floor((x[c] - f.origin[c]) / f.h), 0), n[c] - 1)
            for c in range(x.size - 1, -1, -1)
        )
        k = int(labels[at])
        if k < 0:
            return None
        if self._component is None or self._component[0] != k:
            self._component = (k, labels == k)
        return self._component[1]

    def _track(self, sol, x: np.ndarray) -> np.ndarray | None:
        """The equilibrium mode's step, or None to take the gradient step instead."""
        G = self._grid
        free = sol.free
        if not np.any(free):
            return None
        Vf = np.where(free, sol.V, -np.inf).ravel()
        up, roots = G.basins(Vf)
        e = G.evader_cell(x, Vf)
        if e is None:
            return None
        top = int(roots[int(np.argmax(Vf))])  # the highest cell, ties to the larger index
        if self._within is not None:
            # the highest cell of the evader's own component: one in another is out of reach
            mine = np.where(self._within.ravel(), Vf, -np.inf)
            if np.any(np.isfinite(mine)):
                top = int(roots[int(np.argmax(mine))])
        cur = top
        if self.target is not None:
            k = G.cell(self.target)
            if np.isfinite(Vf[k]):
                cur = int(roots[k])
        span = Vf[top] - float(np.min(Vf[np.isfinite(Vf)]))
        self._span = span
        # in space the shell of pursuers does not cut the evader off from a maximum on its far
        # side: a new target there draws it straight back through the shell, so it takes the
        # larger margin (in the plane the ring separates, and the route goes round it)
        margin = self.pass_margin if G.dim == 3 else self.switch_margin
        if cur != top and Vf[top] - Vf[cur] > margin * span:
            cur = top
        self.target = self.equilibrium.copy() if cur == top else G.refine_max(Vf, cur)
        own = int(roots[e])
        back = self._basin_left(x, Vf, roots, own) if self.no_return > 0.0 else -1
        radius = self.lookahead * G.h
        if own == cur:
            # in the target's basin: climb ∇V, unless ∇V still points back over the pass
            # just crossed (the grid's basins and the continuous field's differ by a cell
            # there): then follow the grid's steepest-ascent chain, until near the maximum
            self._pass = None
            if np.linalg.norm(G.centres[cur] - x) <= radius:
                self._aim = None
                return None
            if G.dim == 3:
                v = self._widest_route(sol, x, Vf, e, cur, float(Vf[e]))
                if v is not None:
                    return v
            chain = G.ascent(up, e, math.ceil(self.lookahead) + 1)
            aim = lookahead_point(G.centres[chain], x, radius)
            d = unit(aim - x)
            if float(sol.gradient(x)[0] @ d) >= 0.0:
                return None
            self.path = G.centres[chain]
            return self._safe_step(sol, x, d)
        value, inner, outer = G.exits(Vf, roots, own, cur)
        if value.size == 0:
            return None
        if back >= 0 and back != cur:
            # hysteresis on the basin: the way back into the basin just left is narrower
            value = value - np.where(roots[outer] == back, self.no_return * span, 0.0)
        if self.race > 0.0:
            # the ways out the pursuers get to first are closed; all closed: flee for now
            mid = 0.5 * (G.centres[inner] + G.centres[outer])
            value = np.where(self.race_open(x, mid), value, -np.inf)
            if not np.any(np.isfinite(value)):
                self._pass = None
                return self._trapped_step(self._state)
        widest = float(np.max(value))
        if G.dim == 3:
            v = self._widest_route(sol, x, Vf, e, cur, min(float(Vf[e]), widest))
            if v is not None:
                return v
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
        aim = pts[k] if k > 0 else lookahead_point(pts, x, radius)
        return self._safe_step(sol, x, unit(aim - x))

    def _basin_left(self, x: np.ndarray, Vf, roots, own: int) -> int:
        """``no_return``: the root cell of the basin just left, or −1 (see the class's
        ``no_return``). A crossing is seen when the cell of the evader's last tracked position
        is in another basin than its cell now; that basin is then remembered by its maximum,
        followed from step to step, and the pass kept on the way in is dropped."""
        G = self._grid
        if self._prev is not None:
            kp = G.cell(self._prev)
            if np.isfinite(Vf[kp]) and int(roots[kp]) != own:
                self._left = G.centres[int(roots[kp])].copy()
                self._pass = None
        self._prev = x.copy()
        if self._left is None:
            return -1
        kl = G.cell(self._left)
        if not np.isfinite(Vf[kl]) or int(roots[kl]) == own:
            self._left = None
            return -1
        back = int(roots[kl])
        self._left = G.centres[back].copy()
        return back

    def _widest_route(self, sol, x, Vf, e: int, cur: int, width: float) -> np.ndarray | None:
        """3-D: a step along the shortest of the (nearly) widest paths to the target's maximum.

        ``width`` is the widest any path from the evader's cell can be (``min(V(x), widest
        way out)``). The path runs over cells no lower than ``width − switch_margin·span``
        that no pursuer's ball touches (the field's free cells only need their centres
        outside a ball; a straight segment between such centres can still cut through it);
        the route headed for the step before is kept while it stays above ``width −
        pass_margin·span`` and is no longer than the new one by more than ``lookahead``
        cells. None when no such path is there.
        """
        G = self._grid
        span = self._span
        Vr = np.where(G.touching(self._P, self.ctx.pursuer_radius), -np.inf, Vf)
        Vr[e] = Vf[e]
        free = np.isfinite(Vr)
        level = width - self.switch_margin * span
        cells = G.geodesic(Vr, free, e, cur, level)
        if cells is None:
            self._aim = None
            return None
        pts = G.centres[cells]
        allowed = Vr >= level
        k = G.farthest_visible(pts, x, allowed)
        aim = pts[k] if k > 0 else lookahead_point(pts, x, self.lookahead * G.h)
        if self._aim is not None:
            # keep the route taken unless it closed or the new one is shorter by the margin
            w, keep = self._aim, width - self.pass_margin * span
            kept = Vr >= keep
            kw = G.cell(w)
            if kept[kw] and G.farthest_visible(np.array([x, w]), x, kept) == 1:
                cw = G.geodesic(Vr, free, kw, cur, keep)
                if cw is not None:
                    pw = np.vstack([w, G.centres[cw]])
                    old = np.linalg.norm(w - x) + _length(pw)
                    new = np.linalg.norm(aim - x) + _length(np.vstack([aim, pts[k + 1 :]]))
                    if old <= new + self.lookahead * G.h:
                        pts, allowed = pw, kept
                        k = G.farthest_visible(pts, x, allowed)
                        aim = pts[k] if k > 0 else pts[0]
        self._aim = aim.copy()
        self.path = pts
        return self._safe_step(sol, x, unit(aim - x))

    def _safe_step(self, sol, x: np.ndarray, d: np.ndarray) -> np.ndarray | None:
        """Full speed along ``d``, the step halved while it would end in a pursuer's disc."""
        ctx = self.ctx
        if np.linalg.norm(d) <= TINY:
            return None
        s = ctx.speed * ctx.dt
        for _ in range(7):
            if bool(np.all(sol.inside(np.array([x + 0.5 * s * d, x + s * d])))):
                return (s / ctx.dt) * d
            s *= 0.5
        return None


def _length(pts: np.ndarray) -> float:
    """The length of the polyline ``pts``."""
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


class StrongPoissonEvader(PoissonEvader):
    """``poisson`` with the strongest setting's options by default (:data:`STRONG_OPTIONS`,
    docs/model.md §7): the registry's ``poisson-strong`` (options as
    :class:`PoissonEvader`'s, any of them may be given). In a 3-D world, where grown discs
    are not built, its ``reach`` defaults to 0 (the flee step stays).

    Examples
    --------
    >>> from evade.policies.evaders.poisson import STRONG_OPTIONS, StrongPoissonEvader
    >>> sorted(STRONG_OPTIONS.items())
    [('reach', 0.25), ('reach_speed', 'current'), ('trapped', 'flee')]
    """

    def __init__(self, ctx: PolicyContext, **options):
        strong = dict(STRONG_OPTIONS)
        if ctx.world.dim != 2:
            strong["reach"] = 0.0
        super().__init__(ctx, **{**strong, **options})


# its options are PoissonEvader's, with the strongest setting's defaults (for the registry's
# option checks and the scenario files' keys)
StrongPoissonEvader.__init__.__signature__ = inspect.signature(PoissonEvader.__init__).replace(
    parameters=[
        p.replace(default=STRONG_OPTIONS[p.name]) if p.name in STRONG_OPTIONS else p
        for p in inspect.signature(PoissonEvader.__init__).parameters.values()
    ]
)
