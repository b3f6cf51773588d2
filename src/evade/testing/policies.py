"""Check a registered policy against the policy contract, as Gymnasium's ``check_env`` does.

The contract (``evade.policies.Policy``): a policy is built as ``Cls(ctx, **options)`` from
an :class:`~evade.PolicyContext` and then

``shape``
    ``act(state)`` returns a velocity of shape ``(d,)`` for an evader and ``(L, d)`` for a
    team of L pursuers, d being the dimension of the world (2);
``finite``
    every component is finite;
``speed``
    no velocity is faster than the agent's maximum speed ``ctx.speed`` (up to 1e-9
    relative);
``deterministic``
    two policies built alike, with generators from the same seed, and fed the same states
    return identical velocities (a policy draws from ``ctx.rng`` only: never from the
    global ``np.random``, the clock or anything shared);
``state unchanged``
    ``act`` does not modify the state it is given;
``info``
    ``info()`` returns a :class:`~collections.abc.Mapping`.

Besides, ``registered`` (the name is known) and ``build`` (construction does not raise) and
``act`` (``act`` does not raise) come first. A broken rule raises :class:`PolicyCheckError`,
an ``AssertionError``, whose message names the policy and the rule.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ..core.errors import EvadeError
from ..policies import (
    PolicyContext,
    State,
    make_evader,
    make_pursuers,
    policy_class,
    policy_names,
    policy_options,
    preset_of,
)
from ..policies.registry import runnable_names
from ..scenarios import builtin_scenarios, load_scenario
from ..sim import Scenario, Starts, policy_context, sample_starts, simulate

__all__ = [
    "CONTRACT",
    "PolicyCheckError",
    "check_all_policies",
    "check_policy",
    "check_scenario",
    "check_states",
    "scenario_for",
]

#: The rules :func:`check_policy` enforces, in the order it checks them at each state.
CONTRACT: dict[str, str] = {
    "registered": "the name is registered for its kind",
    "build": "Cls(ctx, **options) builds without raising",
    "act": "act(state) returns without raising",
    "state unchanged": "act does not modify the state it is given",
    "shape": "act returns shape (d,) for an evader, (L, d) for a team of L",
    "finite": "every component of the velocity is finite",
    "speed": "no velocity is faster than ctx.speed (up to 1e-9 relative)",
    "deterministic": (
        "two policies built from generators of the same seed and fed the same states return "
        "identical velocities"
    ),
    "info": "info() returns a Mapping",
}

_KINDS = ("evader", "pursuer")
#: relative slack of the speed rule
SPEED_RTOL = 1e-9
# cells of the default scenario's field (the built-in has 128; its discs need ≥ 1.5 cells)
_CHECK_CELLS = 64


class PolicyCheckError(AssertionError):
    """A policy broke a rule of the contract.

    Attributes
    ----------
    kind : str
        ``"evader"`` or ``"pursuer"``.
    name : str
        The registered name.
    rule : str
        The rule broken, a key of :data:`CONTRACT`.
    """

    def __init__(self, kind: str, name: str, rule: str, detail: str):
        self.kind, self.name, self.rule, self.detail = kind, name, rule, detail
        super().__init__(f"{kind} policy {name!r} breaks rule {rule!r}: {detail}")


def check_scenario(steps: int = 3) -> Scenario:
    """The default scenario of the checks: the built-in ``two-in-clutter``, made cheap.

    Its field is reduced to 64 cells and its run to ``steps`` steps.

    Examples
    --------
    >>> s = check_scenario()
    >>> s.name, s.field.cells, s.pursuers.count
    ('two-in-clutter', 64, 2)
    """
    s = load_scenario("two-in-clutter")
    return s.with_(field=dict(cells=_CHECK_CELLS), sim=dict(steps=int(steps)))


def scenario_for(
    kind: str, name: str, options: Mapping[str, Any] | None = None, steps: int = 3
) -> Scenario:
    """The scenario a policy is checked on by default: :func:`check_scenario`, or, for a
    policy made for one game that it is not (``example_game``: a learned policy's checkpoint
    says its team size and dimension), the first built-in scenario of that game, made as
    cheap (64 cells, ``steps`` steps). A game no built-in scenario has, or an unknown name,
    gets :func:`check_scenario` (the checks then say what is wrong).

    Examples
    --------
    >>> scenario_for("pursuer", "voronoi").name
    'two-in-clutter'
    """
    s = check_scenario(steps)
    try:
        cls = policy_class(kind, name)
    except EvadeError:
        return s
    preset = preset_of(kind, name)
    opts = {**(dict(preset.options) if preset is not None else {}), **dict(options or {})}
    game = cls.example_game(opts) if hasattr(cls, "example_game") else None
    if game is None or game == (int(s.pursuers.count), int(s.world.dim)):
        return s
    for other in builtin_scenarios():
        sc = load_scenario(other)
        if (int(sc.pursuers.count), int(sc.world.dim)) == tuple(game):
            return sc.with_(field=dict(cells=_CHECK_CELLS), sim=dict(steps=int(steps)))
    return s


def _random_velocities(rng: np.random.Generator, n: int, d: int, speed: float) -> np.ndarray:
    u = rng.normal(size=(n, d))
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    return u * (speed * rng.uniform(0.0, 1.0, size=(n, 1)))


def check_states(
    scenario: Scenario, *, seed: int = 0, steps: int = 3, random_states: int = 2
) -> list[State]:
    """The states :func:`check_policy` feeds a policy, all with positions in the free space.

    1. The scenario's start at t = 0, every velocity zero.
    2. Steps 1 … ``steps`` of a run of the scenario (``evade.simulate`` with its own policies,
       seed ``seed``, not stopped at capture), with the velocities of the last step.
    3. ``random_states`` states with the evader and every pursuer at random free points
       (``pursuers.radius`` from the walls, the pursuers at least two radii from the
       evader) and random velocities no faster than the agents' speeds, drawn from
       ``np.random.default_rng(seed)``.

    Parameters
    ----------
    scenario : Scenario
    seed : int, default 0
    steps : int, default 3
    random_states : int, default 2

    Returns
    -------
    list of State

    Examples
    --------
    >>> states = check_states(check_scenario(), steps=2, random_states=1)
    >>> [s.step for s in states], states[0].pursuers.shape
    ([0, 1, 2, 3], (2, 2))
    >>> bool(np.all(states[0].evader_velocity == 0))
    True
    """
    run = simulate(
        scenario.with_(sim=dict(steps=int(steps), seed=int(seed))), stop_on_capture=False
    )
    dt = run.dt
    states = [
        State(
            t=0.0,
            step=0,
            evader=run.evader[0].copy(),
            evader_velocity=np.zeros_like(run.evader[0]),
            pursuers=run.pursuers[0].copy(),
            pursuer_velocities=np.zeros_like(run.pursuers[0]),
        )
    ]
    for k in range(1, run.steps + 1):
        states.append(
            State(
                t=float(run.times[k]),
                step=k,
                evader=run.evader[k].copy(),
                evader_velocity=(run.evader[k] - run.evader[k - 1]) / dt,
                pursuers=run.pursuers[k].copy(),
                pursuer_velocities=(run.pursuers[k] - run.pursuers[k - 1]) / dt,
            )
        )
    L, d = run.pursuers.shape[1:]
    radius = float(scenario.pursuers.radius)
    rng = np.random.default_rng(seed)
    # free positions as a tournament draws them: every agent a radius from the walls, the
    # pursuers two radii from the evader and from each other
    draw = scenario.with_(
        starts=Starts(mode="uniform", min_separation=2 * radius, clearance=radius, count=L)
    )
    for j in range(int(random_states)):
        placed = sample_starts(draw, rng)
        pts = np.vstack([placed.evader.start, placed.pursuer_starts])
        k = run.steps + 1 + j
        states.append(
            State(
                t=float(k * dt),
                step=k,
                evader=pts[0],
                evader_velocity=_random_velocities(rng, 1, d, scenario.evader.speed)[0],
                pursuers=pts[1:],
                pursuer_velocities=_random_velocities(rng, L, d, scenario.pursuers.speed),
            )
        )
    return states


def _context(scenario: Scenario, kind: str, seed: int) -> PolicyContext:
    return policy_context(
        scenario, kind, np.random.default_rng(seed), len(scenario.pursuer_starts)
    )


_FIELDS = ("evader", "evader_velocity", "pursuers", "pursuer_velocities")


def _copy_state(s: State) -> State:
    return State(
        t=s.t,
        step=s.step,
        **{f: np.array(getattr(s, f), dtype=float, copy=True) for f in _FIELDS},
    )


def _changed(before: State, after: State) -> str | None:
    """The first field of ``after`` that differs from ``before`` (None if none does)."""
    if after.t != before.t or after.step != before.step:
        return "t/step"
    for f in _FIELDS:
        a, b = np.asarray(getattr(after, f)), getattr(before, f)
        if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
            return f
    return None


def check_policy(
    kind: str,
    name: str,
    options: Mapping[str, Any] | None = None,
    *,
    scenario: Scenario | None = None,
    seed: int = 0,
    steps: int = 3,
    random_states: int = 2,
) -> None:
    """Check the registered policy ``name`` against the policy contract (:data:`CONTRACT`).

    Two policies are built alike, ``make_evader(name, ctx, options)`` (or ``make_pursuers``)
    with an :class:`~evade.PolicyContext` from ``scenario`` whose ``rng`` is
    ``np.random.default_rng(seed)``; both are fed the same :func:`check_states` in turn,
    each its own copy, and every output is checked.

    Parameters
    ----------
    kind : {"evader", "pursuer"}
        An evader or a pursuer team.
    name : str
        The registered name (``evade.policies.policy_names(kind)`` lists them).
    options : mapping, optional
        The policy's options, as a scenario file's extra keys would give them.
    scenario : Scenario, optional
        The world, speeds, step, field and team the policy is built for and the run the
        states come from; default :func:`check_scenario` (``two-in-clutter`` at 64 cells).
    seed : int, default 0
        Seeds both policies' generators, the run and the random states.
    steps : int, default 3
        Steps of the run whose states are fed.
    random_states : int, default 2
        Further states at random free positions.

    Raises
    ------
    PolicyCheckError
        (an ``AssertionError``) naming the policy and the broken rule.
    ValueError
        For a ``kind`` other than ``"evader"`` or ``"pursuer"``.

    Examples
    --------
    >>> check_policy("evader", "straight", {"heading": 30.0})
    >>> check_policy("pursuer", "pure-pursuit", seed=3)
    >>> try:
    ...     check_policy("evader", "no-such-policy")
    ... except PolicyCheckError as e:
    ...     print(e.rule)
    registered
    """
    if kind not in _KINDS:
        raise ValueError(f"kind must be 'evader' or 'pursuer', got {kind!r}")
    if scenario is None:
        scenario = scenario_for(kind, name, options, steps)

    def fail(rule: str, detail: str) -> PolicyCheckError:
        return PolicyCheckError(kind, name, rule, detail)

    if name not in policy_names(kind):
        raise fail("registered", f"not among the {kind} policies {policy_names(kind)}")
    states = check_states(scenario, seed=seed, steps=steps, random_states=random_states)
    make = make_evader if kind == "evader" else make_pursuers
    opts = dict(options or {})
    policies = []
    for _ in range(2):
        ctx = _context(scenario, kind, seed)
        try:
            policies.append(make(name, ctx, opts))
        except Exception as exc:
            raise fail(
                "build", f"Cls(ctx, **{opts!r}) raised {type(exc).__name__}: {exc}"
            ) from exc
    speed = ctx.speed
    d = len(states[0].evader)
    expected = (d,) if kind == "evader" else (ctx.team_size, d)

    given: list[tuple[State, State, str]] = []  # (copy kept, state handed over, where)
    for i, state in enumerate(states):
        where = f"at state {i} (step {state.step}, t = {state.t:g})"
        out = []
        for policy in policies:
            handed = _copy_state(state)
            given.append((_copy_state(state), handed, where))
            try:
                v = policy.act(handed)
            except Exception as exc:
                raise fail("act", f"act raised {type(exc).__name__}: {exc} {where}") from exc
            # every state handed over so far: a policy may keep one and change it later
            for kept, seen, at in given:
                changed = _changed(kept, seen)
                if changed is not None:
                    late = "" if seen is handed else f" handed over {at}"
                    raise fail("state unchanged", f"act modified state.{changed}{late} {where}")
            try:
                a = np.array(v, dtype=float)
            except (TypeError, ValueError) as exc:
                raise fail(
                    "shape", f"act returned {type(v).__name__}, not an array {where}"
                ) from exc
            if a.shape != expected:
                raise fail("shape", f"act returned shape {a.shape}, expected {expected} {where}")
            if not np.all(np.isfinite(a)):
                raise fail("finite", f"act returned {a.tolist()} {where}")
            norms = np.linalg.norm(a.reshape(-1, d), axis=1)
            if np.any(norms > speed * (1 + SPEED_RTOL)):
                raise fail(
                    "speed",
                    f"act returned |v| = {float(norms.max()):.12g} > ctx.speed = {speed:g} "
                    f"{where}",
                )
            out.append(a)
        if not np.array_equal(out[0], out[1]):
            raise fail(
                "deterministic",
                f"two policies built alike returned {out[0].tolist()} and {out[1].tolist()} "
                f"{where}",
            )
        for policy in policies:
            _check_info(policy, fail, where)


def _check_info(policy, fail, where: str) -> None:
    info = getattr(policy, "info", None)
    if not callable(info):
        raise fail("info", f"{type(policy).__name__} has no info() method")
    try:
        got = info()
    except Exception as exc:
        raise fail("info", f"info() raised {type(exc).__name__}: {exc} {where}") from exc
    if not isinstance(got, Mapping):
        raise fail("info", f"info() returned {type(got).__name__}, not a Mapping {where}")


def _scenario_or_default(scenario: Scenario | None, steps: int) -> Scenario:
    return check_scenario(steps) if scenario is None else scenario


def check_all_policies(
    kinds: Iterable[str] = _KINDS,
    *,
    options: Mapping[str, Mapping[str, Any]] | None = None,
    scenario: Scenario | None = None,
    seed: int = 0,
    steps: int = 3,
) -> list[tuple[str, str]]:
    """:func:`check_policy` on every registered policy of ``kinds``; all failures at once.

    Parameters
    ----------
    kinds : iterable of {"evader", "pursuer"}, default both
    options : mapping of name (or of ``(kind, name)``) to options, optional
        Options of the policies that need some (a ``(kind, name)`` key for one kind alone:
        the ``learned`` evader and team read different checkpoints). Without an entry, a policy's
        ``example_options(world)`` (see :class:`~evade.policies.PolicyBase`) are used, e.g. a
        ``target`` for the ``harmonic`` evader; a policy with a required option given by
        neither fails the ``build`` rule. A policy whose ``example_options`` returns None
        has no example without a file made for the game (the ``learned`` policies need a
        checkpoint trained for it): it is checked only when ``options`` names it, and
        otherwise left out of the list returned.
    scenario, seed, steps
        As for :func:`check_policy`.

    Returns
    -------
    list of (kind, name)
        The policies checked, every one of which passed.

    Raises
    ------
    PolicyCheckError
        Listing every failure (its ``rule`` is that of the first).

    Examples
    --------
    >>> checked = check_all_policies(["pursuer"], steps=1)
    >>> ("pursuer", "surround-block") in checked and ("pursuer", "voronoi") in checked
    True
    """
    options = dict(options or {})
    checked, failures = [], []
    for kind in kinds:
        runnable = set(runnable_names(kind))
        for name in policy_names(kind):
            opts = options.get((kind, name), options.get(name))
            cls = policy_class(kind, name)
            if opts is None and getattr(cls, "requires_options", ()) and name in runnable:
                opts = {}  # a preset gives what its base requires (a shipped checkpoint)
            if opts is None:
                # a policy that needs options may say which ones work (PolicyBase's
                # example_options); the checker asks it for the scenario's world
                example = getattr(cls, "example_options", None)
                opts = example(_scenario_or_default(scenario, steps).world) if example else None
                if example is not None and opts is None:
                    continue  # no example without a file made for the game (a checkpoint)
            missing = [
                p
                for p, param in policy_options(kind, name).items()
                if param.default is param.empty and p not in (opts or {})
            ]
            try:
                if missing:
                    raise PolicyCheckError(
                        kind,
                        name,
                        "build",
                        f"required option(s) {', '.join(missing)} not given: pass "
                        f"options={{{name!r}: {{...}}}}",
                    )
                check_policy(kind, name, opts, scenario=scenario, seed=seed, steps=steps)
            except PolicyCheckError as exc:
                failures.append(exc)
            else:
                checked.append((kind, name))
    if failures:
        first = failures[0]
        err = PolicyCheckError(
            first.kind,
            first.name,
            first.rule,
            first.detail
            + "".join(f"\n{f.kind} policy {f.name!r}: {f.rule}: {f.detail}" for f in failures[1:]),
        )
        err.failures = failures
        raise err
    return checked
