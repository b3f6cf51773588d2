"""The multigrid set-up is separate from the solve, and an updated hierarchy is exact."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from evade import Circle, PoissonField, Rectangle, World
from evade.core.compiled import HAVE_NUMBA
from evade.discretization import Stencil, stencil_matrix
from evade.solver import build_hierarchy, multilevel_solver

KERNELS = [False, True] if HAVE_NUMBA else [False]


def _random_stencil(rng, ny, nx):
    wx = rng.uniform(0.2, 1.0, (ny, nx + 1))
    wy = rng.uniform(0.2, 1.0, (ny + 1, nx))
    wx[:, [0, -1]] = 0.0
    wy[[0, -1], :] = 0.0
    active = (rng.random((ny, nx)) > 0.1).astype(np.uint8)
    # an inactive cell has no couplings and an identity row
    off = active == 0
    wx[:, :-1][off] = 0.0
    wx[:, 1:][off] = 0.0
    wy[:-1, :][off] = 0.0
    wy[1:, :][off] = 0.0
    faces = wx[:, :-1] + wx[:, 1:] + wy[:-1, :] + wy[1:, :]
    diag = np.where(active > 0, faces + rng.uniform(0.01, 0.5, (ny, nx)), 1.0)
    return Stencil.planar(diag, wx, wy, active)


@pytest.mark.parametrize("use_numba", KERNELS)
def test_solve_matches_a_sparse_direct_solve(use_numba):
    rng = np.random.default_rng(3)
    st = _random_stencil(rng, 37, 50)
    b = rng.random(st.shape) * st.active
    ml = multilevel_solver(st, use_numba=use_numba)
    out = ml.solve(b, tol=1e-11)
    ref = spla.spsolve(stencil_matrix(st).tocsc(), b.ravel()).reshape(st.shape)
    assert out.residuals[-1] <= 1e-11
    assert np.max(np.abs(out.x - ref)) <= 1e-8 * np.max(np.abs(ref))
    # the residual history falls at a multigrid rate, not CG's plain one
    rates = np.array(out.residuals[1:]) / np.array(out.residuals[:-1])
    assert np.exp(np.mean(np.log(rates))) < 0.3


def test_aspreconditioner_accelerates_scipy_cg():
    rng = np.random.default_rng(4)
    st = _random_stencil(rng, 64, 64)
    A = stencil_matrix(st)
    b = (rng.random(st.shape) * st.active).ravel()
    ml = multilevel_solver(st, use_numba=False)
    counts = {}
    for name, M in (("plain", None), ("mg", ml.aspreconditioner())):
        n = [0]

        def cb(xk, n=n):
            n[0] += 1

        x, info = spla.cg(A, b, rtol=1e-8, M=M, callback=cb, maxiter=2000)
        assert info == 0
        assert np.linalg.norm(b - A @ x) <= 1e-8 * np.linalg.norm(b) * 1.01
        counts[name] = n[0]
    assert counts["mg"] * 4 < counts["plain"]


@pytest.mark.parametrize("box_overhead", [0, 10**9])  # box by box / whole levels
@pytest.mark.parametrize("use_numba", KERNELS)
def test_updating_boxes_gives_the_hierarchy_a_fresh_setup_gives(use_numba, box_overhead):
    rng = np.random.default_rng(5)
    st = _random_stencil(rng, 45, 61)
    ml = multilevel_solver(st, use_numba=use_numba)
    ml.box_overhead = box_overhead
    for _ in range(6):
        boxes = []
        for _ in range(3):
            j0, i0 = rng.integers(0, 40), rng.integers(0, 55)
            cj, ci = slice(j0, j0 + rng.integers(1, 6)), slice(i0, i0 + rng.integers(1, 7))
            cj = slice(cj.start, min(cj.stop, 45))
            ci = slice(ci.start, min(ci.stop, 61))
            # new coefficients inside the box (its outer faces are kept, as the field's boxes
            # keep them), consistent diagonal
            inner_x = slice(ci.start + 1, ci.stop)
            inner_y = slice(cj.start + 1, cj.stop)
            st.wx[cj, inner_x] = rng.uniform(0.0, 1.0, st.wx[cj, inner_x].shape)
            st.wy[inner_y, ci] = rng.uniform(0.0, 1.0, st.wy[inner_y, ci].shape)
            faces = st.wx[:, :-1] + st.wx[:, 1:] + st.wy[:-1, :] + st.wy[1:, :]
            st.active[cj, ci] = 1
            st.diag[cj, ci] = faces[cj, ci] + rng.uniform(0.01, 0.5, faces[cj, ci].shape)
            boxes.append((cj, ci))
        ml.update(boxes)
        fresh = build_hierarchy(
            Stencil.planar(st.diag.copy(), st.wx.copy(), st.wy.copy(), st.active.copy()),
            use_numba,
        )
        assert len(fresh) == len(ml.levels)
        for a, f in zip(ml.levels[1:], fresh[1:], strict=True):
            for name in ("diag", "wx", "wy", "active"):
                assert np.array_equal(getattr(a, name), getattr(f, name)), name


def test_the_field_updates_its_hierarchy_instead_of_rebuilding_it():
    world = World(
        boundary=Rectangle((0, 0), (10, 8)),
        obstacles=[Circle((3, 3), 1.0), Rectangle((6, 1), (7, 4))],
    )
    field = PoissonField(world, cells=96)
    field.solve([(5.0, 5.0)], radius=0.35)
    field.hierarchy.box_overhead = 0  # box by box at every level
    rng = np.random.default_rng(6)
    P = np.array([[2.0, 6.0], [8.0, 6.5], [5.0, 1.2]])
    sol = None
    ml = None
    for _ in range(8):
        P = P + rng.normal(0.0, 0.15, P.shape)
        sol = field.solve(P, radius=0.35, x0=sol)
        if ml is None:
            ml = field.hierarchy
        assert field.hierarchy is ml  # set up once, then updated
        A, b = field.system(P, radius=0.35)  # the same system, assembled again
        fresh = build_hierarchy(ml.fine, ml.use_numba)
        for a, f in zip(ml.levels, fresh, strict=True):
            for name in ("diag", "wx", "wy", "active"):
                assert np.array_equal(getattr(a, name), getattr(f, name)), name
        ref = spla.spsolve(A.tocsc(), b).reshape(field.shape)
        ok = sol.active
        assert np.max(np.abs(sol.V[ok] - ref[ok])) <= 1e-6 * np.max(np.abs(ref[ok]))


# --------------------------------------------------------------------------------------------
# the stencil and the reference kernels are written for any dimension: 3-D checks


def _random_stencil_nd(rng, shape):
    d = len(shape)
    active = (rng.random(shape) > 0.1).astype(np.uint8)
    faces = []
    for a in range(d):
        fs = list(shape)
        fs[a] += 1
        w = rng.uniform(0.2, 1.0, fs)
        idx = [slice(None)] * d
        idx[a] = [0, -1]
        w[tuple(idx)] = 0.0
        lo = [slice(None)] * d
        hi = [slice(None)] * d
        lo[a], hi[a] = slice(None, -1), slice(1, None)
        w[tuple(lo)] *= active
        w[tuple(hi)] *= active
        faces.append(w)
    st = Stencil(np.ones(shape), tuple(faces), active)
    st.diag = np.where(active > 0, st.face_sum() + rng.uniform(0.01, 0.5, shape), 1.0)
    return st


def _loop_matrix(st):
    """The matrix by a plain loop over cells and their 2d neighbours (an independent
    reference for the slicing kernels and stencil_matrix)."""
    shape = st.shape
    d = len(shape)
    n = int(np.prod(shape))
    A = np.zeros((n, n))
    for idx in np.ndindex(*shape):
        k = np.ravel_multi_index(idx, shape)
        A[k, k] = st.diag[idx]
        for a in range(d):
            for step, face in ((-1, idx[a]), (1, idx[a] + 1)):
                nb = list(idx)
                nb[a] += step
                if 0 <= nb[a] < shape[a]:
                    fidx = list(idx)
                    fidx[a] = face
                    A[k, np.ravel_multi_index(nb, shape)] -= st.faces[a][tuple(fidx)]
    return A


@pytest.mark.parametrize("shape", [(7, 9), (5, 6, 7)])
def test_reference_kernels_in_2d_and_3d_match_a_loop(shape):
    from evade.solver.multigrid import dense_matrix, np_matvec, np_rbgs

    rng = np.random.default_rng(8)
    st = _random_stencil_nd(rng, shape)
    A = _loop_matrix(st)
    assert np.allclose(stencil_matrix(st).toarray(), A, atol=1e-15)
    assert np.allclose(dense_matrix(st), A, atol=1e-15)
    x = rng.random(shape)
    assert np.allclose(np_matvec(st, x).ravel(), A @ x.ravel(), atol=1e-13)
    # a red and a black half-sweep are one Gauss–Seidel sweep in red-black order
    b = rng.random(shape)
    y = x.copy()
    np_rbgs(st, y, b, 0)
    np_rbgs(st, y, b, 1)
    colour = np.sum(np.indices(shape), axis=0).ravel() % 2
    z = x.ravel().copy()
    for c in (0, 1):
        for k in np.flatnonzero(colour == c):
            z[k] = (b.ravel()[k] - A[k] @ z + A[k, k] * z[k]) / A[k, k]
    assert np.allclose(y.ravel(), z, atol=1e-13)


def test_multigrid_solves_a_3d_system_at_a_multigrid_rate():
    rng = np.random.default_rng(9)
    st = _random_stencil_nd(rng, (18, 20, 22))
    b = rng.random(st.shape) * st.active
    ml = multilevel_solver(st, use_numba=True)  # the compiled 3-D cycle where Numba is
    assert len(ml.levels) >= 3 and all(lv.ndim == 3 for lv in ml.levels)
    out = ml.solve(b, tol=1e-10)
    ref = spla.spsolve(stencil_matrix(st).tocsc(), b.ravel()).reshape(st.shape)
    assert np.max(np.abs(out.x - ref)) <= 1e-7 * np.max(np.abs(ref))
    rates = np.array(out.residuals[1:]) / np.array(out.residuals[:-1])
    assert np.exp(np.mean(np.log(rates))) < 0.35
    # the Robin terms add up level to level (boundary measures add when 2×2×2 cells merge)
    totals = [float(np.sum((lv.diag - lv.face_sum())[lv.active > 0])) for lv in ml.levels]
    assert np.allclose(totals, totals[0])


@pytest.mark.parametrize("box_overhead", [0, 10**9])  # box by box / whole levels
@pytest.mark.parametrize("use_numba", KERNELS)
def test_updating_3d_boxes_gives_a_fresh_setup(use_numba, box_overhead):
    rng = np.random.default_rng(10)
    st = _random_stencil_nd(rng, (20, 18, 22))
    ml = multilevel_solver(st, use_numba=use_numba)
    ml.box_overhead = box_overhead
    for _ in range(3):
        lo = [int(rng.integers(0, n - 6)) for n in st.shape]
        box = tuple(slice(a, a + 5) for a in lo)
        for a in range(3):
            sl = list(box)
            sl[a] = slice(box[a].start + 1, box[a].stop)  # faces strictly inside the box
            st.faces[a][tuple(sl)] = rng.uniform(0.0, 1.0, st.faces[a][tuple(sl)].shape)
        st.active[box] = 1
        st.diag[box] = st.face_sum()[box] + rng.uniform(0.01, 0.5, st.diag[box].shape)
        ml.update([box])
        fresh = build_hierarchy(
            Stencil(st.diag.copy(), tuple(f.copy() for f in st.faces), st.active.copy()), False
        )
        for a, f in zip(ml.levels[1:], fresh[1:], strict=True):
            assert np.array_equal(a.diag, f.diag) and np.array_equal(a.active, f.active)
            for wa, wf in zip(a.faces, f.faces, strict=True):
                assert np.array_equal(wa, wf)


@pytest.mark.parametrize("use_numba", KERNELS)
def test_a_changed_face_on_a_box_edge_is_picked_up(use_numba):
    # the faces on the box's edge change too, and with them the diagonal of the cells across
    # the edge (outside the box): update() must redo the coarse cells above those as well
    rng = np.random.default_rng(11)
    st = _random_stencil(rng, 40, 44)
    ml = multilevel_solver(st, use_numba=use_numba)
    ml.box_overhead = 0
    for j0, i0 in ((10, 20), (3, 0), (33, 37)):
        cj, ci = slice(j0, j0 + 4), slice(i0, i0 + 4)
        robin = st.diag - st.wx[:, :-1] - st.wx[:, 1:] - st.wy[:-1, :] - st.wy[1:, :]
        st.wx[cj, ci.start : ci.stop + 1] = rng.uniform(0.2, 1.0, (4, 5))
        st.wy[cj.start : cj.stop + 1, ci] = rng.uniform(0.2, 1.0, (5, 4))
        st.wx[:, [0, -1]] = 0.0
        st.wy[[0, -1], :] = 0.0
        # the cells that touch a changed face: the box and a ring around it, all in use
        near = (slice(max(j0 - 1, 0), j0 + 5), slice(max(i0 - 1, 0), i0 + 5))
        st.active[near] = 1
        faces = st.wx[:, :-1] + st.wx[:, 1:] + st.wy[:-1, :] + st.wy[1:, :]
        st.diag[near] = faces[near] + np.abs(robin[near]) + 0.01
        ml.update([(cj, ci)])
        fresh = build_hierarchy(
            Stencil.planar(st.diag.copy(), st.wx.copy(), st.wy.copy(), st.active.copy()),
            use_numba,
        )
        for a, f in zip(ml.levels[1:], fresh[1:], strict=True):
            for name in ("diag", "wx", "wy", "active"):
                assert np.array_equal(getattr(a, name), getattr(f, name)), name


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs Numba")
@pytest.mark.parametrize("shape", [(1, 3, 4), (6, 5, 7), (17, 12, 20)])
@pytest.mark.parametrize("nu", [1, 2])
def test_compiled_3d_cycle_equals_the_numpy_reference_cycle(shape, nu):
    from evade.solver.multigrid import VCycle

    rng = np.random.default_rng(sum(shape) + nu)
    st = _random_stencil_nd(rng, shape)
    levels = build_hierarchy(st, use_numba=False)
    fast = VCycle(levels, nu=nu, use_numba=True)
    slow = VCycle(levels, nu=nu, use_numba=False)
    assert fast.compiled and not slow.compiled
    for _ in range(3):
        r = rng.standard_normal(shape)
        a, b = fast(r).copy(), slow(r).copy()
        # the same operations; the reference divides by the diagonal, the compiled smoother
        # multiplies by its inverse
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs Numba")
@pytest.mark.parametrize("warm", [False, True])
def test_compiled_3d_cg_follows_the_reference_iteration(warm):
    rng = np.random.default_rng(12)
    st = _random_stencil_nd(rng, (14, 19, 16))
    b = rng.random(st.shape) * st.active
    x0 = rng.random(st.shape) if warm else None
    seen = []
    fast = multilevel_solver(st, use_numba=True).solve(b, x0, tol=1e-10)
    slow = multilevel_solver(st, use_numba=False).solve(
        b, x0, tol=1e-10, monitor=lambda x, h: seen.append(len(h)) and False
    )
    assert fast.iterations == slow.iterations >= 3
    assert seen == list(range(1, slow.iterations + 1))
    assert np.allclose(fast.residuals, slow.residuals, rtol=1e-6, atol=1e-14)
    assert np.allclose(fast.x, slow.x, atol=1e-9 * np.abs(slow.x).max())


@pytest.mark.skipif(not HAVE_NUMBA, reason="needs Numba")
@pytest.mark.parametrize("shape", [(1, 3, 4), (2, 1, 5), (7, 6, 9)])
@pytest.mark.parametrize("count", [1, 2, 4])
def test_3d_one_pass_legs_equal_the_kernels_one_after_the_other(shape, count):
    # the compiled 3-D cycle's down leg (sweeps + restricted residual) and up leg
    # (correction + sweeps): the numbers of the separate kernels, bit for bit
    from evade.solver import nb_space as nb

    rng = np.random.default_rng(sum(shape) + count)
    st = _random_stencil_nd(rng, shape)
    b = rng.standard_normal(shape)
    inv, tmp = 1.0 / st.diag, np.empty(shape[-1])
    coarse = tuple((n + 1) // 2 for n in shape)
    x, seq = rng.random(shape), np.zeros(shape)  # the fused leg zeroes x itself
    rc, rc_seq = np.empty(coarse), np.empty(coarse)
    nb.nb_smooth_restrict3(x, b, st.diag, inv, *st.faces, count, rc, tmp)
    nb.nb_sweeps3(seq, b, inv, *st.faces, 0, count, tmp)
    nb.nb_residual_restrict3(seq, b, st.diag, *st.faces, rc_seq, tmp)
    assert np.array_equal(x, seq) and np.array_equal(rc, rc_seq)
    ec = rng.standard_normal(coarse)
    seq = x.copy()
    nb.nb_prolong_smooth3(x, ec, st.active, b, inv, *st.faces, count, tmp)
    nb.nb_prolong_add3(seq, ec, st.active)
    nb.nb_sweeps3(seq, b, inv, *st.faces, 1, count, tmp)
    assert np.array_equal(x, seq)
