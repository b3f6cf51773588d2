"""The Poisson evader's cell graph in 2-D and 3-D: compiled kernels equal their NumPy
references, 3-D basins, paths and passes equal independent references, and the
equilibrium mode runs in a 3-D world."""

import itertools
import math

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from evade import (
    Box,
    EvaderConfig,
    FieldConfig,
    PoissonField,
    PursuersConfig,
    Scenario,
    SimConfig,
    World,
    load_scenario,
    simulate,
)
from evade.core.compiled import HAVE_NUMBA
from evade.geometry import Rectangle
from evade.policies.evaders.cellgraph import CellGraph, lookahead_point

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


# -- 3-D: the same graph on the 26-neighbour grid ------------------------------------------


def _graph3(nz, ny, nx):
    """The cell graph of a 3-D field with unit cells, origin 0 and shape (nz, ny, nx)."""
    world = World(boundary=Box((0.0, 0.0, 0.0), (float(nx), float(ny), float(nz))))
    field = PoissonField(world, cells=max(nx, ny, nz))
    assert field.shape == (nz, ny, nx) and field.h == 1.0
    return CellGraph(field)


def _brute_basins(Vf, shape):
    """Steepest ascent by the definition: per cell the highest of itself and its 26
    neighbours (indices clamped) in the order (V, index), then the chains followed."""
    nz, ny, nx = shape
    up = np.empty(Vf.size, dtype=np.int64)
    for k in range(Vf.size):
        z, r = divmod(k, ny * nx)
        y, x = divmod(r, nx)
        best = k
        for dz, dy, dx in itertools.product((-1, 0, 1), repeat=3):
            zz, yy, xx = (
                min(max(a, 0), m - 1) for a, m in ((z + dz, nz), (y + dy, ny), (x + dx, nx))
            )
            q = (zz * ny + yy) * nx + xx
            if (Vf[q], q) > (Vf[best], best):
                best = q
        up[k] = best if np.isfinite(Vf[best]) else k
    roots = up.copy()
    for k in range(Vf.size):
        while up[roots[k]] != roots[k]:
            roots[k] = up[roots[k]]
    return up, roots


def _use(G, use_numba):
    G.use_numba = use_numba
    return G


_BACKENDS = [False, True] if HAVE_NUMBA else [False]


@pytest.mark.parametrize("use_numba", _BACKENDS)
@pytest.mark.parametrize("shape", [(4, 5, 6), (1, 3, 7), (6, 1, 1), (3, 8, 2), (7, 7, 7)])
@pytest.mark.parametrize("levels", [None, 2])  # continuous values, or plateaus (ties)
def test_3d_basins_equal_a_brute_force_ascent(use_numba, shape, levels):
    rng = np.random.default_rng([*shape, levels or 0])
    G = _use(_graph3(*shape), use_numba)
    assert G.dim == 3 and G.shape == shape and G.offsets.shape == (27, 3)
    assert not G.offsets[0].any()  # the zero offset first
    for _ in range(4):
        Vf = _random_field(rng, shape, levels=levels, holes=0.2)
        up, roots = G.basins(Vf)
        ref_up, ref_roots = _brute_basins(Vf, shape)
        free = np.isfinite(Vf)
        assert np.array_equal(up[free], ref_up[free])
        assert np.array_equal(roots[free], ref_roots[free])
        assert np.all(Vf[up][free] >= Vf[free]) and np.array_equal(up[roots], roots)


@pytest.mark.parametrize("use_numba", _BACKENDS)
def test_3d_tied_plateau_top_is_one_basin(use_numba):
    G = _use(_graph3(6, 6, 6), use_numba)
    k, j, i = np.indices((6, 6, 6))
    # a pyramid whose top is the 2 x 2 x 2 block of cells around the centre, all one value
    V = -np.maximum.reduce([np.abs(k - 2.5), np.abs(j - 2.5), np.abs(i - 2.5)])
    _, roots = G.basins(V.ravel())
    assert np.unique(roots).size == 1
    assert roots[0] == (3 * 6 + 3) * 6 + 3  # the tied top cell with the largest index


def _grid_graph_26(shape, allowed):
    """The 26-neighbour graph of the allowed cells, built cell by cell (SciPy CSR)."""
    nz, ny, nx = shape
    rows, cols, w = [], [], []
    for k in np.flatnonzero(allowed):
        z, r = divmod(int(k), ny * nx)
        y, x = divmod(r, nx)
        for dz, dy, dx in itertools.product((-1, 0, 1), repeat=3):
            zz, yy, xx = z + dz, y + dy, x + dx
            if (dz, dy, dx) == (0, 0, 0) or not (0 <= zz < nz and 0 <= yy < ny and 0 <= xx < nx):
                continue
            q = (zz * ny + yy) * nx + xx
            if allowed[q]:
                rows.append(k)
                cols.append(q)
                w.append(math.sqrt(dz * dz + dy * dy + dx * dx))
    n = nz * ny * nx
    return sp.csr_matrix((w, (rows, cols)), shape=(n, n))


@pytest.mark.parametrize("use_numba", _BACKENDS)
@pytest.mark.parametrize("shape", [(5, 6, 7), (2, 9, 4), (8, 3, 3)])
def test_3d_geodesic_is_as_long_as_scipy_dijkstra_on_the_26_neighbour_graph(use_numba, shape):
    rng = np.random.default_rng(list(shape))
    G = _use(_graph3(*shape), use_numba)
    n = G.size
    found = missing = 0
    for _ in range(12):
        Vf = _random_field(rng, shape, levels=3, holes=0.15)
        region = rng.random(n) < rng.uniform(0.5, 1.0)
        start, goal = (int(c) for c in rng.integers(0, n, size=2))
        level = float(rng.choice([-np.inf, 0.0, 1.0]))
        allowed = region & (Vf >= level)
        allowed[[start, goal]] = True
        dist = dijkstra(_grid_graph_26(shape, allowed), indices=goal)
        path = G.geodesic(Vf, region, start, goal, level)
        if not np.isfinite(dist[start]):
            assert path is None
            missing += 1
            continue
        assert path is not None and path[0] == start and path[-1] == goal
        assert np.all(allowed[path]) and np.unique(path).size == path.size
        steps = np.abs(np.diff(np.array(np.unravel_index(path, shape)), axis=1))
        assert np.all(steps.max(axis=0) == 1)  # each step to one of the 26 neighbours
        length = float(np.sum(np.linalg.norm(np.diff(G.centres[path], axis=0), axis=1)))
        assert length == pytest.approx(dist[start], abs=1e-9)
        found += 1
    assert found > 0


def _three_peaks(shape, peaks):
    """V = −min over the peaks of (x − p)² − (y − y₀)² − (z − z₀)² in cell units: a ridge
    of peaks along x on the grid's axis line (y₀, z₀), with valleys between them."""
    nz, ny, _ = shape
    k, j, i = np.indices(shape)
    a = -np.min([(i - p) ** 2 for p in peaks], axis=0).astype(float)
    return (a - (j - ny // 2) ** 2 - (k - nz // 2) ** 2).ravel(), a[0, 0]


@pytest.mark.parametrize("use_numba", _BACKENDS)
def test_3d_exits_cross_the_known_passes_of_a_row_of_peaks(use_numba):
    shape = (5, 7, 16)
    nz, ny, nx = shape
    G = _use(_graph3(*shape), use_numba)
    peaks = (2.0, 7.6, 13.3)
    Vf, a = _three_peaks(shape, peaks)
    _, roots = G.basins(Vf)
    # the basins are the columns each peak's parabola wins (a 1-D ascent along x) ...
    column = np.argmin([np.abs(np.arange(nx) - p) for p in peaks], axis=0)
    axis = (nz // 2 * ny + ny // 2) * nx  # cell (z₀, y₀, 0)
    tops = [int(axis + round(p)) for p in peaks]
    want = np.array(tops)[column]
    assert np.array_equal(roots.reshape(shape)[:, :, :], np.broadcast_to(want, shape))
    # ... and the pass between two neighbouring columns is the edge across their border on
    # the axis line, its weight the lower of the two cells there
    border = np.flatnonzero(np.diff(column))  # last column of each basin
    passes = [min(a[b], a[b + 1]) for b in border]
    for own, goal in ((0, 2), (2, 0), (0, 1), (1, 2), (2, 1)):
        value, inner, outer = G.exits(Vf, roots, tops[own], tops[goal])
        assert np.all(roots[inner] == tops[own]) and np.all(roots[outer] != tops[own])
        assert np.all(value <= np.minimum(Vf[inner], Vf[outer]))
        # the widest route's value: the lower of the passes crossed on the way
        crossed = passes[min(own, goal) : max(own, goal)]
        assert value.max() == min(crossed)
        # reached through the pass on own's side toward the goal, on the axis line
        b = border[own] if own < goal else border[own - 1]
        lo, hi = (b, b + 1) if own < goal else (b + 1, b)
        best = np.flatnonzero(value == value.max())
        ends = zip(inner[best].tolist(), outer[best].tolist(), strict=True)
        assert (axis + lo, axis + hi) in set(ends)
        first, rest = (crossed[0], crossed[1:]) if own < goal else (crossed[-1], crossed[:-1])
        if first < min(rest, default=np.inf):
            assert best.size == 1  # that pass is the bottleneck: a single edge
    # every exit from the middle basin leads somewhere: two sides, both goals reachable
    for goal in (0, 2):
        value, inner, outer = G.exits(Vf, roots, tops[1], tops[goal])
        assert value.size > 0 and set(roots[outer]) <= {tops[0], tops[2]}


@needs_numba
@pytest.mark.parametrize("shape", [(4, 5, 6), (1, 4, 9), (9, 1, 3), (10, 12, 11)])
@pytest.mark.parametrize("kind", ["noise", "plateaus"])
def test_3d_compiled_exits_equal_the_numpy_ones(shape, kind):
    rng = np.random.default_rng([*shape, len(kind)])
    G = _graph3(*shape)
    nonempty = 0
    for _ in range(3):
        Vf = _random_field(rng, shape, levels=3 if kind == "plateaus" else None)
        _, roots = _basins(G, Vf, False)
        basins = np.unique(roots[np.isfinite(Vf)])
        owns = rng.choice(basins, size=min(4, basins.size), replace=False)
        goals = [*rng.choice(basins, size=min(4, basins.size), replace=False)]
        for own in owns:
            for goal in [*goals, own]:
                nonempty += _exits_agree(G, Vf, roots, int(own), int(goal))[0].size > 0
    assert nonempty > 0


def _solved3(cells=30):
    s = load_scenario("cage-3d")
    f = s.field
    field = PoissonField(s.world, cells=cells, C=f.C, q=f.q, g=f.g, pursuer_q=f.pursuer_q)
    sol = field.solve(np.asarray(s.pursuer_starts), radius=s.pursuers.radius)
    return CellGraph(field), np.where(sol.free, sol.V, -np.inf).ravel()


@needs_numba
def test_3d_compiled_kernels_equal_the_numpy_ones_on_a_solved_field():
    G, Vf = _solved3()
    a, b = _basins(G, Vf, True), _basins(G, Vf, False)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    roots = b[1]
    free = np.flatnonzero(np.isfinite(Vf))
    basins = np.unique(roots[free])
    assert basins.size > 2  # inside the shell and outside it
    top = int(roots[int(np.argmax(Vf))])
    for own in basins:
        for goal in basins:
            value = _exits_agree(G, Vf, roots, int(own), int(goal))[0]
            if own != goal and goal == top:
                assert value.size > 0
    rng = np.random.default_rng(4)
    for _ in range(20):
        start, goal = (int(c) for c in rng.choice(free, size=2))
        region = roots == roots[start]
        level = min(Vf[start], Vf[goal]) - rng.uniform(0, 0.3) * np.ptp(Vf[free])
        got = _call(G, "geodesic", True, Vf, region, start, goal, level)
        ref = _call(G, "geodesic", False, Vf, region, start, goal, level)
        assert (got is None) == (ref is None)
        if ref is not None:
            L = [np.sum(np.linalg.norm(np.diff(G.centres[p], axis=0), axis=1)) for p in (got, ref)]
            assert L[0] == pytest.approx(L[1], abs=1e-9)


@needs_numba
def test_3d_compiled_farthest_visible_and_ascent_equal_the_numpy_ones():
    rng = np.random.default_rng(17)
    G = _graph3(9, 10, 12)
    n = G.size
    seen = set()
    for t in range(150):
        allowed = rng.random(n) < rng.uniform(0.7, 1.0)
        x = rng.uniform(-1.0, 12.0, size=3)
        pts = x + np.cumsum(rng.normal(scale=1.5, size=(rng.integers(1, 20), 3)), axis=0)
        if t % 4 == 0:  # on cell faces, edges and corners, where the rounding decides
            pts, x = np.round(pts * 2) / 2, np.round(x)
        k = _call(G, "farthest_visible", True, pts, x, allowed)
        assert isinstance(k, int) and k == _call(G, "farthest_visible", False, pts, x, allowed)
        seen.add(k)
    assert len(seen) > 4
    Vf = _random_field(rng, G.shape, holes=0.0) + np.linspace(0, 3, n)
    up, _ = _basins(G, Vf, False)
    for start in rng.integers(0, n, size=20):
        got = _call(G, "ascent", True, up, int(start), 30)
        ref = _call(G, "ascent", False, up, int(start), 30)
        assert np.array_equal(got, ref) and np.all(np.diff(Vf[ref]) > 0)


def test_3d_cells_centres_and_the_evader_cell():
    G = _graph3(4, 5, 6)
    assert G.centres.shape == (120, 3)
    assert np.array_equal(G.cells_of(G.centres), np.arange(120))
    rng = np.random.default_rng(8)
    P = rng.uniform(-2, 8, size=(300, 3))
    cells = G.cells_of(P)
    assert [G.cell(p) for p in P] == cells.tolist()
    ijk = np.clip(np.floor(P).astype(int), 0, [5, 4, 3])  # x, y, z
    assert np.array_equal(cells, (ijk[:, 2] * 5 + ijk[:, 1]) * 6 + ijk[:, 0])
    # a point in a blocked cell: the highest free cell around it
    Vf = np.arange(120.0)
    k = G.cell((2.5, 2.5, 1.5))
    Vf[k] = -np.inf
    got = G.evader_cell(np.array([2.5, 2.5, 1.5]), Vf)
    assert got == k + 30 + 6 + 1  # the neighbour one cell up in x, y and z


def test_3d_refine_max_finds_the_vertex_of_a_quadratic():
    G = _graph3(6, 7, 8)
    c = np.array([3.8, 2.7, 3.3])  # x, y, z: inside cell (3, 2, 3), off its centre
    d = G.centres - c
    Vf = -(d[:, 0] ** 2 + 2 * d[:, 1] ** 2 + 0.5 * d[:, 2] ** 2)
    k = int(np.argmax(Vf))
    assert np.allclose(G.refine_max(Vf, k), c)  # a parabola through 3 samples is exact
    # no move along an axis where a neighbour is missing (the grid's edge) or blocked
    Vf[k + 1] = -np.inf
    p = G.refine_max(Vf, k)
    assert p[0] == G.centres[k, 0] and np.allclose(p[1:], c[1:])


def test_lookahead_point_in_3d_is_on_the_ball():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    x = np.array([0.2, 0.1, 0.0])
    for radius in (0.5, 1.0, 1.5, 2.0):
        p = lookahead_point(pts, x, radius)
        assert np.linalg.norm(p - x) == pytest.approx(radius)
    assert np.array_equal(lookahead_point(pts, x, 10.0), pts[-1])


def _two_rooms(mode, steps):
    """A 12 x 4 x 4 hall split by a wall with a 1 x 1 doorway at x = 4: the evader and a slow
    pursuer start in the small room, so N lies in the big one, past the doorway's pass."""
    door = ((4.0, 4.5), (1.5, 2.5), (1.5, 2.5))
    wall = [
        Box((4.0, 0.0, 0.0), (4.5, 4.0, 1.5)),
        Box((4.0, 0.0, 2.5), (4.5, 4.0, 4.0)),
        Box((4.0, 0.0, 1.5), (4.5, 1.5, 2.5)),
        Box((4.0, 2.5, 1.5), (4.5, 4.0, 2.5)),
    ]
    world = World(boundary=Box((0, 0, 0), (12, 4, 4)), obstacles=wall)
    sc = Scenario(
        world=world,
        field=FieldConfig(cells=32),
        evader=EvaderConfig(policy="poisson", start=(2.5, 2.0, 2.0), params={"mode": mode}),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((0.8, 2.0, 2.0),), radius=0.6, speed=0.2
        ),
        sim=SimConfig(dt=0.05, steps=steps),
    )
    return world, door, simulate(sc, stop_on_capture=False)


def test_equilibrium_mode_in_3d_goes_through_the_doorway_and_stays_free():
    world, door, res = _two_rooms("equilibrium", 100)
    E = res.evader
    assert E.shape == (101, 3)
    assert np.all(world.signed_distance(E) <= 0.0)  # never inside the wall or the room's
    step = np.linalg.norm(np.diff(E, axis=0), axis=1)
    assert np.all(step <= 1.0 * 0.05 * (1 + 1e-9))  # the speed cap
    assert np.all(res.equilibrium[:-1, 0] > door[0][1])  # N is in the big room ...
    assert E[-1, 0] > door[0][1] + 1.0  # ... and the evader got there
    through = E[(E[:, 0] > door[0][0]) & (E[:, 0] < door[0][1])]
    assert len(through) > 0 and np.all((through[:, 1:] > 1.5) & (through[:, 1:] < 2.5))
    # the gradient mode stays in the small room's local maximum: the test can tell them apart
    _, _, grad = _two_rooms("gradient", 100)
    assert np.all(grad.evader[:, 0] < door[0][0])


@pytest.mark.parametrize("dim", [2, 3])
def test_touching_marks_the_cells_a_ball_meets(dim):
    """``touching``: exactly the cells whose box is nearer than the radius to a centre (a
    brute-force distance from every cell's box), in cell order."""
    rng = np.random.default_rng(7 + dim)
    G = _graph(7, 9) if dim == 2 else _graph3(5, 6, 7)
    hi = np.array(G.shape[::-1], dtype=float)
    for _ in range(20):
        m = int(rng.integers(0, 4))
        P = rng.uniform(-1.0, 1.0, (m, dim)) + rng.uniform(0.0, 1.0, (m, dim)) * hi
        radius = float(rng.uniform(0.1, 2.0))
        gap = np.maximum(np.abs(G.centres[:, None, :] - P[None, :, :]) - 0.5 * G.h, 0.0)
        want = np.any(np.sum(gap**2, axis=2) < radius**2, axis=1)
        got = G.touching(P, radius)
        assert got.dtype == bool and got.shape == (G.size,)
        np.testing.assert_array_equal(got, want)
