"""Obstacle-aware teams: ``voronoi`` and ``surround-block`` with ``metric = "geodesic"``."""

from __future__ import annotations

import numpy as np
import pytest

from evade import Rectangle, State, World, make_pursuers
from evade.core.errors import EvadeError
from evade.geometry.geodesic import GeodesicGrid
from evade.policies import register_evader, unregister
from evade.policies.base import PolicyBase
from evade.policies.pursuers.voronoi import geodesic_partition, shared_boundaries
from evade.scenarios import load_scenario
from evade.sim import EvaderConfig, PursuersConfig, Scenario, SimConfig, simulate
from evade.testing import check_policy

TEAMS = ("voronoi", "surround-block")

# a 10 m room cut by a long wall from the left side to x = 7: not convex
LONG_WALL = World(
    boundary=Rectangle((0.0, 0.0), (10.0, 10.0)),
    obstacles=[Rectangle((0.0, 4.9), (7.0, 5.1))],
)
# a thin wall from the floor to y = 8
THIN_WALL = World(
    boundary=Rectangle((0.0, 0.0), (10.0, 10.0)),
    obstacles=[Rectangle((4.9, 0.0), (5.1, 8.0))],
)


class _Still(PolicyBase):
    def act(self, state):
        return np.zeros(len(state.evader))


@pytest.fixture(autouse=True, scope="module")
def _still_evader():
    register_evader("test-geoteam-still", _Still)
    yield
    unregister("evader", "test-geoteam-still")


def state_of(evader, pursuers, velocity=(0.0, 0.0)) -> State:
    P = np.asarray(pursuers, dtype=float)
    return State(
        t=0.0,
        step=0,
        evader=np.asarray(evader, dtype=float),
        evader_velocity=np.asarray(velocity, dtype=float),
        pursuers=P,
        pursuer_velocities=np.zeros_like(P),
    )


def enters_wall(world: World, p, v, reach: float = 0.3) -> bool:
    """Whether a short step from ``p`` along ``v`` (unit) runs into an obstacle."""
    u = np.asarray(v, dtype=float) / np.linalg.norm(v)
    pts = np.asarray(p, dtype=float) + np.linspace(0.0, reach, 31)[:, None] * u
    return bool(np.any(world.signed_distance(pts) >= 0.0))


# --------------------------------------------------------------------------------------------
# the default is the old behaviour


@pytest.mark.parametrize("team", TEAMS)
def test_default_metric_gives_the_euclidean_trajectories_to_the_bit(team):
    base = load_scenario("two-in-clutter").with_(
        field=dict(cells=32),
        evader=dict(policy="flee"),
        sim=dict(steps=60),
    )
    runs = [
        simulate(base.with_(pursuers=dict(policy=team, params=params)))
        for params in ({}, {"metric": "euclidean"})
    ]
    np.testing.assert_array_equal(runs[0].pursuers, runs[1].pursuers)
    np.testing.assert_array_equal(runs[0].evader, runs[1].evader)


def test_euclidean_surround_block_is_eq_10(make_ctx):
    ctx = make_ctx(THIN_WALL, team_size=2)
    s = state_of([8.0, 5.0], [[2.0, 1.0], [9.0, 9.0]], velocity=(0.0, 1.0))
    v = make_pursuers("surround-block", ctx, {"metric": "euclidean"}).act(s)
    r = s.pursuers - s.evader
    rho = np.linalg.norm(r, axis=1)
    er = r / rho[:, None]
    et = np.column_stack([-er[:, 1], er[:, 0]])
    sin_gap, cos_gap = et @ s.evader_velocity, er @ s.evader_velocity
    omega = np.minimum(0.5, np.abs(np.arctan2(sin_gap, cos_gap)) / ctx.dt)
    W = -0.5 * er + (rho * omega * np.sign(sin_gap))[:, None] * et
    W *= np.minimum(1.0, 1.0 / np.linalg.norm(W, axis=1))[:, None]
    np.testing.assert_allclose(v, W, rtol=1e-12, atol=1e-15)


# --------------------------------------------------------------------------------------------
# the geodesic partition


def partition_of(world: World, evader, pursuers, cells: int = 64):
    g = GeodesicGrid(world, cells=cells, cache=len(pursuers) + 1)
    fe = g.field(evader)
    fp = [g.field(p) for p in pursuers]
    return g, fe, fp, geodesic_partition(fe, fp)


def test_geodesic_partition_covers_the_free_cells_once_and_holds_the_evaders_cell():
    evader = np.array([2.0, 7.0])
    P = np.array([[2.0, 3.0], [9.0, 8.0], [8.0, 1.0]])
    g, fe, fp, labels = partition_of(LONG_WALL, evader, P)
    # one label per cell: the regions are disjoint, and they cover every free cell (the room
    # is connected) and nothing else
    assert set(np.unique(labels)) <= {-2, -1, 0, 1, 2}
    np.testing.assert_array_equal(labels >= -1, g.free)
    assert labels[g.cell_of(evader)[0]] == -1
    for i, p in enumerate(P):
        assert labels[g.cell_of(p)[0]] == i
    # the evader's region is what it reaches strictly first
    D = np.stack([f.source_distance for f in fp])
    ev = labels == -1
    assert np.all(fe.source_distance[ev] < D[:, ev].min(axis=0))
    assert np.all(fe.source_distance[labels >= 0] >= D[:, labels >= 0].min(axis=0))
    # geodesic, not straight: the cell just above the wall at x = 2 is 2 m from the pursuer
    # below it in a straight line, but round the wall's end it is the evader's
    assert labels[g.cell_of([2.0, 5.4])[0]] == -1


def test_shared_boundaries_touch_the_evaders_region_across_no_wall():
    evader = np.array([2.0, 7.0])
    P = np.array([[2.0, 3.0], [9.0, 8.0]])
    g, _, fp, labels = partition_of(LONG_WALL, evader, P)
    C, cells = shared_boundaries(labels, fp)
    # the pursuer under the wall reaches nothing first next to the evader's region: the
    # other one holds the wall's end
    assert len(cells[0]) == 0 and np.all(np.isnan(C[0]))
    assert len(cells[1]) > 0
    assert np.all(labels[cells[1]] == 1)
    a, b = g.edges()
    for c in cells[1]:
        assert np.any(labels[a[b == c]] == -1)
    assert np.all(g.centres[cells[1], 1] > 5.0)  # above the wall, as the evader


# --------------------------------------------------------------------------------------------
# geodesic commands


def test_geodesic_voronoi_commands_have_full_speed_and_go_round_the_wall(make_ctx):
    ctx = make_ctx(LONG_WALL, team_size=3)
    s = state_of([2.0, 7.0], [[2.0, 3.0], [9.0, 8.0], [5.0, 2.0]])
    team = make_pursuers("voronoi", ctx, {"metric": "geodesic"})
    v = team.act(s)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, rtol=1e-12)
    euc = make_pursuers("voronoi", ctx).act(s)
    for i, p in enumerate(s.pursuers):
        assert not enters_wall(LONG_WALL, p, v[i])
    # the two under the wall: the straight partition sends them into it, the geodesic one
    # toward its end at x = 7
    for i in (0, 2):
        assert enters_wall(LONG_WALL, s.pursuers[i], euc[i], reach=3.0)
        assert v[i, 0] > 0.5
    assert team.info()["targets"].shape == (3, 2)


def test_geodesic_voronoi_heads_for_the_boundary_centroid_in_an_open_room(make_ctx):
    # an empty room: the geodesic partition is the straight one up to the grid's bias, so
    # the pursuers in sight of their boundary head roughly where the Euclidean ones do
    world = World(boundary=Rectangle((0.0, 0.0), (10.0, 10.0)))
    ctx = make_ctx(world, team_size=3)
    s = state_of([5.0, 5.0], [[1.0, 2.0], [8.0, 2.0], [5.0, 9.0]])
    geo = make_pursuers("voronoi", ctx, {"metric": "geodesic"})
    euc = make_pursuers("voronoi", ctx)
    vg, ve = geo.act(s), euc.act(s)
    assert np.all(np.sum(vg * ve, axis=1) > np.cos(np.radians(15.0)))
    assert np.all(np.linalg.norm(geo.info()["targets"] - euc.info()["targets"], axis=1) < 1.5)


def test_geodesic_surround_block_goes_round_a_thin_wall(make_ctx):
    ctx = make_ctx(THIN_WALL, team_size=1)
    s = state_of([8.0, 1.0], [[2.0, 1.0]])
    euc = make_pursuers("surround-block", ctx).act(s)
    geo = make_pursuers("surround-block", ctx, {"metric": "geodesic"}).act(s)
    np.testing.assert_allclose(euc, [[0.5, 0.0]], atol=1e-15)  # straight into the wall
    assert enters_wall(THIN_WALL, s.pursuers[0], euc[0], reach=3.0)
    assert geo[0, 1] > 0.4  # up, toward the wall's end at y = 8
    assert not enters_wall(THIN_WALL, s.pursuers[0], geo[0], reach=3.0)
    assert np.linalg.norm(geo[0]) == pytest.approx(0.5, rel=1e-12)  # c, the closing speed


def test_geodesic_surround_block_keeps_the_tangential_part(make_ctx):
    ctx = make_ctx(THIN_WALL, team_size=1)
    s = state_of([8.0, 1.0], [[2.0, 1.0]], velocity=(0.0, 1.0))

    def act(**options):
        return make_pursuers("surround-block", ctx, {"turn_rate": 0.05, **options}).act(s)[0]

    # small gains, no speed cap: the command is the closing part plus the blocking part
    blocking = act(closing_speed=0.0)
    np.testing.assert_array_equal(blocking, act(closing_speed=0.0, metric="geodesic"))
    assert np.linalg.norm(blocking) == pytest.approx(6.0 * 0.05, rel=1e-12)  # rho k
    closing = act(metric="geodesic") - blocking
    assert np.linalg.norm(closing) == pytest.approx(0.5, rel=1e-9)
    assert closing[1] > 0.4  # round the wall's end
    np.testing.assert_allclose(act() - blocking, [0.5, 0.0], atol=1e-12)


# --------------------------------------------------------------------------------------------
# whole runs


def u_trap(team: str, metric: str, seconds: float) -> Scenario:
    """A still evader inside a U whose open side faces away from the pursuer."""
    u = [
        Rectangle((4.0, 3.5), (4.3, 6.5)),
        Rectangle((4.0, 6.2), (7.0, 6.5)),
        Rectangle((4.0, 3.5), (7.0, 3.8)),
    ]
    dt = 0.05
    return Scenario(
        world=World(boundary=Rectangle((0.0, 0.0), (10.0, 10.0)), obstacles=u),
        evader=EvaderConfig(policy="test-geoteam-still", start=(5.5, 5.0)),
        pursuers=PursuersConfig(
            policy=team,
            starts=((1.0, 5.0),),
            speed=1.0,
            capture_radius=0.2,
            params={"metric": metric},
        ),
        sim=SimConfig(dt=dt, steps=round(seconds / dt)),
    )


@pytest.mark.parametrize(("team", "seconds"), [("voronoi", 15.0), ("surround-block", 30.0)])
def test_u_trap_geodesic_team_captures_where_euclidean_stalls(team, seconds):
    geo = simulate(u_trap(team, "geodesic", seconds))
    euc = simulate(u_trap(team, "euclidean", seconds))
    assert geo.captured
    assert not euc.captured
    assert euc.min_distance > 1.0


# --------------------------------------------------------------------------------------------
# errors and the contract


@pytest.mark.parametrize("team", TEAMS)
def test_bad_metric_is_one_clear_line(team):
    with pytest.raises(
        EvadeError,
        match=r"^pursuers\.metric: unknown metric 'x' \(known: euclidean, geodesic\)$",
    ):
        simulate(u_trap(team, "x", seconds=0.1))


@pytest.mark.parametrize("team", TEAMS)
def test_geodesic_teams_keep_the_policy_contract(team):
    check_policy("pursuer", team, {"metric": "geodesic"})
    check_policy("pursuer", team, {"metric": "geodesic", "geodesic_cells": 16})


@pytest.mark.parametrize("team", TEAMS)
def test_geodesic_teams_run_in_3d(team):
    s = load_scenario("cage-3d")
    s = s.with_(
        evader=dict(policy="flee", params={}),
        pursuers=dict(policy=team, params={"metric": "geodesic", "geodesic_cells": 12}),
        sim=dict(steps=5),
    )
    r = simulate(s)
    step = np.linalg.norm(np.diff(r.pursuers, axis=0), axis=2)
    assert np.all(step <= s.pursuers.speed * s.sim.dt * (1.0 + 1e-9))


def test_the_geodesic_teams_have_their_own_names(make_ctx):
    from evade.policies import make_pursuers, policy_names, policy_options

    names = policy_names("pursuer")
    for base in ("pure-pursuit", "surround-block", "voronoi"):
        name = f"{base}-geodesic"
        assert name in names
        assert set(policy_options("pursuer", name)) == set(policy_options("pursuer", base))
        assert policy_options("pursuer", name)["metric"].default == "geodesic"
        ctx = make_ctx(cells=32, pursuer_radius=0.5, team_size=2)
        team = make_pursuers(name, ctx, {})
        assert team.metric == "geodesic"
        assert make_pursuers(name, ctx, {"metric": "euclidean"}).metric == "euclidean"
