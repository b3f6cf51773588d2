"""BatchEngine: many episodes stepped together are each the run of its own Engine."""

from __future__ import annotations

import numpy as np
import pytest

from evade import Engine, EvadeError, load_scenario
from evade.sim.batch import BatchEngine


@pytest.mark.parametrize(
    "name, policy, learned",
    [
        ("two-in-clutter", "flee", True),
        ("round-room", "random-walk", False),
        ("cage-3d", "random-walk", False),
        ("tb3-arena", "flee", True),
    ],
)
def test_each_episode_is_its_own_engines_run(name, policy, learned):
    s = load_scenario(name).with_(evader=dict(policy=policy, params={}), sim=dict(steps=120))
    B = 3
    be = BatchEngine(s, B)
    engs = [Engine(s) for _ in range(B)]
    for k in range(B):
        be.reset(k, seed=20 + k)
        engs[k].reset(seed=20 + k)
    rng = np.random.default_rng(0)
    d = be.dim
    for _ in range(120):
        act = ~be.done
        if not act.any():
            break
        A = rng.uniform(-2, 2, (B, d)) if learned else None
        be.step(evader_velocities=A, active=act)
        for k in range(B):
            if act[k]:
                engs[k].step(evader_velocity=None if A is None else A[k])
    for k in range(B):
        X, V = engs[k].agent_arrays()
        np.testing.assert_array_equal(be.positions[k], X)
        np.testing.assert_array_equal(be.velocities[k], V)
        assert be.captured[k] == engs[k].captured
        assert be.steps[k] == engs[k].step_count
        if engs[k].captured:
            assert be.capture_time[k] == engs[k].capture_time


def test_partly_given_pursuer_velocities_and_errors():
    s = load_scenario("ring-of-eight").with_(evader=dict(policy="flee", params={}))
    be = BatchEngine(s, 2)
    ref = Engine(s)
    be.reset(0, seed=1)
    be.reset(1, seed=1)
    ref.reset(seed=1)
    vp = np.full((2, 8, 2), np.nan)  # NaN rows: the team policy moves those pursuers
    vp[:, 0] = [0.0, 0.0]
    info = ref.step()
    be.step(pursuer_velocities=vp)
    team = info.pursuer_velocities
    moved = be.velocities[0, 2:]
    np.testing.assert_allclose(moved, team[1:], atol=1e-12)
    np.testing.assert_array_equal(be.velocities[0, 1], [0.0, 0.0])
    with pytest.raises(EvadeError, match="same world"):
        be.reset(0, seed=0, scenario=load_scenario("open-square"))
    be.captured[1] = True
    with pytest.raises(RuntimeError, match="over"):
        be.step()


def test_pure_pursuits_batch_act_is_its_act_to_the_bit():
    from evade import make_pursuers
    from evade.policies import State
    from evade.sim import policy_context

    s = load_scenario("ring-of-eight")
    rng = np.random.default_rng(3)
    teams = [
        make_pursuers("pure-pursuit", policy_context(s, "pursuer", np.random.default_rng(k)))
        for k in range(4)
    ]
    X = rng.uniform(0, 10, (4, 9, 2))
    X[2, 3] = X[2, 0]  # a pursuer on the evader: a zero direction
    V = rng.normal(size=(4, 9, 2))
    W = type(teams[0]).act_batch(teams, X, V)
    for b, t in enumerate(teams):
        st = State(t=0.0, step=0, evader=X[b, 0], evader_velocity=V[b, 0],
                   pursuers=X[b, 1:], pursuer_velocities=V[b, 1:])  # fmt: skip
        np.testing.assert_array_equal(W[b], t.act(st))
    geo = make_pursuers("pure-pursuit", policy_context(s, "pursuer", rng), {"metric": "geodesic"})
    assert type(geo).act_batch([geo], X[:1], V[:1]) is None


def test_threads_change_nothing_and_the_default_threads_only_field_solvers():
    """Poisson evaders stepped on one thread, on two and with the default (the cores, for
    policies that solve a field) give the same positions to the bit; a batch of policies
    that solve nothing keeps to one thread by default."""
    s = load_scenario("ring-of-eight").with_(field=dict(cells=56), sim=dict(steps=12))
    runs = []
    for threads in (1, 2, None):
        be = BatchEngine(s, 3, threads=threads)
        for k in range(3):
            be.reset(k, seed=5 + k)
        for _ in range(12):
            be.step()
        runs.append(be.positions.copy())
        if threads is None:
            import os

            assert be.threads == min(3, os.cpu_count() or 1)
        be.close()
    assert runs[0].tobytes() == runs[1].tobytes() == runs[2].tobytes()
    flee = BatchEngine(s.with_(evader=dict(policy="flee", params={})), 2)
    flee.reset(0, seed=0)
    flee.reset(1, seed=1)
    flee.step()
    assert flee.threads == 1
