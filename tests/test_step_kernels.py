"""The compiled pieces of a planar step against the NumPy code they replace, to the bit, and
the conservative free-space test against the exact one."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evade import Circle, Polygon, Rectangle, World
from evade.core.compiled import HAVE_NUMBA

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled kernels need Numba")


def _numpy_closest(r0, r1, eps):
    D = r1 - r0
    a = np.einsum("ij,ij->i", D, D)
    b = np.einsum("ij,ij->i", r0, D)
    c = np.einsum("ij,ij->i", r0, r0)
    ts = np.divide(-b, a, out=np.zeros_like(a), where=a > 0).clip(0.0, 1.0)
    return a, b, c, np.sqrt(np.maximum(c + 2 * b * ts + a * ts**2, 0.0))


def _numpy_cap(V, vmax):
    n = np.sqrt(np.add.reduce(V * V, axis=-1, keepdims=True))
    over = n > vmax
    return V * np.divide(vmax, n, out=np.ones_like(n), where=over)


def test_cap_and_closest_approach_are_numpys_values_to_the_bit():
    from evade.sim.stepkernel import cap_speed2, closest2

    rng = np.random.default_rng(0)
    for _ in range(3000):
        L = int(rng.integers(1, 12))
        V = rng.normal(size=(L + 1, 2)) * rng.choice([0.01, 1.0, 5.0])
        vmax = rng.uniform(0.2, 2.0, (L + 1, 1))
        out = np.empty_like(V)
        cap_speed2(V, vmax, out)
        np.testing.assert_array_equal(out, _numpy_cap(V, vmax))
        r0 = rng.uniform(-3, 3, (L, 2))
        r1 = r0 + rng.normal(size=(L, 2)) * rng.choice([0.0, 0.05, 1.0])
        abc, closest = np.empty((L, 3)), np.empty(L)
        hit = closest2(r0, r1, 0.3, abc, closest)
        a, b, c, cl = _numpy_closest(r0, r1, 0.3)
        np.testing.assert_array_equal(abc, np.column_stack([a, b, c]))
        np.testing.assert_array_equal(closest, cl)
        assert hit == bool((cl <= 0.3).any())


_worlds = [
    World(obstacles=[Circle((3, 3), 1.0), Rectangle((6, 1), (7, 4)),
                     Polygon([(1, 7), (3, 8), (2, 9)])]),
    World(boundary=Circle((5, 5), 5.0), obstacles=[Rectangle((4, 4), (6, 6))]),
    World(boundary=Polygon([(0, 0), (10, 0), (10, 6), (5, 10), (0, 6)]),
          obstacles=[Circle((5, 5), 1.0)]),
]  # fmt: skip


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from(range(len(_worlds))),
    st.lists(st.tuples(st.floats(-1, 11), st.floats(-1, 11)), min_size=1, max_size=6),
    st.sampled_from([-1e-6, -0.1, 0.0]),
)
def test_surely_free_never_claims_a_point_the_exact_test_flags(k, pts, level):
    w = _worlds[k]
    P = np.array(pts, dtype=float)
    if w.surely_free(P, level):
        assert not np.any(w.signed_distance(P) > level)
        assert not np.any(w._exceeds(P, level))


def test_surely_free_holds_well_inside_and_fails_at_walls():
    w = _worlds[0]
    assert w.surely_free(np.array([[5.0, 5.0], [8.0, 8.0]]), -1e-6)
    assert not w.surely_free(np.array([[5.0, 5.0], [4.0, 3.0]]), -1e-6)  # on the circle
    assert not w.surely_free(np.array([[0.0, 5.0]]), -1e-6)  # on the wall
