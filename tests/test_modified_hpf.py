"""The modified harmonic field of the paper's eqs. 4–6 and the ``modified-hpf`` evader."""

import numpy as np
import pytest

import evade
from evade import (
    Box,
    Circle,
    EvadeError,
    EvaderConfig,
    FieldConfig,
    ModifiedHarmonicField,
    PoissonField,
    PursuersConfig,
    Rectangle,
    Scenario,
    SimConfig,
    World,
    simulate,
)
from evade.testing import check_policy

CELLS = 64


def ring_points(centre, r, n=24):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)]), t


def test_g_is_unit_and_points_into_the_free_space():
    world = World(obstacles=[Rectangle((4.0, 6.5), (6.0, 8.0))])
    P = [(2.5, 2.5), (7.5, 3.0)]
    sol = ModifiedHarmonicField(world, cells=CELLS).solve(P, 0.6)
    h = sol.field.h
    # next to the walls and the obstacle, G · n > 0 for n the normal into the free space
    d = 2.5 * h
    near = np.array(
        [[d, 5.0], [10 - d, 5.0], [5.0, d], [8.5, 10 - d], [5.0, 6.5 - d], [3.5 - d + 0.0, 7.2]]
    )
    inward = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [0, -1], [-1, 0]], float)
    # (the last point is left of the obstacle's left face at x = 4: the normal there is −x)
    near[-1, 0] = 4.0 - d
    G = sol.direction(near)
    assert np.allclose(np.linalg.norm(G, axis=1), 1.0)
    assert np.all(np.sum(G * inward, axis=1) > 0.5), np.sum(G * inward, axis=1)
    # around each pursuer circle, G points away from the pursuer
    for p in P:
        pts, t = ring_points(p, 0.6 + 2.5 * h)
        out = np.column_stack([np.cos(t), np.sin(t)])
        G = sol.direction(pts)
        assert np.allclose(np.linalg.norm(G, axis=1), 1.0)
        assert np.all(np.sum(G * out, axis=1) > 0.5)
    # everywhere away from N it is a unit field, and V is 1 on the boundaries, 0 at N
    X, Y = np.meshgrid(np.linspace(0.5, 9.5, 15), np.linspace(0.5, 9.5, 15))
    pts = np.column_stack([X.ravel(), Y.ravel()])
    N = sol.equilibrium()
    pts = pts[sol.inside(pts) & (np.linalg.norm(pts - N, axis=1) > 3 * h)]
    assert np.allclose(np.linalg.norm(sol.direction(pts), axis=1), 1.0)
    assert float(sol.value(N[None])[0]) < 0.05
    assert np.nanmax(sol.V) <= 1.0 + 1e-9


def test_g_descends_v_and_its_streamlines_end_at_n():
    sol = ModifiedHarmonicField(World(), cells=CELLS).solve([(2.0, 7.0)], 0.6)
    N = sol.equilibrium()
    for start in ([1.0, 1.0], [9.0, 9.0], [9.0, 1.0], [3.0, 9.0]):
        x = np.array(start)
        v0 = float(sol.value(x[None])[0])
        for _ in range(400):
            if np.linalg.norm(x - N) < 0.2:
                break
            x = x + 0.05 * sol.direction(x[None])[0]
        assert np.linalg.norm(x - N) < 0.2, (start, x, N)
        assert float(sol.value(x[None])[0]) < v0


def test_the_disc_room_has_the_closed_form():
    # a disc room: the Green's function of the disc gives N at the centre, G = −x/|x|
    sol = ModifiedHarmonicField(World(boundary=Circle((0.0, 0.0), 5.0)), cells=CELLS).solve()
    h = sol.field.h
    assert np.linalg.norm(sol.equilibrium()) < 0.25 * h
    pts, t = ring_points((0.0, 0.0), 3.0, 16)
    G = sol.direction(pts)
    radial = -np.column_stack([np.cos(t), np.sin(t)])
    ang = np.degrees(np.arccos(np.clip(np.sum(G * radial, axis=1), -1, 1)))
    assert ang.max() < 3.0
    # and V is the log profile: V = 1 − log(5/r)/log(5/r₀), up to the sink's size r₀
    r = np.array([1.0, 2.0, 3.0, 4.0])
    V = sol.value(np.column_stack([r, 0 * r]))
    ratio = (1 - V) / np.log(5.0 / r)  # = 1/log(5/r₀) for every r
    assert np.ptp(ratio) < 0.03 * ratio.mean()


def test_n_is_on_the_symmetry_axis_and_in_the_free_space():
    world = World(obstacles=[Circle((5.0, 8.5), 0.8)])
    sol = ModifiedHarmonicField(world, cells=CELLS).solve([(2.0, 2.0), (8.0, 2.0)], 0.6)
    N = sol.equilibrium()
    assert abs(N[0] - 5.0) < 0.05 * sol.field.h
    assert bool(sol.inside(N[None])[0])
    assert N[1] > 4.0  # away from the pair of pursuers below


def test_n_moves_away_from_an_approaching_pursuer():
    field = ModifiedHarmonicField(World(), cells=CELLS)
    gaps = []
    for px in (1.5, 2.5, 3.5):
        sol = field.solve([(px, 5.0)], 0.6)
        N = sol.equilibrium()
        assert bool(sol.inside(N[None])[0])
        gaps.append(N[0])
    # the pursuer comes from the left; N retreats to the right
    assert gaps[0] < gaps[1] < gaps[2]
    assert gaps[0] > 5.0


SCENES = {
    "corner-pair": [(2.0, 2.0), (8.0, 3.0)],
    "three": [(2.0, 8.0), (8.0, 8.0), (5.0, 2.0)],
    "side": [(1.5, 5.0), (5.0, 1.5)],
}


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_fig6_n_emerges_away_from_pursuers_and_walls(scene):
    P = np.array(SCENES[scene])
    world = World()
    inradius = 5.0  # the 10 x 10 room's
    mod = ModifiedHarmonicField(world, cells=CELLS).solve(P, 0.6)
    poi = PoissonField(world, cells=CELLS).solve(P, 0.6)
    for sol in (mod, poi):
        N = sol.equilibrium()
        assert bool(sol.inside(N[None])[0])
        to_pursuer = float(np.min(np.linalg.norm(P - N, axis=1)))
        to_wall = float(-world.signed_distance(N[None])[0])
        assert to_pursuer > 0.5 * inradius, (scene, N, to_pursuer)
        assert to_wall > 0.4 * inradius, (scene, N, to_wall)
    # the two fields agree on where the safe spot is, to within a fifth of the room
    gap = float(np.linalg.norm(mod.equilibrium() - poi.equilibrium()))
    assert gap < 0.2 * world.size


def test_a_3d_world_gets_one_clear_line():
    world = World(boundary=Box((0, 0, 0), (4, 4, 4)))
    with pytest.raises(EvadeError, match=r"^world: the modified harmonic field is planar only"):
        ModifiedHarmonicField(world, cells=8)
    with pytest.raises(EvadeError, match=r"^pursuers\.radius"):
        ModifiedHarmonicField(World(), cells=16).solve([(2.0, 2.0)], 0.1)


def test_the_evader_keeps_the_policy_contract():
    assert "modified-hpf" in evade.policies.policy_names("evader")
    check_policy("evader", "modified-hpf", {})


def test_a_short_simulation_stays_in_free_space_and_follows_n():
    world = World(obstacles=[Circle((6.5, 6.5), 1.0)])
    sc = Scenario(
        world=world,
        field=FieldConfig(cells=32),
        evader=EvaderConfig(policy="modified-hpf", start=(1.5, 8.5)),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((1.0, 1.0),), speed=0.3, radius=0.6
        ),
        sim=SimConfig(dt=0.1, steps=80),
    )
    res = simulate(sc, stop_on_capture=False)
    assert np.all(world.signed_distance(res.evader) < 0.0)
    gaps = np.linalg.norm(res.evader - res.pursuers[:, 0], axis=1)
    assert gaps.min() > 2 * 0.6
    # the sim records N(t) from the evader's info; the evader ends at the last one
    assert np.all(np.isfinite(res.equilibrium))
    assert np.linalg.norm(res.evader[-1] - res.equilibrium[-1]) < 0.5
