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


def test_cap_and_closest_approach_are_the_numpy_paths_values_to_the_bit(monkeypatch):
    # the references are the library's own NumPy code, not a copy of it: the engine's and
    # capture.py's paths without Numba, each pursuer of closest_approach_batch an episode of
    # its own (so its per-episode least distance is that pursuer's), and the cap of
    # core.numeric.cap_speed row by row (which the engine's cap is documented to give)
    from evade.core.numeric import cap_speed
    from evade.sim import capture, engine
    from evade.sim.stepkernel import cap_speed2, closest2

    def numpy_path(module, fn, *args):
        with monkeypatch.context() as m:
            m.setattr(module, "HAVE_NUMBA", False)
            return fn(*args)

    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(2000):
        L = int(rng.integers(1, 12))
        V = rng.normal(size=(L + 1, 2)) * rng.choice([0.01, 1.0, 5.0])
        vmax = rng.uniform(0.2, 2.0, (L + 1, 1))
        out = np.empty_like(V)
        cap_speed2(V, vmax, out)
        np.testing.assert_array_equal(out, numpy_path(engine, engine._cap_speed, V, vmax))
        rows = np.vstack([cap_speed(V[i : i + 1], vmax[i, 0]) for i in range(L + 1)])
        np.testing.assert_array_equal(out, rows)
        eps = 0.3
        r0 = rng.uniform(-3, 3, (L, 2))
        r1 = r0 + rng.normal(size=(L, 2)) * rng.choice([0.0, 0.05, 1.0])
        abc, closest = np.empty((L, 3)), np.empty(L)
        hit = closest2(r0, r1, eps, abc, closest)
        tau, least = capture.closest_approach_batch(r0[:, None, :], r1[:, None, :], eps)
        np.testing.assert_array_equal(closest, least)
        assert hit == bool(np.isfinite(tau).any())
        # a = |D|², b = r0·D, c = |r0|² (the closest2 docstring), to rounding
        D = r1 - r0
        ref = np.column_stack([np.linalg.norm(D, axis=1) ** 2, (r0 * D).sum(axis=1),
                               np.linalg.norm(r0, axis=1) ** 2])  # fmt: skip
        np.testing.assert_allclose(abc, ref, rtol=1e-12, atol=1e-12)
        # and closest_approach, which takes its first τ from a, b, c: compiled = NumPy
        compiled = capture.closest_approach(r0, r1, eps)
        assert compiled == numpy_path(capture, capture.closest_approach, r0, r1, eps)
        if compiled[0] is not None:
            hits += 1
            assert compiled[0] == np.nanmin(tau)
    assert 100 < hits < 1900  # both outcomes are exercised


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
