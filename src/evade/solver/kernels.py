"""Compiled multigrid kernels (Numba, cached on disk). Imported only when Numba is there.

Each has a NumPy twin in :mod:`evade.solver.multigrid` that the tests compare it with.
"""

import math

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)
# reductions and row loops that may be reordered (vectorised): the values differ from the
# NumPy twins' in the last bits only
_fast = nb.njit(cache=True, nogil=True, fastmath=True)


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


@_fast
def nb_dot(a, b):
    s = 0.0
    fa = a.ravel()
    fb = b.ravel()
    for k in range(fa.size):
        s += fa[k] * fb[k]
    return s


@_jit
def nb_matvec_dot(p, diag, wx, wy, Ap):
    nb_matvec(p, diag, wx, wy, Ap)
    return nb_dot(p, Ap)


@_fast
def nb_cg_step(x, r, p, Ap, alpha):
    fx, fr, fp, fa = x.ravel(), r.ravel(), p.ravel(), Ap.ravel()
    s = 0.0
    for k in range(fx.size):
        fx[k] += alpha * fp[k]
        fr[k] -= alpha * fa[k]
        s += fr[k] * fr[k]
    return s


@_jit
def nb_direction(p, z, beta):
    fp, fz = p.ravel(), z.ravel()
    for k in range(fp.size):
        fp[k] = fz[k] + beta * fp[k]


@_jit
def nb_extend(V, layers):
    """Fill NaN cells next to known ones, layer by layer (as :func:`.fields.solution.extend`)."""
    return _extend_until(V, layers, np.ones(V.shape, dtype=np.bool_))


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
def _chol_solve(L, b, x):
    """``x ← (L Lᵀ)⁻¹ b`` for a lower-triangular ``L`` (the coarsest level's factor)."""
    fb = b.ravel()
    fx = x.ravel()
    n = fb.size
    for k in range(n):
        s = fb[k]
        for m in range(k):
            s -= L[k, m] * fx[m]
        fx[k] = s / L[k, k]
    for k in range(n - 1, -1, -1):
        s = fx[k]
        for m in range(k + 1, n):
            s -= L[m, k] * fx[m]
        fx[k] = s / L[k, k]


@_jit
def nb_vcycle(D, INV, WX, WY, ACT, X, B, tmp, L, nu, r, z):
    """``z ←`` one symmetric V(ν, ν) cycle applied to ``r`` (``X``, ``B``: per-level work
    arrays; level 0's are ``z`` and ``r`` themselves; ``INV`` the inverse diagonals)."""
    n = len(D)
    for lv in range(n - 1):
        x = z if lv == 0 else X[lv]
        b = r if lv == 0 else B[lv]
        x[:, :] = 0.0
        for _ in range(nu):
            nb_sweep(x, b, INV[lv], WX[lv], WY[lv], 0, tmp)
        nb_residual_restrict(x, b, D[lv], WX[lv], WY[lv], B[lv + 1])
    if n == 1:
        _chol_solve(L, r, z)
        return
    _chol_solve(L, B[n - 1], X[n - 1])
    for lv in range(n - 2, -1, -1):
        x = z if lv == 0 else X[lv]
        b = r if lv == 0 else B[lv]
        nb_prolong_add(x, X[lv + 1], ACT[lv])
        for _ in range(nu):
            nb_sweep(x, b, INV[lv], WX[lv], WY[lv], 1, tmp)


@_jit
def nb_pcg_iterate(
    D, INV, WX, WY, ACT, X, B, tmp, L, nu, b, x, r, p, z, Ap, state, tol, bn, count
):
    """Up to ``count`` iterations of CG preconditioned by :func:`nb_vcycle`.

    ``state`` carries ``[rᵀz, fresh]`` between calls: ``fresh = 1`` when ``p`` already is
    the next search direction (set up by the caller as ``p = z = M r``), else the iteration
    first preconditions the current residual. Returns the relative residuals of the
    iterations done; stops early once one is at most ``tol`` (confirmed on the true
    residual) or when the iteration breaks down (a non-positive ``pᵀAp``: the last entry is
    then NaN).
    """
    out = np.empty(count)
    d0, wx0, wy0 = D[0], WX[0], WY[0]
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
def _lowest(W):
    """The smallest known (not NaN) value of ``W``; inf when there is none."""
    lo = np.inf
    for v in W.ravel():
        if not np.isnan(v) and v < lo:
            lo = v
    return lo


@_jit
def nb_window_sample_at(V, active, use_active, h, x0, y0, P, window, layers, out):
    """:func:`nb_window_sample` at the points ``P`` (n, 2) of a grid with origin
    ``(x0, y0)``: the bilinear cell and weights found as ``fields.solution._locate`` does."""
    ny, nx = V.shape
    n = P.shape[0]
    i0 = np.empty(n, dtype=np.int64)
    j0 = np.empty(n, dtype=np.int64)
    tx = np.empty(n)
    ty = np.empty(n)
    for k in range(n):
        fx = min(max((P[k, 0] - x0) / h - 0.5, 0.0), nx - 1.0)
        fy = min(max((P[k, 1] - y0) / h - 0.5, 0.0), ny - 1.0)
        i0[k] = min(int(np.floor(fx)), max(nx - 2, 0))
        j0[k] = min(int(np.floor(fy)), max(ny - 2, 0))
        tx[k] = fx - i0[k]
        ty[k] = fy - j0[k]
    nb_window_sample(V, active, use_active, h, i0, j0, tx, ty, window, layers, out)


@_jit
def nb_window_sample(V, active, use_active, h, i0, j0, tx, ty, window, layers, out):
    """Bilinear samples of the extended V and of its central-difference gradient at points.

    The compiled twin of :func:`evade.fields.solution.window_samples`: for point ``k`` the
    cells within ``window`` of ``(j0[k], i0[k])`` are extended by ``layers`` (as
    :func:`nb_extend`) and ``out[k] = (V, ∂V/∂x, ∂V/∂y)`` interpolated there, the
    differences taken as ``numpy.gradient`` takes them (one-sided at the window's edge).
    ``active`` marks known cells when ``use_active``, else NaN in ``V`` does.
    """
    ny, nx = V.shape
    for k in range(i0.size):
        ja, jb = max(j0[k] - window, 0), min(j0[k] + window + 2, ny)
        ia, ib = max(i0[k] - window, 0), min(i0[k] + window + 2, nx)
        W = np.empty((jb - ja, ib - ia))
        for j in range(ja, jb):
            for i in range(ia, ib):
                ok = active[j, i] if use_active else True
                W[j - ja, i - ia] = V[j, i] if ok else np.nan
        E = nb_extend(W, layers)
        m, n = E.shape
        lo = _lowest(W)
        for j in range(m):
            for i in range(n):
                if not np.isfinite(E[j, i]):
                    E[j, i] = lo
        jj, ii = j0[k] - ja, i0[k] - ia
        acc = np.zeros(3)
        for dj in range(2):
            for di in range(2):
                j = min(jj + dj, m - 1)
                i = min(ii + di, n - 1)
                w = (tx[k] if di else 1.0 - tx[k]) * (ty[k] if dj else 1.0 - ty[k])
                if n == 1:
                    gx = 0.0
                elif i == 0:
                    gx = (E[j, 1] - E[j, 0]) / h
                elif i == n - 1:
                    gx = (E[j, n - 1] - E[j, n - 2]) / h
                else:
                    gx = (E[j, i + 1] - E[j, i - 1]) / (2.0 * h)
                if m == 1:
                    gy = 0.0
                elif j == 0:
                    gy = (E[1, i] - E[0, i]) / h
                elif j == m - 1:
                    gy = (E[m - 1, i] - E[m - 2, i]) / h
                else:
                    gy = (E[j + 1, i] - E[j - 1, i]) / (2.0 * h)
                acc[0] += w * E[j, i]
                acc[1] += w * gx
                acc[2] += w * gy
        out[k, 0] = acc[0]
        out[k, 1] = acc[1]
        out[k, 2] = acc[2]


@_jit
def nb_argmax_where(V, mask):
    """The flat index of the largest ``V`` where ``mask`` (the first on ties; −1: none)."""
    fv = V.ravel()
    fm = mask.ravel()
    best = -1
    bv = -np.inf
    for k in range(fv.size):
        if fm[k] and (best < 0 or fv[k] > bv):
            best = k
            bv = fv[k]
    return best


@_jit
def nb_extrapolate(V, prior, out):
    """``out ← 2·V − prior`` where both are known (not NaN), ``V`` where only it is, else 0."""
    fv, fp, fo = V.ravel(), prior.ravel(), out.ravel()
    for k in range(fv.size):
        v = fv[k]
        if np.isnan(v):
            fo[k] = 0.0
        elif np.isnan(fp[k]):
            fo[k] = v
        else:
            fo[k] = 2.0 * v - fp[k]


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
def _extend_until(V, layers, need):
    """Fill NaN cells next to known ones, layer by layer (``layers`` at most, as
    :func:`.fields.solution.extend`), stopping after the layer that makes every ``need``
    cell known: a cell's value is set once, at the first layer that reaches it, so the cells
    asked for have the values the full ``layers`` would give them (others may stay NaN).
    :func:`nb_extend` asks for every cell."""
    E = V.copy()
    ny, nx = E.shape
    known = np.empty((ny, nx), dtype=np.bool_)
    dj = (0, 0, 1, -1)
    di = (1, -1, 0, 0)
    for _ in range(layers):
        missing = 0
        wanted = 0
        for j in range(ny):
            for i in range(nx):
                known[j, i] = not np.isnan(E[j, i])
                if not known[j, i]:
                    missing += 1
                    if need[j, i]:
                        wanted += 1
        if missing == 0 or wanted == 0:
            break
        for j in range(ny):
            for i in range(nx):
                if known[j, i]:
                    continue
                acc = 0.0
                cnt = 0
                for d in range(4):
                    j1, i1 = j + dj[d], i + di[d]
                    if j1 < 0 or j1 >= ny or i1 < 0 or i1 >= nx or not known[j1, i1]:
                        continue
                    v1 = E[j1, i1]
                    j2, i2 = j1 + dj[d], i1 + di[d]
                    if 0 <= j2 < ny and 0 <= i2 < nx and known[j2, i2]:
                        acc += 2.0 * v1 - E[j2, i2]
                    else:
                        acc += v1
                    cnt += 1
                if cnt > 0:
                    E[j, i] = acc / cnt
    return E


@_jit
def nb_fill_uncovered(x, V, now, before, boxes, margin):
    """Cells active ``now`` but not ``before`` (the ones a moving disc uncovered), in windows
    ``margin`` cells around each box ``(j0, j1, i0, i1)``, get ``V`` extended by ``margin``
    layers over the window (:func:`nb_extend`; still unknown: the window's smallest value)."""
    ny, nx = x.shape
    for k in range(boxes.shape[0]):
        ja, jb = max(boxes[k, 0] - margin, 0), min(boxes[k, 1] + margin, ny)
        ia, ib = max(boxes[k, 2] - margin, 0), min(boxes[k, 3] + margin, nx)
        found = False
        for j in range(ja, jb):
            for i in range(ia, ib):
                if now[j, i] and not before[j, i]:
                    found = True
        if not found:
            continue
        W = np.ascontiguousarray(V[ja:jb, ia:ib])
        need = np.empty(W.shape, dtype=np.bool_)
        for j in range(ja, jb):
            for i in range(ia, ib):
                need[j - ja, i - ia] = now[j, i] and not before[j, i]
        E = _extend_until(W, margin, need)
        lo = _lowest(W)
        for j in range(ja, jb):
            for i in range(ia, ib):
                if now[j, i] and not before[j, i]:
                    e = E[j - ja, i - ia]
                    x[j, i] = e if np.isfinite(e) else lo


@_jit
def nb_equilibrium(V, mask):
    """The largest ``V`` where ``mask``: ``(flat index, dx, dy)`` with the offsets (in cells)
    of the vertices of the parabolas through it and its neighbours in x and y (neighbours off
    the mask count as −inf; 0 at the grid's edge). Index −1 when the mask is empty."""
    ny, nx = V.shape
    k = nb_argmax_where(V, mask)
    if k < 0:
        return -1, 0.0, 0.0
    j, i = k // nx, k % nx
    c = V[j, i]
    d = np.zeros(2)
    for axis in range(2):
        n = nx if axis == 0 else ny
        m = i if axis == 0 else j
        if m == 0 or m == n - 1:
            continue
        if axis == 0:
            lo = V[j, i - 1] if mask[j, i - 1] else -np.inf
            hi = V[j, i + 1] if mask[j, i + 1] else -np.inf
        else:
            lo = V[j - 1, i] if mask[j - 1, i] else -np.inf
            hi = V[j + 1, i] if mask[j + 1, i] else -np.inf
        d[axis] = _parabola_offset(lo, c, hi)
    return k, d[0], d[1]


@_jit
def _parabola_offset(lo, mid, hi):
    """:func:`evade.core.numeric.parabola_offset`, compiled."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return 0.0
    den = lo - 2.0 * mid + hi
    if not den < 0:
        return 0.0
    return min(max(0.5 * (lo - hi) / den, -0.5), 0.5)


@_jit
def _merge_boxes(B, n):
    """Greedy merge of the first ``n`` boxes ``(j0, j1, i0, i1)`` of ``B`` in place (each box
    that overlaps or touches an earlier merged box is folded into it; empty boxes dropped):
    the compiled twin of :func:`evade.solver.multigrid.merge_boxes`. Returns the new count."""
    out = np.empty((max(n, 1), 4), dtype=np.int64)
    c = 0
    for k in range(n):
        j0, j1, i0, i1 = B[k, 0], B[k, 1], B[k, 2], B[k, 3]
        if j0 >= j1 or i0 >= i1:
            continue
        done = False
        for m in range(c):
            if out[m, 0] <= j1 and j0 <= out[m, 1] and out[m, 2] <= i1 and i0 <= out[m, 3]:
                out[m, 0] = min(out[m, 0], j0)
                out[m, 1] = max(out[m, 1], j1)
                out[m, 2] = min(out[m, 2], i0)
                out[m, 3] = max(out[m, 3], i1)
                done = True
                break
        if not done:
            out[c, 0], out[c, 1], out[c, 2], out[c, 3] = j0, j1, i0, i1
            c += 1
    for m in range(c):
        for a in range(4):
            B[m, a] = out[m, a]
    return c


@_jit
def _invert_boxes(d, inv, B, n):
    for k in range(n):
        for j in range(B[k, 0], B[k, 1]):
            for i in range(B[k, 2], B[k, 3]):
                inv[j, i] = 1.0 / d[j, i]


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


@_jit
def nb_solution_arrays(V, area, phi_c, inv_h2, Vout, active, frac, free):
    """One pass for a solved field's arrays: ``Vout`` (V, NaN without free area), ``active``
    (free area > 0), ``frac`` (area / h², float32) and ``free`` (active with a free centre)."""
    fv, fa, fp = V.ravel(), area.ravel(), phi_c.ravel()
    fo, fact, ff, ffree = Vout.ravel(), active.ravel(), frac.ravel(), free.ravel()
    for k in range(fv.size):
        on = fa[k] > 0.0
        fact[k] = on
        fo[k] = fv[k] if on else np.nan
        ff[k] = fa[k] * inv_h2
        ffree[k] = on and fp[k] < 0.0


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
def nb_extend3(V, layers):
    """Fill NaN cells next to known ones, layer by layer: :func:`.fields.solution.extend_nd`
    in 3-D (axis neighbours x+, x−, y+, y−, z+, z−, each giving ``2·V(n1) − V(n2)`` or
    ``V(n1)``), still unknown cells left NaN."""
    E = V.copy()
    nz, ny, nx = E.shape
    known = np.empty((nz, ny, nx), dtype=np.bool_)
    dk = (0, 0, 0, 0, 1, -1)
    dj = (0, 0, 1, -1, 0, 0)
    di = (1, -1, 0, 0, 0, 0)
    for _ in range(layers):
        missing = 0
        for k in range(nz):
            for j in range(ny):
                for i in range(nx):
                    known[k, j, i] = not np.isnan(E[k, j, i])
                    if not known[k, j, i]:
                        missing += 1
        if missing == 0:
            break
        for k in range(nz):
            for j in range(ny):
                for i in range(nx):
                    if known[k, j, i]:
                        continue
                    acc = 0.0
                    cnt = 0
                    for d in range(6):
                        k1, j1, i1 = k + dk[d], j + dj[d], i + di[d]
                        if not (0 <= k1 < nz and 0 <= j1 < ny and 0 <= i1 < nx):
                            continue
                        if not known[k1, j1, i1]:
                            continue
                        v1 = E[k1, j1, i1]
                        k2, j2, i2 = k1 + dk[d], j1 + dj[d], i1 + di[d]
                        if 0 <= k2 < nz and 0 <= j2 < ny and 0 <= i2 < nx and known[k2, j2, i2]:
                            acc += 2.0 * v1 - E[k2, j2, i2]
                        else:
                            acc += v1
                        cnt += 1
                    if cnt > 0:
                        E[k, j, i] = acc / cnt
    return E


@_jit
def nb_fill_uncovered3(x, V, now, before, blocks, margin):
    """The 3-D warm start's repair of each block ``(k0, k1, j0, j1, i0, i1)``: its cells no
    longer active get 0, and those active ``now`` but not ``before`` (a moving ball
    uncovered them) get ``V`` extended over the block and ``margin`` cells around it, a layer
    at a time until they are all reached (at most ``margin`` layers; still unknown: the
    window's smallest value)."""
    nz, ny, nx = x.shape
    for b in range(blocks.shape[0]):
        k0, k1, j0, j1, i0, i1 = (blocks[b, 0], blocks[b, 1], blocks[b, 2], blocks[b, 3],
                                  blocks[b, 4], blocks[b, 5])  # fmt: skip
        found = 0
        for k in range(k0, k1):
            for j in range(j0, j1):
                for i in range(i0, i1):
                    if not now[k, j, i]:
                        x[k, j, i] = 0.0
                    elif not before[k, j, i]:
                        found += 1
        if found == 0:
            continue
        ka, kb = max(k0 - margin, 0), min(k1 + margin, nz)
        ja, jb = max(j0 - margin, 0), min(j1 + margin, ny)
        ia, ib = max(i0 - margin, 0), min(i1 + margin, nx)
        W = np.ascontiguousarray(V[ka:kb, ja:jb, ia:ib])
        lo = _lowest(W)
        E = W
        for _ in range(margin):
            E = nb_extend3(E, 1)
            left = 0
            for k in range(k0, k1):
                for j in range(j0, j1):
                    for i in range(i0, i1):
                        new = now[k, j, i] and not before[k, j, i]
                        if new and np.isnan(E[k - ka, j - ja, i - ia]):
                            left += 1
            if left == 0:
                break
        for k in range(k0, k1):
            for j in range(j0, j1):
                for i in range(i0, i1):
                    if now[k, j, i] and not before[k, j, i]:
                        e = E[k - ka, j - ja, i - ia]
                        x[k, j, i] = e if np.isfinite(e) else lo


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
def nb_sample3(V, active, origin, h, P, val, grad, ok):
    """V and ∇V at the points ``P`` (n, 3), trilinear in the cell values and in their
    central differences, for the points whose 4 × 4 × 4 cells (the eight around the point
    and one more on every side) are all ``active`` and inside the grid: there the
    extension of :func:`nb_extend3` changes nothing and the numbers are those of the
    whole-grid path. ``ok[p]`` says which points were done; the others are left to it."""
    nz, ny, nx = V.shape
    n = (nx, ny, nz)
    for p in range(P.shape[0]):
        i0 = [0, 0, 0]
        t = [0.0, 0.0, 0.0]
        inside = True
        for a in range(3):
            f = (P[p, a] - origin[a]) / h - 0.5
            f = min(max(f, 0.0), n[a] - 1.0)
            c = min(int(math.floor(f)), max(n[a] - 2, 0))  # noqa: RUF046 (Numba typing)
            i0[a] = c
            t[a] = f - c
            if c < 1 or c + 2 > n[a] - 1:
                inside = False
        ok[p] = False
        if not inside:
            continue
        ia, ja, ka = i0[0], i0[1], i0[2]
        full = True
        for k in range(ka - 1, ka + 3):
            for j in range(ja - 1, ja + 3):
                for i in range(ia - 1, ia + 3):
                    if not active[k, j, i]:
                        full = False
        if not full:
            continue
        v = 0.0
        gx = 0.0
        gy = 0.0
        gz = 0.0
        for dz in range(2):
            for dy in range(2):
                for dx in range(2):
                    w = (t[0] if dx else 1 - t[0]) * (t[1] if dy else 1 - t[1])
                    w = w * (t[2] if dz else 1 - t[2])
                    k, j, i = ka + dz, ja + dy, ia + dx
                    v += w * V[k, j, i]
                    gx += w * ((V[k, j, i + 1] - V[k, j, i - 1]) / (2.0 * h))
                    gy += w * ((V[k, j + 1, i] - V[k, j - 1, i]) / (2.0 * h))
                    gz += w * ((V[k + 1, j, i] - V[k - 1, j, i]) / (2.0 * h))
        val[p] = v
        grad[p, 0] = gx
        grad[p, 1] = gy
        grad[p, 2] = gz
        ok[p] = True
