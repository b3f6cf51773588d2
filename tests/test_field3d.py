"""The 3-D cut-cell system (issue 9): exact measures for linear level sets, the closed forms
of docs/model.md §3 at second order, and multigrid against the direct solve."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evade import Box, Cylinder, Sphere, World
from evade.core.compiled import HAVE_NUMBA
from evade.discretization.cutcell3d import assemble_3d, cut_geometry_3d, tet_measures
from evade.solver import direct_solve, multilevel_solver
from evade.testing.convergence import observed_order


def _grid(lo, hi, n):
    """Node and centre coordinates of n cells along the longest side of the box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    h = float(np.max(hi - lo)) / n
    counts = np.maximum(1, np.ceil((hi - lo) / h - 1e-9).astype(int))
    axes_n = [lo[a] + h * np.arange(counts[a] + 1) for a in range(3)]
    axes_c = [lo[a] + h * (np.arange(counts[a]) + 0.5) for a in range(3)]
    Zn, Yn, Xn = np.meshgrid(axes_n[2], axes_n[1], axes_n[0], indexing="ij")
    Zc, Yc, Xc = np.meshgrid(axes_c[2], axes_c[1], axes_c[0], indexing="ij")
    nodes = np.stack([Xn, Yn, Zn], axis=-1)
    centres = np.stack([Xc, Yc, Zc], axis=-1)
    return h, nodes, centres


def _level(world, P):
    return world.signed_distance(P.reshape(-1, 3)).reshape(P.shape[:-1])


@pytest.mark.parametrize("s", [0.3, 0.75, 1.0])
def test_a_plane_cut_is_measured_exactly(s):
    # φ linear: the tetrahedra see it exactly, so volume and area are those of the corner
    # {x + y + z < s} of the unit cube, s³/6 and (√3/2) s², at any resolution
    for n in (3, 5, 8):
        h, nodes, _ = _grid((0, 0, 0), (1, 1, 1), n)
        phi = nodes.sum(axis=-1) - s
        geo = cut_geometry_3d(phi, h)
        assert geo.volume.sum() == pytest.approx(s**3 / 6, rel=1e-12)
        assert geo.area.sum() == pytest.approx(math.sqrt(3) / 2 * s**2, rel=1e-12)
        # the faces on x = 0 are open where y + z < s: a triangle of area s²/2
        assert geo.faces[2][:, :, 0].sum() == 0.0  # the rim is wall
        inner = geo.faces[2][:, :, 1]  # the plane x = h, where y + z < s − h
        assert inner.sum() * h * h == pytest.approx(max(s - h, 0) ** 2 / 2, rel=1e-12)


finite = st.floats(-1.0, 1.0, allow_nan=False).filter(lambda v: abs(v) > 1e-6)


@settings(max_examples=80, deadline=None)
@given(st.lists(finite, min_size=4, max_size=4), st.integers(0, 2**31 - 1))
def test_a_tetrahedron_splits_into_its_two_sides(F, seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(1, 4, 3))
    F = np.array([F])
    v_neg, a_neg = tet_measures(X, F)
    v_pos, a_pos = tet_measures(X, -F)
    full = abs(np.linalg.det(X[0, 1:] - X[0, 0])) / 6.0
    assert v_neg[0] + v_pos[0] == pytest.approx(full, rel=1e-9, abs=1e-12)
    assert a_neg[0] == pytest.approx(a_pos[0], rel=1e-9, abs=1e-12)
    assert 0.0 <= v_neg[0] <= full * (1 + 1e-12)


def _ball_error(n, R=1.0, C=1.0, q=1.0, g=1.0):
    world = World(boundary=Sphere((0.0, 0.0, 0.0), R))
    h, nodes, centres = _grid((-R, -R, -R), (R, R, R), n)
    phic = _level(world, centres)
    st_, b, _ = assemble_3d(_level(world, nodes), phic, h, C, q, g)
    x = multilevel_solver(st_, use_numba=False).solve(b, tol=1e-11).x
    r = np.linalg.norm(centres, axis=-1)
    exact = (g + C * R / 3) / q + C * (R**2 - r**2) / 6
    m = (st_.active > 0) & (phic < 0)
    return h, float(np.abs(x[m] - exact[m]).max()), x, m, centres


def test_ball_second_order_and_its_equilibrium_is_the_centre():
    hs, errs = [], []
    for n in (16, 24, 32, 48):
        h, e, x, m, centres = _ball_error(n)
        hs.append(h)
        errs.append(e)
    assert observed_order(hs, errs) >= 1.8, errs
    top = centres.reshape(-1, 3)[int(np.argmax(np.where(m, x, -np.inf)))]
    assert np.linalg.norm(top) <= math.sqrt(3) / 2 * hs[-1] + 1e-12  # a centre-adjacent cell


def shell_coefficients(r1, r2, C, q, g, qp, gp):
    """A, B of V = A + B/r − C r²/6 between a ball r1 (Robin qp, gp) and a room r2 (q, g):
    the 2×2 system of docs/model.md §3."""
    M = np.array([[q, q / r2 - 1 / r2**2], [qp, 1 / r1**2 + qp / r1]])
    rhs = np.array([g + C * r2 / 3 + q * C * r2**2 / 6, gp - C * r1 / 3 + qp * C * r1**2 / 6])
    return np.linalg.solve(M, rhs)


def test_spherical_shell_second_order_with_its_own_robin_data_on_the_ball():
    r1, r2, C, q, g, qp, gp = 0.35, 1.0, 1.0, 1.0, 1.0, 3.0, 0.5
    A, B = shell_coefficients(r1, r2, C, q, g, qp, gp)
    hs, errs = [], []
    for n in (32, 48, 64, 96):
        h, nodes, centres = _grid((-r2,) * 3, (r2,) * 3, n)
        rn, rc = np.linalg.norm(nodes, axis=-1), np.linalg.norm(centres, axis=-1)
        wall, ball = rn - r2, r1 - rn
        phic = np.maximum(rc - r2, r1 - rc)
        st_, b, _ = assemble_3d(
            np.maximum(wall, ball), phic, h, C, q, g, parts=[(wall, q, g), (ball, qp, gp)]
        )
        # the compiled solver where there is one (the same iteration; 96³ in NumPy is slow)
        x = multilevel_solver(st_, use_numba=HAVE_NUMBA).solve(b, tol=1e-11).x
        m = (st_.active > 0) & (phic < 0)
        exact = A + B / rc - C * rc**2 / 6
        hs.append(h)
        errs.append(float(np.abs(x[m] - exact[m]).max()))
    assert observed_order(hs, errs) >= 1.8, errs
    # the closed form itself: both Robin conditions hold
    dV = lambda r: -B / r**2 - C * r / 3  # noqa: E731
    V = lambda r: A + B / r - C * r**2 / 6  # noqa: E731
    assert dV(r2) + q * V(r2) == pytest.approx(g)
    assert -dV(r1) + qp * V(r1) == pytest.approx(gp)


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)  # fmt: skip
@given(st.integers(0, 2**31 - 1))
def test_multigrid_equals_the_direct_solve_on_random_3d_clutter(seed):
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(rng.integers(1, 5)):
        c = rng.uniform(1.0, 9.0, 3) * (1, 1, 0.4)
        kind = rng.integers(3)
        if kind == 0:
            obstacles.append(Sphere(tuple(c), float(rng.uniform(0.4, 1.2))))
        elif kind == 1:
            obstacles.append(Box(tuple(c - 0.6), tuple(c + rng.uniform(0.3, 1.0, 3))))
        else:
            obstacles.append(Cylinder(tuple(c[:2]), float(rng.uniform(0.3, 1.0)), (0.0, 2.5)))
    world = World(boundary=Box((0, 0, 0), (10, 10, 4)), obstacles=obstacles)
    h, nodes, centres = _grid((0, 0, 0), (10, 10, 4), 20)
    st_, b, _ = assemble_3d(_level(world, nodes), _level(world, centres), h, 1.0, 1.0, 1.0)
    ref = direct_solve(st_, b).x
    x = multilevel_solver(st_, use_numba=False).solve(b, tol=1e-10).x
    m = st_.active > 0
    assert np.allclose(x[m], ref[m], rtol=0, atol=1e-7 * np.abs(ref[m]).max())
    assert np.all(ref[m] > 0)  # an M-matrix with b ≥ 0: V > 0


# --------------------------------------------------------------------------------------------
# the same through PoissonField (a 3-D world gives the 3-D field)


def test_poisson_field_on_a_3d_world_solves_the_ball_at_second_order():
    from evade import PoissonField

    world = World(boundary=Sphere((0.0, 0.0, 0.0), 1.0))
    hs, ev, eg = [], [], []
    pts = np.array([[0.3, -0.2, 0.1], [-0.25, 0.35, -0.3], [0.1, 0.1, 0.45]])
    for n in (16, 24, 32, 48):
        f = PoissonField(world, cells=n)
        sol = f.solve(tol=1e-11)
        m = sol.free
        Zc, Yc, Xc = np.meshgrid(f.zc, f.yc, f.xc, indexing="ij")
        r2 = Xc**2 + Yc**2 + Zc**2
        exact = (1.0 + 1.0 / 3) + (1.0 - r2) / 6
        hs.append(f.h)
        ev.append(float(np.abs(sol.V[m] - exact[m]).max()))
        eg.append(float(np.abs(sol.gradient(pts) - (-pts / 3.0)).max()))  # ∇V = −C x / 3
    assert observed_order(hs, ev) >= 1.8, ev
    assert observed_order(hs, eg) >= 1.5, eg
    assert np.linalg.norm(sol.equilibrium()) < 0.1 * hs[-1]  # the centre, refined
    assert sol.equilibrium().shape == (3,)


def test_the_3d_field_with_a_pursuer_ball_warm_starts_and_equals_the_direct_solve():
    from evade import EvadeError, PoissonField

    world = World(
        boundary=Box((0, 0, 0), (10, 10, 4)),
        obstacles=[Cylinder((3.0, 3.0), 0.8, (0.0, 4.0)), Sphere((7.0, 6.0, 2.0), 1.0)],
    )
    f = PoissonField(world, cells=24, pursuer_q=3.0)
    P = np.array([[5.0, 5.0, 2.0], [2.0, 8.0, 1.5]])
    cold = f.solve(P, 1.0)
    ref = f.solve(P, 1.0, method="direct")
    m = ref.active
    assert np.allclose(cold.V[m], ref.V[m], atol=1e-6 * np.nanmax(ref.V))
    warm = f.solve(P + 0.05, 1.0, x0=cold)
    assert warm.iterations < cold.iterations
    assert not bool(cold.inside([[5.0, 5.0, 2.0]])[0]) and bool(cold.inside([[8.0, 2.0, 2.0]])[0])
    N = ref.equilibrium()
    assert bool(ref.inside([N])[0])
    with pytest.raises(EvadeError, match=r"^pursuers: expected an \(L, 3\) array"):
        f.solve([(1.0, 1.0)], 1.0)
    with pytest.raises(EvadeError, match=r"^pursuers\.radius: 0\.1 is too small"):
        f.solve(P, 0.1)


@pytest.mark.parametrize("scenario", ["open-square", "open-cube-3d"])
def test_a_ball_over_every_free_cell_still_gives_a_solution(scenario):
    """Pursuers' discs can cover the whole free space late in a run (the evader is then
    caught): the field still answers, in the plane and in space alike, with N in the room."""
    from evade import PoissonField, load_scenario

    world = load_scenario(scenario).world
    centre = np.full(world.dim, 5.0)
    sol = PoissonField(world, cells=16).solve(pursuers=centre[None], radius=9.0)
    N = sol.equilibrium()
    assert N.shape == (world.dim,) and np.all(np.isfinite(N))
    assert world.contains(N[None])[0]
