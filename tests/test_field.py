"""The evasion field against closed forms (docs/model.md §3), limits and invariants."""

import itertools

import numpy as np
import pytest

from evade import Circle, EvadeError, HarmonicField, PoissonField, Rectangle, World
from evade.testing.convergence import (
    annulus_solution,
    disc_dirichlet_solution,
    disc_gradient,
    disc_solution,
    free_cell_error,
    free_cells,
    measure_convergence,
    observed_order,
    slab_solution,
)

C, Q, G = 1.0, 1.0, 1.0

GRIDS = [16, 32, 64, 128]


def test_disc_second_order():
    R = 1.0
    world = World(boundary=Circle((0.0, 0.0), R))

    def case(cells):
        f = PoissonField(world, cells=cells, C=C, q=Q, g=G)
        return f.h, free_cell_error(f, f.solve(), disc_solution(R, C, Q, G))

    study = measure_convergence(case, GRIDS)
    assert study.order > 1.8, study
    # the tolerance scales with h²: a constant that holds on every grid
    assert all(e < 0.5 * h**2 for e, h in zip(study.errors, study.h, strict=True)), study


def test_annulus_pursuer_at_centre_second_order():
    r1, r2 = 0.3, 1.0
    exact = annulus_solution(r1, r2, C, Q, G)
    world = World(boundary=Circle((0.0, 0.0), r2))
    hs, errs = [], []
    for cells in GRIDS:
        f = PoissonField(world, cells=cells, C=C, q=Q, g=G)
        sol = f.solve(pursuers=[(0.0, 0.0)], radius=r1)
        hs.append(f.h)
        errs.append(free_cell_error(f, sol, exact))
    assert observed_order(hs, errs) > 1.8, errs
    # V at a point between the circles, interpolated
    pt = np.array([[0.45, 0.4]])
    assert abs(sol.value(pt)[0] - exact(pt[:, 0], pt[:, 1])[0]) < 2 * hs[-1] ** 2


def test_slab_with_cut_walls_second_order():
    # walls at x = 0 and x = L made by obstacles, off the grid lines; a long strip so that
    # the ends (Robin walls at y = 0, H) do not reach its middle
    L, H, q = 1.0, 16.0, 4.0
    world = World(
        boundary=Rectangle((-0.37, 0.0), (L + 0.41, H)),
        obstacles=[Rectangle((-1.0, -1.0), (0.0, H + 1)), Rectangle((L, -1.0), (L + 1, H + 1))],
    )
    exact = slab_solution(L, C, q, G)

    def middle(X, Y):
        return np.abs(Y - H / 2) < 1.0

    hs, errs = [], []
    for cells in [128, 256, 512]:
        f = PoissonField(world, cells=cells, C=C, q=q, g=G)
        sol = f.solve()
        hs.append(f.h)
        errs.append(free_cell_error(f, sol, exact, middle))
    assert observed_order(hs, errs) > 1.8, errs
    # the maximum sits at L/2
    band = (np.abs(f.yc - H / 2) < 0.5)[:, None] & sol.active
    i = np.nanargmax(np.where(band, sol.V, -np.inf)) % f.nx
    assert abs(f.xc[i] - L / 2) <= f.h


def test_gradient_converges_inside():
    R = 1.0
    world = World(boundary=Circle((0.0, 0.0), R))
    rng = np.random.default_rng(1)
    ang = rng.uniform(0, 2 * np.pi, 50)
    rad = np.sqrt(rng.uniform(0, 0.8**2, 50))
    P = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    hs, errs = [], []
    for cells in GRIDS:
        f = PoissonField(world, cells=cells)
        g = f.solve().gradient(P)
        hs.append(f.h)
        errs.append(np.max(np.abs(g - disc_gradient(P, C))))
    # first order is all a cut-cell scheme promises near walls (Bochkov & Gibou); away from
    # them central differences of a second-order V do better (≈ 2.2 observed)
    assert observed_order(hs, errs) > 1.5, errs


def test_robin_solution_sits_cr_over_2q_above_the_dirichlet_one():
    # Exactly, V_q − V_D = C R / (2q) at every point of the disc, V_D being the Dirichlet
    # solution with V = g/q on the wall. The scheme must reproduce that gap cell by cell, to
    # 1 % of the gap, while the gap falls by a factor 30 (a scheme that mis-scales the Robin
    # term, or pins V to g/q on the wall, is off by far more), and its error against the
    # Robin closed form must stay second-order small at every q.
    R, cells = 1.0, 64
    world = World(boundary=Circle((0.0, 0.0), R))
    qs = [1.0, 3.0, 10.0, 30.0]
    means = []
    for q in qs:
        f = PoissonField(world, cells=cells, C=C, q=q, g=G)
        sol = f.solve(method="direct")
        X, Y = np.meshgrid(f.xc, f.yc)
        m = free_cells(f, sol)
        diff = (sol.V - disc_dirichlet_solution(R, C, wall_value=G / q)(X, Y))[m]
        gap = C * R / (2 * q)
        assert np.all(np.abs(diff - gap) <= 0.01 * gap), (q, diff.min(), diff.max(), gap)
        means.append(diff.mean())
        assert free_cell_error(f, sol, disc_solution(R, C, q, G)) < 0.2 * f.h**2, q
    # the gap falls as 1/q
    slope = np.polyfit(np.log(qs), np.log(means), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.01), means
    # and the solutions themselves approach the Dirichlet closed form monotonically
    errs = []
    for q in [1.0, 1e1, 1e2, 1e3]:
        fq = PoissonField(world, cells=cells, C=C, q=q, g=G)
        errs.append(free_cell_error(fq, fq.solve(), disc_dirichlet_solution(R, C, G / q)))
    assert all(b < a for a, b in itertools.pairwise(errs)), errs


def test_q_to_infinity_is_dirichlet():
    R = 1.0
    world = World(boundary=Circle((0.0, 0.0), R))
    hs, lim = [], []
    for cells in GRIDS:
        fq = PoissonField(world, cells=cells, C=C, q=1e8, g=1e8)
        hs.append(fq.h)
        # a property of the discretization: solve it exactly (a plain relative residual of
        # 1e-8 says little about V when the rows carry q = 1e8)
        sol = fq.solve(method="direct")
        lim.append(free_cell_error(fq, sol, disc_dirichlet_solution(R, C, wall_value=1.0)))
    # values are pinned at cell centres just outside the wall there: first order at best
    # (≈ 0.75 observed on these grids), and within one cell's worth of error
    assert observed_order(hs, lim) > 0.6, lim
    assert all(e < h for e, h in zip(lim, hs, strict=True)), lim
    f = PoissonField(world, cells=64, C=C, q=1.0, g=1.0)
    assert f.solve(method="direct").residual < 1e-10
    assert f.solve().residual <= 1e-8


def room(obstacles=()):
    return World(boundary=Rectangle((0.0, 0.0), (10.0, 10.0)), obstacles=list(obstacles))


def test_minimum_on_boundary_maximum_inside():
    world = room([Circle((3.0, 3.0), 1.0), Rectangle((6.0, 1.0), (7.0, 4.0))])
    f = PoissonField(world, cells=64)
    sol = f.solve(pursuers=[(2.0, 7.5), (8.0, 7.5)], radius=0.4)
    X, Y = np.meshgrid(f.xc, f.yc)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    phi = world.signed_distance(pts)
    for p in [(2.0, 7.5), (8.0, 7.5)]:
        phi = np.maximum(phi, 0.4 - np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1]))
    phi = phi.reshape(X.shape)
    V = sol.V
    interior = sol.active & (phi < -2 * f.h)
    near = sol.active & (phi > -f.h)
    assert np.nanmin(V[near]) < np.nanmin(V[interior])
    # V > 0 everywhere (M-matrix with a positive right-hand side)
    assert np.nanmin(V) > 0
    # the equilibrium is inside, away from everything
    N = sol.equilibrium()
    assert sol.inside([N])[0]
    assert world.signed_distance([N])[0] < -1.0


def test_mirror_symmetry():
    world = room([Circle((5.0, 2.0), 0.8), Circle((5.0, 8.0), 0.8), Rectangle((7, 4), (8, 6))])
    f = PoissonField(world, cells=80)
    sol = f.solve(pursuers=[(3.0, 3.0), (3.0, 7.0)], radius=0.5)
    V = sol.V
    assert np.allclose(V, V[::-1, :], equal_nan=True, atol=1e-10 * np.nanmax(V))
    N = sol.equilibrium()
    assert abs(N[1] - 5.0) < 1e-9
    P = np.array([[4.0, 4.2], [6.0, 3.3]])
    Pm = P * [1, -1] + [0, 10]
    g, gm = sol.gradient(P), sol.gradient(Pm)
    assert np.allclose(g[:, 0], gm[:, 0]) and np.allclose(g[:, 1], -gm[:, 1])


def test_equilibrium_moves_away_from_approaching_pursuer():
    f = PoissonField(room(), cells=64)
    u = np.array([1.0, 1.0]) / np.sqrt(2)
    Ns = []
    for s in np.linspace(0.0, 3.0, 7):
        p = np.array([1.5, 1.5]) + s * u
        Ns.append(f.solve(pursuers=[p], radius=0.4).equilibrium())
    Ns = np.array(Ns)
    along = (Ns - Ns[0]) @ u
    assert np.all(np.diff(along) > 0), along
    assert along[-1] > 0.5


def test_gradient_continuous_under_subcell_motion():
    f = PoissonField(room([Circle((7.0, 7.0), 1.0)]), cells=64)
    x = np.array([[6.0, 4.5]])
    steps = np.arange(31) * f.h / 10  # three cells in tenths of a cell
    grads = np.array([f.solve([(3.0 + s, 4.2)], radius=0.5).gradient(x)[0] for s in steps])
    vals = np.array([f.solve([(3.0 + s, 4.2)], radius=0.5).value(x)[0] for s in steps[:3]])
    d = np.linalg.norm(np.diff(grads, axis=0), axis=1)
    # every tenth-of-a-cell move changes ∇V (a staircase mask would leave most unchanged) ...
    assert np.all(d > 0)
    assert np.all(np.diff(vals) < 0)  # the pursuer comes closer: V there drops
    # ... and no move changes it much more than another (no jumps at cell edges)
    assert d.max() < 3 * np.median(d), d


def test_per_boundary_robin_data():
    # a stronger g on the pursuer circle raises V near it, weaker lowers it
    world = room()
    base = PoissonField(world, cells=48).solve([(5.0, 5.0)], radius=0.6)
    hot = PoissonField(world, cells=48, pursuer_g=5.0).solve([(5.0, 5.0)], radius=0.6)
    pt = [[5.0, 5.8]]
    assert hot.value(pt)[0] > base.value(pt)[0]
    corner = [[0.4, 0.4]]
    assert abs(hot.value(corner)[0] - base.value(corner)[0]) < 0.05 * base.value(corner)[0]


def test_harmonic_field_log_profile():
    # target disc of radius rt at the centre of a round room of radius R: V = ln(r/rt)/ln(R/rt)
    R, rt = 1.0, 0.2
    world = World(boundary=Circle((0.0, 0.0), R))
    hs, errs, means = [], [], []
    for cells in GRIDS:
        hf = HarmonicField(world, cells=cells)
        sol = hf.solve(target=(0.0, 0.0), target_radius=rt)
        X, Y = np.meshgrid(hf.xc, hf.yc)
        r = np.hypot(X, Y)
        m = sol.active & (r > rt) & (r < R)
        E = np.abs(sol.V - np.log(r / rt) / np.log(R / rt))[m]
        errs.append(E.max())
        means.append(E.mean())
        hs.append(hf.h)
    # Dirichlet values are imposed at cell centres next to the wall: first order, erratic in
    # the max norm (which cell centres fall just inside the target varies with h)
    assert all(e < h for e, h in zip(errs, hs, strict=True)), errs
    assert means[-1] < means[1] / 3, means


def test_harmonic_descends_to_target():
    hf = HarmonicField(room([Circle((5.0, 5.0), 1.5)]), cells=48)
    sol = hf.solve(pursuers=[(2.0, 8.0)], radius=0.5, target=(8.0, 2.0))
    assert np.nanmax(sol.V) <= 1 + 1e-6 and np.nanmin(sol.V) >= -1e-6
    x = np.array([3.0, 6.0])
    # following −∇V reaches the target
    for _ in range(400):
        g = sol.gradient([x])[0]
        x = x - 0.05 * g / np.linalg.norm(g)
        if np.hypot(*(x - (8.0, 2.0))) < 0.2:
            break
    assert np.hypot(*(x - (8.0, 2.0))) < 0.2


def test_bad_input():
    with pytest.raises(EvadeError, match="pursuers.radius"):
        PoissonField(room(), cells=16).solve([(5.0, 5.0)], radius=0.3)
    with pytest.raises(EvadeError, match="field.cells"):
        PoissonField(room(), cells=2)
    with pytest.raises(EvadeError, match="field.C"):
        PoissonField(room(), cells=16, C=-1.0)
    with pytest.raises(EvadeError, match="finite"):
        PoissonField(room(), cells=16).solve([(np.nan, 5.0)], radius=1.0)
    with pytest.raises(EvadeError, match="target"):
        HarmonicField(room(), cells=16).solve([(5.0, 5.0)], radius=1.0)
