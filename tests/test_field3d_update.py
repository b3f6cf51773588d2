"""The 3-D field set up once and updated (issue 9): block re-assembly against the
whole-grid assembly, the hierarchy's box updates against a rebuild, the compiled 3-D
kernels against their NumPy references, the warm start and the accuracy rule in 3-D."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from evade import Accuracy, Box, Cylinder, EvadeError, HarmonicField, PoissonField, Sphere, World
from evade.core.compiled import HAVE_NUMBA
from evade.fields.solution import extend_nd
from evade.solver import multigrid as mg
from evade.testing.convergence import observed_order

needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="Numba (the `fast` extra) is missing")


def _hall():
    return World(
        boundary=Box((0, 0, 0), (6, 5, 4)),
        obstacles=[
            Cylinder((1.5, 1.5), 0.5, (0.0, 4.0)),
            Sphere((4.0, 3.0, 2.0), 0.7),
            Box((4.5, 0.5, 0.0), (5.5, 1.5, 1.2)),
        ],
    )


def _free_points(world, rng, n, margin=0.9):
    out = []
    while len(out) < n:
        p = rng.uniform(world.bounds[:3], world.bounds[3:])
        if world.signed_distance(p[None, :])[0] < -margin:
            out.append(p)
    return np.array(out)


def _same_system(field, P, r):
    A, b = field.system(P, r)
    A2, b2 = field.system(P, r, rebuild=True)
    scale = abs(A2).max()
    assert abs(A - A2).max() <= 1e-13 * scale
    assert np.allclose(b, b2, rtol=0, atol=1e-13 * np.abs(b2).max())


@pytest.mark.parametrize("use_numba", [False, True] if HAVE_NUMBA else [False])
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1))
def test_block_updates_reproduce_the_whole_grid_assembly(use_numba, seed):
    # balls move, overlap walls and each other, jump, change in number and vanish: the
    # workspace updated block by block must equal the system assembled from scratch
    rng = np.random.default_rng(seed)
    world = _hall()
    field = PoissonField(world, cells=24, pursuer_q=3.0, pursuer_g=0.5)
    field.use_numba = use_numba
    r = 0.45
    P = rng.uniform((0.5, 0.5, 0.5), (5.5, 4.5, 3.5), (4, 3))
    for step in range(5):
        P = P + rng.normal(scale=0.12, size=P.shape)
        if step == 2:
            P[0] = rng.uniform((0.5, 0.5, 0.5), (5.5, 4.5, 3.5))  # a jump
        if step == 3:
            P = P[:2]  # fewer pursuers
        _same_system(field, P, r)
    _same_system(field, (), None)  # all gone: the walls' system again


@pytest.mark.parametrize("use_numba", [False, True] if HAVE_NUMBA else [False])
def test_the_hierarchy_updated_in_boxes_equals_a_rebuild(use_numba):
    rng = np.random.default_rng(5)
    field = PoissonField(_hall(), cells=32, pursuer_q=3.0)
    field.use_numba = use_numba
    P = rng.uniform((1.0, 1.0, 1.0), (5.0, 4.0, 3.0), (5, 3))
    sol = field.solve(P, 0.4)
    for _ in range(4):
        P = P + rng.normal(scale=0.15, size=P.shape)
        sol = field.solve(P, 0.4, x0=sol)
        ref = mg.build_hierarchy(field.hierarchy.fine, use_numba=False)
        for a, b in zip(field.hierarchy.levels, ref, strict=True):
            assert np.array_equal(a.active, b.active)
            assert np.allclose(a.diag, b.diag, rtol=1e-14, atol=0)
            for fa, fb in zip(a.faces, b.faces, strict=True):
                assert np.allclose(fa, fb, rtol=1e-14, atol=0)


def test_incremental_solves_equal_a_fresh_field_and_the_direct_solve():
    rng = np.random.default_rng(11)
    world = _hall()
    moving = PoissonField(world, cells=28, pursuer_q=2.0)
    P = rng.uniform((1.0, 1.0, 1.0), (5.0, 4.0, 3.0), (3, 3))
    sol = None
    for _ in range(4):
        P = P + rng.normal(scale=0.1, size=P.shape)
        sol = moving.solve(P, 0.45, x0=sol, tol=1e-10)
    fresh = PoissonField(world, cells=28, pursuer_q=2.0).solve(P, 0.45, method="direct")
    m = fresh.active
    assert np.array_equal(sol.active, m)
    assert np.max(np.abs(sol.V[m] - fresh.V[m])) <= 1e-7 * np.max(np.abs(fresh.V[m]))
    # a warm start from an older solution (not the last) is repaired everywhere
    older = sol
    moving.solve(P + 0.3, 0.45, x0=sol)
    again = moving.solve(P, 0.45, x0=older, tol=1e-10)
    assert np.max(np.abs(again.V[m] - fresh.V[m])) <= 1e-7 * np.max(np.abs(fresh.V[m]))


def _angle(a, b):
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b)))


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1))
def test_the_accuracy_rule_in_3d_keeps_the_direction_and_the_equilibrium(seed):
    # a moving team; each control update stops by the rule, and its ∇V direction at the
    # evader and its N are checked against a tight solve of the same system
    rng = np.random.default_rng(seed)
    world = _hall()
    field = PoissonField(world, cells=28, pursuer_q=3.0)
    x = _free_points(world, rng, 1)[0]
    P = x + rng.normal(size=(4, 3)) * 1.6
    acc = Accuracy(angle=0.05, equilibrium=0.05)
    sol, its = None, []
    for _ in range(5):
        P = P + rng.normal(scale=0.05, size=P.shape)
        sol = field.solve(P, 0.4, x0=sol, accuracy=acc, points=[x])
        its.append(sol.iterations)
    if not bool(sol.inside([x])[0]):
        return
    ref = PoissonField(world, cells=28, pursuer_q=3.0).solve(P, 0.4, tol=1e-12)
    assert _angle(sol.gradient([x])[0], ref.gradient([x])[0]) <= 0.5
    assert np.linalg.norm(sol.equilibrium() - ref.equilibrium()) <= field.h
    tight = field.solve(P, 0.4, x0=sol, tol=1e-8)
    assert its[-1] <= max(tight.iterations, 1) + 1


def test_value_and_gradient_from_a_window_equal_the_whole_grid():
    rng = np.random.default_rng(2)
    world = _hall()
    sol = PoissonField(world, cells=30).solve(rng.uniform(1, 3, (2, 3)), 0.4)
    P = _free_points(world, rng, 6, margin=0.2)
    # one point at a time: straight from the cells or from a window around the point
    few = np.vstack([sol.value(P[i : i + 1]) for i in range(len(P))]).ravel()
    grads = np.vstack([sol.gradient(P[i : i + 1]) for i in range(len(P))])
    assert np.isfinite(sol.extended_values()).all()  # the whole grid from here on
    sol.field.use_numba = False
    assert np.allclose(few, sol.value(P), rtol=1e-13, atol=1e-13)
    assert np.allclose(grads, sol.gradient(P), rtol=1e-12, atol=1e-12)


# -- the compiled 3-D kernels against their references ---------------------------------


def _stencil(shape, rng):
    nz, ny, nx = shape
    az, ay, ax = (rng.random((nz + 1, ny, nx)), rng.random((nz, ny + 1, nx)),
                  rng.random((nz, ny, nx + 1)))  # fmt: skip
    az[[0, -1]] = 0.0
    ay[:, [0, -1]] = 0.0
    ax[:, :, [0, -1]] = 0.0
    active = (rng.random(shape) > 0.15).astype(np.uint8)
    diag = ax[:, :, :-1] + ax[:, :, 1:] + ay[:, :-1] + ay[:, 1:] + az[:-1] + az[1:] + 0.3
    diag = np.where(active > 0, diag, 1.0)
    return mg.Stencil(diag, (az, ay, ax), active)


@needs_numba
@pytest.mark.parametrize("shape", [(1, 3, 4), (5, 6, 7), (10, 9, 12)])
def test_fused_sweeps_and_residual_restriction_equal_the_sequential_kernels(shape):
    from evade.solver import nb_space as nb

    rng = np.random.default_rng(sum(shape))
    s = _stencil(shape, rng)
    x, b = rng.random(shape), rng.random(shape)
    tmp = np.empty(shape[-1])
    inv = 1.0 / s.diag
    for first in (0, 1):
        for count in (1, 2, 3, 4):
            fused, seq = x.copy(), x.copy()
            nb.nb_sweeps3(fused, b, inv, *s.faces, first, count, tmp)
            for h in range(count):
                mg.np_rbgs(s, seq, b, (first + h) % 2)
            assert np.allclose(fused, seq, rtol=1e-12, atol=1e-12), (first, count)
    coarse = tuple((n + 1) // 2 for n in shape)
    rc, ref = np.empty(coarse), np.empty(coarse)
    nb.nb_residual_restrict3(x, b, s.diag, *s.faces, rc, tmp)
    r = np.empty(shape)
    mg.np_residual(s, x, b, r)
    mg.np_restrict(r, ref)
    assert np.allclose(rc, ref, rtol=1e-12, atol=1e-12)


@needs_numba
@pytest.mark.parametrize("shape", [(2, 3, 5), (7, 8, 9), (12, 10, 11)])
def test_compiled_box_coarsening_equals_the_whole_level(shape):
    from evade.solver import nb_space as nb

    rng = np.random.default_rng(sum(shape) + 1)
    f = _stencil(shape, rng)
    whole = mg._coarse_like(f)
    mg.np_coarsen(f, whole)
    boxed = mg._coarse_like(f)
    cs = whole.shape
    k = max(cs[0] // 2, 1)  # two pieces that tile the level
    boxes = [(0, k, 0, cs[1], 0, cs[2]), (k, cs[0], 0, cs[1], 0, cs[2])]
    for bx in boxes:
        nb.nb_coarsen_box3(f.diag, *f.faces, f.active, boxed.diag, *boxed.faces, boxed.active,
                           np.array(bx, dtype=np.int64))  # fmt: skip
    assert np.array_equal(boxed.active, whole.active)
    assert np.array_equal(boxed.diag, whole.diag)
    for a, b in zip(boxed.faces, whole.faces, strict=True):
        assert np.array_equal(a, b)


@needs_numba
def test_compiled_extension_and_point_samples_equal_the_references():
    from evade.fields import nb_space as nb

    rng = np.random.default_rng(8)
    V = rng.random((9, 10, 11))
    V[rng.random(V.shape) < 0.35] = np.nan
    V[3:6, 3:6, 3:6] = np.nan  # a blocked lump deeper than one layer
    for layers in (1, 2, 3):
        E1 = nb.nb_extend3(V, layers)
        E2 = extend_nd(V, layers)
        known = np.isfinite(E1)
        E2 = np.where(known, E2, np.nan)  # extend_nd fills what is left with min(V)
        assert np.allclose(E1[known], E2[known], rtol=1e-13, atol=1e-13)
    # point samples straight from the cells equal the extended-window path
    world = _hall()
    sol = PoissonField(world, cells=30).solve([(2.5, 2.5, 2.0)], 0.4)
    f = sol.field
    P = _free_points(world, rng, 20, margin=0.5)
    for p in P:
        val, grad, ok = np.empty(1), np.empty((1, 3)), np.empty(1, dtype=bool)
        nb.nb_sample3(sol.V, sol.active, np.array(f.origin), f.h, p[None, :], val, grad, ok)
        if not ok[0]:
            continue
        f.use_numba = False
        try:
            g, v = sol.gradient([p])[0], sol.value([p])[0]
        finally:
            f.use_numba = True
        assert val[0] == pytest.approx(v, rel=1e-13, abs=1e-13)
        assert np.allclose(grad[0], g, rtol=1e-12, atol=1e-12)


def test_the_harmonic_field_in_3d_has_the_spherical_profile():
    # target ball rt at the centre of a spherical room R, V = 1 on the wall, 0 on the
    # target: V = (1/rt − 1/r) / (1/rt − 1/R)
    R, rt = 1.0, 0.25
    world = World(boundary=Sphere((0.0, 0.0, 0.0), R))
    inner, means, hs = [], [], []
    for cells in (16, 24, 32, 40):
        hf = HarmonicField(world, cells=cells)
        sol = hf.solve(target=(0.0, 0.0, 0.0), target_radius=rt, method="multigrid", tol=1e-10)
        Z, Y, X = np.meshgrid(hf.zc, hf.yc, hf.xc, indexing="ij")
        r = np.sqrt(X**2 + Y**2 + Z**2)
        m = sol.active & (r > rt) & (r < R)
        E = np.abs(sol.V - (1 / rt - 1 / r) / (1 / rt - 1 / R))
        means.append(E[m].mean())
        inner.append(E[m & (r > rt + 2 * hf.h) & (r < R - 2 * hf.h)].max())
        hs.append(hf.h)
    # Dirichlet values at the cell centres next to the walls: first order, as in 2-D (the
    # cells right at the steep target ball are erratic in the max norm, so they are left
    # out of the pointwise bound)
    assert observed_order(hs, means) >= 0.9, means
    assert all(e < h for e, h in zip(inner, hs, strict=True)), inner
    # it descends toward the target, and says what it needs
    sol = HarmonicField(world, cells=16).solve([(0.0, 0.6, 0.0)], 0.2, target=(0.0, -0.5, 0.0))
    assert sol.value([[0.0, -0.3, 0.0]])[0] < sol.value([[0.0, 0.3, 0.0]])[0]
    with pytest.raises(EvadeError, match=r"^target: the harmonic field needs a target"):
        HarmonicField(world, cells=16).solve()


def test_the_harmonic_evader_reaches_its_target_in_3d():
    from evade import EvaderConfig, FieldConfig, PursuersConfig, Scenario, SimConfig, simulate

    world = World(boundary=Box((0, 0, 0), (6, 6, 4)), obstacles=[Sphere((3.0, 3.0, 2.0), 0.8)])
    target = (5.0, 5.0, 3.0)
    sc = Scenario(
        world=world,
        field=FieldConfig(cells=24),
        evader=EvaderConfig(policy="harmonic", start=(1.0, 1.0, 1.0), params={"target": target}),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((1.0, 5.0, 1.0),), speed=0.2, radius=0.5
        ),
        sim=SimConfig(dt=0.1, steps=120),
    )
    res = simulate(sc, stop_on_capture=False)
    assert np.all(world.signed_distance(res.evader) <= 0.0)
    assert np.linalg.norm(res.evader[-1] - np.array(target)) < 0.3
    with pytest.raises(EvadeError, match=r"^evader\.target"):
        simulate(sc.with_(evader=dict(params={"target": (5.0, 5.0)})))
