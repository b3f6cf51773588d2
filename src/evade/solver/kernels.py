"""Compiled multigrid kernels (Numba, cached on disk). Imported only when Numba is there.

Each has a NumPy twin in :mod:`evade.solver.multigrid` that the tests compare it with.
"""

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)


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


@_jit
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
    E = V.copy()
    ny, nx = E.shape
    known = np.empty((ny, nx), dtype=np.bool_)
    dj = (0, 0, 1, -1)
    di = (1, -1, 0, 0)
    for _ in range(layers):
        missing = 0
        for j in range(ny):
            for i in range(nx):
                known[j, i] = not np.isnan(E[j, i])
                if not known[j, i]:
                    missing += 1
        if missing == 0:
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
