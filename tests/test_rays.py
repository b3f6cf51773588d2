"""Range readings (geometry.rays): closed forms against a fine march along each ray, the
compiled kernels against the NumPy path, and a pixel walk on maps against the pixels."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evade import Box, Circle, Cylinder, Polygon, Rectangle, Sphere, World, load_scenario
from evade.geometry.rays import RayCaster, cast_rays, ray_directions


def _march(world, X, D, step):
    """The first sample along each ray outside the free space (a brute-force reading)."""
    ts = np.arange(0.0, world.size * 1.5, step)
    out = np.empty((len(X), len(D)))
    for i, x in enumerate(X):
        for j, u in enumerate(D):
            bad = world.signed_distance(x + ts[:, None] * u) >= 0
            out[i, j] = ts[np.argmax(bad)] if bad.any() else np.inf
    return out


def _free_points(world, n, rng):
    d = world.dim
    b = np.asarray(world.bounds)
    X = b[:d] + rng.uniform(size=(20 * n, d)) * (b[d:] - b[:d])
    return X[world.signed_distance(X) < -0.05][:n]


@pytest.mark.parametrize("use_numba", [True, False])
@pytest.mark.parametrize("name", ["two-in-clutter", "round-room", "cage-3d", "open-cube-3d"])
def test_closed_forms_match_a_fine_march(name, use_numba):
    w = load_scenario(name).world
    rng = np.random.default_rng(0)
    X = _free_points(w, 12, rng)
    D = ray_directions(w.dim, 10)
    R = RayCaster(w, D, use_numba=use_numba)(X)
    step = 2e-3
    ref = np.minimum(_march(w, X, D, step), w.size)
    assert np.all(R <= ref + 1e-9) and np.all(R >= ref - step - 1e-9)


def test_every_shape_kind_and_the_numpy_path_agree():
    w2 = World(
        boundary=Polygon([(0, 0), (10, 0), (10, 6), (5, 10), (0, 6)]),
        obstacles=[
            Circle((3, 3), 1),
            Rectangle((6, 2), (7, 5)),
            Polygon([(2, 6), (4, 6), (3, 8)]),
        ],
    )
    w3 = World(
        boundary=Sphere((5, 5, 5), 5.0),
        obstacles=[Box((2, 2, 2), (3, 4, 3)), Cylinder((6, 6), 1.0, (3, 7)), Sphere((5, 3, 6), 1)],
    )
    for w in (w2, w3):
        rng = np.random.default_rng(1)
        X = _free_points(w, 30, rng)
        D = ray_directions(w.dim, 16)
        a = RayCaster(w, D, use_numba=True)(X)
        b = RayCaster(w, D, use_numba=False)(X)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        ref = np.minimum(_march(w, X, D, 2e-3), w.size)
        assert np.all(a <= ref + 1e-9) and np.all(a >= ref - 2e-3 - 1e-9)


def test_a_ray_cap_and_the_doc_example():
    w = World(obstacles=[Circle((7.0, 5.0), 1.0)])
    assert cast_rays(w, [[5.0, 5.0]], [[1.0, 0.0], [-1.0, 0.0]], 20.0).tolist() == [[1.0, 5.0]]
    assert cast_rays(w, [[5.0, 5.0]], [[-1.0, 0.0]], 2.0).tolist() == [[2.0]]


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(1, 9), st.floats(1, 9), st.floats(0.2, 1.5)), min_size=1, max_size=5
    ),
    st.integers(0, 2**31 - 1),
)
def test_random_rooms_of_circles(circles, seed):
    w = World(obstacles=[Circle((x, y), r) for x, y, r in circles])
    rng = np.random.default_rng(seed)
    X = _free_points(w, 4, rng)
    if not len(X):
        return
    D = ray_directions(2, 6)
    R = RayCaster(w, D)(X)
    ref = np.minimum(_march(w, X, D, 5e-3), w.size)
    assert np.all(R <= ref + 1e-9) and np.all(R >= ref - 5e-3 - 1e-9)


@pytest.mark.parametrize("name", ["tb3-arena", "depot"])
def test_the_pixel_walk_stops_at_the_first_blocked_pixel(name):
    w = load_scenario(name).world
    g = w.grid
    rng = np.random.default_rng(2)
    X = _free_points(w, 25, rng)
    D = ray_directions(2, 8)
    a = RayCaster(w, D, use_numba=True)(X)
    b = RayCaster(w, D, use_numba=False)(X)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    h = g.resolution
    for i, x in enumerate(X):
        for j, u in enumerate(D):
            t = a[i, j]
            if t >= w.size - 1e-9:
                continue
            ts = np.arange(0.0, t - 1e-6, h / 8)
            r, c = g.cell_of(x + ts[:, None] * u)
            assert np.all(r >= 0) and g.free[r, c].all()  # free all the way
            r, c = g.cell_of([x + (t + 1e-6) * u])
            assert r[0] < 0 or not g.free[r[0], c[0]]  # and blocked just past it


def test_a_shape_of_a_users_own_is_sphere_traced_on_both_paths():
    from dataclasses import dataclass

    from evade import Shape

    @dataclass(frozen=True)
    class Blob(Shape):  # a disc only through its signed distance
        def signed_distance(self, points):
            P = np.asarray(points, dtype=float).reshape(-1, 2)
            return np.hypot(P[:, 0] - 7.0, P[:, 1] - 5.0) - 1.0

        @property
        def bounds(self):
            return (6.0, 4.0, 8.0, 6.0)

    own = World(obstacles=[Blob(), Rectangle((1, 1), (2, 2))])
    ref = World(obstacles=[Circle((7.0, 5.0), 1.0), Rectangle((1, 1), (2, 2))])
    X = np.array([[5.0, 5.0], [4.0, 8.0], [8.5, 2.0]])
    D = ray_directions(2, 12)
    want = RayCaster(ref, D)(X)
    # a ray that nearly grazes the disc converges slowly and may stop short after its step
    # budget: it is only held to never reading past the wall
    R = X[:, None, :] - np.array([7.0, 5.0])
    miss = np.abs(np.abs(R[..., 0] * D[None, :, 1] - R[..., 1] * D[None, :, 0]) - 1.0)
    clear = miss > 0.05
    tol = 1e-3 * own.size  # the tracing stops within its tolerance short of the wall
    for use_numba in (True, False):
        got = RayCaster(own, D, use_numba=use_numba)(X)
        assert np.all(got <= want + 1e-9)
        assert np.all(got[clear] >= want[clear] - tol)
