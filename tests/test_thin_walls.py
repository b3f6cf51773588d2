"""Walls thinner than a cell (docs/model.md §4): the field's cells and faces follow the free
space's connectivity. Two rooms split by a wall with no door, in the plane, on a map and in
space, at grids whose node lines miss the wall: the stencil graph has the rooms apart and V
in one room does not move when the pursuers in the other do. Worlds without such walls keep
their systems bit for bit; moving discs never reopen a shut face; incremental = rebuild."""

import numpy as np
import pytest
from scipy.sparse.csgraph import connected_components

from evade import Box, PoissonField, Polygon, Rectangle, World, builtin_scenarios, load_scenario
from evade.core.compiled import HAVE_NUMBA
from evade.discretization.assembly import CutCellGrid
from evade.discretization.subcell import face_caps, sub_steps
from evade.geometry.occupancy import OccupancyGrid

NUMBA = [False, True] if HAVE_NUMBA else [False]


def _rooms(x0):
    """A 10 x 10 room split by a 10 cm wall at x in [x0, x0 + 0.1], no door."""
    wall = Rectangle((x0, 0.0), (x0 + 0.1, 10.0))
    return World(boundary=Rectangle((0, 0), (10, 10)), obstacles=[wall])


def _map_rooms():
    """The same rooms as a map of 5 cm pixels with a 2-pixel wall at x in [5.05, 5.15]."""
    cells = np.zeros((200, 200), dtype=int)
    cells[:, 101:103] = 100
    return World(grid=OccupancyGrid(cells, resolution=0.05))


def _plate(x0):
    """A 4 x 2 x 2 box split by a 6 cm plate at x in [x0, x0 + 0.06]."""
    return World(
        boundary=Box((0, 0, 0), (4, 2, 2)), obstacles=[Box((x0, 0, 0), (x0 + 0.06, 2, 2))]
    )


def _components(field):
    A, _ = field.system()
    A = A.tocsr().copy()
    A.setdiag(0)
    A.eliminate_zeros()
    return connected_components(A, directed=False)[1].reshape(field.shape)


def _separated(field, in_a, a_pursuer, b_moves, r):
    """The rooms are two components and V at ``in_a`` does not move as the pursuer in B
    does (``b_moves``: its positions)."""
    lab = _components(field)
    d = len(field.shape)
    left = lab[(slice(None),) * (d - 1) + (slice(0, 3),)]
    right = lab[(slice(None),) * (d - 1) + (slice(-3, None),)]
    assert not set(left.ravel()) & set(right.ravel())
    V = [field.solve(np.vstack([a_pursuer, p]), r, method="direct").value(in_a) for p in b_moves]
    for v in V[1:]:
        assert np.max(np.abs(v - V[0]) / np.abs(V[0])) < 1e-12
    return V


IN_A_2D = np.array([[7.5, 5.0], [8.5, 2.0], [6.0, 8.0]])  # >= 2h from the wall
B_2D = [np.array([[2.0, 3.0]]), np.array([[3.0, 7.0]]), np.array([[4.4, 5.0]])]


@pytest.mark.parametrize("x0", [4.95, 5.02, 5.07])
def test_two_rooms_in_the_plane_stay_apart(x0):
    # 64 cells: h = 0.156; at 5.02 the wall lies strictly between two node lines
    field = PoissonField(_rooms(x0), cells=64)
    _separated(field, IN_A_2D, np.array([[8.0, 8.5]]), B_2D, 0.5)


def test_two_rooms_on_a_map_stay_apart():
    field = PoissonField(_map_rooms(), cells=64)
    assert (face_caps(field)[1] == 0).sum() == 64  # every row's face at the wall is shut
    _separated(field, IN_A_2D, np.array([[8.0, 8.5]]), B_2D, 0.5)


@pytest.mark.parametrize("x0", [2.0, 2.03])
def test_two_rooms_in_space_stay_apart(x0):
    # 32 cells: h = 0.125; at 2.0 the plate's face is a node plane (phi = -2e-16 there)
    field = PoissonField(_plate(x0), cells=32)
    a = np.array([[3.0, 1.0, 1.0], [3.4, 0.6, 1.5]])
    moves = [np.array([[1.0, 0.6, 0.6]]), np.array([[1.0, 1.4, 1.3]])]
    _separated(field, a, np.array([[3.3, 1.4, 0.5]]), moves, 0.4)


def test_a_shut_face_is_a_robin_wall_on_both_sides():
    # the wall lies inside column 32; of its two faces at x = 5.0 and 5.156 one is shut,
    # and the whole free cells on both sides of it gain that face's length as wall
    g = CutCellGrid(_rooms(5.02), cells=64)
    caps_x = face_caps(g)[1]
    shut = np.flatnonzero((caps_x == 0).all(axis=0))
    assert len(shut) == 1 and (caps_x[:, [i for i in range(g.nx + 1) if i != shut[0]]] == 1).all()
    i = shut[0]
    rows = slice(1, g.ny - 1)
    assert (g.static.ax[:, i] == 0).all()
    for c in (i - 1, i):
        assert np.allclose(g.static.ell[rows, c], g.h, rtol=0, atol=1e-14)


def test_worlds_without_thin_walls_keep_every_face():
    for name in builtin_scenarios():
        s = load_scenario(name)
        if name == "depot":
            continue  # a real map: its one- and two-pixel walls are thin
        caps = face_caps(PoissonField.from_config(s.world, s.field))
        assert all((c == 1.0).all() for c in caps), name


def test_sub_steps_resolve_the_thinnest_wall():
    for x0, cells in ((5.02, 64), (5.02, 16), (5.02, 512)):
        w = _rooms(x0)
        h = 10.0 / cells
        S = sub_steps(w, h)
        assert 2 <= S <= 16 and (h / S < 0.1 or S == 16)
    with pytest.warns(UserWarning, match="thinner than"):
        sub_steps(_rooms(5.02), 10.0 / 4)


@pytest.mark.parametrize("use_numba", NUMBA)
def test_discs_over_a_thin_wall_keep_it_shut_and_updates_equal_a_rebuild(use_numba):
    field = PoissonField(_rooms(5.02), cells=64)
    field.use_numba = use_numba
    caps_x = face_caps(field)[1]
    r = 0.5
    for x in np.linspace(4.3, 5.8, 7):  # a pursuer crossing the wall's cells
        P = np.array([[x, 5.0 + 0.1 * x], [2.0, 2.0]])
        st, b, area, _ = field.assemble(P, r)
        assert (st.wx[caps_x == 0] == 0).all()
        st2, b2, area2, _ = field.assemble(P, r, rebuild=True)
        got, ref = (st.diag, st.wx, st.wy, b, area), (st2.diag, st2.wx, st2.wy, b2, area2)
        for u, v in zip(got, ref, strict=True):
            assert np.allclose(u, v, rtol=0, atol=1e-13 * np.abs(v).max())


@pytest.mark.parametrize("use_numba", NUMBA)
def test_balls_over_a_thin_plate_keep_it_shut_and_updates_equal_a_rebuild(use_numba):
    field = PoissonField(_plate(2.03), cells=32)
    field.use_numba = use_numba
    caps_x = face_caps(field)[2]
    assert (caps_x == 0).sum() == 16 * 16
    r = 0.4
    for x in np.linspace(1.5, 2.6, 5):  # a ball crossing the plate's cells
        P = np.array([[x, 1.0, 0.9 + 0.1 * x], [0.5, 0.5, 0.5]])
        A, b = field.system(P, r)
        assert (field._ws.st.faces[2][caps_x == 0] == 0).all()
        A2, b2 = field.system(P, r, rebuild=True)
        assert abs(A - A2).max() <= 1e-13 * abs(A2).max()
        assert np.allclose(b, b2, rtol=0, atol=1e-13 * np.abs(b2).max())


def test_a_thin_diagonal_wall_keeps_the_rooms_apart():
    # 8 cm across, at 45 degrees from corner to corner: no axis sub-edge steps over it
    d = 0.08 / np.sqrt(2)
    strip = Polygon(
        [(-1, -1 - d + 0.03), (-1, -1 + d + 0.03), (11, 11 + d + 0.03), (11, 11 - d + 0.03)]
    )
    field = PoissonField(World(boundary=Rectangle((0, 0), (10, 10)), obstacles=[strip]), cells=64)
    lab = _components(field)
    assert lab[-3, 2] != lab[2, -3]
    upper_left = np.array([[2.0, 8.0], [1.0, 6.0], [4.0, 9.0]])
    V = [
        field.solve(np.array([[2.5, 8.5], p]), 0.4, method="direct").value(upper_left)
        for p in ([7.0, 2.0], [8.5, 5.0])
    ]
    assert np.max(np.abs(V[1] - V[0]) / np.abs(V[0])) < 1e-12


def test_a_door_in_a_thin_wall_stays_open():
    # the wall of the two rooms with a 1 m door: one component, and V in one room feels the
    # pursuers in the other
    walls = [Rectangle((5.02, 0.0), (5.12, 7.0)), Rectangle((5.02, 8.0), (5.12, 10.0))]
    field = PoissonField(World(boundary=Rectangle((0, 0), (10, 10)), obstacles=walls), cells=64)
    shut = (face_caps(field)[1] == 0).any(axis=1)  # per row of cells (h = 0.156)
    door = (field.yc > 7.0) & (field.yc < 8.0)
    wall = (field.yc < 7.0 - 2 * field.h) | (field.yc > 8.0 + 2 * field.h)
    assert not shut[door].any() and shut[wall].all()
    lab = _components(field)
    assert len(set(lab[field.static.area > 0].ravel())) == 1
    V = [
        field.solve(np.array([[8.0, 8.5], p[0]]), 0.5, method="direct").value(IN_A_2D)
        for p in B_2D[:2]
    ]
    assert np.max(np.abs(V[1] - V[0]) / np.abs(V[0])) > 1e-4


TWO_ROOMS = """
name = "two-rooms"
description = "two rooms split by a 10 cm wall, no door; the pursuer in the left one"

[world]
boundary = {{ rectangle = [[0, 0], [10, 10]] }}
obstacles = [ {{ rectangle = [[{x0}, 0.0], [{x1}, 10.0]] }} ]

[field]
cells = 64

[evader]
policy = "{evader}"
start = [2.5, 5.0]
speed = 1.0

[pursuers]
policy = "pure-pursuit"
starts = [[0.5, 0.5]]
speed = 0.5
radius = 0.4

[sim]
dt = 0.05
steps = 60
seed = 0
"""


def test_components_part_the_rooms_and_are_shared_with_replicas():
    field = PoissonField(_rooms(5.02), cells=64)
    lab = field.components()
    left = lab[0, 0]
    assert lab.max() == 1 and np.all(lab[:, :31] == left) and np.all(lab[:, -31:] != left)
    assert field.replica().components() is lab
    space = PoissonField(_plate(2.03), cells=32).components()
    assert space.max() == 1 and space[0, 0, 0] != space[0, 0, -1]
    one = PoissonField(World(boundary=Rectangle((0, 0), (10, 10))), cells=32).components()
    assert np.all(one == 0)


@pytest.mark.parametrize("evader", ["poisson", "poisson-strong"])
def test_the_poisson_evader_seeks_its_equilibrium_in_its_own_room(tmp_path, evader):
    """The empty room beyond a thin wall holds the field's highest value; the evader's N(t)
    stays in its own room (the other is out of its reach), and so does the evader."""
    from evade import simulate

    path = tmp_path / "rooms.toml"
    # the wall between the node lines x = 25h and 26h (h = 10/64): only the caps shut it
    path.write_text(TWO_ROOMS.format(x0=3.95, x1=4.05, evader=evader))
    result = simulate(load_scenario(path))
    field = PoissonField(_rooms(3.95), cells=64)
    sol = field.solve([[0.5, 0.5]], 0.4)
    assert sol.equilibrium()[0] > 4.05  # the field's own maximum is in the empty room
    N = result.equilibrium[np.all(np.isfinite(result.equilibrium), axis=1)]
    assert len(N) > 10 and np.all(N[:, 0] < 3.95)
    assert np.all(result.evader[:, 0] < 3.95)
