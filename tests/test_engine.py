"""The stepping engine owns the state; simulate() is a loop over it; the registry is lazy."""

import subprocess
import sys

import numpy as np
import pytest

from evade import Engine, EvadeError, load_scenario, simulate
from evade.policies import (
    Policy,
    PolicyBase,
    entry_point,
    make_evader,
    policy_class,
    policy_names,
    register_evader,
    unregister,
)


def _small(name="two-in-clutter", steps=40, **sim):
    s = load_scenario(name)
    return s.with_(field=dict(cells=64), sim=dict(steps=steps, **sim))


@pytest.mark.parametrize("evader", ["poisson", "random-walk"])
def test_stepping_by_hand_gives_simulate(evader):
    s = _small().with_(evader=dict(policy=evader))
    ref = simulate(s)
    eng = Engine(s)
    eng.reset()
    while not eng.done:
        info = eng.step()
        assert info.state.step == eng.step_count
        assert np.allclose(info.state.evader, eng.state.evader)
    got = eng.result()
    assert np.array_equal(got.evader, ref.evader)
    assert np.array_equal(got.pursuers, ref.pursuers)
    assert np.array_equal(got.equilibrium, ref.equilibrium, equal_nan=True)
    assert got.metrics() == ref.metrics()


def test_reset_with_a_seed_replays_and_another_seed_differs():
    s = _small().with_(evader=dict(policy="random-walk"))
    eng = Engine(s)
    runs = []
    for seed in (3, 3, 4):
        eng.reset(seed)
        while not eng.done:
            eng.step()
        runs.append(eng.result().evader)
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
    # the default seed is the scenario's
    eng.reset()
    while not eng.done:
        eng.step()
    assert np.array_equal(eng.result().evader, simulate(s).evader)


def test_a_given_velocity_replaces_the_policy_and_is_capped():
    # an empty room, the evader in its middle: a step of dt at speed 1 is never cut
    s = load_scenario("open-square").with_(
        field=dict(cells=64), sim=dict(steps=5), evader=dict(policy="flee", start=(5.0, 5.0))
    )
    eng = Engine(s)
    x0 = eng.reset().evader
    assert s.world.signed_distance([x0])[0] < -1.0
    info = eng.step(evader_velocity=[10.0, 0.0])  # ten times the speed: capped to 1
    assert np.allclose(info.evader_velocity, [s.evader.speed, 0.0])
    assert np.allclose(info.state.evader - x0, [s.evader.speed * s.sim.dt, 0.0], atol=1e-12)
    # the pursuers still follow their own policy
    ref = Engine(s)
    ref.reset()
    assert np.allclose(info.pursuer_velocities, ref.step().pursuer_velocities)
    with pytest.raises(EvadeError, match="evader.policy"):
        eng.step(evader_velocity=[np.nan, 0.0])
    with pytest.raises(EvadeError, match="expected shape"):
        eng.step(pursuer_velocities=np.zeros(3))


def test_the_result_carries_the_seed_of_the_run():
    s = _small(steps=4).with_(evader=dict(policy="random-walk"))
    eng = Engine(s)
    eng.reset(seed=7)
    while not eng.done:
        eng.step()
    r = eng.result()
    assert r.metrics()["seed"] == 7
    again = simulate(r.scenario)  # the scenario of the result replays the run
    assert np.array_equal(again.evader, r.evader)


def test_policies_of_the_first_interface_still_run():
    # act() alone, and an `equilibrium` attribute: what evade 0.1 asked of a policy
    class Old:
        def __init__(self, ctx):
            self.equilibrium = np.array([1.0, 2.0])

        def act(self, state):
            return np.zeros(2)

    register_evader("test-old-style", Old)
    try:
        r = simulate(_small(steps=3).with_(evader=dict(policy="test-old-style")))
        # N at every time it acted; at the final time it is not asked again (no look())
        assert np.allclose(r.equilibrium[:-1], [1.0, 2.0])
        assert np.all(np.isnan(r.equilibrium[-1]))
    finally:
        unregister("evader", "test-old-style")


@pytest.mark.parametrize("params", [{}, {"reach": 0.25, "trapped": "flee"}])
def test_a_result_never_makes_the_evader_act(params):
    # the final N comes from the evader's look(), which leaves it as it was: its field,
    # solution and target; and N there is what one more act() would have given
    s = _small(steps=6).with_(evader=dict(params=params))
    eng = Engine(s, stop_on_capture=False)
    eng.reset()
    while not eng.done:
        eng.step()
    ev = eng.evader
    before = (ev.solution, ev.target, ev.discs, ev.field.hierarchy, ev.field.changed_boxes())
    serial = ev.field._serial
    r = eng.result()
    r2 = eng.result()
    assert ev.field._serial == serial  # the evader's own field solved nothing
    after = (ev.solution, ev.target, ev.discs, ev.field.hierarchy, ev.field.changed_boxes())
    assert after[0] is before[0] and after[3] is before[3] and after[4] == before[4]
    np.testing.assert_array_equal(after[1], before[1])
    np.testing.assert_array_equal(r.equilibrium, r2.equilibrium)
    ev.act(eng.state)  # the step a look stands for
    np.testing.assert_array_equal(r.equilibrium[-1], ev.equilibrium)
    C, R = r.discs
    np.testing.assert_array_equal(C[-1], ev.discs[0])
    np.testing.assert_array_equal(R[-1], np.broadcast_to(ev.discs[1], R[-1].shape))


def test_the_engine_refuses_to_run_past_the_end_or_before_reset():
    eng = Engine(_small(steps=1))
    for touch in (lambda: eng.step(), lambda: eng.state, lambda: eng.done, eng.result):
        with pytest.raises(RuntimeError, match="reset"):
            touch()
    eng.reset()
    eng.step()
    assert eng.done
    with pytest.raises(RuntimeError, match="done"):
        eng.step()


def test_capture_ends_the_run_at_the_capture_step():
    s = load_scenario("open-square").with_(field=dict(cells=64), sim=dict(steps=2000))
    eng = Engine(s)
    eng.reset()
    while not eng.done:
        info = eng.step()
    assert info.captured and eng.captured
    assert eng.step_count < 2000
    assert eng.capture_time <= eng.t + 1e-12
    assert eng.capture_time > eng.t - s.sim.dt - 1e-12


def test_policies_follow_the_protocol_and_report_info():
    eng = Engine(_small(steps=2))
    eng.reset()
    eng.step()
    assert isinstance(eng.evader, Policy) and isinstance(eng.pursuers, Policy)
    info = eng.evader.info()
    assert set(info) >= {"equilibrium", "target", "path"}
    assert eng.evader.info()["equilibrium"].shape == (2,)


def test_listing_policies_imports_none_of_them():
    code = (
        "import sys, evade\n"
        "from evade.policies import policy_names\n"
        "names = policy_names('evader') + policy_names('pursuer')\n"
        "assert 'poisson' in names and 'voronoi' in names\n"
        "loaded = [m for m in sys.modules if m.startswith('evade.policies.evaders.')\n"
        "          or m.startswith('evade.policies.pursuers.')]\n"
        "assert loaded == [], loaded\n"
        "heavy = [m for m in ('matplotlib', 'numba', 'dask') if m in sys.modules]\n"
        "assert heavy == [], heavy\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_entry_points_load_on_first_use_and_names_are_unique():
    register_evader("test-lazy-flee", "evade.policies.evaders.basic:FleeEvader")
    try:
        assert entry_point("evader", "test-lazy-flee") == "evade.policies.evaders.basic:FleeEvader"
        cls = policy_class("evader", "test-lazy-flee")
        assert cls.__name__ == "FleeEvader"
        with pytest.raises(ValueError, match="already registered"):
            register_evader("test-lazy-flee", "evade.policies.evaders.basic:StraightEvader")
    finally:
        unregister("evader", "test-lazy-flee")
    assert "test-lazy-flee" not in policy_names("evader")
    register_evader("test-broken", "evade.policies.evaders.basic:NoSuchClass")
    try:
        with pytest.raises(EvadeError, match="cannot load"):
            policy_class("evader", "test-broken")
    finally:
        unregister("evader", "test-broken")
    with pytest.raises(EvadeError, match=r"^evader\.policy: unknown evader policy 'nope'"):
        make_evader("nope", None)


def test_a_class_registered_by_decorator_runs_in_the_engine():
    @register_evader("test-still")
    class Still(PolicyBase):
        def act(self, state):
            return np.zeros(2)

    try:
        s = _small(steps=3).with_(evader=dict(policy="test-still"))
        r = simulate(s)
        assert np.allclose(r.evader, r.evader[0])
    finally:
        unregister("evader", "test-still")


def test_the_grid_check_is_the_same_for_scenarios_and_fields():
    from evade import PoissonField, validate_scenario

    # a radius of exactly 1.5 cells (up to rounding) passes both, or fails both
    for cells, radius in ((50, 0.3), (49, 0.3), (64, 0.234375)):
        s = load_scenario("open-square").with_(
            field=dict(cells=cells), pursuers=dict(radius=radius)
        )
        try:
            validate_scenario(s)
            ok_scenario = True
        except EvadeError:
            ok_scenario = False
        try:
            PoissonField(s.world, cells=cells).solve([(2.0, 2.0)], radius=radius)
            ok_field = True
        except EvadeError:
            ok_field = False
        assert ok_scenario == ok_field, (cells, radius)


def test_an_alias_leaves_the_class_its_name():
    from evade.policies.evaders.basic import FleeEvader

    before = policy_class("evader", "flee").name
    register_evader("test-alias-flee", FleeEvader)
    try:
        assert policy_class("evader", "test-alias-flee") is FleeEvader
        assert FleeEvader.name == before == "flee"
    finally:
        unregister("evader", "test-alias-flee")


def test_all_nan_rows_of_given_team_velocities_are_the_team_policys():
    s = load_scenario("ring-of-eight").with_(evader=dict(policy="flee", params={}))
    ref, eng = Engine(s), Engine(s)
    ref.reset(seed=3)
    eng.reset(seed=3)
    team = ref.step().pursuer_velocities
    vp = np.full((8, 2), np.nan)
    vp[2] = [0.0, 0.0]
    info = eng.step(pursuer_velocities=vp)
    np.testing.assert_array_equal(info.pursuer_velocities[[0, 1, 3, 4, 5, 6, 7]],
                                  team[[0, 1, 3, 4, 5, 6, 7]])  # fmt: skip
    np.testing.assert_array_equal(info.pursuer_velocities[2], [0.0, 0.0])
    assert np.isnan(vp[0]).all()  # the caller's array is not written
    half = np.zeros((8, 2))
    half[1, 0] = np.nan  # a row only partly NaN is a bad velocity, not a request
    with pytest.raises(EvadeError, match="non-finite"):
        eng.step(pursuer_velocities=half)
