"""Compiled multigrid kernels of space (Numba, cached on disk; 7-point stencil): smoother,
fused sweeps, residual, ``pᵀAp``, transfers and the box-by-box coarsening; the whole V-cycle
and CG iteration in one call each (:func:`nb_vcycle3`, :func:`nb_pcg_iterate3`,
:func:`nb_start3`) and the box-by-box hierarchy update (:func:`nb_update_levels3`). Imported
only when Numba is there.

The kernels shared with 2-D are in :mod:`evade.solver.nb_common`.
"""

import numpy as np
import scipy.linalg as sla
from numba import njit, objmode

from .nb_common import _fast, _jit, _merge_boxes, nb_cg_step, nb_direction, nb_dot

# ---------------------------------------------------------------------------------------
# 3-D kernels for the level-by-level cycle (7-point stencil; faces az (nz+1, ny, nx),
# ay (nz, ny+1, nx), ax (nz, ny, nx+1)); their NumPy twins are the d-generic np_* of
# multigrid.py. A row of cells is computed at once from clamped neighbours (a missing one
# has a zero face), in a loop that vectorises.


@_fast
def _row3(x, az, ay, ax, k, j, out):
    """``out[i] = Σ w·x_neighbour`` over the six neighbours of the cells of row (k, j)."""
    nz, ny, nx = x.shape
    xr = x[k, j]
    xs = x[k, max(j - 1, 0)]
    xn = x[k, min(j + 1, ny - 1)]
    xd = x[max(k - 1, 0), j]
    xu = x[min(k + 1, nz - 1), j]
    wr, ws, wn, wd, wu = ax[k, j], ay[k, j], ay[k, j + 1], az[k, j], az[k + 1, j]
    for i in range(nx):
        out[i] = ws[i] * xs[i] + wn[i] * xn[i] + wd[i] * xd[i] + wu[i] * xu[i]
    for i in range(1, nx):
        out[i] += wr[i] * xr[i - 1]
    for i in range(nx - 1):
        out[i] += wr[i + 1] * xr[i + 1]


@_jit
def nb_rbgs3(x, b, diag, az, ay, ax, color, tmp):
    """Gauss–Seidel on the cells with ``(i + j + k) % 2 == color`` (``tmp``: a work row)."""
    nz, ny, nx = x.shape
    for k in range(nz):
        for j in range(ny):
            _row3(x, az, ay, ax, k, j, tmp)
            d, br, xr = diag[k, j], b[k, j], x[k, j]
            for i in range((j + k + color) % 2, nx, 2):
                xr[i] = (br[i] + tmp[i]) / d[i]


@_fast
def _half_plane3(x, b, inv, az, ay, ax, p, color, tmp):
    """Gauss–Seidel on the cells of plane ``p`` with ``(i + j + p) % 2 == color``: a row's
    ``b + Σ w·x_neighbour`` computed at once, then the colour's cells scaled by ``inv``."""
    nz, ny, nx = x.shape
    for j in range(ny):
        xr = x[p, j]
        xs = x[p, max(j - 1, 0)]
        xn = x[p, min(j + 1, ny - 1)]
        xd = x[max(p - 1, 0), j]
        xu = x[min(p + 1, nz - 1), j]
        wr, ws, wn, wd, wu = ax[p, j], ay[p, j], ay[p, j + 1], az[p, j], az[p + 1, j]
        br, ir = b[p, j], inv[p, j]
        for i in range(nx):
            tmp[i] = br[i] + ws[i] * xs[i] + wn[i] * xn[i] + wd[i] * xd[i] + wu[i] * xu[i]
        for i in range(1, nx):
            tmp[i] += wr[i] * xr[i - 1]
        for i in range(nx - 1):
            tmp[i] += wr[i + 1] * xr[i + 1]
        for i in range((j + p + color) % 2, nx, 2):
            xr[i] = tmp[i] * ir[i]


@_fast
def nb_sweeps3(x, b, inv, az, ay, ax, first, count, tmp):
    """``count`` Gauss–Seidel half-sweeps of alternating colour, ``first`` first, with the
    inverse diagonal ``inv``, in one pass over the planes: half-sweep h works on plane
    k − h while the first works on plane k, so a plane is used ``count`` times while it is
    in cache. A colour's update reads only the other colour, and every plane it reads is
    already where the sweeps one after the other would have it, so the result is theirs
    (:func:`nb_rbgs3`, to rounding: a product with 1/diag for the division)."""
    nz = x.shape[0]
    for k in range(nz + count - 1):
        for h in range(count):
            p = k - h
            if 0 <= p < nz:
                _half_plane3(x, b, inv, az, ay, ax, p, (first + h) % 2, tmp)


@_jit
def nb_residual3(x, b, diag, az, ay, ax, r, tmp):
    nz, ny, nx = x.shape
    for k in range(nz):
        for j in range(ny):
            _row3(x, az, ay, ax, k, j, tmp)
            for i in range(nx):
                r[k, j, i] = b[k, j, i] - diag[k, j, i] * x[k, j, i] + tmp[i]


@_jit
def nb_matvec_dot3(p, diag, az, ay, ax, Ap, tmp):
    """``Ap ← A p``; returns ``pᵀAp``."""
    nz, ny, nx = p.shape
    s = 0.0
    for k in range(nz):
        for j in range(ny):
            _row3(p, az, ay, ax, k, j, tmp)
            for i in range(nx):
                v = diag[k, j, i] * p[k, j, i] - tmp[i]
                Ap[k, j, i] = v
                s += p[k, j, i] * v
    return s


@_jit
def nb_restrict3(r, rc):
    nz, ny, nx = r.shape
    rc[:, :, :] = 0.0
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                rc[k // 2, j // 2, i // 2] += r[k, j, i]


@_jit
def nb_prolong_add3(x, ec, active):
    nz, ny, nx = x.shape
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                if active[k, j, i]:
                    x[k, j, i] += ec[k // 2, j // 2, i // 2]


@_jit
def nb_residual_restrict3(x, b, diag, az, ay, ax, rc, tmp):
    """``rc ←`` the residual ``b − A x`` summed over the children of each coarse cell
    (:func:`nb_residual3` then :func:`nb_restrict3` without the fine residual array)."""
    nz, ny, nx = x.shape
    rc[:, :, :] = 0.0
    for k in range(nz):
        for j in range(ny):
            _row3(x, az, ay, ax, k, j, tmp)
            out = rc[k // 2, j // 2]
            for i in range(nx):
                out[i // 2] += b[k, j, i] - diag[k, j, i] * x[k, j, i] + tmp[i]


@_jit
def _fsum3(diag_faces_z, fy, fx, k, j, i):
    """A cell's face sum in :meth:`Stencil.face_sum`'s order (x−, x+, y−, y+, z−, z+)."""
    s = fx[k, j, i] + fx[k, j, i + 1]
    s = s + fy[k, j, i]
    s = s + fy[k, j + 1, i]
    s = s + diag_faces_z[k, j, i]
    return s + diag_faces_z[k + 1, j, i]


@_jit
def nb_coarsen_box3(diag, fz, fy, fx, active, dc, cz, cy, cx, ac, box):
    """Recompute the coarse cells ``box = (K0, K1, J0, J1, I0, I1)`` of a 3-D level and all
    their faces in place from the fine level: :func:`.multigrid.np_coarsen` restricted to a
    box, term for term in its order (children summed z-, y-, x-offset nested; a coarse face
    is half the sum of the fine faces it covers, paired along the other axes in turn)."""
    nz, ny, nx = diag.shape
    ncz, ncy, ncx = dc.shape
    K0, K1, J0, J1, I0, I1 = box[0], box[1], box[2], box[3], box[4], box[5]
    for K in range(K0, K1):
        for J in range(J0, J1):
            for I in range(I0, I1):
                acc = 0.0
                on = 0
                for k in range(2 * K, min(2 * K + 2, nz)):
                    for j in range(2 * J, min(2 * J + 2, ny)):
                        for i in range(2 * I, min(2 * I + 2, nx)):
                            if active[k, j, i]:
                                acc += diag[k, j, i] - _fsum3(fz, fy, fx, k, j, i)
                                on += 1
                dc[K, J, I] = acc
                ac[K, J, I] = 1 if on > 0 else 0
    for K in range(K0, K1 + 1):  # faces across z: pairs in y, then in x
        for J in range(J0, J1):
            for I in range(I0, I1):
                if K == 0 or K == ncz:
                    cz[K, J, I] = 0.0
                    continue
                k = 2 * K
                tot = 0.0
                for i in range(2 * I, min(2 * I + 2, nx)):
                    s = fz[k, 2 * J, i]
                    if 2 * J + 1 < ny:
                        s += fz[k, 2 * J + 1, i]
                    tot = s if i == 2 * I else tot + s
                cz[K, J, I] = 0.5 * tot
    for K in range(K0, K1):  # faces across y: pairs in z, then in x
        for J in range(J0, J1 + 1):
            for I in range(I0, I1):
                if J == 0 or J == ncy:
                    cy[K, J, I] = 0.0
                    continue
                j = 2 * J
                tot = 0.0
                for i in range(2 * I, min(2 * I + 2, nx)):
                    s = fy[2 * K, j, i]
                    if 2 * K + 1 < nz:
                        s += fy[2 * K + 1, j, i]
                    tot = s if i == 2 * I else tot + s
                cy[K, J, I] = 0.5 * tot
    for K in range(K0, K1):  # faces across x: pairs in z, then in y
        for J in range(J0, J1):
            for I in range(I0, I1 + 1):
                if I == 0 or I == ncx:
                    cx[K, J, I] = 0.0
                    continue
                i = 2 * I
                tot = 0.0
                for j in range(2 * J, min(2 * J + 2, ny)):
                    s = fx[2 * K, j, i]
                    if 2 * K + 1 < nz:
                        s += fx[2 * K + 1, j, i]
                    tot = s if j == 2 * J else tot + s
                cx[K, J, I] = 0.5 * tot
    for K in range(K0, K1):
        for J in range(J0, J1):
            for I in range(I0, I1):
                if ac[K, J, I]:
                    dc[K, J, I] = _fsum3(cz, cy, cx, K, J, I) + dc[K, J, I]
                else:
                    dc[K, J, I] = 1.0


@_jit
def nb_coarsen3(diag, fz, fy, fx, active, dc, cz, cy, cx, ac):
    """The whole coarse level from the fine level: :func:`nb_coarsen_box3` over all of it
    (array-equal to :func:`.reference.np_coarsen`)."""
    box = np.array([0, dc.shape[0], 0, dc.shape[1], 0, dc.shape[2]], dtype=np.int64)
    nb_coarsen_box3(diag, fz, fy, fx, active, dc, cz, cy, cx, ac, box)


# ---------------------------------------------------------------------------------------
# the whole V-cycle and the CG iteration in one compiled call each: the level kernels above
# called in the order of the NumPy-level cycle (multigrid.VCycle._cycle) and of its CG
# (multigrid._pcg), so that the results are theirs bit for bit. The coarsest level is solved
# by LAPACK (SciPy's ``cho_solve``, from object mode: some 15 µs a cycle) as the reference
# does, whose rounding a compiled triangular solve would not reproduce.


def _lapack_cho_solve(L, b, x):
    """``x ← (L Lᵀ)⁻¹ b`` by LAPACK (the coarsest level's solve, in the interpreter)."""
    x[...] = sla.cho_solve((L, True), b.ravel(), check_finite=False).reshape(x.shape)


@njit(cache=True)  # not nogil: object mode holds the GIL
def _coarsest3(L, b, x):
    with objmode():
        _lapack_cho_solve(L, b, x)


@_jit
def _residual_plane_add3(x, b, diag, az, ay, ax, k, rc, tmp):
    """``rc[k // 2] +=`` plane ``k``'s residual summed over pairs of cells in y and x (one
    plane of :func:`nb_residual_restrict3`, the same terms in the same order)."""
    ny, nx = x.shape[1], x.shape[2]
    for j in range(ny):
        _row3(x, az, ay, ax, k, j, tmp)
        out = rc[k // 2, j // 2]
        for i in range(nx):
            out[i // 2] += b[k, j, i] - diag[k, j, i] * x[k, j, i] + tmp[i]


@_jit
def nb_smooth_restrict3(x, b, diag, inv, az, ay, ax, count, rc, tmp):
    """The down leg of a level in one pass over its planes: ``x ← 0``, ``count`` half-sweeps
    of alternating colour (red first; :func:`nb_sweeps3`'s pipeline), then ``rc ←`` the
    restricted residual on plane k − ``count`` while the first half-sweep is on plane k
    (plane k + 1 zeroed just before): the numbers of :func:`nb_sweeps3` then
    :func:`nb_residual_restrict3`, bit for bit."""
    nz = x.shape[0]
    rc[:, :, :] = 0.0
    x[0] = 0.0
    for k in range(nz + count):
        if k + 1 < nz:
            x[k + 1] = 0.0
        for h in range(count):
            p = k - h
            if 0 <= p < nz:
                _half_plane3(x, b, inv, az, ay, ax, p, h % 2, tmp)
        q = k - count
        if q >= 0:
            _residual_plane_add3(x, b, diag, az, ay, ax, q, rc, tmp)


@_jit
def nb_prolong_smooth3(x, ec, active, b, inv, az, ay, ax, count, tmp):
    """The up leg of a level in one pass over its planes: ``x +=`` the coarse correction
    (:func:`nb_prolong_add3`) on plane k, then ``count`` half-sweeps of alternating colour
    (black first) on planes k − 1 − h: the numbers of the steps one after the other, bit
    for bit."""
    nz, ny, nx = x.shape
    for k in range(nz + count):
        if k < nz:
            for j in range(ny):
                xr, ar, er = x[k, j], active[k, j], ec[k // 2, j // 2]
                for i in range(nx):
                    if ar[i]:
                        xr[i] += er[i // 2]
        for h in range(count):
            p = k - 1 - h
            if 0 <= p < nz:
                _half_plane3(x, b, inv, az, ay, ax, p, (1 + h) % 2, tmp)


@_jit
def nb_vcycle3(D, INV, AZ, AY, AX, ACT, X, B, tmp, L, nu, r, z):
    """``z ←`` one symmetric V(ν, ν) cycle applied to ``r`` (``X``, ``B``: per-level work
    arrays; level 0's are ``z`` and ``r`` themselves; ``INV`` the inverse diagonals; ``tmp``
    a work row as long as the longest row): on each level the half-sweeps of the colours
    ``0, 1, …`` and the residual restricted (:func:`nb_smooth_restrict3`), then up again
    the correction and the colours ``1, 0, …`` (:func:`nb_prolong_smooth3`), one pass over
    the level each."""
    n = len(D)
    if n == 1:
        _coarsest3(L, r, z)
        return
    for lv in range(n - 1):
        x = z if lv == 0 else X[lv]
        b = r if lv == 0 else B[lv]
        nb_smooth_restrict3(x, b, D[lv], INV[lv], AZ[lv], AY[lv], AX[lv], 2 * nu, B[lv + 1], tmp)
    _coarsest3(L, B[n - 1], X[n - 1])
    for lv in range(n - 2, -1, -1):
        x = z if lv == 0 else X[lv]
        b = r if lv == 0 else B[lv]
        nb_prolong_smooth3(x, X[lv + 1], ACT[lv], b, INV[lv], AZ[lv], AY[lv], AX[lv], 2 * nu, tmp)


@_jit
def nb_start3(x, b, diag, az, ay, ax, active, r, tmp):
    """The start of CG: ``x`` times the activity (unused cells zero), ``r ← b − A x``;
    returns ``(bᵀb, rᵀr)``, each kernel the reference CG's."""
    fx, fa = x.ravel(), active.ravel()
    for k in range(fx.size):
        fx[k] = fx[k] * fa[k]
    bb = nb_dot(b, b)
    nb_residual3(x, b, diag, az, ay, ax, r, tmp)
    return bb, nb_dot(r, r)


@_jit
def nb_pcg_iterate3(
    D, INV, AZ, AY, AX, ACT, X, B, tmp, L, nu, b, x, r, p, z, Ap, state, tol, bn, count
):
    """Up to ``count`` iterations of CG preconditioned by :func:`nb_vcycle3`: the planar
    :func:`~.nb_plane.nb_pcg_iterate` (its ``state``, early stop and breakdown) on the
    spatial kernels."""
    out = np.empty(count)
    d0, az0, ay0, ax0 = D[0], AZ[0], AY[0], AX[0]
    if state[1] == 2.0:  # the first call: p = z = M r, and its rᵀz
        nb_vcycle3(D, INV, AZ, AY, AX, ACT, X, B, tmp, L, nu, r, p)
        state[0] = nb_dot(r, p)
        state[1] = 1.0
    rz = state[0]
    for it in range(count):
        if state[1] == 0.0:
            nb_vcycle3(D, INV, AZ, AY, AX, ACT, X, B, tmp, L, nu, r, z)
            rz_new = nb_dot(r, z)
            nb_direction(p, z, rz_new / rz)
            rz = rz_new
            state[0] = rz
        state[1] = 0.0
        pAp = nb_matvec_dot3(p, d0, az0, ay0, ax0, Ap, tmp)
        if not (pAp > 0.0 and np.isfinite(pAp)):
            out[it] = np.nan
            return out[: it + 1]
        rr = nb_cg_step(x, r, p, Ap, rz / pAp)
        rel = np.sqrt(rr) / bn
        out[it] = rel
        if rel <= tol:
            nb_residual3(x, b, d0, az0, ay0, ax0, r, tmp)
            true = np.sqrt(nb_dot(r, r)) / bn
            if true <= tol:
                out[it] = true
                return out[: it + 1]
    return out


@_jit
def _invert_boxes3(d, inv, B, n):
    for m in range(n):
        for k in range(B[m, 0], B[m, 1]):
            for j in range(B[m, 2], B[m, 3]):
                for i in range(B[m, 4], B[m, 5]):
                    inv[k, j, i] = 1.0 / d[k, j, i]


@_jit
def nb_update_levels3(D, INV, AZ, AY, AX, ACT, boxes, overhead):
    """The whole hierarchy update of :meth:`evade.solver.MultilevelSolver.update` for 3-D
    levels in one call (:func:`~.nb_plane.nb_update_levels` in space): fine ``boxes``
    ``(k0, k1, j0, j1, i0, i1)`` widened by a cell and merged, each coarse level recomputed
    over the boxes above them (or whole, once the boxes would cost more: ``overhead`` cells
    per box), the inverse diagonals refreshed where the diagonals changed. Returns False
    when nothing changed below the fine level."""
    shape = D[0].shape
    m = boxes.shape[0]
    B = np.empty((max(m, 1), 6), dtype=np.int64)
    for k in range(m):
        for a in range(3):
            B[k, 2 * a] = max(boxes[k, 2 * a] - 1, 0)
            B[k, 2 * a + 1] = min(boxes[k, 2 * a + 1] + 1, shape[a])
    c = _merge_boxes(B, m)
    _invert_boxes3(D[0], INV[0], B, c)
    whole = False
    for lv in range(len(D) - 1):
        if not whole and c == 0:
            return False
        f = D[lv]
        if not whole:
            cost = overhead * c
            for k in range(c):
                cost += (B[k, 1] - B[k, 0]) * (B[k, 3] - B[k, 2]) * (B[k, 5] - B[k, 4])
            whole = cost >= f.size
        dc = D[lv + 1]
        fz, fy, fx, fa = AZ[lv], AY[lv], AX[lv], ACT[lv]
        cz, cy, cx, ca = AZ[lv + 1], AY[lv + 1], AX[lv + 1], ACT[lv + 1]
        if whole:
            nb_coarsen3(f, fz, fy, fx, fa, dc, cz, cy, cx, ca)
            fi, fd = INV[lv + 1].ravel(), dc.ravel()
            for q in range(fd.size):
                fi[q] = 1.0 / fd[q]
            continue
        cs = dc.shape
        n2 = 0
        box = np.empty(6, dtype=np.int64)
        for k in range(c):
            empty = False
            for a in range(3):
                lo, hi = B[k, 2 * a] // 2, min((B[k, 2 * a + 1] + 1) // 2, cs[a])
                box[2 * a], box[2 * a + 1] = lo, hi
                empty = empty or lo >= hi
            if not empty:
                nb_coarsen_box3(f, fz, fy, fx, fa, dc, cz, cy, cx, ca, box)
                for a in range(6):
                    B[n2, a] = box[a]
                n2 += 1
        c = _merge_boxes(B, n2)
        _invert_boxes3(dc, INV[lv + 1], B, c)
    return True
