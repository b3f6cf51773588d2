"""The geodesic distance (evade.geometry.geodesic) and pure pursuit along it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evade import Rectangle, World
from evade.core.errors import EvadeError
from evade.geometry.geodesic import GeodesicGrid
from evade.policies import register_evader, unregister
from evade.policies.base import PolicyBase
from evade.sim import EvaderConfig, PursuersConfig, Scenario, SimConfig, simulate
from evade.testing import check_policy

# 8-neighbour metric's worst excess over the Euclidean length (22.5° to the axes)
OCTILE_BIAS = math.sqrt(4.0 - 2.0 * math.sqrt(2.0)) - 1.0


class _Still(PolicyBase):
    def act(self, state):
        return np.zeros(len(state.evader))


@pytest.fixture(autouse=True, scope="module")
def _still_evader():
    register_evader("test-geodesic-still", _Still)
    yield
    unregister("evader", "test-geodesic-still")


def test_empty_room_graph_distance_is_euclidean_within_the_octile_bias():
    g = GeodesicGrid(World(), cells=40)
    src = np.array([1.3, 2.1])
    f = g.field(src)
    free = np.isfinite(f.node_distance)
    assert free.all()
    exact = np.linalg.norm(g.centres - g.centres[f.root], axis=1)
    d = f.node_distance
    assert np.all(d >= exact - 1e-9)
    assert np.all(d <= exact * (1.0 + OCTILE_BIAS) + 1e-9)
    # a point in sight of the source is measured straight: exact
    pts = np.array([[9.0, 9.0], [5.0, 0.5], [0.2, 9.8]])
    np.testing.assert_allclose(f.distance(pts), np.linalg.norm(pts - src, axis=1), rtol=1e-12)


@pytest.mark.parametrize("cells", [50, 100])
def test_distance_round_a_thin_wall_is_the_length_round_its_end(cells):
    wall = Rectangle((4.95, 0.0), (5.05, 7.0))  # from the floor to y = 7
    g = GeodesicGrid(World(obstacles=[wall]), cells=cells)
    src = np.array([2.0, 1.0])
    f = g.field(src)
    end = np.array([5.0, 7.0])
    pts = np.array([[8.0, 1.0], [6.0, 2.0], [9.0, 5.0], [5.5, 0.5]])
    exact = np.linalg.norm(end - src) + np.linalg.norm(pts - end, axis=1)
    d = f.distance(pts)
    assert np.all(d >= exact - 1e-9)  # a free path is never shorter than the shortest one
    assert np.all(d <= exact + 3.0 * g.h)  # it keeps within a cell or so of the wall's end
    # the point on the source's side is seen: straight
    assert f.distance([[4.0, 6.0]])[0] == pytest.approx(math.hypot(2.0, 5.0), rel=1e-12)


def test_the_field_is_cached_per_source_cell():
    g = GeodesicGrid(World(), cells=20)
    f1 = g.field([1.1, 1.1])
    f2 = g.field([1.2, 1.2])  # same cell: the same search
    f3 = g.field([3.0, 3.0])
    assert f2.node_distance is f1.node_distance
    assert f3.node_distance is not f1.node_distance


def u_trap(metric: str, seconds: float = 20.0) -> Scenario:
    """A still evader inside a U whose open side faces away from the pursuer."""
    u = [
        Rectangle((4.0, 3.5), (4.3, 6.5)),  # the back, facing the pursuer
        Rectangle((4.0, 6.2), (7.0, 6.5)),  # the arms, open to the right
        Rectangle((4.0, 3.5), (7.0, 3.8)),
    ]
    dt = 0.05
    return Scenario(
        world=World(boundary=Rectangle((0.0, 0.0), (10.0, 10.0)), obstacles=u),
        evader=EvaderConfig(policy="test-geodesic-still", start=(5.5, 5.0)),
        pursuers=PursuersConfig(
            policy="pure-pursuit",
            starts=((1.0, 5.0),),
            speed=1.0,
            capture_radius=0.2,
            params={"metric": metric},
        ),
        sim=SimConfig(dt=dt, steps=round(seconds / dt)),
    )


def test_u_trap_geodesic_pursuit_captures_where_euclidean_stalls():
    geo = simulate(u_trap("geodesic"))
    euc = simulate(u_trap("euclidean"))
    assert geo.captured
    # round the arm: ≈ 3.35 + 3.0 + 2.1 m at 1 m/s (plus the clearance at the corners)
    assert 8.0 < geo.capture_time < 11.0
    assert not euc.captured  # against the back of the U, in the same 20 s
    assert euc.min_distance > 1.0


def test_bad_metric_is_one_clear_line():
    with pytest.raises(
        EvadeError,
        match=r"^pursuers\.metric: unknown metric 'x' "
        r"\(known: euclidean, geodesic\)$",
    ):
        simulate(u_trap("x", seconds=0.1))


def test_geodesic_pure_pursuit_keeps_the_policy_contract():
    check_policy("pursuer", "pure-pursuit", {"metric": "geodesic"})
    check_policy("pursuer", "pure-pursuit", {"metric": "geodesic", "geodesic_cells": 16})
