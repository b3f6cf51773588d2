"""Tests of the simulator: closed forms of pursuit, wall handling, determinism, settling."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from evade import (
    Circle,
    EvadeError,
    EvaderConfig,
    FieldConfig,
    Polygon,
    PursuersConfig,
    Rectangle,
    Ring,
    Scenario,
    SimConfig,
    World,
    register_pursuer,
    simulate,
)
from evade.policies import unregister

BIG = World(boundary=Rectangle((-100.0, -100.0), (100.0, 100.0)))


class _Still:
    """A team that never moves (test only)."""

    def __init__(self, ctx):
        self.n = ctx.team_size

    def act(self, state):
        return np.zeros((self.n, 2))

    def info(self):
        return {}


@pytest.fixture(autouse=True, scope="module")
def _still_team():
    """The standing team is registered for this module's tests only."""
    register_pursuer("test-simulate-still", _Still)
    yield
    unregister("pursuer", "test-simulate-still")


def chase(r0, theta0_deg, v_e, v_p, eps, dt, steps):
    """Pursuer at the origin, evader at (r0, 0) running at θ0 from the line of sight."""
    return Scenario(
        world=BIG,
        evader=EvaderConfig(
            policy="straight", start=(r0, 0.0), speed=v_e, params={"heading": theta0_deg}
        ),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((0.0, 0.0),), speed=v_p, capture_radius=eps
        ),
        sim=SimConfig(dt=dt, steps=steps),
    )


# --------------------------------------------------------------------------------------------
# pure pursuit against its closed form (docs/model.md §8)


@pytest.mark.parametrize("ratio", [0.3, 0.6])
@pytest.mark.parametrize("theta0", [0.0, 60.0, 90.0, 135.0])
def test_pure_pursuit_capture_time_matches_the_closed_form(theta0, ratio):
    r0, v_p, eps = 4.0, 1.0, 0.01
    v_e = ratio * v_p
    th = math.radians(theta0)
    T = (r0 * (v_p + v_e * math.cos(th)) - eps * (v_p + v_e)) / (v_p**2 - v_e**2)
    errors = []
    for dt in (0.02, 0.005):
        res = simulate(chase(r0, theta0, v_e, v_p, eps, dt, math.ceil(1.5 * T / dt)))
        assert res.captured
        assert res.dm[-1] < eps + v_p * dt + v_e * dt
        errors.append(abs(res.capture_time - T))
    coarse, fine = errors
    assert coarse <= 1.0 * 0.02, (T, errors)  # first order: error ≤ K·dt with K = 1
    assert fine <= 1.0 * 0.005, (T, errors)
    assert fine <= max(0.5 * coarse, 1e-9), (T, errors)  # and it shrinks with dt


def test_equal_speeds_perpendicular_start_never_capture_and_distance_tends_to_half():
    r0, v = 2.0, 1.0
    res = simulate(chase(r0, 90.0, v, v, 0.05, 0.01, 4000), stop_on_capture=False)
    assert not res.captured
    assert res.capture_time is None
    assert np.all(np.diff(res.dm) <= 1e-9)  # the pursuer never loses ground
    assert res.dm[-1] == pytest.approx(r0 / 2, rel=0.03)
    assert res.min_distance == pytest.approx(res.dm[-1], rel=1e-6)


def test_capture_is_found_inside_a_step():
    # head-on at 2 m/s closing speed with a huge step: distance 1.0 → -1.0 within one step
    s = Scenario(
        world=BIG,
        evader=EvaderConfig(
            policy="straight", start=(1.0, 0.0), speed=1.0, params={"heading": 180}
        ),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((0.0, 0.0),), speed=1.0, capture_radius=0.1
        ),
        sim=SimConfig(dt=1.0, steps=5),
    )
    res = simulate(s)
    assert res.captured and res.steps == 1
    assert res.capture_time == pytest.approx((1.0 - 0.1) / 2.0)
    assert res.dm[-1] > 0.1  # they crossed: the end of the step is past the capture
    assert res.min_distance <= 0.1
    full = simulate(s, stop_on_capture=False)
    assert full.steps == 5 and full.captured
    assert full.capture_time == pytest.approx(res.capture_time)


# --------------------------------------------------------------------------------------------
# surround and block


def _angle_gap(a, b):
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


@pytest.mark.parametrize("feedforward", [True, False])
def test_surround_block_slides_pursuers_toward_the_evader_heading(feedforward):
    heading = 30.0
    v_e = 1.0 if feedforward else 0.1  # without feed-forward the evader must be slow
    s = Scenario(
        world=BIG,
        evader=EvaderConfig(
            policy="straight", start=(0, 0), speed=v_e, params={"heading": heading}
        ),
        pursuers=PursuersConfig(
            policy="surround-block",
            ring=Ring(count=8, radius=3.0, phase=heading),  # pursuers 0 and 4 ahead/behind
            speed=5.0,
            params={"closing_speed": 0.5, "turn_rate": 0.3, "feedforward": feedforward},
        ),
        sim=SimConfig(dt=0.05, steps=6),
    )
    res = simulate(s)
    phi = math.radians(heading)
    rel = res.pursuers - res.evader[:, None, :]
    theta = np.arctan2(rel[..., 1], rel[..., 0])
    gap = _angle_gap(theta, phi)
    rho = np.linalg.norm(rel, axis=2)
    for k in range(1, res.steps):  # from step 1 on the evader's velocity is known
        for i in range(8):
            if i in (0, 4):  # exactly ahead/behind: sgn = 0, they stay on the line
                assert gap[k + 1, i] == pytest.approx(gap[k, i], abs=1e-9)
            else:
                assert gap[k + 1, i] < gap[k, i] - 1e-4, (k, i)
        assert np.all(rho[k + 1] < rho[k])  # and the ring closes


def test_random_walk_is_surrounded_by_surround_block():
    s = Scenario(
        world=World(),
        evader=EvaderConfig(policy="random-walk", start=(5, 5)),
        pursuers=PursuersConfig(policy="surround-block", ring=Ring(8, 3.0)),
        sim=SimConfig(dt=0.05, steps=400, seed=1),
    )
    res = simulate(s)
    assert res.captured
    assert res.dm[0] == pytest.approx(3.0)


# --------------------------------------------------------------------------------------------
# Voronoi pursuit against the Poisson evader


def test_voronoi_pursuers_capture_a_poisson_evader_at_equal_speed():
    s = Scenario(
        world=World(boundary=Rectangle((0, 0), (10, 10))),
        field=FieldConfig(cells=64),
        evader=EvaderConfig(policy="poisson", start=(5.0, 5.0), speed=1.0),
        pursuers=PursuersConfig(
            policy="voronoi",
            starts=((1.0, 1.0), (9.0, 1.5), (8.5, 9.0), (1.5, 8.0)),
            speed=1.0,
        ),
        sim=SimConfig(dt=0.05, steps=600),
    )
    res = simulate(s)
    assert res.captured
    assert res.capture_time < 30.0
    # the evader used its field all along: N(t) recorded at every step
    assert np.all(np.isfinite(res.equilibrium))
    assert res.dm[0] > 4.0


# --------------------------------------------------------------------------------------------
# nobody ever leaves the free space


@st.composite
def layouts(draw):
    kind = draw(st.sampled_from(["rectangle", "circle", "polygon"]))
    if kind == "rectangle":
        boundary = Rectangle((0.0, 0.0), (10.0, 8.0))
    elif kind == "circle":
        boundary = Circle((5.0, 5.0), 5.0)
    else:  # a non-convex L-shaped room
        boundary = Polygon([(0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10)])
    obstacles = []
    for _ in range(draw(st.integers(0, 4))):
        cx = draw(st.floats(0.5, 9.5))
        cy = draw(st.floats(0.5, 9.5))
        if draw(st.booleans()):
            obstacles.append(Circle((cx, cy), draw(st.floats(0.3, 1.5))))
        else:
            w = draw(st.floats(0.4, 3.0))
            h = draw(st.floats(0.4, 3.0))
            obstacles.append(Rectangle((cx, cy), (cx + w, cy + h)))
    world = World(boundary=boundary, obstacles=tuple(obstacles))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = world.bounds
    cand = np.column_stack([rng.uniform(x0, x1, 400), rng.uniform(y0, y1, 400)])
    free = cand[world.signed_distance(cand) < -0.05]
    n_p = draw(st.integers(1, 4))
    # a room too cluttered for the agents is no case: rejected, not silently passed
    assume(len(free) >= n_p + 1)
    return world, free[: n_p + 1], seed


CHEAP_EVADERS = ["straight", "flee", "random-walk"]
CHEAP_PURSUERS = ["pure-pursuit", "surround-block", "voronoi"]


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(
    layout=layouts(),
    evader=st.sampled_from(CHEAP_EVADERS),
    pursuers=st.sampled_from(CHEAP_PURSUERS),
    heading=st.floats(0.0, 360.0),
    speed=st.floats(0.5, 4.0),
    dt=st.sampled_from([0.05, 0.2, 0.5]),
)
def test_no_agent_ever_enters_an_obstacle_or_leaves_the_room(
    layout, evader, pursuers, heading, speed, dt
):
    world, starts, seed = layout
    params = {"heading": heading} if evader == "straight" else {}
    s = Scenario(
        world=world,
        evader=EvaderConfig(policy=evader, start=tuple(starts[0]), speed=speed, params=params),
        pursuers=PursuersConfig(
            policy=pursuers,
            starts=tuple(map(tuple, starts[1:])),
            speed=speed * 0.9,
            capture_radius=0.01,
        ),
        sim=SimConfig(dt=dt, steps=30, seed=seed % 1000),
    )
    res = simulate(s, stop_on_capture=False)
    every = np.vstack([res.evader, res.pursuers.reshape(-1, 2)])
    assert np.all(np.isfinite(every))
    assert np.all(world.contains(every)), world.signed_distance(every).max()
    # and no move is longer than the agent's speed allows
    step_e = np.linalg.norm(np.diff(res.evader, axis=0), axis=1)
    step_p = np.linalg.norm(np.diff(res.pursuers, axis=0), axis=2)
    tol = 1e-6 * world.size
    assert np.all(step_e <= speed * dt + tol)
    assert np.all(step_p <= 0.9 * speed * dt + tol)


def test_straight_evader_slides_along_a_wall():
    # heading 45° into the top wall: after reaching it, it keeps moving along +x
    s = Scenario(
        world=World(boundary=Rectangle((0, 0), (10, 10))),
        evader=EvaderConfig(
            policy="straight", start=(2.0, 9.0), speed=1.0, params={"heading": 45}
        ),
        pursuers=PursuersConfig(policy="test-simulate-still", starts=((1.0, 1.0),)),
        sim=SimConfig(dt=0.1, steps=40),
    )
    res = simulate(s)
    x, y = res.evader[-1]
    assert y == pytest.approx(10.0, abs=1e-4) and y < 10.0
    # 1 m up at 45° (√2 m of path), then 4 − √2 m of sliding at speed cos 45°
    assert x == pytest.approx(2.0 + 1.0 + (4.0 - math.sqrt(2)) * math.cos(math.pi / 4), abs=0.02)


def test_an_agent_starting_in_an_obstacle_is_refused():
    s = Scenario(
        world=World(obstacles=(Circle((5, 5), 1.0),)),
        evader=EvaderConfig(policy="straight", start=(5.0, 5.0)),
        pursuers=PursuersConfig(policy="pure-pursuit", starts=((1.0, 1.0),)),
        sim=SimConfig(steps=3),
    )
    with pytest.raises(EvadeError, match=r"^evader\.start"):
        simulate(s)


# --------------------------------------------------------------------------------------------
# determinism, results and metrics


def _walk(seed, steps=50):
    return Scenario(
        world=World(),
        evader=EvaderConfig(policy="random-walk", start=(5, 5)),
        pursuers=PursuersConfig(policy="surround-block", ring=Ring(6, 4.0)),
        sim=SimConfig(dt=0.05, steps=steps, seed=seed),
        name="walk",
    )


def test_same_seed_same_run_and_another_seed_another_walk():
    a, b, c = simulate(_walk(11)), simulate(_walk(11)), simulate(_walk(12))
    np.testing.assert_array_equal(a.evader, b.evader)
    np.testing.assert_array_equal(a.pursuers, b.pursuers)
    np.testing.assert_array_equal(a.dm, b.dm)
    assert a.metrics() == b.metrics()
    n = min(a.steps, c.steps)
    assert not np.allclose(a.evader[1:n], c.evader[1:n])


def test_random_walk_increments_in_a_simulation_are_uniform():
    speed, dt = 1.0, 0.05
    s = Scenario(
        world=BIG,
        evader=EvaderConfig(policy="random-walk", start=(0, 0), speed=speed),
        pursuers=PursuersConfig(policy="test-simulate-still", starts=((90.0, 90.0),)),
        sim=SimConfig(dt=dt, steps=2000, seed=5),
    )
    res = simulate(s)
    U = np.diff(res.evader, axis=0) / dt
    a = speed / math.sqrt(2)
    n = len(U)
    assert n == 2000
    assert np.all(np.abs(U) <= a * (1 + 1e-9))
    for k in range(2):
        assert abs(U[:, k].mean()) < 4 * a / math.sqrt(3 * n)
        assert abs(U[:, k].var() - a**2 / 3) < 4 * a**2 * math.sqrt(4 / 45 / n)


def test_result_shapes_and_metrics():
    res = simulate(_walk(3, steps=20))
    T1 = res.steps + 1
    assert res.times.shape == (T1,)
    assert res.evader.shape == (T1, 2)
    assert res.pursuers.shape == (T1, 6, 2)
    assert res.distances.shape == (T1, 6)
    np.testing.assert_allclose(res.dm, res.distances.min(axis=1))
    np.testing.assert_allclose(res.times, np.arange(T1) * 0.05)
    assert res.dt == 0.05
    assert np.all(np.isnan(res.equilibrium))  # a random walker has no field
    m = res.metrics()
    for key in (
        "captured",
        "capture_time",
        "min_distance",
        "mean_distance",
        "final_distance",
        "steps",
        "dt",
        "evader",
        "pursuers",
        "seed",
        "scenario",
    ):
        assert key in m
    assert m["evader"] == "random-walk" and m["pursuers"] == "surround-block"
    assert m["seed"] == 3 and m["scenario"] == "walk" and m["steps"] == res.steps
    assert m["final_distance"] == pytest.approx(res.dm[-1])
    assert m["min_distance"] <= res.dm.min() + 1e-12
    assert m["captured"] is False and m["capture_time"] is None
    # not caught: then no approach, not even one inside a step, reached the capture radius
    assert m["min_distance"] > res.scenario.pursuers.capture_radius
    calls = []
    simulate(_walk(3, steps=7), progress=lambda k, n: calls.append((k, n)))
    assert calls == [(k, 7) for k in range(1, 8)]


# --------------------------------------------------------------------------------------------
# the Poisson evader settles at its equilibrium


EXACT = {"tol": 1e-8}  # the Poisson evader's solves stop at this residual


def test_poisson_evader_settles_at_the_equilibrium_without_chatter():
    speed, dt = 1.0, 0.05
    s = Scenario(
        world=World(boundary=Rectangle((0, 0), (8, 8))),
        field=FieldConfig(cells=48),
        # a 1e-8 residual: N(t) is then the same at every step to 1e-9 (the accuracy rule
        # would let it move within its 0.05 cells)
        evader=EvaderConfig(policy="poisson", start=(2.5, 5.5), speed=speed, params=EXACT),
        pursuers=PursuersConfig(
            policy="test-simulate-still", starts=((1.0, 1.0), (7.0, 2.0), (2.0, 7.0))
        ),
        sim=SimConfig(dt=dt, steps=200),
    )
    res = simulate(s)
    assert res.steps == 200 and not res.captured
    steps = np.linalg.norm(np.diff(res.evader, axis=0), axis=1)
    assert steps[:5].min() > 0.99 * speed * dt  # it starts at full speed
    assert steps[-30:].max() < 0.02 * speed * dt  # and then it stays put
    h = 8.0 / 48
    N = res.equilibrium[-1]
    assert np.linalg.norm(res.evader[-1] - N) < 1.5 * h
    assert np.linalg.norm(res.evader[0] - N) > 2.0  # the test is not trivial
    # pursuers never moved, so N(t) is the same at every step
    assert np.ptp(res.equilibrium, axis=0).max() < 1e-9


# --------------------------------------------------------------------------------------------
# the equilibrium mode leaves a trap that plain gradient ascent cannot


def _still_ring(mode: str, steps: int = 150) -> Scenario:
    # eight still pursuers on a ring of radius 1.6 around the evader; their discs (δ = 0.4)
    # leave gaps of 0.42 between them. With pursuer_q = 3 the ring's inside holds a local
    # maximum of V while the global one, N, lies outside, in another basin.
    return Scenario(
        world=World(),
        field=FieldConfig(cells=48, pursuer_q=3.0),
        # a 1e-8 residual: the room is symmetric, so N is a tie between corner maxima that
        # only exact solves break the same way at every step
        evader=EvaderConfig(policy="poisson", start=(5.0, 5.0), params={"mode": mode, **EXACT}),
        pursuers=PursuersConfig(policy="test-simulate-still", ring=Ring(8, 1.6, 0.0), radius=0.4),
        sim=SimConfig(dt=0.05, steps=steps),
    )


def test_gradient_mode_stays_at_the_local_maximum_inside_a_still_ring():
    res = simulate(_still_ring("gradient", steps=60))
    r = np.linalg.norm(res.evader - (5.0, 5.0), axis=1)
    assert r.max() < 1.6 - 0.4
    # the global maximum is outside the ring: the evader is stuck in another basin
    assert np.linalg.norm(res.equilibrium[-1] - (5.0, 5.0)) > 1.6 + 0.4


def test_equilibrium_mode_leaves_a_still_ring_through_a_gap_and_settles_at_n():
    res = simulate(_still_ring("equilibrium"))
    delta, h = 0.4, 10.0 / 48
    assert not res.captured
    assert res.distances.min() > delta  # never inside a pursuer's disc
    N = res.equilibrium[-1]
    assert np.linalg.norm(N - (5.0, 5.0)) > 1.6 + delta  # N is outside the ring
    assert np.linalg.norm(res.evader[-1] - N) < 1.5 * h  # it got there
    steps = np.linalg.norm(np.diff(res.evader, axis=0), axis=1)
    assert steps[-20:].max() < 0.02 * 0.05  # and stays put at N: no chatter
    # it went out between two neighbouring pursuers
    out = int(np.argmax(np.linalg.norm(res.evader - (5.0, 5.0), axis=1) > 1.6))
    ang = np.degrees(np.arctan2(*(res.evader[out] - 5.0)[::-1])) % 45.0
    assert 10.0 < ang < 35.0
