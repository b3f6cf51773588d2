"""Compiled multigrid kernels of space (Numba, cached on disk; 7-point stencil) for the
level-by-level cycle: smoother, fused sweeps, residual, ``pᵀAp``, transfers and the box-by-box
coarsening. Imported only when Numba is there.

The kernels shared with 2-D are in :mod:`evade.solver.nb_common`.
"""

from .nb_common import _fast, _jit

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
