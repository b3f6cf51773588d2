"""The mover's compiled path (Numba) gives, to the bit, what its plain array code gives.

The compiled signed distance and normal of a world (``geometry/sdfkernel.py``) against
``World.signed_distance`` and ``World.normal``; the compiled moves (``sim/slidekernel.py``)
against ``Mover._move_reference`` on random worlds of every built-in shape (round rooms and
an L-shaped room included), from points on, near and far from the walls, with moves pressed
into walls and corners; and no move ever ends inside an obstacle.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from evade import Circle, EvadeError, Polygon, Rectangle, World, load_scenario
from evade.core.compiled import HAVE_NUMBA
from evade.sim import Mover
from evade.sim import mover as mover_module
from test_geometry_fast import SETTINGS, probe_points, same, worlds

pytestmark = pytest.mark.skipif(
    not HAVE_NUMBA or mover_module.dot_form() < 0,
    reason="Numba (the `fast` extra) missing, or NumPy's 2-vector dot products rounded in "
    "none of the forms the compiled mover knows (the Python trace is used)",
)


def movers(world: World) -> tuple[Mover, Mover, Mover]:
    """The compiled mover, the one traced in Python and the plain array code."""
    compiled, python, plain = Mover(world), Mover(world), Mover(world)
    python.compiled = False
    plain.fast = False
    assert compiled.fast and compiled.compiled and python.fast
    return compiled, python, plain


def free_points(world: World, rng, n: int = 60) -> np.ndarray:
    """Points of the free space: anywhere, and within round-off of its walls."""
    P = probe_points(world, rng, 200)
    P = P[world.signed_distance(P) < 0.0]
    return P[rng.permutation(len(P))[:n]]


def pressed_moves(world: World, X: np.ndarray, rng, scale: float) -> np.ndarray:
    """Moves into the nearest wall (along the outward normal, give or take a tangential
    part), a few along it, and some at random."""
    N = world.normal(X)
    T = np.column_stack((-N[:, 1], N[:, 0]))
    a = rng.uniform(-1.0, 1.0, size=(len(X), 1))
    D = (N + a * T) * scale
    pick = rng.uniform(size=len(X))
    D[pick < 0.2] = (T * scale)[pick < 0.2]
    rand = pick > 0.8
    D[rand] = rng.normal(size=(int(rand.sum()), 2)) * scale
    return D


def compiled_margin(world: World) -> float:
    """How far from the walls every move ends (the mover's margin)."""
    return Mover(world).margin


def check_moves(world: World, X: np.ndarray, D: np.ndarray) -> np.ndarray:
    compiled, python, plain = movers(world)
    out = None
    for i in range(0, len(X), 9):  # teams of a few agents, as the engine moves them
        out = compiled.move(X[i : i + 9], D[i : i + 9])
        assert same(out, plain.move(X[i : i + 9], D[i : i + 9]))
        assert same(out, python.move(X[i : i + 9], D[i : i + 9]))
        assert np.all(world.signed_distance(out) < 0.0)
        # no move from a point a run can be at (as far from the walls as a move ends) goes
        # farther than its length, the push-ins off the walls included; a start nearer a
        # wall is pushed off it first
        run = world.signed_distance(X[i : i + 9]) <= -compiled_margin(world)
        reach = np.linalg.norm(out - X[i : i + 9], axis=1)[run]
        ulp = 4 * np.finfo(float).eps * (1.0 + np.abs(X[i : i + 9]).max())  # out − X's rounding
        assert np.all(reach <= np.linalg.norm(D[i : i + 9], axis=1)[run] * (1 + 1e-12) + ulp)
    return out


@SETTINGS
@given(world=worlds(), seed=st.integers(0, 2**32 - 1))
def test_the_compiled_distance_and_normal_are_the_worlds(world, seed):
    from evade.geometry import sdfkernel

    P = probe_points(world, np.random.default_rng(seed), 500)
    W = world._sdf_table
    phi = np.empty(len(P))
    sdfkernel.signed_distances(P, W, phi)
    assert same(phi, world.signed_distance(P))
    N = np.empty_like(P)
    sdfkernel.normals(P, W, N)
    assert same(N, world.normal(P))


def test_the_compiled_distance_keeps_the_sign_of_the_zero_np_maximum_keeps():
    # the room's wall and an obstacle's side meet at x = 0: the pieces give +0.0 and −0.0
    from evade.geometry import sdfkernel

    for room, obstacle in (
        (Rectangle((0, 0), (10, 10)), Rectangle((-2, 3), (0, 5))),
        (Rectangle((-2, 3), (0, 5)), Rectangle((0, 0), (10, 10))),
        (Rectangle((0, 0), (10, 10)), Polygon(((-2, 3), (0, 3), (0, 5)))),
    ):
        world = World(boundary=room, obstacles=(obstacle, Circle((5.0, 5.0), 1.0)))
        P = np.array([[0.0, 4.0], [0.0, 3.0], [-0.0, 4.5]])
        phi = np.empty(len(P))
        sdfkernel.signed_distances(P, world._sdf_table, phi)
        assert same(phi, world.signed_distance(P))


@SETTINGS
@given(
    world=worlds(),
    seed=st.integers(0, 2**32 - 1),
    scale=st.sampled_from([0.0, 1e-7, 0.01, 0.05, 0.3, 1.0, 4.0]),
)
def test_compiled_moves_pressed_into_walls_are_the_plain_moves(world, seed, scale):
    rng = np.random.default_rng(seed)
    X = free_points(world, rng)
    if len(X):
        check_moves(world, X, pressed_moves(world, X, rng, scale))


@SETTINGS
@given(world=worlds(), seed=st.integers(0, 2**32 - 1))
def test_agents_held_against_walls_and_corners_step_after_step(world, seed):
    # every agent pushes the same way for many steps: into a wall, along it, into a corner
    rng = np.random.default_rng(seed)
    X = free_points(world, rng, 9)
    if not len(X):
        return
    u = rng.normal(size=2)
    D = np.tile(u / np.linalg.norm(u) * rng.choice([0.05, 0.2, 0.9]), (len(X), 1))
    compiled, _, plain = movers(world)
    Y = X.copy()
    for _ in range(20):
        X, Y = compiled.move(X, D), plain.move(Y, D)
        assert same(X, Y)
        assert np.all(world.signed_distance(X) < 0.0)


@pytest.mark.parametrize("name", ["ring-of-eight", "two-in-clutter", "round-room"])
@pytest.mark.parametrize("heading", [225.0, 250.0, 45.0])
def test_a_scenarios_agents_driven_into_its_obstacles(name, heading):
    world = load_scenario(name).world
    a = math.radians(heading)
    rng = np.random.default_rng(int(heading))
    X = free_points(world, rng, 9)
    D = np.tile([0.15 * math.cos(a), 0.15 * math.sin(a)], (len(X), 1))
    compiled, _, plain = movers(world)
    Y = X.copy()
    for _ in range(80):
        X, Y = compiled.move(X, D), plain.move(Y, D)
        assert same(X, Y)
    phi = world.signed_distance(X)
    assert np.all(phi < 0.0)
    assert np.mean(phi > -1e-4) > 0.5  # most of them end pressed against a wall


def test_corners_where_an_obstacle_meets_the_room():
    world = World(
        boundary=Polygon(((0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10))),
        obstacles=(Rectangle((1.0, 5.0), (4.0, 6.0)), Circle((1.0, 1.0), 1.0)),
    )
    X = np.array([[3.9999975, 6.0000025], [3.99, 3.99], [0.5, 5.01], [2.1, 0.05], [9.9, 3.9]])
    D = np.array([[-0.46436857, -0.77094865], [0.5, 0.5], [-0.4, -0.3], [-0.3, -0.2], [1, 1]])
    out = check_moves(world, X, D)
    assert np.all(np.linalg.norm(out - X, axis=1) <= np.linalg.norm(D, axis=1) + 1e-9)


def test_the_compiled_path_is_skipped_where_it_cannot_match():
    # a polygon with a repeated vertex: an edge of zero length (NumPy's distance is NaN)
    world = World(obstacles=(Polygon(((2, 2), (4, 2), (4, 2), (3, 4))),))
    assert world._sdf_table is None
    m = Mover(world)
    assert m.fast and not m.compiled
    # errors and odd inputs still go the Python way
    m = Mover(World())
    assert m.compiled
    with pytest.raises(ValueError):
        m.move(np.zeros((0, 2)), np.zeros((0, 2)))
    X = np.array([[5.0, 5.0]])
    for d in ([np.nan, 0.0], [np.inf, 0.0], [1e30, 0.0]):
        with pytest.raises(EvadeError, match="sim.dt"):
            m.move(X, np.array([d]))


def test_without_numba_the_python_trace_is_used(monkeypatch):
    monkeypatch.setattr(mover_module, "HAVE_NUMBA", False)
    m = Mover(load_scenario("ring-of-eight").world)
    assert m.fast and not m.compiled
    X, D = np.array([[1.2, 1.2], [5.0, 5.0]]), np.array([[-0.5, -0.5], [0.1, 0.0]])
    m.fast = True
    out = m.move(X, D)
    m.fast = False
    assert same(out, m.move(X, D))


def exact_dots(a, b) -> tuple[float, float, float]:
    p0, p1 = a[0] * b[0], a[1] * b[1]
    return (
        p0 + p1,
        float(Fraction(p0) + Fraction(a[1]) * Fraction(b[1])),
        float(Fraction(p1) + Fraction(a[0]) * Fraction(b[0])),
    )


def test_the_dot_form_is_numpys():
    from evade.sim import slidekernel

    form = mover_module.dot_form()
    assert form in (0, 1, 2)
    rng = np.random.default_rng(3)
    for _ in range(2000):
        a, b = rng.normal(size=2), rng.normal(size=2)
        want = [slidekernel._dot(*a, *b, f) for f in range(3)]
        assert want == list(exact_dots(a.tolist(), b.tolist()))  # each form as documented
        assert float(a @ b) == want[form]
        assert float(np.linalg.norm(a)) == math.sqrt(slidekernel._dot(*a, *a, form))
    a, b, c = 0.1, 0.7, -0.07
    assert slidekernel.fma(a, b, c) == float(Fraction(a) * Fraction(b) + Fraction(c))
