"""The fast solver: kernels against their references, agreement with the direct solve,
convergence rates from the residual history, warm starts, failures that raise."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import evade.solver.multigrid as mg
from evade import Circle, EvadeError, PoissonField, Rectangle, SolverError, World

needs_numba = pytest.mark.skipif(not mg.HAVE_NUMBA, reason="Numba (the `fast` extra) missing")


def cluttered():
    return World(
        boundary=Rectangle((0.0, 0.0), (10.0, 10.0)),
        obstacles=[Circle((3.0, 3.0), 1.0), Rectangle((6.0, 1.0), (7.0, 4.0))],
    )


def ring(n=8, r=2.0, c=(5.0, 5.0), phase=0.0):
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)])


def random_stencil(rng, ny, nx):
    """An SPD five-point stencil with some unused cells, like a cut-cell system."""
    active = (rng.random((ny, nx)) > 0.1).astype(np.uint8)
    wx = rng.random((ny, nx + 1))
    wy = rng.random((ny + 1, nx))
    wx[:, [0, -1]] = 0.0
    wy[[0, -1], :] = 0.0
    wx[:, 1:] *= active
    wx[:, :-1] *= active
    wy[1:, :] *= active
    wy[:-1, :] *= active
    robin = rng.random((ny, nx)) * 0.3
    diag = wx[:, :-1] + wx[:, 1:] + wy[:-1, :] + wy[1:, :] + robin
    diag = np.where(active > 0, diag, 1.0)
    return mg.Stencil.planar(diag, wx, wy, active)


@needs_numba
@pytest.mark.parametrize("shape", [(17, 23), (32, 32), (45, 30)])
def test_compiled_kernels_match_numpy(shape):
    from evade.solver import nb_plane as nbk

    rng = np.random.default_rng(0)
    s = random_stencil(rng, *shape)
    x = rng.random(shape)
    b = rng.random(shape)
    y = np.empty(shape)
    nbk.nb_matvec(x, s.diag, s.wx, s.wy, y)
    assert np.allclose(y, mg.np_matvec(s, x), rtol=1e-14, atol=1e-14)
    r1, r2 = np.empty(shape), np.empty(shape)
    nbk.nb_residual(x, b, s.diag, s.wx, s.wy, r1)
    mg.np_residual(s, x, b, r2)
    assert np.allclose(r1, r2, atol=1e-14)
    for color in (0, 1):
        x1, x2 = x.copy(), x.copy()
        nbk.nb_rbgs(x1, b, s.diag, s.wx, s.wy, color)
        mg.np_rbgs(s, x2, b, color)
        assert np.allclose(x1, x2, atol=1e-14)
    c1 = mg.build_hierarchy(s, use_numba=True)
    c2 = mg.build_hierarchy(s, use_numba=False)
    assert len(c1) == len(c2) >= 2
    for a, z in zip(c1, c2, strict=True):
        for name in ("diag", "wx", "wy", "active"):
            assert np.allclose(getattr(a, name), getattr(z, name), atol=1e-14), name


def test_coarse_levels_are_spd_and_conserve_robin():
    rng = np.random.default_rng(1)
    s = random_stencil(rng, 20, 24)
    levels = mg.build_hierarchy(s, use_numba=False)
    assert len(levels) >= 3  # 20×24 coarsens to 10×12, 5×6, …: the checks below compare levels
    for lv in levels:
        A = mg.dense_matrix(lv)
        assert np.allclose(A, A.T)
        assert np.linalg.eigvalsh(A).min() > 0

    # the Robin terms (diagonal minus couplings) add up level to level
    def robin_total(lv):
        act = lv.active > 0
        faces = lv.wx[:, :-1] + lv.wx[:, 1:] + lv.wy[:-1, :] + lv.wy[1:, :]
        return float(np.sum((lv.diag - faces)[act]))

    totals = [robin_total(lv) for lv in levels]
    assert np.allclose(totals, totals[0])


@pytest.mark.parametrize("numba", [True, False])
def test_multigrid_matches_direct_on_closed_form_cases(numba):
    if numba and not mg.HAVE_NUMBA:
        pytest.skip("Numba missing")
    disc = World(boundary=Circle((0.0, 0.0), 1.0))
    for pursuers, radius in [((), None), ([(0.0, 0.0)], 0.3)]:
        f = PoissonField(disc, cells=64)
        f.use_numba = numba
        a = f.solve(pursuers, radius)
        d = f.solve(pursuers, radius, method="direct")
        assert a.method == "multigrid" and a.residual <= 1e-8
        assert np.nanmax(np.abs(a.V - d.V)) / np.nanmax(d.V) < 1e-7


def test_residuals_fall_by_a_steady_factor():
    f = PoissonField(cluttered(), cells=128)
    sol = f.solve(ring(), 0.3)
    h = np.array(sol.residual_history)
    assert h[-1] <= 1e-8 < h[0]
    rates = h[1:] / h[:-1]
    # the first iteration gains a factor 2, every later one at least 4, on average over 8
    assert rates[0] < 0.5 and rates[1:].max() < 0.25, rates
    assert np.exp(np.mean(np.log(rates))) < 0.125, rates
    # cost per digit does not grow with the grid (mesh independence)
    g = PoissonField(cluttered(), cells=256).solve(ring(), 0.3)
    assert g.iterations <= sol.iterations + 2


def test_warm_start_needs_fewer_iterations():
    f = PoissonField(cluttered(), cells=128)
    P0 = ring()
    P1 = P0 + 0.05 * (np.array([5.0, 5.0]) - P0) / 2.0  # one step toward the evader
    prev = f.solve(P0, 0.3)
    warm = f.solve(P1, 0.3, x0=prev)
    cold = f.solve(P1, 0.3)
    assert warm.iterations < cold.iterations
    assert np.nanmax(np.abs(warm.V - cold.V)) < 1e-6 * np.nanmax(cold.V)
    # an array warm start works too and is checked
    arr = f.solve(P1, 0.3, x0=np.nan_to_num(prev.V))
    assert arr.iterations <= cold.iterations
    with pytest.raises(EvadeError, match="x0"):
        f.solve(P1, 0.3, x0=np.full((3, 3), 1.0))
    with pytest.raises(EvadeError, match="x0"):
        f.solve(P1, 0.3, x0=np.full(f.shape, np.nan))


def test_raises_when_tolerance_is_out_of_reach():
    f = PoissonField(cluttered(), cells=64)
    f.maxiter = 2
    with pytest.raises(SolverError, match="did not reach"):
        f.solve(ring(), 0.3, tol=1e-12)
    with pytest.raises(EvadeError, match="tol"):
        f.solve(ring(), 0.3, tol=0.0)


def test_raises_on_an_indefinite_system():
    rng = np.random.default_rng(2)
    s = random_stencil(rng, 12, 12)
    s.diag[3:6, 3:6] = -5.0  # no longer positive definite
    with pytest.raises(SolverError):
        mg.mg_pcg(s, rng.random((12, 12)), use_numba=False, maxiter=50)


def test_non_finite_input_is_refused():
    f = PoissonField(cluttered(), cells=64)
    with pytest.raises(EvadeError, match="finite"):
        f.solve([(np.inf, 2.0)], 0.3)


@pytest.mark.parametrize("numba", [True, False])
def test_incremental_system_equals_rebuild(numba):
    if numba and not mg.HAVE_NUMBA:
        pytest.skip("Numba missing")
    rng = np.random.default_rng(3)
    f = PoissonField(cluttered(), cells=80, pursuer_q=3.0, pursuer_g=0.5)
    f.use_numba = numba
    for _ in range(12):
        P = rng.uniform(-0.5, 10.5, (rng.integers(1, 9), 2))  # some touch or leave the room
        st_a, b_a, area_a, phi_a = f.assemble(P, 0.4)
        st_b, b_b, area_b, phi_b = f.assemble(P, 0.4, rebuild=True)
        for u, v in [
            (st_a.diag, st_b.diag),
            (st_a.wx, st_b.wx),
            (st_a.wy, st_b.wy),
            (b_a, b_b),
            (area_a, area_b),
            (phi_a, phi_b),
        ]:
            assert np.allclose(u, v, rtol=0, atol=1e-13)
        assert np.array_equal(st_a.active, st_b.active)


def test_local_sampling_equals_whole_grid():
    f = PoissonField(cluttered(), cells=96)
    sol = f.solve(ring(), 0.3)
    rng = np.random.default_rng(4)
    pts = rng.uniform(0.0, 10.0, (40, 2))
    pts = pts[sol.inside(pts)][:12]  # V and ∇V are defined in the free region
    assert len(pts) == 12
    g_local = sol.gradient(pts)
    v_local = sol.value(pts)
    many = np.vstack([pts, rng.uniform(0, 10, (40, 2))])  # more points: whole-grid path
    assert np.allclose(sol.gradient(many)[:12], g_local, atol=1e-12)
    assert np.allclose(sol.value(many)[:12], v_local, atol=1e-12)


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)  # fmt: skip
@given(
    obstacles=st.lists(
        st.tuples(st.floats(1.0, 9.0), st.floats(1.0, 9.0), st.floats(0.3, 1.2)),
        min_size=0,
        max_size=5,
    ),
    pursuers=st.lists(st.tuples(st.floats(0.5, 9.5), st.floats(0.5, 9.5)), min_size=1, max_size=8),
    q=st.sampled_from([0.5, 1.0, 4.0]),
)
def test_multigrid_matches_direct_on_random_clutter(obstacles, pursuers, q):
    world = World(
        boundary=Rectangle((0.0, 0.0), (10.0, 10.0)),
        obstacles=[Circle((x, y), r) for x, y, r in obstacles],
    )
    f = PoissonField(world, cells=48, q=q)
    a = f.solve(pursuers, 0.4)
    d = f.solve(pursuers, 0.4, method="direct")
    assert (a.method, d.method) == ("multigrid", "direct")  # two solvers, not one twice
    m = d.active
    assert np.max(np.abs(a.V[m] - d.V[m])) <= 1e-6 * np.max(np.abs(d.V[m]))


@needs_numba
def test_compiled_extension_matches_numpy():
    from evade.fields.solution import extend as _extend

    rng = np.random.default_rng(5)
    for _ in range(5):
        V = rng.random((30, 40))
        V[rng.random(V.shape) < 0.4] = np.nan
        V[5:15, 5:20] = np.nan
        a = _extend(V, 4, use_numba=True)
        b = _extend(V, 4, use_numba=False)
        assert np.isfinite(a).all()
        assert np.array_equal(a, b)


@needs_numba
@pytest.mark.parametrize("shape", [(1, 5), (2, 1), (7, 6), (33, 20)])
@pytest.mark.parametrize("count", [1, 2, 4, 6])
def test_one_pass_legs_equal_the_sweeps_one_after_the_other(shape, count):
    # the fused down leg (sweeps + restricted residual) and up leg (correction + sweeps)
    # of the compiled V-cycle: the sequential kernels' numbers, bit for bit
    from evade.solver import nb_plane as nb

    rng = np.random.default_rng(sum(shape) + count)
    s = random_stencil(rng, *shape)
    b = rng.standard_normal(shape)
    inv, tmp = 1.0 / s.diag, np.empty(shape[1])
    coarse = tuple((n + 1) // 2 for n in shape)
    x, ref = rng.random(shape), np.zeros(shape)  # the fused leg zeroes x itself
    rc, rc_ref = np.empty(coarse), np.empty(coarse)
    nb.nb_smooth_restrict(x, b, s.diag, inv, s.wx, s.wy, count, rc, tmp)
    for h in range(count):
        mg.np_rbgs(s, ref, b, h % 2)
    assert np.allclose(x, ref, rtol=1e-13, atol=1e-13)  # the reference divides
    if count % 2 == 0:  # whole sweeps: the compiled sweep's numbers exactly
        seq = np.zeros(shape)
        for _ in range(count // 2):
            nb.nb_sweep(seq, b, inv, s.wx, s.wy, 0, tmp)
        assert np.array_equal(x, seq)
    nb.nb_residual_restrict(x, b, s.diag, s.wx, s.wy, rc_ref)
    assert np.array_equal(rc, rc_ref)
    ec = rng.standard_normal(coarse)
    up, seq = x.copy(), x.copy()
    nb.nb_prolong_smooth(up, ec, s.active, b, inv, s.wx, s.wy, count, tmp)
    nb.nb_prolong_add(seq, ec, s.active)
    ref = seq.copy()
    for h in range(count):
        mg.np_rbgs(s, ref, b, (1 + h) % 2)
    assert np.allclose(up, ref, rtol=1e-13, atol=1e-13)
    if count % 2 == 0:
        for _ in range(count // 2):
            nb.nb_sweep(seq, b, inv, s.wx, s.wy, 1, tmp)
        assert np.array_equal(up, seq)
