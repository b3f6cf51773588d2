"""The Poisson evader's parts: its options dataclass, the speed model, presets as data."""

import dataclasses

import numpy as np
import pytest

from evade import EvadeError, World
from evade.policies import Preset, make_evader, policy_options, preset_of, register_evader
from evade.policies.evaders.poisson_parts import (
    SPEED_MODELS,
    PoissonOptions,
    PursuerSpeeds,
)
from evade.policies.registry import STRONG_OPTIONS, unregister


@pytest.mark.parametrize(
    "option, value",
    [("lookahead", 6.0), ("switch_margin", 0.1), ("pass_margin", 0.2), ("target_margin", 0.1),
     ("race", 0.5), ("no_return", 0.2)],
)  # fmt: skip
def test_the_gradient_mode_refuses_the_options_it_does_not_use(option, value):
    with pytest.raises(EvadeError, match=rf"^evader\.{option}: used only in mode"):
        PoissonOptions(mode="gradient", **{option: value})
    PoissonOptions(mode="equilibrium", **{option: value})  # the tracker uses it
    PoissonOptions(mode="gradient", line_search=False, reach=0.25, lead=0.5)  # these it does


def test_the_options_are_frozen_checked_and_name_the_field():
    o = PoissonOptions(lookahead=3, reach=1)
    assert isinstance(o.lookahead, float) and isinstance(o.reach, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.reach = 0.5
    for bad, field in ((dict(speeds="mean"), "speeds"), (dict(reach_speed="x"), "reach_speed"),
                       (dict(race_speed=3), "race_speed"), (dict(lookahead=0.5), "lookahead"),
                       (dict(tol=2.0), "tol"), (dict(trapped="hide"), "trapped"),
                       (dict(target_margin=-1), "target_margin")):  # fmt: skip
        with pytest.raises(EvadeError, match=rf"^evader\.{field}: "):
            PoissonOptions(**bad)
    with pytest.raises(EvadeError, match=r"^evader\.speed: not an option"):
        make_evader("poisson", _ctx(), {"speed": "max"})


def _ctx(world=None, cells=64):
    from evade import FieldConfig, PolicyContext

    return PolicyContext(
        world=world or World(), speed=1.0, dt=0.05, rng=np.random.default_rng(0),
        field=FieldConfig(cells=cells), pursuer_radius=0.3, capture_radius=0.15,
        evader_speed=1.0, pursuer_speed=0.8, team_size=2,
    )  # fmt: skip


def test_one_speed_model_for_every_part():
    # reach_speed and race_speed default to `speeds`, and each may name any model
    o = PoissonOptions(speeds="max")
    assert (o.reach_speeds, o.race_speeds) == ("max", "max")
    o = PoissonOptions(speeds="seen", race_speed="closing")
    assert (o.reach_speeds, o.race_speeds) == ("seen", "closing")
    assert o.needs_seen and not PoissonOptions().needs_seen
    for model in SPEED_MODELS:
        PoissonOptions(reach_speed=model, race_speed=model, speeds=model)


def test_the_speed_model_against_hand_computed_speeds(make_state):
    sp = PursuerSpeeds(_ctx())
    x = np.array([5.0, 5.0])
    P = np.array([[2.0, 5.0], [8.0, 5.0]])
    V = np.array([[0.6, 0.0], [0.3, 0.4]])  # the first runs at the point (5, 5), speed 0.6
    st = make_state(x, P, V)
    Y = np.array([[5.0, 5.0], [2.0, 9.0]])
    np.testing.assert_allclose(sp.toward("max", st, Y), np.full((2, 2), 0.8))
    np.testing.assert_allclose(sp.toward("current", st, Y), [[0.6, 0.5], [0.6, 0.5]])
    # closing: the part of each velocity toward each point, 0 when moving away
    want = np.array([[0.6, 0.0], [0.0, max((0.3 * -6 + 0.4 * 4) / np.hypot(6, 4), 0.0)]])
    np.testing.assert_allclose(sp.toward("closing", st, Y), want, atol=1e-15)
    # seen: the fastest so far; observing a slower state keeps the faster speed
    sp.observe(st)
    sp.observe(make_state(x, P, np.zeros((2, 2))))
    np.testing.assert_allclose(sp.toward("seen", st, Y[:1]), [[0.6, 0.5]])
    np.testing.assert_allclose(sp.seen, [0.6, 0.5])


def test_race_with_closing_speeds_ignores_a_pursuer_running_away(make_state):
    # a way out ahead of a pursuer that runs from it stays open; coming at it, it closes
    ev = make_evader("poisson", _ctx(), {"race": 1.0, "race_speed": "closing"})
    x = np.array([5.0, 5.0])
    Y = np.array([[3.0, 5.0]])  # 2 s for the evader; 1 − 0.15 = 0.85 for the pursuer
    P = np.array([[2.0, 5.0], [9.0, 9.0]])
    away = make_state(x, P, [[-0.8, 0.0], [0.0, 0.0]])
    toward = make_state(x, P, [[0.8, 0.0], [0.0, 0.0]])
    assert ev.race_open(x, Y, state=away).tolist() == [True]
    assert ev.race_open(x, Y, state=toward).tolist() == [False]
    with pytest.raises(EvadeError, match="race_open: no state"):
        ev.race_open(x, Y)  # before any act, a state must be given


def test_presets_are_data_over_a_class():
    # the strongest setting but reach_speed, which the speed model `speeds` sets (its
    # default "current" is the setting's)
    mine = {k: v for k, v in STRONG_OPTIONS.items() if k != "reach_speed"}
    assert preset_of("evader", "poisson").options == mine
    assert preset_of("evader", "poisson-strong").defaults(2) == mine
    assert preset_of("evader", "poisson").defaults(3)["reach"] == 0.0
    assert preset_of("evader", "poisson-paper") is None
    assert preset_of("pursuer", "voronoi-geodesic").options == {"metric": "geodesic"}
    base = policy_options("evader", "poisson-paper")
    mine = policy_options("evader", "poisson")
    ev = make_evader("poisson", _ctx(), {"speeds": "seen"})  # one model for every part
    assert (ev.reach_speed, ev.race_speed) == ("seen", "seen")
    assert set(base) == set(mine)
    assert {k for k in base if base[k].default != mine[k].default} == {"reach", "trapped"}
    register_evader("test-cautious", Preset("poisson-paper", {"race": 1.0}))
    try:
        ev = make_evader("test-cautious", _ctx())
        assert (ev.race, ev.race_speed, ev.reach) == (1.0, "current", 0.0)
        assert make_evader("test-cautious", _ctx(), {"race": 0.5}).race == 0.5  # given wins
        with pytest.raises(ValueError, match="not itself a preset"):
            register_evader("test-twice", Preset("test-cautious", {}))
        register_evader("test-typo", Preset("poisson-paper", {"rech": 0.2}))
        with pytest.raises(EvadeError, match=r"preset 'test-typo' sets 'rech'"):
            make_evader("test-typo", _ctx())
        with pytest.raises(EvadeError, match=r"preset 'test-typo' sets 'rech'"):
            policy_options("evader", "test-typo")
    finally:
        unregister("evader", "test-cautious")
        unregister("evader", "test-typo")


def test_info_reports_the_discs_and_the_equilibrium(make_state):
    ev = make_evader("poisson", _ctx())
    st = make_state([5.0, 5.0], [[2.0, 5.0], [8.0, 8.0]], [[0.5, 0.0], [0.0, 0.0]])
    ev.act(st)
    info = ev.info()
    C, R = info["discs"]
    C2, R2 = ev.discs_for(st)
    np.testing.assert_array_equal(C, C2)
    np.testing.assert_array_equal(R, R2)
    assert R[0] > 0.3 and R[1] == 0.3  # the moving pursuer's disc grown, the other's not
    np.testing.assert_array_equal(info["equilibrium"], ev.equilibrium)
    # looking changes nothing; it takes the next step (warm-started from the last
    # solution, so N moves by less than the accuracy rule's bound here: the same state)
    look = ev.look(st)
    assert ev.info()["solution"] is info["solution"] and ev.solution.serial == 1
    h = ev.field.h
    assert np.linalg.norm(look["equilibrium"] - info["equilibrium"]) < 0.5 * h


def test_a_fork_takes_only_the_origins_solutions_up_to_the_fork_as_its_own():
    # solutions the origin makes after the fork belong to another state of its workspace:
    # the fork starts from them as from a foreign array, never as from its own last solve
    from evade import Box, PoissonField

    world = World(boundary=Box((0.0, 0.0, 0.0), (4.0, 4.0, 4.0)))
    root = PoissonField(world, cells=16)
    s1 = root.solve([(1.0, 1.0, 1.0)], 0.6)
    f = root.fork()
    f.solve([(1.2, 1.0, 1.0)], 0.6, x0=s1, tol=1e-3)
    rb = root.solve([(3.0, 3.0, 3.0)], 0.6, x0=s1, tol=1e-3)  # the same serial as the fork's
    got = f.solve([(1.4, 1.0, 1.0)], 0.6, x0=rb, tol=1e-3)
    want = PoissonField(world, cells=16).solve([(1.4, 1.0, 1.0)], 0.6, x0=rb, tol=1e-3)
    # a foreign solution: no warm start, as a fresh field takes it
    np.testing.assert_array_equal(got.V, want.V)
    again = root.fork().solve([(1.4, 1.0, 1.0)], 0.6, x0=rb, tol=1e-3)  # forked after rb
    b = root.solve([(1.4, 1.0, 1.0)], 0.6, x0=rb, tol=1e-3)
    np.testing.assert_array_equal(again.V, b.V)


def test_a_policy_whose_info_has_other_discs_still_runs():
    from evade import load_scenario, simulate
    from evade.policies import PolicyBase

    class Odd(PolicyBase):
        def act(self, state):
            return np.zeros(2)

        def info(self):
            return {"discs": [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)]}  # not (centres, radius)

    register_evader("test-odd-discs", Odd)
    try:
        s = load_scenario("open-square").with_(
            evader=dict(policy="test-odd-discs", params={}), sim=dict(steps=3)
        )
        r = simulate(s)
        assert r.discs is not None and np.all(np.isnan(r.discs[0]))
    finally:
        unregister("evader", "test-odd-discs")
