"""The stepping engine: it owns the state of one simulation and advances it a step at a time.

For :func:`evade.simulate`, the tournament and the RL environments (:mod:`evade.envs`) it is
the one loop: every step both policies act on the same :class:`~evade.State`; each velocity
is capped at the agent's maximum speed and each move is kept in the free space (cut at the
first wall it meets, then slid along the wall). Capture is ``DM ≤ capture_radius`` (paper
eq. 12, docs/model.md §1), looked for also inside each step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core import validate
from ..core.compiled import HAVE_NUMBA, kernels
from ..core.errors import EvadeError
from ..geometry import World
from ..policies import PolicyContext, State, make_evader, make_pursuers, policy_info
from .capture import closest_approach
from .config import Scenario
from .mover import Mover
from .result import Result

__all__ = ["Engine", "StepInfo", "build_policies", "policy_context"]


@dataclass(frozen=True)
class StepInfo:
    """What one :meth:`Engine.step` did.

    Attributes
    ----------
    state : State
        The state after the step.
    evader_velocity, pursuer_velocities : ndarray
        The velocities asked for (after the speed cap), shapes (d,) and (L, d).
    dm : float
        DM at the end of the step.
    closest : float
        The smallest evader–pursuer distance within the step.
    captured : bool
        Whether the evader has been caught (in this step or before).
    done : bool
        Whether the run is over (the step limit, or capture with ``stop_on_capture``).
    """

    evader_velocity: np.ndarray
    pursuer_velocities: np.ndarray
    dm: float
    closest: float
    captured: bool
    done: bool
    #: (t, step, x, ẋ, P, Ṗ) after the step, arrays the engine never changes again
    snapshot: tuple = field(repr=False, compare=False)

    @property
    def state(self) -> State:
        """The state after the step (built when asked for: a stepping loop that does not
        look at it pays nothing)."""
        return _state(*self.snapshot)


class Engine:
    """One simulation, stepped: ``reset(seed)`` then ``step()`` until ``done``.

    Parameters
    ----------
    scenario : Scenario
        The world, the agents and their policies, ``sim.dt`` and ``sim.steps``.
    stop_on_capture : bool, default True
        The run is ``done`` at the step in which the evader is caught.

    Notes
    -----
    Every random choice flows from the seed given to :meth:`reset` (default
    ``scenario.sim.seed``): one ``np.random.default_rng(seed)`` spawns independent streams for
    the evader and the pursuer team.

    A move from ``x`` by ``d = v·dt`` (``|v|`` capped at the agent's speed) is sampled at a
    spacing under ``world.feature_size / 2``; at the first sample outside the free space the
    move is cut, by bisection, just inside the wall, and what is left of ``d`` is slid along
    the wall (its component along ``world.normal`` removed) and cut again. Capture is
    detected on the linear relative motion over each step: the first ``τ ∈ [0, dt]`` with
    ``|r₀ + τ(r₁ − r₀)/dt| = ε``.

    Examples
    --------
    >>> from evade import Engine, load_scenario
    >>> eng = Engine(load_scenario("open-square").with_(sim=dict(steps=3)))
    >>> state = eng.reset(seed=1)
    >>> while not eng.done:
    ...     info = eng.step()
    >>> eng.result().steps
    3
    """

    def __init__(self, scenario: Scenario, *, stop_on_capture: bool = True):
        sim = scenario.sim
        self.scenario = scenario
        self.world: World = scenario.world
        self.dt = validate.number(sim.dt, "sim.dt", positive=True)
        self.max_steps = validate.integer(sim.steps, "sim.steps", minimum=0)
        self.stop_on_capture = bool(stop_on_capture)
        self.capture_radius = float(scenario.pursuers.capture_radius)
        self.evader_speed = float(scenario.evader.speed)
        self.pursuer_speed = float(scenario.pursuers.speed)
        self._x0 = _start(self.world, scenario.evader.start, "evader.start")
        P0 = np.asarray(scenario.pursuer_starts, dtype=float).reshape(-1, self._x0.size)
        if len(P0) == 0:
            raise EvadeError("pursuers: the team is empty; give `starts` or a `ring`")
        self._P0 = np.array(
            [_start(self.world, p, f"pursuers.starts[{i}]") for i, p in enumerate(P0)]
        )
        self._mover = Mover(self.world)
        # the speed cap of each row of the velocities (the evader's, then the pursuers')
        self._speeds = np.array([self.evader_speed] + [self.pursuer_speed] * len(self._P0))
        self._speeds = self._speeds.reshape(-1, 1)
        self.evader = None
        self.pursuers = None
        self._seed = None
        self._k = 0

    # -- the state ------------------------------------------------------------------------

    def _require_reset(self, what: str) -> None:
        if self.evader is None:
            raise RuntimeError(f"Engine.{what}: call reset() first")

    @property
    def dim(self) -> int:
        """The workspace's dimension d."""
        return int(self._x0.size)

    @property
    def team_size(self) -> int:
        return len(self._P0)

    @property
    def step_count(self) -> int:
        """Steps taken since the last :meth:`reset`."""
        self._require_reset("step_count")
        return self._k

    @property
    def t(self) -> float:
        return self._k * self.dt

    @property
    def state(self) -> State:
        """The current state (a copy: a policy or a caller may keep it)."""
        self._require_reset("state")
        return _state(self.t, self._k, self._x, self._xv, self._P, self._Pv)

    def agent_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Every agent's position and last velocity as two new (L + 1, d) arrays, the evader
        in row 0 (what :attr:`state` holds, without building a :class:`~evade.State`)."""
        self._require_reset("agent_arrays")
        L, d = self.team_size, self.dim
        X = np.empty((L + 1, d))
        X[0] = self._x
        X[1:] = self._P
        V = np.empty((L + 1, d))
        V[0] = self._xv
        V[1:] = self._Pv
        return X, V

    @property
    def captured(self) -> bool:
        return self._captured

    @property
    def capture_time(self) -> float | None:
        return self._capture_time

    @property
    def done(self) -> bool:
        """The step limit is reached, or the evader is caught and ``stop_on_capture``."""
        self._require_reset("done")
        return self._k >= self.max_steps or (self._captured and self.stop_on_capture)

    @property
    def dm(self) -> float:
        """DM now: the distance from the evader to the nearest pursuer."""
        return _dm(self._x, self._P)

    # -- running --------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> State:
        """Put the agents at their starts and build fresh policies; returns the first state.

        ``seed`` (default ``scenario.sim.seed``) seeds every random stream of the run.
        """
        s = self.scenario
        self._seed = int(s.sim.seed if seed is None else seed)
        self.evader, self.pursuers = build_policies(s, self._seed, self.team_size)
        d = self.dim
        self._k = 0
        self._x = self._x0.copy()
        self._P = self._P0.copy()
        self._xv = np.zeros(d)
        self._Pv = np.zeros((self.team_size, d))
        d0 = self.dm
        self._min_dm = d0
        self._captured = d0 <= self.capture_radius
        self._capture_time = 0.0 if self._captured else None
        self._X = [self._x.copy()]
        self._XP = [self._P.copy()]
        self._nan = np.full(d, np.nan)
        self._nan.flags.writeable = False  # one "no equilibrium" row, shared by every step
        self._N = [self._nan]
        self._D = [None]  # the evader's discs at each recorded time (None: none reported)
        self._final_look = None
        return self.state

    def step(self, evader_velocity=None, pursuer_velocities=None) -> StepInfo:
        """Advance one step of ``dt``.

        Both policies act on the current state; a velocity given here replaces the policy's
        (an externally controlled agent, e.g. a learner), and that policy is then not asked
        (it neither acts nor draws from its random stream in this step). A row of
        ``pursuer_velocities`` that is all NaN is left to the team policy (a team partly
        controlled from outside). Velocities are capped at the agent's speed; moves stop at
        walls and slide along them.
        """
        self._require_reset("step")
        if self.done:
            raise RuntimeError("Engine.step: the run is over (done); call reset()")
        s = self.scenario
        d, L = self.dim, self.team_size
        holes = None  # rows of the given team velocities left to the team policy
        if pursuer_velocities is not None:
            vp, holes = _given_team(pursuer_velocities, (L, d))
        state = None
        if evader_velocity is None or holes is None or holes.any():
            state = self.state
        if evader_velocity is None:
            ve = _velocities(self.evader.act(state), (d,), "evader", s.evader.policy)
            info = policy_info(self.evader)
            self._N[-1] = _equilibrium_of(info, d, self._nan)
            self._D[-1] = info.get("discs")
        else:
            ve = _velocities(evader_velocity, (d,), "evader", "the given action")
        if holes is None or holes.any():
            team = _velocities(self.pursuers.act(state), (L, d), "pursuers", s.pursuers.policy)
            if holes is None:
                vp = team
            else:
                vp[holes] = team[holes]
        # every agent's velocity, capped at its speed (the values core.numeric.cap_speed gives)
        V = np.empty((L + 1, d))
        V[0] = ve
        V[1:] = vp
        V = _cap_speed(V, self._speeds)
        ve, vp = V[0], V[1:]
        x, P = self._x, self._P
        X = np.empty((L + 1, d))
        X[0] = x
        X[1:] = P
        moved = self._mover.move(X, V * self.dt)
        x1, P1 = moved[0], moved[1:]

        tau, closest = closest_approach(x - P, x1 - P1, self.capture_radius)
        self._min_dm = min(self._min_dm, closest)
        if tau is not None and not self._captured:
            self._captured = True
            self._capture_time = float(self._k * self.dt + tau * self.dt)

        self._xv, self._Pv = (x1 - x) / self.dt, (P1 - P) / self.dt
        self._x, self._P = x1, P1
        self._k += 1
        self._X.append(x1.copy())
        self._XP.append(P1.copy())
        self._N.append(self._nan)
        self._D.append(None)
        self._final_look = None
        return StepInfo(
            snapshot=(self.t, self._k, self._x, self._xv, self._P, self._Pv),
            evader_velocity=ve,
            pursuer_velocities=vp,
            dm=self.dm,
            closest=float(closest),
            captured=self._captured,
            done=self.done,
        )

    def result(self) -> Result:
        """The run so far as a :class:`~evade.Result` (its scenario carries the seed used).

        Once the run is ``done``, an evader that can look without acting (a ``look(state)``
        method returning what its ``info()`` would after acting on ``state``, as the Poisson
        evader has) is asked for N at the final positions, so that N(t) is known at the
        last recorded time too; before that, and for other evaders, N at the current time
        is NaN. Asking for a result never makes a policy act or changes its state.
        """
        self._require_reset("result")
        d = self.dim
        look = getattr(self.evader, "look", None)
        if self.done and callable(look) and self._final_look != self._k:
            info = look(self.state)
            self._N[-1] = _equilibrium_of(info, d, self._nan)
            self._D[-1] = info.get("discs")
            self._final_look = self._k
        n = self._k + 1
        X = np.array(self._X).reshape(n, d)
        XP = np.array(self._XP).reshape(n, self.team_size, d)
        N = np.array(self._N).reshape(n, d)
        dm = np.min(np.linalg.norm(XP - X[:, None, :], axis=2), axis=1)
        times = np.arange(self.max_steps + 1)[:n] * self.dt
        s = self.scenario
        return Result(
            scenario=s if self._seed == s.sim.seed else s.with_(sim=dict(seed=self._seed)),
            times=times,
            evader=X,
            pursuers=XP,
            dm=dm,
            equilibrium=N,
            captured=bool(self._captured),
            capture_time=self._capture_time,
            min_distance=float(min(self._min_dm, float(np.min(dm)))),
            discs=_disc_arrays(self._D, self.team_size, d),
        )


def _state(t, step: int, x, xv, P, Pv) -> State:
    """A snapshot for the policies (copies: a policy may keep it)."""
    return State(
        t=float(t),
        step=int(step),
        evader=x.copy(),
        evader_velocity=xv.copy(),
        pursuers=P.copy(),
        pursuer_velocities=Pv.copy(),
    )


def _start(world: World, p, where: str) -> np.ndarray:
    x = np.asarray(validate.point(p, where, dim=world.dim), dtype=float)
    if not bool(world.contains(x)[0]):
        coords = ", ".join(f"{v:g}" for v in x)
        raise EvadeError(f"{where}: ({coords}) is inside an obstacle or outside the room")
    return x


def _velocities(v, shape: tuple[int, ...], who: str, name: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float).reshape(shape)
    except (TypeError, ValueError):
        raise EvadeError(
            f"{who}.policy: {name!r} returned {np.shape(v)}, expected shape {shape}"
        ) from None
    if not np.isfinite(a).all():
        raise EvadeError(f"{who}.policy: {name!r} returned a non-finite velocity")
    return a


def _given_team(v, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Given team velocities as an array of ``shape`` and the mask of its all-NaN rows (the
    team policy's); any other non-finite entry is an error, as for :func:`_velocities`."""
    try:
        a = np.array(v, dtype=float).reshape(shape)
    except (TypeError, ValueError):
        raise EvadeError(
            f"pursuers.policy: 'the given action' returned {np.shape(v)}, expected shape {shape}"
        ) from None
    holes = np.isnan(a).all(axis=1)
    if not np.isfinite(a[~holes]).all():
        raise EvadeError("pursuers.policy: 'the given action' returned a non-finite velocity")
    return a, holes


def policy_context(scenario: Scenario, kind: str, rng, team_size: int | None = None):
    """The :class:`~evade.PolicyContext` a scenario's evader (``kind="evader"``) or pursuer
    team (``"pursuer"``) is built with, drawing from ``rng``.

    Examples
    --------
    >>> import numpy as np
    >>> from evade import load_scenario
    >>> ctx = policy_context(load_scenario("ring-of-eight"), "pursuer", np.random.default_rng(0))
    >>> ctx.team_size, ctx.speed == ctx.pursuer_speed
    (8, True)
    """
    ev, pu = scenario.evader, scenario.pursuers
    return PolicyContext(
        world=scenario.world,
        speed=float(ev.speed if kind == "evader" else pu.speed),
        dt=float(scenario.sim.dt),
        rng=rng,
        field=scenario.field,
        pursuer_radius=float(pu.radius),
        capture_radius=float(pu.capture_radius),
        evader_speed=float(ev.speed),
        pursuer_speed=float(pu.speed),
        team_size=int(pu.count if team_size is None else team_size),
    )


def build_policies(scenario: Scenario, seed: int, team_size: int):
    """The evader's and the pursuer team's policies of a run seeded with ``seed``: one
    ``np.random.default_rng(seed)`` spawns their two independent streams."""
    root = np.random.default_rng(int(seed))
    ev_rng, pu_rng = root.spawn(2)
    evader = make_evader(
        scenario.evader.policy,
        policy_context(scenario, "evader", ev_rng, team_size),
        dict(scenario.evader.params),
    )
    pursuers = make_pursuers(
        scenario.pursuers.policy,
        policy_context(scenario, "pursuer", pu_rng, team_size),
        dict(scenario.pursuers.params),
    )
    return evader, pursuers


def _disc_arrays(recorded: list, L: int, d: int):
    """The recorded discs as ``(centres (n, L, d), radii (n, L))``, NaN where none were
    reported; None when the evader reported none at all."""
    if all(r is None for r in recorded):
        return None
    n = len(recorded)
    C = np.full((n, L, d), np.nan)
    R = np.full((n, L), np.nan)
    for k, got in enumerate(recorded):
        if got is None:
            continue
        try:
            centres, radius = got
            centres = np.asarray(centres, dtype=float).reshape(-1, d)
            radii = np.broadcast_to(np.asarray(radius, dtype=float), (L,))
        except (TypeError, ValueError):
            continue  # not (centres, radius): a policy's own "discs", not drawn
        if centres.shape[0] != L:
            continue  # a policy's own discs of another count: not drawn
        C[k] = centres
        R[k] = radii
    return C, R


def _equilibrium_of(info: dict, d: int, nan: np.ndarray) -> np.ndarray:
    e = info.get("equilibrium")
    if e is None:
        return nan
    return np.asarray(e, dtype=float).reshape(d)


def _dm(x: np.ndarray, P: np.ndarray) -> float:
    """``min_i |P_i − x|`` with the operations of ``np.linalg.norm(P - x, axis=1)``: the
    square root of the summed squares (and the root of the least sum is the least root)."""
    R = P - x
    return math.sqrt(np.add.reduce(R * R, axis=1).min())


def _cap_speed(V: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Rows of ``V`` longer than ``vmax`` (a column, one cap per row) scaled down to it.

    The very values of :func:`evade.core.numeric.cap_speed` row by row (the norm as
    ``np.linalg.norm`` computes it along an axis, the scale ``vmax / |v|``). When no row is
    over its cap this is ``V`` itself (``V * 1.0`` has the same values).
    """
    if HAVE_NUMBA and V.ndim == 2 and V.shape[1] == 2:
        out = np.empty_like(V)
        kernels("evade.sim.stepkernel").cap_speed2(np.ascontiguousarray(V, dtype=float), vmax, out)
        return out
    n = np.sqrt(np.add.reduce(V * V, axis=-1, keepdims=True))
    over = n > vmax
    if not over.any():
        return V
    return V * np.divide(vmax, n, out=np.ones_like(n), where=over)
