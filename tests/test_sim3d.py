"""The simulator and the agents in a 3-D workspace (issue 9): moves never enter an obstacle,
speeds are capped, trajectories carry z, both Poisson modes run in 3-D."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from evade import (
    Box,
    Cylinder,
    EvadeError,
    EvaderConfig,
    FieldConfig,
    PoissonField,
    PursuersConfig,
    Ring,
    Scenario,
    SimConfig,
    Sphere,
    World,
    load_scenario,
    simulate,
)
from evade.sim import trajectory_columns, write_trajectory_csv


def _world(rng):
    obstacles = []
    for _ in range(rng.integers(1, 6)):
        c = rng.uniform((1, 1, 0.5), (9, 9, 3.5))
        kind = rng.integers(3)
        if kind == 0:
            obstacles.append(Sphere(tuple(c), float(rng.uniform(0.3, 1.0))))
        elif kind == 1:
            obstacles.append(Box(tuple(c - 0.5), tuple(c + rng.uniform(0.2, 0.9, 3))))
        else:
            obstacles.append(Cylinder(tuple(c[:2]), float(rng.uniform(0.3, 0.8)), (0.0, 4.0)))
    return World(boundary=Box((0, 0, 0), (10, 10, 4)), obstacles=obstacles)


def _free_point(world, rng, clearance=0.3):
    for _ in range(10_000):
        p = rng.uniform((0, 0, 0), (10, 10, 4))
        if world.signed_distance(p[None])[0] < -clearance:
            return tuple(float(v) for v in p)
    raise AssertionError("no free point")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(0, 2**31 - 1),
    st.sampled_from(["flee", "random-walk", "straight"]),
    st.floats(-180, 180),
    st.floats(-60, 60),
)
# a pursuer pushed off the floor after a slide went 5e-7 of its step past the speed cap
@example(201, "straight", 0.0, -22.75)
def test_no_agent_ever_enters_an_obstacle_in_3d(seed, evader, heading, elevation):
    rng = np.random.default_rng(seed)
    world = _world(rng)
    params = {"heading": heading, "elevation": elevation} if evader == "straight" else {}
    sc = Scenario(
        world=world,
        field=FieldConfig(cells=20),
        evader=EvaderConfig(policy=evader, start=_free_point(world, rng), params=params),
        pursuers=PursuersConfig(
            policy="pure-pursuit",
            starts=tuple(_free_point(world, rng) for _ in range(rng.integers(1, 4))),
            radius=1.0,
            speed=0.9,
        ),
        sim=SimConfig(dt=0.1, steps=80, seed=seed % 1000),
    )
    res = simulate(sc, stop_on_capture=False)
    assert res.evader.shape == (res.steps + 1, 3)
    pts = np.vstack([res.evader, res.pursuers.reshape(-1, 3)])
    assert np.all(world.signed_distance(pts) <= 0.0)  # nobody inside an obstacle or a wall
    step = np.linalg.norm(np.diff(res.evader, axis=0), axis=1)
    assert np.all(step <= 1.0 * 0.1 * (1 + 1e-9))  # the speed cap
    steps_p = np.linalg.norm(np.diff(res.pursuers, axis=0), axis=2)
    assert np.all(steps_p <= 0.9 * 0.1 * (1 + 1e-9))
    dm = np.min(np.linalg.norm(res.pursuers - res.evader[:, None, :], axis=2), axis=1)
    assert np.allclose(res.dm, dm)


def test_straight_in_3d_and_trajectories_with_z(tmp_path):
    sc = Scenario(
        world=World(boundary=Box((0, 0, 0), (10, 10, 4))),
        evader=EvaderConfig(policy="straight", start=(2, 2, 1), params={"elevation": 30.0}),
        pursuers=PursuersConfig(policy="pure-pursuit", starts=((9, 9, 3),), speed=0.1),
        sim=SimConfig(dt=0.1, steps=10),
    )
    res = simulate(sc)
    v = (res.evader[1] - res.evader[0]) / 0.1
    assert np.allclose(v, [np.cos(np.pi / 6), 0.0, np.sin(np.pi / 6)])
    path = write_trajectory_csv(tmp_path / "trajectory.csv", res)
    head = path.read_text().splitlines()[0].split(",")
    assert head == trajectory_columns(1, 3)
    assert head[2:5] == ["evader_x", "evader_y", "evader_z"] and head[-3] == "eq_z"
    assert head[-2:] == ["spread", "gap"]
    assert trajectory_columns(1) == [
        "step", "t", "evader_x", "evader_y", "p0_x", "p0_y", "dm", "eq_x", "eq_y", "spread",
        "gap",
    ]  # fmt: skip


def test_the_poisson_evader_climbs_the_3d_field_in_gradient_mode():
    world = World(boundary=Box((0, 0, 0), (10, 10, 4)), obstacles=[Cylinder((5, 5), 1.0, (0, 4))])
    P = ((1.0, 1.0, 1.0), (1.0, 8.0, 3.0))
    sc = Scenario(
        world=world,
        field=FieldConfig(cells=20),
        evader=EvaderConfig(policy="poisson", start=(8, 8, 2), params={"mode": "gradient"}),
        pursuers=PursuersConfig(policy="pure-pursuit", starts=P, radius=1.0, speed=0.5),
        sim=SimConfig(steps=3),
    )
    res = simulate(sc)
    sol = PoissonField(world, cells=20).solve(np.array(P), 1.0)
    g = sol.gradient([res.evader[0]])[0]
    d = res.evader[1] - res.evader[0]
    assert np.degrees(np.arccos(d @ g / np.linalg.norm(d) / np.linalg.norm(g))) < 0.5
    assert res.equilibrium.shape == (4, 3) and np.all(np.isfinite(res.equilibrium[:-1]))


def test_planar_only_names_the_policy_in_a_3d_world():
    # the helper for policies that are 2-D so far (the Poisson evader's equilibrium mode
    # used it until it ran in 3-D): one line naming the option and the world's dimension
    from types import SimpleNamespace

    from evade.policies.common import planar_only

    ctx = SimpleNamespace(world=World(boundary=Box((0, 0, 0), (10, 10, 4))))
    with pytest.raises(EvadeError, match=r"^evader\.mode: 'x' works in 2-D worlds only.*3-D"):
        planar_only(ctx, "evader.mode", "x")
    planar_only(SimpleNamespace(world=World()), "evader.mode", "x")  # a planar world passes


def test_the_poisson_evader_runs_its_equilibrium_mode_in_a_3d_world():
    sc = Scenario(
        world=World(boundary=Box((0, 0, 0), (10, 10, 4))),
        field=FieldConfig(cells=20),
        evader=EvaderConfig(policy="poisson", start=(5, 5, 2)),  # the default mode
        pursuers=PursuersConfig(policy="pure-pursuit", starts=((1, 1, 1),), radius=1.0),
        sim=SimConfig(steps=2),
    )
    res = simulate(sc)
    assert res.evader.shape == (3, 3) and np.all(np.isfinite(res.equilibrium[:-1]))
    assert np.linalg.norm(res.evader[1] - res.evader[0]) > 0.5 * 0.05  # it moves


def test_voronoi_in_3d_needs_a_box_room():
    sc = Scenario(
        world=World(boundary=Sphere((0, 0, 0), 5.0)),
        field=FieldConfig(cells=20),
        evader=EvaderConfig(policy="flee", start=(1, 1, 1)),
        pursuers=PursuersConfig(policy="voronoi", starts=((-2, -2, 0),), radius=1.0),
        sim=SimConfig(steps=2),
    )
    with pytest.raises(EvadeError, match=r"^pursuers\.policy: 'voronoi' in 3-D needs a box room"):
        simulate(sc)


def test_elevation_needs_a_3d_world_and_a_ring_lies_flat_around_a_3d_centre():
    with pytest.raises(EvadeError, match=r"^evader\.elevation: only a 3-D world"):
        simulate(
            Scenario(
                evader=EvaderConfig(policy="straight", params={"elevation": 10.0}),
                pursuers=PursuersConfig(policy="pure-pursuit", starts=((1.0, 1.0),)),
            )
        )
    pos = PursuersConfig(ring=Ring(4, 2.0)).positions((5.0, 5.0, 2.0))
    assert pos.shape == (4, 3) and np.allclose(pos[:, 2], 2.0)
    assert np.allclose(np.linalg.norm(pos[:, :2] - 5.0, axis=1), 2.0)


def test_surround_block_in_3d_is_the_planar_law_in_a_plane_and_closes_in(make_ctx):
    from evade.policies import State, make_pursuers

    rng = np.random.default_rng(3)
    opts = {"closing_speed": 0.3, "turn_rate": 0.7}
    common = dict(rng=rng, field=FieldConfig(), team_size=5)
    ctx2 = make_ctx(World(), **common)
    ctx3 = make_ctx(World(boundary=Box((0, 0, 0), (10, 10, 4))), **common)
    team2, team3 = (
        make_pursuers("surround-block", ctx2, opts),
        make_pursuers("surround-block", ctx3, opts),
    )
    for _ in range(20):
        x = rng.uniform(3, 7, 2)
        P = x + rng.normal(0, 1.5, (5, 2))
        v = rng.normal(0, 1, 2)
        w2 = team2.act(
            State(t=0.0, step=0, evader=x, pursuers=P, evader_velocity=v, pursuer_velocities=0 * P)
        )
        z = np.full((5, 1), 2.0)
        w3 = team3.act(
            State(t=0.0, step=0, evader=np.r_[x, 2.0], pursuers=np.hstack([P, z]),
                  evader_velocity=np.r_[v, 0.0], pursuer_velocities=np.zeros((5, 3)))
        )  # fmt: skip
        assert np.allclose(w3[:, :2], w2, atol=1e-9) and np.allclose(w3[:, 2], 0.0)
    # out of the plane: every pursuer closes in at the closing speed along its radius
    x, v = np.array([5.0, 5.0, 2.0]), np.array([0.0, 0.0, 1.0])
    u = rng.normal(0, 1.0, (6, 3))
    P = x + 0.8 * u / np.linalg.norm(u, axis=1, keepdims=True)  # |W| stays under the cap
    W = team3.act(
        State(t=0.0, step=0, evader=x, pursuers=P, evader_velocity=v, pursuer_velocities=0 * P)
    )
    er = (P - x) / np.linalg.norm(P - x, axis=1, keepdims=True)
    assert np.allclose(np.einsum("ij,ij->i", W, er), -0.3)
    # and turns toward the heading: the tangential part points up (v is +z)
    tang = W - np.einsum("ij,ij->i", W, er)[:, None] * er
    assert np.all(tang[:, 2] >= -1e-12)


def test_shell_directions_are_even_and_rotated():
    from evade import Shell

    ico = Shell(12, 1.0).directions()
    assert np.allclose(np.linalg.norm(ico, axis=1), 1.0)
    D = np.linalg.norm(ico[:, None] - ico[None], axis=2)
    nearest = np.sort(D, axis=1)[:, 1]
    assert np.allclose(nearest, nearest[0])  # every vertex has its 5 neighbours equally near
    assert np.allclose(ico.sum(axis=0), 0.0)
    fib = Shell(30, 2.0).positions((0.0, 0.0, 0.0))
    assert np.allclose(np.linalg.norm(fib, axis=1), 2.0)
    Df = np.linalg.norm(fib[:, None] - fib[None], axis=2) + 10 * np.eye(30)
    assert Df.min() > 0.5 * 2.0 * np.sqrt(4 * np.pi / 30)  # no two crowd together
    q = np.array([0.3, -0.2, 0.8, 0.1])
    turned = Shell(12, 1.0, tuple(q / np.linalg.norm(q))).directions()
    G0, G1 = ico @ ico.T, turned @ turned.T
    assert np.allclose(G0, G1) and not np.allclose(turned, ico)  # a rotation, not the same


def test_shell_in_scenario_files_draws_a_rotation_per_seed(tmp_path):
    from evade import load_scenario
    from evade.scenarios import scenario_to_toml
    from evade.sim import sample_starts

    text = """name = "shell"
[world]
boundary = { box = [[0, 0, 0], [10, 10, 6]] }
[field]
cells = 30
[evader]
policy = "flee"
start = [5, 5, 3]
[pursuers]
policy = "surround-block"
shell = { count = 12, radius = 2.0 }
radius = 0.6
[starts]
mode = "ring"
"""
    path = tmp_path / "s.toml"
    path.write_text(text)
    sc = load_scenario(path)
    assert sc.pursuers.count == 12 and sc.pursuers.positions(sc.evader.start).shape == (12, 3)
    a = sample_starts(sc, np.random.default_rng(1)).pursuers
    b = sample_starts(sc, np.random.default_rng(1)).pursuers
    c = sample_starts(sc, np.random.default_rng(2)).pursuers
    assert a.shell.rotation == b.shell.rotation != c.shell.rotation
    back = tmp_path / "back.toml"
    back.write_text(scenario_to_toml(sc))
    assert load_scenario(back).pursuers.shell == sc.pursuers.shell
    for bad, msg in (
        (text.replace("[world]\nboundary = { box = [[0, 0, 0], [10, 10, 6]] }",
                      "[world]").replace("[5, 5, 3]", "[5, 5]"),
         r"pursuers\.shell: a shell is for 3-D worlds"),
        (text.replace("radius = 0.6", "radius = 0.6\nring = { count = 3, radius = 1 }"),
         r"pursuers\.shell: give either pursuers\.ring or pursuers\.shell, not both"),
    ):  # fmt: skip
        path.write_text(bad)
        with pytest.raises(EvadeError, match=msg):
            load_scenario(path)


@pytest.mark.parametrize("evader", ["flee", "random-walk", "straight", "poisson"])
def test_voronoi_pursuers_catch_every_evader_in_the_open_cube(evader):
    from evade import load_scenario
    from evade.scenarios import with_policies

    sc = load_scenario("open-cube-3d")
    assert sc.world.dim == 3 and sc.pursuers.policy == "voronoi"
    res = simulate(with_policies(sc, evader=evader))
    assert res.captured, (evader, res.dm.min())


def test_voronoi_faces_in_a_box_are_the_bisector_rectangles():
    from evade.policies.pursuers.voronoi import voronoi_faces_3d

    room = (np.zeros(3), np.array([10.0, 10.0, 10.0]))
    x = np.array([5.0, 5.0, 5.0])
    P = np.array([[7.0, 5.0, 5.0], [3.0, 5.0, 5.0], [5.0, 8.0, 5.0], [5.0, 5.0, 9.9]])
    faces = voronoi_faces_3d(room, x, P)
    # the cell is 4 ≤ x ≤ 6, 0 ≤ y ≤ 6.5, 0 ≤ z ≤ 7.45
    (c0, a0), (c2, a2), (c3, a3) = faces[0], faces[2], faces[3]
    assert np.allclose(c0, [6.0, 3.25, 3.725]) and a0 == pytest.approx(6.5 * 7.45)
    assert np.allclose(c2, [5.0, 6.5, 3.725]) and a2 == pytest.approx(2.0 * 7.45)
    assert np.allclose(c3, [5.0, 3.25, 7.45]) and a3 == pytest.approx(2.0 * 6.5)
    assert set(faces) == {0, 1, 2, 3}


def test_the_poisson_evader_breaks_out_of_the_cage_3d_shell():
    """cage-3d (a shell of 12 surround-and-block pursuers round the evader): for a few shell
    rotations the equilibrium mode gets out through a gap and is not caught, and no route
    it follows crosses a cell that a pursuer's ball touches (but the evader's own)."""
    from evade.policies.evaders import poisson as pm
    from evade.sim import Engine, sample_starts

    base = load_scenario("cage-3d").with_(sim=dict(steps=160))
    routes = []
    orig = pm.PoissonEvader._widest_route

    def spy(self, sol, x, Vf, e, cur, width):
        v = orig(self, sol, x, Vf, e, cur, width)
        if v is not None:
            G = self._grid
            bad = G.touching(self._P, self.ctx.pursuer_radius)
            cells = G.cells_of(self.path)
            routes.append(bool(np.any(bad[cells[cells != e]])))  # the evader's own cell aside
        return v

    pm.PoissonEvader._widest_route = spy
    try:
        for seed in range(3):
            sc = replace(sample_starts(base, np.random.default_rng(seed)), starts=None)
            eng = Engine(sc)
            eng.reset()
            while not eng.done:
                eng.step()
            res = eng.result()
            assert not res.metrics()["captured"]
            # out of the shell: farther from the pursuers' centre than they are, at some time
            c = res.pursuers.mean(axis=1)
            out = np.linalg.norm(res.evader - c, axis=1)
            shell = np.linalg.norm(res.pursuers - c[:, None, :], axis=2).mean(axis=1)
            assert np.any(out > shell)
    finally:
        pm.PoissonEvader._widest_route = orig
    assert routes and not any(routes)
