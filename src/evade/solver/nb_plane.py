"""Compiled multigrid kernels of the plane (Numba, cached on disk; 5-point stencil, faces
``wx`` (ny, nx+1) and ``wy`` (ny+1, nx)). Imported only when Numba is there.

The level-by-level kernels (matvec, residual, smoother, transfers, coarsening), the whole
V-cycle and CG iteration in one call each (:func:`nb_vcycle`, :func:`nb_pcg_iterate`,
:func:`nb_start`) and the box-by-box hierarchy update (:func:`nb_update_levels`). Each has a
NumPy twin in :mod:`evade.solver.reference` that the tests compare it with; the kernels
shared with 3-D are in :mod:`evade.solver.nb_common`.
"""

import numpy as np

from .nb_common import (
    _chol_solve,
    _fast,
    _invert_boxes,
    _jit,
    _merge_boxes,
    nb_cg_step,
    nb_direction,
    nb_dot,
)


@_jit
def nb_matvec(x, diag, wx, wy, y):
    ny, nx = x.shape
    for j in range(ny):
        for i in range(nx):
            s = diag[j, i] * x[j, i]
            if i > 0:
                s -= wx[j, i] * x[j, i - 1]
            if i < nx - 1:
                s -= wx[j, i + 1] * x[j, i + 1]
            if j > 0:
                s -= wy[j, i] * x[j - 1, i]
            if j < ny - 1:
                s -= wy[j + 1, i] * x[j + 1, i]
            y[j, i] = s


@_jit
def nb_residual(x, b, diag, wx, wy, r):
    ny, nx = x.shape
    for j in range(ny):
        for i in range(nx):
            s = b[j, i] - diag[j, i] * x[j, i]
            if i > 0:
                s += wx[j, i] * x[j, i - 1]
            if i < nx - 1:
                s += wx[j, i + 1] * x[j, i + 1]
            if j > 0:
                s += wy[j, i] * x[j - 1, i]
            if j < ny - 1:
                s += wy[j + 1, i] * x[j + 1, i]
            r[j, i] = s


@_jit
def nb_rbgs(x, b, diag, wx, wy, color):
    ny, nx = x.shape
    for j in range(ny):
        for i in range((j + color) % 2, nx, 2):
            s = b[j, i]
            if i > 0:
                s += wx[j, i] * x[j, i - 1]
            if i < nx - 1:
                s += wx[j, i + 1] * x[j, i + 1]
            if j > 0:
                s += wy[j, i] * x[j - 1, i]
            if j < ny - 1:
                s += wy[j + 1, i] * x[j + 1, i]
            x[j, i] = s / diag[j, i]


@_jit
def nb_restrict(r, rc):
    ny, nx = r.shape
    nyc, nxc = rc.shape
    for J in range(nyc):
        for I in range(nxc):
            rc[J, I] = 0.0
    for j in range(ny):
        for i in range(nx):
            rc[j // 2, i // 2] += r[j, i]


@_jit
def nb_prolong_add(x, ec, active):
    ny, nx = x.shape
    for j in range(ny):
        for i in range(nx):
            if active[j, i]:
                x[j, i] += ec[j // 2, i // 2]


@_jit
def nb_coarsen(diag, wx, wy, active, dc, wxc, wyc, ac):
    ny, nx = diag.shape
    nyc, nxc = dc.shape
    for J in range(nyc):
        for I in range(nxc):
            dc[J, I] = 0.0
            ac[J, I] = 0
    for J in range(nyc):
        for I in range(nxc + 1):
            wxc[J, I] = 0.0
    for J in range(nyc + 1):
        for I in range(nxc):
            wyc[J, I] = 0.0
    # children's Robin terms add up (dc holds them for now)
    for j in range(ny):
        for i in range(nx):
            if active[j, i]:
                rob = diag[j, i] - (wx[j, i] + wx[j, i + 1] + wy[j, i] + wy[j + 1, i])
                dc[j // 2, i // 2] += rob
                ac[j // 2, i // 2] = 1
    for J in range(nyc):
        for I in range(1, nxc):
            s = wx[2 * J, 2 * I]
            if 2 * J + 1 < ny:
                s += wx[2 * J + 1, 2 * I]
            wxc[J, I] = 0.5 * s
    for J in range(1, nyc):
        for I in range(nxc):
            s = wy[2 * J, 2 * I]
            if 2 * I + 1 < nx:
                s += wy[2 * J, 2 * I + 1]
            wyc[J, I] = 0.5 * s
    for J in range(nyc):
        for I in range(nxc):
            if ac[J, I]:
                dc[J, I] += wxc[J, I] + wxc[J, I + 1] + wyc[J, I] + wyc[J + 1, I]
            else:
                dc[J, I] = 1.0


@_jit
def nb_matvec_dot(p, diag, wx, wy, Ap):
    nb_matvec(p, diag, wx, wy, Ap)
    return nb_dot(p, Ap)


# ---------------------------------------------------------------------------------------
# the whole V-cycle and the CG iteration in one compiled call each (no Python per level).
# The arithmetic is that of the kernels above, term for term in the same order (a missing
# neighbour at the grid's edge is read at a clamped index and multiplied by its zero face),
# so the results are bit for bit those of the level-by-level path.


@_fast
def _half_row(x, b, inv, wx, wy, j, start, tmp):
    """Gauss–Seidel on the cells of row ``j`` from ``start`` in steps of 2 (one colour).

    Every cell of the row is computed from the old values (a colour's cells read only the
    other colour's), in a loop that vectorizes, and one colour is stored.
    """
    ny, nx = x.shape
    xr = x[j]
    xd = x[max(j - 1, 0)]
    xu = x[min(j + 1, ny - 1)]
    wr, wd, wu, br, ir = wx[j], wy[j], wy[j + 1], b[j], inv[j]
    if nx == 1:
        tmp[0] = (br[0] + wd[0] * xd[0] + wu[0] * xu[0]) * ir[0]
    else:
        for i in range(1, nx - 1):
            tmp[i] = (
                br[i] + wr[i] * xr[i - 1] + wr[i + 1] * xr[i + 1] + wd[i] * xd[i] + wu[i] * xu[i]
            ) * ir[i]
        tmp[0] = (br[0] + wr[1] * xr[1] + wd[0] * xd[0] + wu[0] * xu[0]) * ir[0]
        m = nx - 1
        tmp[m] = (br[m] + wr[m] * xr[m - 1] + wd[m] * xd[m] + wu[m] * xu[m]) * ir[m]
    for i in range(start, nx, 2):
        xr[i] = tmp[i]


@_jit
def nb_sweep(x, b, inv, wx, wy, first, tmp):
    """A red-black Gauss–Seidel sweep: colour ``first`` then the other, in one pass.

    ``inv`` is the inverse diagonal, ``tmp`` a work row at least as long as a row. The second
    colour's row ``j − 1`` is done right after the first colour's row ``j`` (every neighbour
    it reads is then final), which equals two full half-sweeps.
    """
    ny = x.shape[0]
    for j in range(ny + 1):
        if j < ny:
            _half_row(x, b, inv, wx, wy, j, (j + first) % 2, tmp)
        if j >= 1:
            _half_row(x, b, inv, wx, wy, j - 1, (j - first) % 2, tmp)


@_jit
def _residual_at(x, b, diag, wx, wy, j, i):
    """``(b − A x)`` at cell (j, i), a missing neighbour read at a clamped index (its face is
    zero), the terms added in :func:`nb_residual`'s order."""
    ny, nx = x.shape
    s = b[j, i] - diag[j, i] * x[j, i]
    s += wx[j, i] * x[j, max(i - 1, 0)]
    s += wx[j, i + 1] * x[j, min(i + 1, nx - 1)]
    s += wy[j, i] * x[max(j - 1, 0), i]
    s += wy[j + 1, i] * x[min(j + 1, ny - 1), i]
    return s


@_jit
def nb_residual_restrict(x, b, diag, wx, wy, rc):
    """``rc ←`` the sum over each coarse cell's children of ``b − A x``."""
    ny, nx = x.shape
    rc[:, :] = 0.0
    for j in range(ny):
        for i in range(nx):
            rc[j // 2, i // 2] += _residual_at(x, b, diag, wx, wy, j, i)


@_jit
def _residual_row_add(x, b, diag, wx, wy, j, rc):
    """``rc[j // 2] +=`` row ``j``'s residual summed in pairs of cells (one row of
    :func:`nb_residual_restrict`, the same terms in the same order)."""
    out = rc[j // 2]
    for i in range(x.shape[1]):
        out[i // 2] += _residual_at(x, b, diag, wx, wy, j, i)


@_jit
def nb_smooth_restrict(x, b, diag, inv, wx, wy, count, rc, tmp):
    """The down leg of a level in one pass over its rows: ``x ← 0``, ``count`` half-sweeps
    of alternating colour (red first), then ``rc ←`` the restricted residual. Half-sweep h
    works on row j − h while the first works on row j (row j + 1 zeroed just before), and
    the residual on row j − count, so each row is used while it is in cache; every cell is
    updated from the very values the sweeps one after the other (:func:`nb_sweep`, then
    :func:`nb_residual_restrict`) would use, so the numbers are theirs bit for bit."""
    ny = x.shape[0]
    rc[:, :] = 0.0
    x[0, :] = 0.0
    for j in range(ny + count):
        if j + 1 < ny:
            x[j + 1, :] = 0.0  # the row the first half-sweep on row j reads ahead
        for h in range(count):
            p = j - h
            if 0 <= p < ny:
                _half_row(x, b, inv, wx, wy, p, (p + h) % 2, tmp)
        q = j - count
        if q >= 0:
            _residual_row_add(x, b, diag, wx, wy, q, rc)


@_jit
def nb_prolong_smooth(x, ec, active, b, inv, wx, wy, count, tmp):
    """The up leg of a level in one pass over its rows: ``x +=`` the coarse correction
    (:func:`nb_prolong_add`), then ``count`` half-sweeps of alternating colour (black
    first), half-sweep h on row j − 1 − h while the correction is added to row j (the
    numbers of the steps one after the other, bit for bit)."""
    ny, nx = x.shape
    for j in range(ny + count):
        if j < ny:
            xr, ar, er = x[j], active[j], ec[j // 2]
            for i in range(nx):
                if ar[i]:
                    xr[i] += er[i // 2]
        for h in range(count):
            p = j - 1 - h
            if 0 <= p < ny:
                _half_row(x, b, inv, wx, wy, p, (p + 1 + h) % 2, tmp)


@_jit
def nb_vcycle(D, INV, WX, WY, ACT, X, B, tmp, L, nu, r, z):
    """``z ←`` one symmetric V(ν, ν) cycle applied to ``r`` (``X``, ``B``: per-level work
    arrays; level 0's are ``z`` and ``r`` themselves; ``INV`` the inverse diagonals): on each
    level ν red-black sweeps and the residual restricted (:func:`nb_smooth_restrict`), then
    up again the correction and ν black-red sweeps (:func:`nb_prolong_smooth`), one pass
    over the level each."""
    n = len(D)
    for lv in range(n - 1):
        x = z if lv == 0 else X[lv]
        b = r if lv == 0 else B[lv]
        nb_smooth_restrict(x, b, D[lv], INV[lv], WX[lv], WY[lv], 2 * nu, B[lv + 1], tmp)
    if n == 1:
        _chol_solve(L, r, z)
        return
    _chol_solve(L, B[n - 1], X[n - 1])
    for lv in range(n - 2, -1, -1):
        x = z if lv == 0 else X[lv]
        b = r if lv == 0 else B[lv]
        nb_prolong_smooth(x, X[lv + 1], ACT[lv], b, INV[lv], WX[lv], WY[lv], 2 * nu, tmp)


@_jit
def nb_pcg_iterate(
    D, INV, WX, WY, ACT, X, B, tmp, L, nu, b, x, r, p, z, Ap, state, tol, bn, count
):
    """Up to ``count`` iterations of CG preconditioned by :func:`nb_vcycle`.

    ``state`` carries ``[rᵀz, fresh]`` between calls: ``fresh = 1`` when ``p`` already is
    the next search direction (set up by the caller as ``p = z = M r``), else the iteration
    first preconditions the current residual; ``fresh = 2`` sets ``p = z = M r`` and
    ``rᵀz`` up first (the start of a solve). Returns the relative residuals of the
    iterations done; stops early once one is at most ``tol`` (confirmed on the true
    residual) or when the iteration breaks down (a non-positive ``pᵀAp``: the last entry is
    then NaN).
    """
    out = np.empty(count)
    d0, wx0, wy0 = D[0], WX[0], WY[0]
    if state[1] == 2.0:  # the first call: p = z = M r, and its rᵀz
        nb_vcycle(D, INV, WX, WY, ACT, X, B, tmp, L, nu, r, p)
        state[0] = nb_dot(r, p)
        state[1] = 1.0
    rz = state[0]
    for it in range(count):
        if state[1] == 0.0:
            nb_vcycle(D, INV, WX, WY, ACT, X, B, tmp, L, nu, r, z)
            rz_new = nb_dot(r, z)
            nb_direction(p, z, rz_new / rz)
            rz = rz_new
            state[0] = rz
        state[1] = 0.0
        pAp = nb_matvec_dot(p, d0, wx0, wy0, Ap)
        if not (pAp > 0.0 and np.isfinite(pAp)):
            out[it] = np.nan
            return out[: it + 1]
        rr = nb_cg_step(x, r, p, Ap, rz / pAp)
        rel = np.sqrt(rr) / bn
        out[it] = rel
        if rel <= tol:
            nb_residual(x, b, d0, wx0, wy0, r)
            true = np.sqrt(nb_dot(r, r)) / bn
            if true <= tol:
                out[it] = true
                return out[: it + 1]
    return out


@_jit
def nb_coarsen_box(diag, wx, wy, active, dc, wxc, wyc, ac, J0, J1, I0, I1):
    """Recompute coarse cells ``[J0, J1) × [I0, I1)`` of a level and all their faces, in
    place, from the fine level: :func:`nb_coarsen` restricted to a box, the same arithmetic
    in the same order (so the values equal a whole-level coarsening bit for bit)."""
    ny, nx = diag.shape
    nyc, nxc = dc.shape
    for J in range(J0, J1):
        for I in range(I0, I1):
            acc = 0.0
            on = 0
            for j in range(2 * J, min(2 * J + 2, ny)):
                for i in range(2 * I, min(2 * I + 2, nx)):
                    if active[j, i]:
                        acc += diag[j, i] - (wx[j, i] + wx[j, i + 1] + wy[j, i] + wy[j + 1, i])
                        on = 1
            dc[J, I] = acc
            ac[J, I] = on
        for I in range(I0, I1 + 1):
            if I == 0 or I == nxc:
                wxc[J, I] = 0.0
            else:
                s = wx[2 * J, 2 * I]
                if 2 * J + 1 < ny:
                    s += wx[2 * J + 1, 2 * I]
                wxc[J, I] = 0.5 * s
    for J in range(J0, J1 + 1):
        for I in range(I0, I1):
            if J == 0 or J == nyc:
                wyc[J, I] = 0.0
            else:
                s = wy[2 * J, 2 * I]
                if 2 * I + 1 < nx:
                    s += wy[2 * J, 2 * I + 1]
                wyc[J, I] = 0.5 * s
    for J in range(J0, J1):
        for I in range(I0, I1):
            if ac[J, I]:
                dc[J, I] += wxc[J, I] + wxc[J, I + 1] + wyc[J, I] + wyc[J + 1, I]
            else:
                dc[J, I] = 1.0


@_jit
def nb_update_levels(D, INV, WX, WY, ACT, boxes, overhead):
    """The whole hierarchy update of :meth:`evade.solver.MultilevelSolver.update` for 2-D
    levels, in one call: fine ``boxes`` ``(j0, j1, i0, i1)`` widened by a cell and merged,
    each coarse level recomputed over the boxes above them (or whole, once the boxes would
    cost more: ``overhead`` cells per box), the inverse diagonals refreshed where the
    diagonals changed. Returns False when nothing changed below the fine level."""
    ny, nx = D[0].shape
    m = boxes.shape[0]
    B = np.empty((max(m, 1), 4), dtype=np.int64)
    for k in range(m):
        B[k, 0] = max(boxes[k, 0] - 1, 0)
        B[k, 1] = min(boxes[k, 1] + 1, ny)
        B[k, 2] = max(boxes[k, 2] - 1, 0)
        B[k, 3] = min(boxes[k, 3] + 1, nx)
    c = _merge_boxes(B, m)
    _invert_boxes(D[0], INV[0], B, c)
    whole = False
    for lv in range(len(D) - 1):
        if not whole and c == 0:
            return False
        f = D[lv]
        if not whole:
            cost = overhead * c
            for k in range(c):
                cost += (B[k, 1] - B[k, 0]) * (B[k, 3] - B[k, 2])
            whole = cost >= f.size
        dc = D[lv + 1]
        if whole:
            nb_coarsen(f, WX[lv], WY[lv], ACT[lv], dc, WX[lv + 1], WY[lv + 1], ACT[lv + 1])
            inv = INV[lv + 1]
            for j in range(dc.shape[0]):
                for i in range(dc.shape[1]):
                    inv[j, i] = 1.0 / dc[j, i]
            continue
        nyc, nxc = dc.shape
        n2 = 0
        for k in range(c):
            j0, j1 = B[k, 0] // 2, min((B[k, 1] + 1) // 2, nyc)
            i0, i1 = B[k, 2] // 2, min((B[k, 3] + 1) // 2, nxc)
            if j0 < j1 and i0 < i1:
                nb_coarsen_box(
                    f, WX[lv], WY[lv], ACT[lv], dc, WX[lv + 1], WY[lv + 1], ACT[lv + 1],
                    j0, j1, i0, i1,
                )  # fmt: skip
                B[n2, 0], B[n2, 1], B[n2, 2], B[n2, 3] = j0, j1, i0, i1
                n2 += 1
        c = _merge_boxes(B, n2)
        _invert_boxes(dc, INV[lv + 1], B, c)
    return True


@_fast
def nb_start(x, b, diag, wx, wy, active, r):
    """The start of CG in one pass: ``x`` zeroed in unused cells, ``r ← b − A x``; returns
    ``(bᵀb, rᵀr)``."""
    ny, nx = x.shape
    fx, fa = x.ravel(), active.ravel()
    for k in range(fx.size):
        if not fa[k]:
            fx[k] = 0.0
    bb = 0.0
    rr = 0.0
    for j in range(ny):
        jm = max(j - 1, 0)
        jp = min(j + 1, ny - 1)
        for i in range(nx):
            # written out, not _residual_at: this kernel is compiled with fastmath
            im = max(i - 1, 0)
            ip = min(i + 1, nx - 1)
            s = b[j, i] - diag[j, i] * x[j, i]
            s += wx[j, i] * x[j, im]
            s += wx[j, i + 1] * x[j, ip]
            s += wy[j, i] * x[jm, i]
            s += wy[j + 1, i] * x[jp, i]
            r[j, i] = s
            bb += b[j, i] * b[j, i]
            rr += s * s
    return bb, rr


@_jit
def nb_dense_matrix(diag, wx, wy, A):
    """``A`` (n, n) overwritten with the level's matrix as a dense array (the numbers of
    :func:`evade.solver.multigrid.dense_matrix`: the diagonal, ``0 − w`` at each pair of
    neighbours, +0 elsewhere); returns whether any entry differs (``!=``) from what ``A``
    held before, so that a factorisation of the old contents can be kept."""
    ny, nx = diag.shape
    n = ny * nx
    changed = False
    for k in range(n):
        j, i = k // nx, k % nx
        row = A[k]
        for m in range(n):
            v = 0.0
            if m == k:
                v = diag[j, i]
            elif m == k + 1 and i + 1 < nx:
                v = 0.0 - wx[j, i + 1]
            elif m == k - 1 and i > 0:
                v = 0.0 - wx[j, i]
            elif m == k + nx:
                v = 0.0 - wy[j + 1, i]
            elif m == k - nx:
                v = 0.0 - wy[j, i]
            if row[m] != v:
                changed = True
            row[m] = v
    return changed
