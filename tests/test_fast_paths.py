"""The control step's fast paths (issue 8) against their references.

The compiled V-cycle and CG against the level-by-level NumPy ones, the compiled sampling,
equilibrium, warm start and extrapolation against their NumPy twins, and the accuracy rule
against the direct solve on the same system.
"""

import math

import numpy as np
import pytest

import evade.solver.multigrid as mg
from evade import Accuracy, Circle, EvadeError, FieldBatch, PoissonField, Rectangle, World
from evade.fields.solution import equilibrium_of, window_samples
from evade.scenarios import load_scenario
from evade.sim import Engine

needs_numba = pytest.mark.skipif(not mg.HAVE_NUMBA, reason="Numba (the `fast` extra) missing")


def _stencil(rng, ny, nx):
    """An SPD five-point stencil with unused cells (identity rows), like a cut-cell system."""
    active = (rng.random((ny, nx)) > 0.1).astype(np.uint8)
    wx = rng.uniform(0.1, 1.0, (ny, nx + 1))
    wy = rng.uniform(0.1, 1.0, (ny + 1, nx))
    wx[:, [0, -1]] = 0.0
    wy[[0, -1], :] = 0.0
    off = active == 0
    for w, sl in (
        (wx, np.s_[:, :-1]),
        (wx, np.s_[:, 1:]),
        (wy, np.s_[:-1, :]),
        (wy, np.s_[1:, :]),
    ):
        w[sl][off] = 0.0
    faces = wx[:, :-1] + wx[:, 1:] + wy[:-1, :] + wy[1:, :]
    diag = np.where(active > 0, faces + rng.uniform(0.01, 0.5, (ny, nx)), 1.0)
    return mg.Stencil.planar(diag, wx, wy, active)


def _angle(a, b) -> float:
    return math.degrees(math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b)))


def cluttered():
    return World(
        boundary=Rectangle((0.0, 0.0), (10.0, 10.0)),
        obstacles=[Circle((3.0, 3.0), 1.0), Rectangle((6.0, 1.0), (7.0, 4.0))],
    )


@needs_numba
@pytest.mark.parametrize("shape", [(1, 9), (5, 7), (33, 47), (64, 64), (90, 61)])
@pytest.mark.parametrize("nu", [1, 2])
def test_compiled_vcycle_equals_the_level_by_level_cycle(shape, nu):
    rng = np.random.default_rng(sum(shape) + nu)
    st = _stencil(rng, *shape)
    levels = mg.build_hierarchy(st, use_numba=False)
    fast = mg.VCycle(levels, nu=nu, use_numba=True)
    slow = mg.VCycle(levels, nu=nu, use_numba=False)
    assert fast.compiled and not slow.compiled
    for _ in range(3):
        r = rng.standard_normal(shape)
        a, b = fast(r).copy(), slow(r).copy()
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


@needs_numba
@pytest.mark.parametrize("warm", [False, True])
def test_compiled_cg_follows_the_reference_iteration(warm):
    rng = np.random.default_rng(7)
    st = _stencil(rng, 70, 55)
    b = rng.random(st.shape) * st.active
    x0 = rng.random(st.shape) if warm else None
    fast = mg.multilevel_solver(st, use_numba=True).solve(b, x0, tol=1e-10)
    slow = mg.multilevel_solver(st, use_numba=False).solve(b, x0, tol=1e-10)
    assert fast.iterations == slow.iterations
    assert np.allclose(fast.residuals, slow.residuals, rtol=1e-6, atol=1e-14)
    assert np.allclose(fast.x, slow.x, atol=1e-11 * np.abs(slow.x).max())


@pytest.mark.parametrize("use_numba", [False, True] if mg.HAVE_NUMBA else [False])
def test_a_monitor_sees_every_iterate_and_can_stop_the_solve(use_numba):
    rng = np.random.default_rng(8)
    st = _stencil(rng, 40, 40)
    b = rng.random(st.shape) * st.active
    seen = []

    def monitor(x, residuals):
        seen.append((len(residuals), float(np.abs(x).sum())))
        return len(residuals) == 3  # stop after the second iteration

    out = mg.multilevel_solver(st, use_numba=use_numba).solve(b, tol=1e-12, monitor=monitor)
    assert out.iterations == 2 and len(out.residuals) == 3
    assert [n for n, _ in seen] == [1, 2, 3]  # the start, then each iterate
    assert seen[0][1] == 0.0 and seen[1][1] > 0.0


@needs_numba
def test_compiled_sampling_and_equilibrium_match_numpy():
    f = PoissonField(cluttered(), cells=72)
    rng = np.random.default_rng(3)
    P = rng.uniform(1.0, 9.0, (5, 2))
    sol = f.solve(P, 0.4)
    pts = np.vstack([rng.uniform(0.0, 10.0, (60, 2)), [[0.0, 0.0], [10.0, 10.0], [3.0, 4.05]]])
    for V, active in ((sol.V, None), (np.nan_to_num(sol.V), sol.active)):
        a = window_samples(f, V, active, pts, (0, 1, 2), use_numba=True)
        b = window_samples(f, sol.V, None, pts, (0, 1, 2), use_numba=False)
        for u, v in zip(a, b, strict=True):
            assert np.allclose(u, v, rtol=1e-13, atol=1e-13)
    for mask in (sol.free, sol.active, np.zeros(f.shape, bool) | (rng.random(f.shape) > 0.5)):
        ka, Na = equilibrium_of(f, np.nan_to_num(sol.V, nan=-1.0), mask, use_numba=True)
        kb, Nb = equilibrium_of(f, np.nan_to_num(sol.V, nan=-1.0), mask, use_numba=False)
        assert ka == kb
        assert np.allclose(Na, Nb, atol=1e-13)


@needs_numba
def test_compiled_warm_start_matches_numpy():
    rng = np.random.default_rng(11)
    fields = [PoissonField(cluttered(), cells=64) for _ in range(2)]
    fields[1].use_numba = False
    P = rng.uniform(1.0, 9.0, (6, 2))
    sols = [f.solve(P, 0.5) for f in fields]
    for step in range(5):
        P = P + rng.normal(0.0, 0.12, P.shape)  # some cells are uncovered, some covered
        starts = []
        for k, f in enumerate(fields):
            st, *_ = f.assemble(P, 0.5)
            starts.append(f.warm_start(sols[k], st))
            sols[k] = f.solve(P, 0.5, x0=sols[k])
        assert np.allclose(starts[0], starts[1], rtol=1e-12, atol=1e-12), step
        if step > 0:  # the solutions carry their predecessor: the start extrapolates
            assert sols[0].prior is not None


def test_extrapolated_warm_start_is_closer_when_the_pursuers_move_smoothly():
    f = PoissonField(cluttered(), cells=64)
    c = np.array([[5.0, 6.5], [8.0, 7.0], [2.0, 8.0]])
    v = np.array([[0.3, -0.2], [-0.25, 0.1], [0.2, 0.2]])
    sol = f.solve(c, 0.4, tol=1e-12)
    sol = f.solve(c + 0.1 * v, 0.4, x0=sol, tol=1e-12)
    P = c + 0.2 * v
    ref = f.solve(P, 0.4, method="direct")
    st, *_ = f.assemble(P, 0.4)
    errors = {}
    for on in (True, False):
        f.extrapolate = on
        x = f.warm_start(sol, st)
        m = ref.free
        errors[on] = float(np.abs(x[m] - ref.V[m]).max())
    assert errors[True] < 0.5 * errors[False]


def _engine(cells, params=None, steps=120):
    sc = load_scenario("ring-of-eight").with_(field=dict(cells=cells), sim=dict(steps=steps))
    if params:
        sc = sc.with_(evader=dict(params=params))
    eng = Engine(sc, stop_on_capture=False)
    eng.reset()
    return sc, eng


def test_the_accuracy_rule_is_within_the_bounds_against_the_direct_solve():
    # every step of a run: the evader's solve (accuracy rule, warm-started and extrapolated)
    # against a direct solve of the same system
    _, eng = _engine(64)
    worst_angle = worst_n = 0.0
    iterations = []
    for _ in range(120):
        x = eng.state.evader.copy()  # where the evader is when it solves
        eng.step()
        sol = eng.evader.solution
        iterations.append(sol.iterations)
        ref = eng.evader.field.solve(*eng.evader.discs, method="direct")
        if bool(sol.inside(x)[0]):
            worst_angle = max(worst_angle, _angle(sol.gradient(x)[0], ref.gradient(x)[0]))
        worst_n = max(worst_n, float(np.linalg.norm(sol.equilibrium() - ref.equilibrium())))
    h = eng.evader.field.h
    assert worst_angle <= 0.5
    assert worst_n <= h
    # and it is the point: far fewer iterations than a 1e-8 residual takes
    _, exact = _engine(64, {"tol": 1e-8}, steps=20)
    for _ in range(20):
        exact.step()
    assert np.mean(iterations) < 0.5 * exact.evader.solution.iterations


def test_accuracy_is_validated():
    with pytest.raises(EvadeError, match=r"^accuracy\.angle: must be positive"):
        Accuracy(angle=0.0)
    with pytest.raises(EvadeError, match=r"^accuracy\.equilibrium: must be positive"):
        Accuracy(equilibrium=-1.0)
    f = PoissonField(World(), cells=16)
    with pytest.raises(EvadeError, match=r"^accuracy: expected an Accuracy"):
        f.solve([(2.0, 2.0)], 1.0, accuracy=0.05)
    with pytest.raises(EvadeError, match=r"^evader\.tol"):
        _engine(64, {"tol": 2.0})


@pytest.mark.parametrize("threads", [1, 2])
def test_a_batch_solves_exactly_what_lone_fields_solve(threads):
    rng = np.random.default_rng(21)
    batch = FieldBatch(PoissonField(cluttered(), cells=48), size=3, threads=threads)
    lone = [PoissonField(cluttered(), cells=48) for _ in range(3)]
    P = [rng.uniform(1.0, 9.0, (n, 2)) for n in (2, 5, 3)]  # teams of different sizes
    x = rng.uniform(4.0, 6.0, (3, 2))
    prev_b = prev_l = [None] * 3
    for _ in range(4):
        P = [p + rng.normal(0.0, 0.1, p.shape) for p in P]
        sols = batch.solve(P, 0.5, x0=prev_b, accuracy=Accuracy(), points=x[:, None, :])
        ref = [
            f.solve(p, 0.5, x0=s, accuracy=Accuracy(), points=xk[None, :])
            for f, p, s, xk in zip(lone, P, prev_l, x, strict=True)
        ]
        for a, b in zip(sols, ref, strict=True):
            assert np.array_equal(a.V, b.V, equal_nan=True)
            assert a.iterations == b.iterations
        prev_b, prev_l = sols, ref
    batch.close()


def test_replicas_share_the_set_up_but_not_the_system():
    f = PoissonField(cluttered(), cells=40)
    twin = f.replica()
    assert twin.static is f.static and twin.phi_nodes is f.phi_nodes  # shared geometry
    a = f.solve([(5.0, 5.0)], 0.6)
    twin.solve([(2.0, 8.0)], 0.6)  # does not touch f's system
    again = f.solve([(5.0, 5.0)], 0.6, x0=a)
    np.testing.assert_allclose(again.V, a.V, atol=1e-9, equal_nan=True)
    assert f.hierarchy is not twin.hierarchy


def test_batch_input_is_checked():
    batch = FieldBatch(PoissonField(World(), cells=32), size=2, threads=1)
    assert len(batch) == 2
    with pytest.raises(EvadeError, match=r"^pursuers: expected one entry per member \(2\), got 1"):
        batch.solve([[(2.0, 2.0)]], 0.8)
    with pytest.raises(EvadeError, match=r"^x0: expected one entry per member"):
        batch.solve([[(2.0, 2.0)], [(3.0, 3.0)]], 0.8, x0=[None])
    with pytest.raises(EvadeError, match=r"^size: must be positive"):
        FieldBatch(PoissonField(World(), cells=32), size=0)
    with pytest.raises(EvadeError, match=r"^field: expected a PoissonField"):
        FieldBatch("field", size=2)


@needs_numba
@pytest.mark.parametrize("shape", [(1, 1, 5), (3, 4, 5), (9, 7, 12)])
def test_compiled_3d_kernels_match_numpy(shape):
    rng = np.random.default_rng(sum(shape))
    nz, ny, nx = shape
    active = (rng.random(shape) > 0.1).astype(np.uint8)
    az, ay, ax = (
        rng.random((nz + 1, ny, nx)),
        rng.random((nz, ny + 1, nx)),
        rng.random((nz, ny, nx + 1)),
    )
    az[[0, -1]] = 0.0
    ay[:, [0, -1]] = 0.0
    ax[:, :, [0, -1]] = 0.0
    diag = ax[:, :, :-1] + ax[:, :, 1:] + ay[:, :-1] + ay[:, 1:] + az[:-1] + az[1:] + 0.2
    st = mg.Stencil(diag, (az, ay, ax), active)
    fast, slow = mg.kernels(True, ndim=3), mg.kernels(False, ndim=3)
    x, b = rng.random(shape), rng.random(shape)
    for color in (0, 1):
        x1, x2 = x.copy(), x.copy()
        fast.rbgs(st, x1, b, color)
        slow.rbgs(st, x2, b, color)
        assert np.allclose(x1, x2, rtol=1e-13, atol=1e-13)
    r1, r2 = np.empty(shape), np.empty(shape)
    fast.residual(st, x, b, r1)
    slow.residual(st, x, b, r2)
    assert np.allclose(r1, r2, rtol=1e-13, atol=1e-13)
    a1, a2 = np.empty(shape), np.empty(shape)
    assert fast.matvec_dot(st, x, a1) == pytest.approx(slow.matvec_dot(st, x, a2), rel=1e-12)
    assert np.allclose(a1, a2, rtol=1e-13, atol=1e-13)
    coarse = tuple((n + 1) // 2 for n in shape)
    c1, c2 = np.empty(coarse), np.empty(coarse)
    fast.restrict(r1, c1)
    slow.restrict(r1, c2)
    assert np.allclose(c1, c2, rtol=1e-13, atol=1e-13)
    e = rng.random(coarse)
    y1, y2 = x.copy(), x.copy()
    fast.prolong_add(y1, e, active)
    slow.prolong_add(y2, e, active)
    assert np.array_equal(y1, y2)
    # and whole solves agree
    s1 = mg.multilevel_solver(st, use_numba=True).solve(b * active, tol=1e-10)
    s2 = mg.multilevel_solver(st, use_numba=False).solve(b * active, tol=1e-10)
    assert np.allclose(s1.x, s2.x, atol=1e-9 * np.abs(s2.x).max())
