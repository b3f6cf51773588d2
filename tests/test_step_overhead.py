"""The compiled shortcuts of the field solve's per-step work against what they replace, to
the bit: the coarsest level's dense matrix built in place (and the refactorisation it
skips), and the warm start's fill of uncovered cells on a list of unknown cells."""

import numpy as np
import pytest

import evade.solver.multigrid as mg

needs_numba = pytest.mark.skipif(not mg.HAVE_NUMBA, reason="Numba (the `fast` extra) missing")


def _stencil(rng, ny, nx):
    active = (rng.random((ny, nx)) > 0.2).astype(np.uint8)
    wx = rng.uniform(0.0, 1.0, (ny, nx + 1))
    wy = rng.uniform(0.0, 1.0, (ny + 1, nx))
    wx[:, [0, -1]] = 0.0
    wy[[0, -1], :] = 0.0
    wx[rng.random(wx.shape) < 0.2] = 0.0  # shut faces: the matrix's zeros must be +0
    diag = np.where(active > 0, 4.5 + rng.random((ny, nx)), 1.0)
    return mg.Stencil.planar(diag, wx, wy, active)


@needs_numba
@pytest.mark.parametrize("shape", [(1, 1), (1, 6), (5, 1), (8, 8), (7, 9)])
def test_the_dense_matrix_in_place_is_dense_matrix_to_the_bit(shape):
    from evade.solver.nb_plane import nb_dense_matrix

    rng = np.random.default_rng(sum(shape))
    st = _stencil(rng, *shape)
    n = st.diag.size
    A = np.full((n, n), np.nan)
    assert nb_dense_matrix(st.diag, st.wx, st.wy, A)
    ref = mg.dense_matrix(st)
    assert A.tobytes() == ref.tobytes()  # signed zeros included
    assert not nb_dense_matrix(st.diag, st.wx, st.wy, A)  # the same again: unchanged
    if n > 1:
        st.diag[0, 0] += 1.0
        assert nb_dense_matrix(st.diag, st.wx, st.wy, A)
        assert A.tobytes() == mg.dense_matrix(st).tobytes()


@needs_numba
def test_the_coarsest_level_is_refactored_exactly_when_it_changes():
    rng = np.random.default_rng(5)
    st = _stencil(rng, 8, 8)
    fast = mg.VCycle([st], use_numba=True)
    assert fast._dense is not None
    L = fast._lower
    fast.factorize()
    assert fast._lower is L  # nothing changed: the factor is kept
    st.wx[3, 4] *= 0.5
    st.diag[3, 3] += 0.1
    fast.factorize()
    assert fast._lower is not L
    assert np.array_equal(fast._lower, np.linalg.cholesky(mg.dense_matrix(st)))
    st.diag[0, 0] = -50.0  # not positive definite: raises, and again on the next try
    for _ in range(2):
        with pytest.raises(mg.SolverError):
            fast.factorize()


def _fill_reference(x, V, now, before, boxes, margin):
    """The fill as it was first written: per window the whole-window extension of
    ``_extend_until`` and the window's lowest value of ``_lowest``."""
    from evade.fields.nb_plane import _extend_until, _lowest

    ny, nx = x.shape
    for j0, j1, i0, i1 in boxes:
        ja, jb = max(j0 - margin, 0), min(j1 + margin, ny)
        ia, ib = max(i0 - margin, 0), min(i1 + margin, nx)
        need = now[ja:jb, ia:ib] & ~before[ja:jb, ia:ib]
        if not need.any():
            continue
        W = np.ascontiguousarray(V[ja:jb, ia:ib])
        E = _extend_until(W, margin, need)
        lo = _lowest(W)
        sub = x[ja:jb, ia:ib]
        sub[need] = np.where(np.isfinite(E), E, lo)[need]


@needs_numba
@pytest.mark.parametrize("seed", range(8))
def test_the_fill_of_uncovered_cells_is_the_whole_window_extension(seed):
    from evade.fields.nb_plane import nb_fill_uncovered

    rng = np.random.default_rng(seed)
    ny, nx = rng.integers(12, 40, 2)
    before = rng.random((ny, nx)) > 0.3
    # discs: blocks unknown before, some of their cells known now (uncovered)
    for _ in range(4):
        j, i, r = rng.integers(0, ny), rng.integers(0, nx), rng.integers(1, 6)
        before[max(j - r, 0) : j + r, max(i - r, 0) : i + r] = False
    now = before | (rng.random((ny, nx)) > 0.6)
    V = np.where(before, rng.standard_normal((ny, nx)), np.nan)
    if seed == 0:
        V[:] = np.nan  # nothing known: every filled cell takes the window's lowest (inf)
        before[:] = False
    boxes = []
    for _ in range(rng.integers(1, 6)):
        j0, i0 = rng.integers(0, ny - 2), rng.integers(0, nx - 2)
        j1, i1 = min(j0 + rng.integers(2, 10), ny), min(i0 + rng.integers(2, 10), nx)
        boxes.append((j0, j1, i0, i1))
    boxes = np.array(boxes, dtype=np.int64)
    x0 = rng.standard_normal((ny, nx))
    for margin in (1, 2, 8):
        a, b = x0.copy(), x0.copy()
        nb_fill_uncovered(a, V, now, before, boxes, margin)
        _fill_reference(b, V, now, before, boxes, margin)
        assert a.tobytes() == b.tobytes(), margin


@needs_numba
def test_the_compiled_node_boxes_are_the_grids():
    from evade import PoissonField, World
    from evade.discretization.boxkernel import disc_node_boxes

    f = PoissonField(World(), cells=40)
    rng = np.random.default_rng(2)
    C = rng.uniform(-1.0, 11.0, (200, 2))  # some discs past the walls: clipped or dropped
    C[:10] = np.round(C[:10] / f.h) * f.h  # on grid lines
    R = rng.uniform(0.05, 1.5, 200)
    out = np.empty((200, 4), dtype=np.int64)
    n = disc_node_boxes(C, R, f.origin[0], f.origin[1], f.h, f.nx, f.ny, 2, out)
    want = []
    for c, r in zip(C, R, strict=True):
        nj, ni = f.node_box(c, float(r), margin=2)
        if nj.stop - nj.start >= 2 and ni.stop - ni.start >= 2:
            want.append((nj.start, nj.stop, ni.start, ni.stop))
    assert 0 < len(want) < 200
    assert out[:n].tolist() == [list(w) for w in want]


@needs_numba
@pytest.mark.parametrize("seed", range(4))
def test_overlapping_boxes_are_computed_once_to_the_bit(seed, monkeypatch):
    """The system update over overlapping disc boxes (each node and cell computed by the
    first box that holds it) equals the boxes recomputed one after the other, each with
    every disc: the update as it was before the overlap was shared."""
    from evade import Circle, PoissonField, World
    from evade.discretization import boxkernel

    calls = []
    real = boxkernel.update_boxes

    def spy(*args):
        calls.append([a.copy() if isinstance(a, np.ndarray) else a for a in args])
        real(*args)

    monkeypatch.setattr(boxkernel, "update_boxes", spy)
    rng = np.random.default_rng(seed)
    f = PoissonField(World(obstacles=[Circle((3.0, 6.0), 1.0)]), cells=48)
    for _ in range(3):  # clustered discs of several radii: their boxes overlap
        P = rng.uniform(3.0, 7.0, (6, 2))
        f.solve(pursuers=P, radius=rng.uniform(0.3, 1.6, 6), tol=1e-6)
    assert calls
    for args in calls:
        nodes = args[0]
        centres, radii = args[9], args[10]
        assert len(nodes) > 1
        a = [x.copy() if isinstance(x, np.ndarray) else x for x in args]
        b = [x.copy() if isinstance(x, np.ndarray) else x for x in args]
        real(*a)
        for j0, j1, i0, i1 in nodes:
            boxkernel.update_box(j0, j1, i0, i1, *b[1:9], centres, radii, *b[11:])
        for x, y in zip(a[16:], b[16:], strict=True):
            assert x.tobytes() == y.tobytes()
