"""The Poisson evader's cell graph: compiled kernels equal their NumPy references."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evade import PoissonField, World, load_scenario
from evade.core.compiled import HAVE_NUMBA
from evade.geometry import Rectangle
from evade.policies.evaders.cellgraph import CellGraph

needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="Numba (the `fast` extra) missing")


def _graph(ny, nx):
    world = World(boundary=Rectangle((0.0, 0.0), (float(nx), float(ny))))
    field = PoissonField(world, cells=max(nx, ny))
    assert field.shape == (ny, nx)
    return CellGraph(field)


def _call(G, name, use_numba, *args):
    G.use_numba = use_numba
    try:
        return getattr(G, name)(*args)
    finally:
        G.use_numba = CellGraph.use_numba


def _basins(G, Vf, use_numba):
    return _call(G, "basins", use_numba, Vf)


def _random_field(rng, shape, levels=None, holes=0.2):
    """Values on a grid, flattened: continuous or on ``levels`` plateaus; −inf in holes."""
    V = rng.random(shape)
    if levels is not None:
        V = np.floor(V * levels)
    V[rng.random(shape) < holes] = -np.inf
    return V.ravel()


def _smooth_field(rng, shape, bumps=6, holes=0.1):
    """A sum of Gaussian bumps (a few basins, as a solved field has), with −inf holes."""
    ny, nx = shape
    y, x = np.mgrid[0:ny, 0:nx]
    V = np.zeros(shape)
    for _ in range(bumps):
        cx, cy, r = rng.uniform(0, nx), rng.uniform(0, ny), rng.uniform(2, 0.4 * max(shape))
        V += rng.uniform(0.5, 1.5) * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / r**2)
    V[rng.random(shape) < holes] = -np.inf
    return V.ravel()


def _solved(cells=96):
    s = load_scenario("ring-of-eight")
    field = PoissonField(s.world, cells=cells)
    sol = field.solve(s.pursuer_starts, radius=0.3)
    return CellGraph(field), np.where(sol.free, sol.V, -np.inf).ravel()


@needs_numba
@pytest.mark.parametrize("shape", [(9, 13), (1, 7), (6, 1), (24, 24)])
@pytest.mark.parametrize("levels", [None, 3])  # continuous values, or plateaus (ties)
def test_compiled_basins_equal_the_numpy_ones(shape, levels):
    rng = np.random.default_rng(sum(shape) + (levels or 0))
    G = _graph(*shape)
    for _ in range(5):
        V = rng.random(shape)
        if levels is not None:
            V = np.floor(V * levels)
        V[rng.random(shape) < 0.2] = -np.inf  # cells off the free region
        Vf = V.ravel()
        up1, roots1 = _basins(G, Vf, True)
        up0, roots0 = _basins(G, Vf, False)
        assert np.array_equal(up1, up0)
        assert np.array_equal(roots1, roots0)
        # a root is its own uphill cell, and V never falls along a chain
        assert np.array_equal(up0[roots0], roots0)
        free = np.isfinite(Vf)
        assert np.all(Vf[up0][free] >= Vf[free])


@pytest.mark.parametrize("use_numba", [False, True] if HAVE_NUMBA else [False])
def test_an_exactly_tied_top_is_one_basin(use_numba):
    # a symmetric bump whose top is four cells of the very same value, as mirror-symmetric
    # scenes give; ordering cells by (V, index) makes them one basin with one maximum
    G = _graph(10, 10)
    j, i = np.indices((10, 10))
    V = -np.maximum(np.abs(j - 4.5), np.abs(i - 4.5))  # top: cells (4|5, 4|5), all −0.5
    _, roots = _basins(G, V.ravel(), use_numba)
    assert np.unique(roots).size == 1
    assert roots[0] == 5 * 10 + 5  # the tied top cell with the largest index


@needs_numba
def test_compiled_basins_on_a_solved_field():
    G, Vf = _solved()
    a, b = _basins(G, Vf, True), _basins(G, Vf, False)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    # the global maximum N's cell is a root of its own basin
    top = int(np.argmax(Vf))
    assert a[1][top] == top


def _exits_agree(G, Vf, roots, own, goal):
    got = _call(G, "exits", True, Vf, roots, own, goal)
    ref = _call(G, "exits", False, Vf, roots, own, goal)
    for g, r in zip(got, ref, strict=True):
        assert g.dtype.kind == r.dtype.kind and g.shape == r.shape
        assert np.array_equal(g, r)  # values, and the order of the edges
    return ref


@needs_numba
@pytest.mark.parametrize("shape", [(9, 13), (1, 7), (6, 1), (24, 24), (40, 31)])
@pytest.mark.parametrize("kind", ["noise", "plateaus", "bumps"])
def test_compiled_exits_equal_the_numpy_ones(shape, kind):
    rng = np.random.default_rng([*shape, len(kind)])
    G = _graph(*shape)
    nonempty = 0
    for _ in range(4):
        if kind == "bumps":
            Vf = _smooth_field(rng, shape)
        else:
            Vf = _random_field(rng, shape, levels=3 if kind == "plateaus" else None)
        _, roots = _basins(G, Vf, False)
        free = np.isfinite(Vf)
        basins = np.unique(roots[free])
        owns = rng.choice(basins, size=min(4, basins.size), replace=False)
        # goals: other basins, the own one, and a cell that is no basin's maximum
        goals = [*rng.choice(basins, size=min(4, basins.size), replace=False)]
        goals.append(int(np.flatnonzero(roots != np.arange(Vf.size))[0]) if Vf.size > 9 else 0)
        for own in owns:
            for goal in [*goals, own]:
                value = _exits_agree(G, Vf, roots, int(own), int(goal))[0]
                nonempty += value.size > 0
    assert nonempty > 0 or min(shape) == 1


@needs_numba
def test_compiled_exits_on_a_solved_field():
    G, Vf = _solved()
    _, roots = _basins(G, Vf, False)
    basins = np.unique(roots[np.isfinite(Vf)])
    assert basins.size > 2
    top = int(np.argmax(Vf))
    for own in basins:
        for goal in basins:
            value, inner, outer = _exits_agree(G, Vf, roots, int(own), int(goal))
            if own != goal and goal == top:
                assert value.size > 0  # the global maximum is reached from everywhere
            assert np.all(roots[inner] == own) and np.all(roots[outer] != own)


@needs_numba
def test_compiled_exits_break_ties_like_the_reference():
    # two basins, the maxima in the outer columns, meeting along a level valley: all the
    # edges out have the same value, so only their order tells the first from the others
    G = _graph(5, 6)
    i, j = np.meshgrid(np.arange(6), np.arange(5))
    V = np.abs(i - 2.5) + 0.01 * j * ((i == 0) | (i == 5))
    Vf = V.ravel()
    _, roots = _basins(G, Vf, False)
    basins = np.unique(roots)
    assert basins.size == 2
    for own, goal in (basins, basins[::-1]):
        value, inner, _ = _exits_agree(G, Vf, roots, int(own), int(goal))
        assert value.size == 5 and np.all(value == 0.5)
        assert np.all(np.diff(inner) > 0)


def _path_length(cells, nx):
    j, i = np.divmod(np.asarray(cells), nx)
    return float(np.sum(np.hypot(np.diff(j), np.diff(i))))


def _check_geodesic(G, Vf, region, start, goal, level):
    got = _call(G, "geodesic", True, Vf, region, start, goal, level)
    ref = _call(G, "geodesic", False, Vf, region, start, goal, level)
    assert (got is None) == (ref is None)
    if ref is None:
        return False
    allowed = region & (Vf >= level)
    allowed[[start, goal]] = True
    j, i = np.divmod(got, G.nx)
    assert got[0] == start and got[-1] == goal
    assert np.all(allowed[got])
    steps = np.maximum(np.abs(np.diff(j)), np.abs(np.diff(i)))
    assert np.all(steps == 1)  # 8-neighbours, no cell twice in a row
    assert np.unique(got).size == got.size
    assert abs(_path_length(got, G.nx) - _path_length(ref, G.nx)) <= 1e-9
    return True


@needs_numba
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    shape=st.tuples(st.integers(1, 30), st.integers(4, 30)),
    flip=st.booleans(),
    density=st.floats(0.3, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_compiled_geodesic_is_a_shortest_path(shape, flip, density, seed):
    shape = shape[::-1] if flip else shape
    rng = np.random.default_rng(seed)
    G = _graph(*shape)
    n = G.ny * G.nx
    Vf = _random_field(rng, shape, levels=4, holes=0.1)
    region = rng.random(n) < density
    for _ in range(8):
        start, goal = (int(c) for c in rng.integers(0, n, size=2))
        level = float(rng.choice([-np.inf, 0.0, 1.0, 2.0]))
        _check_geodesic(G, Vf, region, start, goal, level)


@needs_numba
def test_compiled_geodesic_on_open_and_disconnected_regions():
    rng = np.random.default_rng(7)
    G = _graph(20, 30)
    n = G.ny * G.nx
    Vf = np.zeros(n)
    region = np.ones(n, dtype=bool)
    found = missing = 0
    for _ in range(20):  # open grid: many equally short paths
        start, goal = (int(c) for c in rng.integers(0, n, size=2))
        found += _check_geodesic(G, Vf, region, start, goal, 0.0)
    wall = region.reshape(20, 30).copy()
    wall[:, 14] = False  # a wall splits the region in two
    wall = wall.ravel()
    for _ in range(20):
        start, goal = (int(c) for c in rng.integers(0, n, size=2))
        ok = _check_geodesic(G, Vf, wall, start, goal, 0.0)
        across = (start % 30 < 14) != (goal % 30 < 14) and 14 not in (start % 30, goal % 30)
        assert ok != across
        missing += not ok
    assert found == 20 and missing > 0
    # start and goal themselves are always allowed, even off the region and below the level
    path = _call(G, "geodesic", True, Vf, np.zeros(n, dtype=bool), 0, 1, 1.0)
    assert path is not None and path.tolist() == [0, 1]
    assert _call(G, "geodesic", True, Vf, region, 5, 5, 0.0).tolist() == [5]


@needs_numba
def test_compiled_geodesic_on_a_solved_field():
    G, Vf = _solved()
    _, roots = _basins(G, Vf, False)
    rng = np.random.default_rng(3)
    free = np.flatnonzero(np.isfinite(Vf))
    found = 0
    for _ in range(30):
        start, goal = (int(c) for c in rng.choice(free, size=2))
        region = roots == roots[start]
        level = min(Vf[start], Vf[goal]) - rng.uniform(0, 0.2) * np.ptp(Vf[free])
        found += _check_geodesic(G, Vf, region, start, goal, level)
    assert found > 0


@needs_numba
def test_compiled_farthest_visible_equals_the_numpy_one():
    rng = np.random.default_rng(11)
    G = _graph(24, 32)
    n = G.ny * G.nx
    seen = set()
    for t in range(200):
        allowed = rng.random(n) < rng.uniform(0.6, 1.0)
        x = rng.uniform(-1.0, 33.0, size=2)
        pts = x + np.cumsum(rng.normal(scale=2.0, size=(rng.integers(1, 30), 2)), axis=0)
        if t % 4 == 0:  # on cell corners and edges, where the rounding decides
            pts = np.round(pts * 2) / 2
            x = np.round(x)
        k = _call(G, "farthest_visible", True, pts, x, allowed)
        assert isinstance(k, int)
        assert k == _call(G, "farthest_visible", False, pts, x, allowed)
        seen.add(k)
    assert len(seen) > 5


@needs_numba
def test_compiled_farthest_visible_rounds_like_the_numpy_one_at_cell_boundaries():
    # segments whose samples fall on (or a rounding error off) a cell boundary, with the
    # cell the reference puts such a sample in blocked: the kernel must block it too
    rng = np.random.default_rng(13)
    G = _graph(12, 16)
    assert G.h == 1.0 and np.all(np.asarray(G.field.origin) == 0.0)
    checked = 0
    while checked < 200:
        x = rng.integers(1, 15, size=2) + rng.integers(0, 10, size=2) / 10
        p = x + rng.integers(-5, 6, size=2) * rng.choice([0.1, 0.3, 0.7, 1 / 3])
        pts = np.array([x, p])
        m = max(2, math.ceil(float(np.linalg.norm(p - x)) / 0.5))
        S = x + (np.arange(1, m + 1) / m)[:, None] * (p - x)
        near = np.abs(S - np.round(S)) < 1e-9
        if not near.any():
            continue
        allowed = np.ones(G.ny * G.nx, dtype=bool)
        allowed[G.cells_of(S[np.flatnonzero(near.any(axis=1))[:1]])] = False
        ref = _call(G, "farthest_visible", False, pts, x, allowed)
        assert _call(G, "farthest_visible", True, pts, x, allowed) == ref == 0
        checked += 1


@needs_numba
def test_compiled_ascent_equals_the_numpy_one():
    rng = np.random.default_rng(5)
    G = _graph(30, 30)
    for _ in range(5):
        Vf = _random_field(rng, (30, 30), levels=None, holes=0.0)
        Vf = Vf + np.linspace(0, 3, Vf.size)  # long chains up the rows
        up, _ = _basins(G, Vf, False)
        for start in rng.integers(0, Vf.size, size=20):
            for m in (0, 1, 5, 40):
                got = _call(G, "ascent", True, up, int(start), m)
                ref = _call(G, "ascent", False, up, int(start), m)
                assert got.dtype == ref.dtype and np.array_equal(got, ref)


def test_cell_is_the_cell_of_cells_of():
    G = _graph(9, 13)
    rng = np.random.default_rng(2)
    P = np.concatenate([rng.uniform(-3, 16, size=(300, 2)), rng.integers(-2, 15, (100, 2))])
    cells = G.cells_of(P.astype(float))
    assert [G.cell(p) for p in P] == cells.tolist()
    assert all(type(G.cell(p)) is int for p in P[:5])
    assert math.isclose(G.h, 1.0)
