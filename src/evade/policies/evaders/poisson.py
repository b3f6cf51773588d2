"""The Poisson evader: follows the evasion field's equilibrium N(t), or climbs ∇V."""

from __future__ import annotations

import copy
import math
from dataclasses import fields

import numpy as np

from ...core.errors import EvadeError
from ...core.numeric import TINY, unit
from ...fields import Accuracy, PoissonField
from ..base import PolicyBase, PolicyContext, State
from ..common import line_search_step
from ..registry import STRONG_OPTIONS
from .cellgraph import CellGraph, lookahead_point
from .poisson_parts import DiscModel, ExitFilter, PoissonOptions, PursuerSpeeds, TrappedRule

__all__ = [
    "STRONG_OPTIONS",
    "STRONG_REACH",
    "PoissonEvader",
    "PoissonOptions",
    "StrongPoissonEvader",
]

#: the ``reach`` chosen on the held-out scenes (docs/model.md §7): the strongest setting
#: there (:data:`STRONG_OPTIONS`: the registered ``poisson``'s defaults)
STRONG_REACH = STRONG_OPTIONS["reach"]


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
       when N is higher by ``target_margin`` of the range (by default ``pass_margin`` in
       space, ``switch_margin`` in the plane). The planar steps 3-5 apply where no such
       route is there.

    Both modes work in 2-D and 3-D worlds: the cell graph (:class:`.cellgraph.CellGraph`)
    takes the dimension from the field's grid, and in 3-D the pursuer discs are balls.

    A path step that would end inside a pursuer's disc is halved (up to six times, then
    replaced by the gradient step). When the evader is not in the free region of the solve
    (inside a pursuer's disc) the field says nothing useful there, and it flees straight
    away from the nearest pursuer at full speed (or as ``trapped`` says).

    The defaults below are the paper's plain field: the registered ``poisson-paper``. The
    registered ``poisson`` is this class with the strongest setting on the held-out scenes
    as its defaults (:data:`STRONG_OPTIONS`, a :class:`~evade.policies.registry.Preset`:
    ``reach = 0.25``, ``trapped = "flee"``; ``reach = 0`` in a 3-D world, where grown balls
    were not measured).

    The evader is made of parts (:mod:`.poisson_parts`, docs/model.md §7): a disc model
    (plain, ``lead``, ``reach``), one speed model for every part that needs the pursuers'
    speeds (``speeds``), an exit filter (``race``, ``no_return``), a trapped rule
    (``trapped``) and this tracker. Its options are one frozen dataclass,
    :class:`~.poisson_parts.PoissonOptions` (attribute ``options``); each means the same in
    2-D and 3-D, or is refused in 3-D with a message. The options of the tracker's ways out
    (``lookahead``, ``switch_margin``, ``pass_margin``, ``target_margin``, ``race``,
    ``no_return``) are refused in the gradient mode, which does not use them.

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
    target_margin : float, optional
        Hysteresis of the target alone: the fraction of the range by which another maximum
        must be higher than the target to replace it. None (the default) takes
        ``switch_margin`` in a planar world and ``pass_margin`` in a 3-D one (in space a new
        target beyond the shell of balls draws the evader straight back through it, so the
        target changes less readily).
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
        (≥ 0.) Grow each pursuer's disc (ball, in a 3-D world) into the region that pursuer
        reaches before the evader, as if it were ``reach`` times as fast as it is: with :math:`k =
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
        one. In space the region reached first is the Apollonius ball of the same radius and
        centre (the derivation, docs/model.md §7, holds in any dimension), and the field
        takes one radius per ball. ``reach = 1`` makes the free region about the evader's
        dominance region less δ
        (its Voronoi cell at equal speeds); smaller values shrink the discs toward the
        plain ones. The escape step inside a disc is unchanged. 0 (the default) is the
        paper's plain field, step for step. The strongest setting on eleven held-out scenes
        (docs/model.md §7, :data:`STRONG_OPTIONS`) is ``reach = 0.25`` with ``reach_speed =
        "current"`` (:data:`STRONG_REACH`) and ``trapped = "flee"``: there, with 20 seeds,
        it lowered the captures from 304 to 184 of 880 and the cells where the evader did
        worse than ``flee`` from 8 to 0 of 44 (the grown discs alone: 221 and 5): the
        registered ``poisson``'s defaults (a preset; ``poisson-strong`` is the same).
    speeds : {"current", "max", "seen", "closing"}, default "current"
        The one speed model: the pursuers' speeds every part that needs them uses (``reach``
        and ``race``, unless ``reach_speed`` or ``race_speed`` name another). Each
        pursuer's speed over the last step (``state.pursuer_velocities``), the pursuers'
        speed limit (``pursuers.speed``), the fastest each has been seen to move so far this
        episode (:meth:`fastest_seen`), or the part of its last velocity toward the point
        the part is about (the evader for ``reach``, the way out for ``race``; 0 when it
        moves away).
    reach_speed : {"current", "max", "closing", "seen"}, optional
        The speed model of ``reach`` (None, the default: ``speeds``), the speed :math:`s_i`
        there: each pursuer's speed over the last step
        (``state.pursuer_velocities``), the pursuers' speed limit (``pursuers.speed``), the
        part of its last velocity toward the evader (0 when it moves away), or the fastest
        it has been seen to move so far this episode (:meth:`fastest_seen`). A pursuer at
        rest keeps its plain disc with ``"current"`` and ``"closing"``; with ``"seen"`` one
        that came at full speed and now waits (at a doorway, say) keeps the disc of its
        full speed, while a team that has only ever moved slowly keeps small discs.
        ``"max"`` is the pessimistic bound: with it a ring that closes slowly (the
        demo's, at 0.15 of the evader's speed, with a limit equal to the evader's) grows
        discs that shut every gap, and the evader is caught in it.
    race : float, default 0.0
        (≥ 0; planar worlds, equilibrium mode.) Leave the basin only by a way out the evader
        wins the race to: a way out (the midpoint :math:`y` of its edge, step 4) is closed
        when some pursuer could get within the capture radius :math:`r_c` of it before the
        evader gets there, with the pursuers' time scaled by ``race`` (refused in a 3-D
        world, where the evader takes one route instead of a way out of its basin),

        .. math:: \min_i\,\frac{|y - x_{p_i}| - r_c}{s_p} \;<\;
                  \text{race}\cdot\frac{|y - x|}{v_e}

        (:math:`s_p` the speeds of ``race_speed``, straight-line distances: the pursuers' real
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
    race_speed : {"current", "max", "closing", "seen"}, optional
        The speed model of ``race`` (None, the default: ``speeds``), the pursuers' speed
        :math:`s_p` there: the speed limit (``pursuers.speed``), the pessimistic bound,
        each pursuer's own speed over the last step (``state.pursuer_velocities``; a pursuer
        at rest closes no way out), the part of it toward the way out (a pursuer moving
        away closes none), or the fastest each has been seen to move so far
        (:meth:`fastest_seen`; one waiting at rest after running still closes the ways out
        near it). The limit
        closes every gap a team *could* reach first, even one whose pursuers move slowly
        (the ring of the demo closes at 0.15 of the evader's speed, so ``"max"``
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
        (≥ 0; equilibrium mode, the planar ways out of step 4: refused in a 3-D world.)
        Hysteresis on the basin: once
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

    #: the options, in one validated, frozen dataclass (the registry reads them from here)
    Options = PoissonOptions

    def __init__(self, ctx: PolicyContext, **options):
        known = {f.name for f in fields(PoissonOptions)}
        for key in options:
            if key not in known:
                raise EvadeError(
                    f"evader.{key}: not an option of the Poisson evader "
                    f"(known: {', '.join(sorted(known))})"
                )
        opts = PoissonOptions(**options).check(ctx)
        self.ctx = ctx
        self.options = opts
        for f in fields(opts):
            setattr(self, f.name, getattr(opts, f.name))
        # the speed models the parts use, resolved (``speeds`` where not given)
        self.reach_speed = opts.reach_speeds
        self.race_speed = opts.race_speeds
        self.accuracy = Accuracy(angle=opts.angle_tol, equilibrium=opts.equilibrium_tol)
        # the walls' set-up shared with every other evader of this world and grid
        self.field = PoissonField.shared(ctx.world, ctx.field)
        # the parts (docs/model.md §7)
        self.speeds_model = PursuerSpeeds(ctx)
        self.disc_model = DiscModel(ctx, opts, self.field.h)
        self.exits = ExitFilter(ctx, opts)
        self.trapped_rule = TrappedRule(ctx, opts.trapped)
        self._state = None  # the state of this step (the pursuers' real positions)
        self.solution = None
        self.discs = None
        self.equilibrium = None
        self.target = None
        self.path = None
        self._pass = None  # the pass the evader is heading for
        self._aim = None  # 3-D: the point of the route headed for
        self._P = None  # the discs' centres at this step
        self._span = 0.0  # max V − min V over the free cells at this step
        # a pass moves by about a step of the pursuers' per step: look for it that far
        self._keep_radius = max(3.0 * self.field.h, 3.0 * (ctx.speed + ctx.pursuer_speed) * ctx.dt)
        self._grid = None if opts.mode == "gradient" else CellGraph(self.field)
        self._target_margin = opts.target_hysteresis(ctx.world.dim)
        # the free space's component the evader is in, (label, cells), the last one found;
        # and the cells of this step's (None: the walls leave one component)
        self._component = None
        self._one_component = None
        self._within = None

    def info(self) -> dict:
        """``equilibrium`` (N(t)), ``target``, ``path`` (None where not computed),
        ``solution``, and ``discs``: ``(centres, radius)`` the field was solved for."""
        return {
            "equilibrium": self.equilibrium,
            "target": self.target,
            "path": self.path,
            "solution": self.solution,
            "discs": self.discs,
        }

    def look(self, state: State) -> dict:
        """What :meth:`act` would report for ``state`` (its :meth:`info`), without changing
        this evader: the step is taken by a copy of it that solves on a fork of its field
        (:meth:`~evade.PoissonField.fork`), so the numbers are those of the next ``act``
        and this evader's field, solution and target stay as they are. The simulator asks
        it for N at the final time."""
        twin = copy.copy(self)
        twin.field = self.field.fork()
        twin.speeds_model = copy.copy(self.speeds_model)
        twin.exits = copy.copy(self.exits)
        twin.act(state)
        return twin.info()

    def discs_for(self, state: State, *, seen=None) -> tuple[np.ndarray, float | np.ndarray]:
        """The pursuers' discs the field is solved for in ``state``: ``(centres, radius)``,
        moved by ``lead`` and grown by ``reach`` (then one radius per disc); the pursuers'
        own discs when both are off (:class:`~.poisson_parts.DiscModel`). ``seen`` (L,): the
        pursuers' fastest speeds so far, for the ``"seen"`` speed model; None:
        :meth:`fastest_seen` of ``state``."""
        return self.disc_model.discs(state, self.speeds_model, seen=seen)

    def fastest_seen(self, state: State) -> np.ndarray:
        """Each pursuer's fastest speed seen so far this episode, this state's included: the
        largest norm of its velocity over the states :meth:`act` was given and ``state``
        (``state.pursuer_velocities``); shape (L,). The ``"seen"`` speed model."""
        return self.speeds_model.fastest(state)

    def act(self, state: State) -> np.ndarray:
        x = np.asarray(state.evader, dtype=float)
        if self.options.needs_seen:
            self.speeds_model.observe(state)
        P, radius = self.disc_model.discs(state, self.speeds_model)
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
            return self.trapped_rule.step(state)
        if self.mode == "equilibrium":
            v = self._track(sol, x)
            if v is not None:
                return v
        return self._ascent(sol, x)

    def led_pursuers(self, state: State) -> np.ndarray:
        """The disc centres the field is solved for with ``lead > 0``: each pursuer moved on
        by ``lead`` seconds at its velocity, clipped to the free space along the way (see the
        class's ``lead``); shape (L, d)."""
        return self.disc_model.led(state)

    def reach_discs(
        self, evader, pursuers, velocities=None, *, speeds=None, compiled: bool | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The discs the field is solved for with ``reach > 0``: centres (L, d) and radii
        (L,), each pursuer's disc grown into the region it reaches first (see the class's
        ``reach`` and ``reach_speed``; ``velocities`` (L, d), the pursuers' last ones, are
        used with the ``"current"`` and ``"closing"`` models, ``speeds`` (L,), their fastest
        so far, with ``"seen"``: None takes the norms of ``velocities``). ``compiled``: the
        Numba kernel (None: when Numba is installed) or the NumPy code; the same numbers."""
        return self.disc_model.grown(
            evader, pursuers, velocities, speeds=speeds, compiled=compiled
        )

    def race_open(self, evader, points, *, state: State | None = None) -> np.ndarray:
        """Whether the evader wins the race (see the class's ``race``) to each of ``points``
        (m, d) against the pursuers of ``state`` (None: the state of the last :meth:`act`);
        shape (m,) of bool. Changes nothing."""
        state = self._state if state is None else state
        if state is None:
            raise EvadeError("race_open: no state given and the evader has not acted yet")
        return self.exits.race_open(state, evader, points, self.speeds_model)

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
        if cur != top and Vf[top] - Vf[cur] > self._target_margin * span:
            cur = top
        self.target = self.equilibrium.copy() if cur == top else G.refine_max(Vf, cur)
        own = int(roots[e])
        back = -1
        if self.no_return > 0.0:
            back, crossed = self.exits.basin_left(G, x, Vf, roots, own)
            if crossed:
                self._pass = None  # the pass kept on the way in is the way back now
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
            value = np.where(self.race_open(x, mid, state=self._state), value, -np.inf)
            if not np.any(np.isfinite(value)):
                self._pass = None
                return self.trapped_rule.step(self._state)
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
    docs/model.md §7), for code that builds it by class. The registered ``poisson`` and
    ``poisson-strong`` are not this class but presets, data
    (:class:`~evade.policies.registry.Preset`): the same options, ``reach = 0`` in a 3-D
    world.

    Examples
    --------
    >>> from evade.policies.evaders.poisson import STRONG_OPTIONS, StrongPoissonEvader
    >>> sorted(STRONG_OPTIONS.items())
    [('reach', 0.25), ('reach_speed', 'current'), ('trapped', 'flee')]
    """

    def __init__(self, ctx: PolicyContext, **options):
        from ..registry import STRONG_PRESET

        strong = {**STRONG_OPTIONS, **STRONG_PRESET.defaults(ctx.world.dim)}
        super().__init__(ctx, **{**strong, **options})
