"""The Poisson evader's cell graph: compiled kernels equal their NumPy references."""

import numpy as np
import pytest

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


def _basins(G, Vf, use_numba):
    G.use_numba = use_numba
    try:
        return G.basins(Vf)
    finally:
        G.use_numba = CellGraph.use_numba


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


@needs_numba
def test_compiled_basins_on_a_solved_field():
    s = load_scenario("ring-of-eight")
    field = PoissonField(s.world, cells=96)
    sol = field.solve(s.pursuer_starts, radius=0.3)
    G = CellGraph(field)
    Vf = np.where(sol.free, sol.V, -np.inf).ravel()
    a, b = _basins(G, Vf, True), _basins(G, Vf, False)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    # the global maximum N's cell is a root of its own basin
    top = int(np.argmax(Vf))
    assert a[1][top] == top
