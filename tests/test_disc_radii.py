"""Pursuer discs of their own radii: ``PoissonField.solve(pursuers, radius)`` with L radii.

A common radius given as a number is the field as it always was; given as L equal radii it is
the same system bit for bit. With different radii the incremental update (walls set up once,
boxes round the discs patched) equals the whole-grid rebuild, on the NumPy and the compiled
paths, and the two paths agree.
"""

import numpy as np
import pytest

import evade.solver.multigrid as mg
from evade import Circle, EvadeError, PoissonField, Rectangle, World
from evade.discretization import Discs

PARTS = ("diag", "wx", "wy", "b", "area", "phi_c", "active")
PATHS = [True, False] if mg.HAVE_NUMBA else [False]


def cluttered():
    return World(
        boundary=Rectangle((0.0, 0.0), (10.0, 10.0)),
        obstacles=[Circle((3.0, 3.0), 1.0), Rectangle((6.0, 1.0), (7.0, 4.0))],
    )


def parts(field, P, r, rebuild=False):
    st, b, area, phi_c = field.assemble(P, r, rebuild=rebuild)
    return dict(
        diag=st.diag.copy(), wx=st.wx.copy(), wy=st.wy.copy(), b=b.copy(), area=area.copy(),
        phi_c=phi_c.copy(), active=st.active.copy(),
    )  # fmt: skip


def draws(rng, count):
    """Random discs, some touching or leaving the room, some much larger than it."""
    for _ in range(count):
        L = int(rng.integers(1, 9))
        P = rng.uniform(-0.5, 10.5, (L, 2))
        R = rng.uniform(0.2, 3.0, L)
        if rng.random() < 0.3:
            R[0] = 25.0  # a grown disc: its centre far off, its edge across the room
            P[0] = rng.uniform(-15.0, -5.0, 2)
        yield P, R


@pytest.mark.parametrize("numba", PATHS)
def test_equal_radii_are_the_scalar_radius_bit_for_bit(numba):
    rng = np.random.default_rng(0)
    f = PoissonField(cluttered(), cells=80, pursuer_q=3.0, pursuer_g=0.5)
    f.use_numba = numba
    for _ in range(8):
        P = rng.uniform(-0.5, 10.5, (int(rng.integers(1, 9)), 2))
        for rebuild in (False, True):
            a = parts(f, P, 0.4, rebuild)
            b = parts(f, P, np.full(len(P), 0.4), rebuild)
            for name in PARTS:
                assert np.array_equal(a[name], b[name]), name
    sol = f.solve(P, 0.4)
    again = f.solve(P, [0.4] * len(P))
    assert np.array_equal(np.nan_to_num(sol.V), np.nan_to_num(again.V))


@pytest.mark.parametrize("numba", PATHS)
def test_incremental_system_equals_rebuild_with_radii_per_disc(numba):
    rng = np.random.default_rng(3)
    f = PoissonField(cluttered(), cells=80, pursuer_q=3.0, pursuer_g=0.5)
    f.use_numba = numba
    for P, R in draws(rng, 16):
        a = parts(f, P, R)
        b = parts(f, P, R, rebuild=True)
        # sqrt(dx² + dy²) against hypot: last-bit differences, a little larger where a
        # disc of radius 25 cuts a cell edge nearly at a node
        for name in PARTS[:-1]:
            assert np.allclose(a[name], b[name], rtol=0, atol=1e-12), name
        assert np.array_equal(a["active"], b["active"])


@pytest.mark.skipif(not mg.HAVE_NUMBA, reason="Numba missing")
def test_compiled_and_numpy_paths_agree_with_radii_per_disc():
    rng = np.random.default_rng(4)
    fast = PoissonField(cluttered(), cells=64)
    slow = PoissonField(cluttered(), cells=64)
    slow.use_numba = False
    for P, R in draws(rng, 12):
        a, b = parts(fast, P, R), parts(slow, P, R)
        for name in PARTS[:-1]:
            assert np.allclose(a[name], b[name], rtol=0, atol=1e-12), name
        assert np.array_equal(a["active"], b["active"])
        sa, sb = fast.solve(P, R, tol=1e-10), slow.solve(P, R, tol=1e-10)
        m = sa.active & sb.active
        assert np.array_equal(sa.active, sb.active)
        assert np.max(np.abs(sa.V[m] - sb.V[m])) <= 1e-7 * np.max(np.abs(sb.V[m]))


def test_each_disc_has_its_own_radius():
    f = PoissonField(World(), cells=64)
    P = np.array([[2.0, 2.0], [7.0, 7.0]])
    sol = f.solve(P, [0.4, 1.5])
    assert not sol.inside([[7.0, 8.2]])[0]  # 1.2 from the large disc's centre
    assert sol.inside([[2.0, 3.2]])[0]  # 1.2 from the small one's
    assert not sol.inside([[2.0, 2.3]])[0]
    grp = sol._groups[0]
    np.testing.assert_array_equal(grp.radii, [0.4, 1.5])
    assert grp.radius == 1.5 and not grp.uniform
    # the large disc pulls V down farther out than the small one
    near_small, near_large = sol.value([[2.0, 3.7], [7.0, 8.7]])
    assert near_large < near_small
    # against the direct solve of the same system
    d = f.solve(P, [0.4, 1.5], method="direct")
    m = d.active
    assert np.max(np.abs(sol.V[m] - d.V[m])) <= 1e-6 * np.max(np.abs(d.V[m]))


def test_radii_are_checked():
    f = PoissonField(World(), cells=64)
    P = [[2.0, 2.0], [7.0, 7.0]]
    with pytest.raises(EvadeError, match="pursuers.radius"):
        f.solve(P, [0.4, 0.5, 0.6])
    with pytest.raises(EvadeError, match=r"pursuers.radius\[1\]"):
        f.solve(P, [0.4, 0.05])  # below 1.5 h
    with pytest.raises(EvadeError, match=r"pursuers.radius\[0\]"):
        f.solve(P, [-0.4, 0.5])
    with pytest.raises(EvadeError, match="radii"):
        Discs(np.zeros((2, 2)), [0.3], "pursuers")


@pytest.mark.parametrize("numba", PATHS)
def test_warm_start_survives_a_disc_that_uncovers_much_at_once(numba):
    # a grown disc shrinking between two solves uncovers cells far from every cell that was
    # free: the warm start has no values to extend there and starts them at 0
    f = PoissonField(World(), cells=64)
    f.use_numba = numba
    P = np.array([[-12.0, 5.0], [8.0, 8.0]])
    first = f.solve(P, [20.5, 0.3])  # free: a strip along the right wall
    assert np.count_nonzero(first.active) < 0.2 * first.active.size
    second = f.solve(P, [12.5, 0.3], x0=first)
    ref = f.solve(P, [12.5, 0.3])
    m = ref.active
    assert np.max(np.abs(second.V[m] - ref.V[m])) <= 1e-6 * np.max(ref.V[m])
