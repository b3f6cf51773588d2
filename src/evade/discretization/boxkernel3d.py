"""Compiled re-assembly of a block of the 3-D system around pursuer balls.

The same numbers as :func:`evade.discretization.cutcell3d.assemble_3d` run on the block (the
NumPy reference, which the tests hold it to), computed cell by cell in one Numba call: the
node level set ``max(walls, balls)``, the Kuhn tetrahedra of the cut cells only, the face
apertures, the wall area split between the walls and the balls, the Robin rows. Arrays are
``[k, j, i]`` (z, y, x). Imported only when Numba is installed.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)

# the Kuhn tetrahedra of the unit cube (the order of cutcell3d._TETS): vertex offsets
# (x, y, z) of (0, e_a, e_a + e_b, 1) for the permutations (a, b, c) of the axes
_PERMS = ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0))
_KUHN = np.zeros((6, 4, 3))
for _t, (_a, _b, _c) in enumerate(_PERMS):
    _KUHN[_t, 1, _a] = 1.0
    _KUHN[_t, 2, _a] = _KUHN[_t, 2, _b] = 1.0
    _KUHN[_t, 3, :] = 1.0
# the same as corner numbers dx + 2 dy + 4 dz, and each corner's offsets
_KUHN_CORNERS = (_KUHN @ np.array([1.0, 2.0, 4.0])).astype(np.int64)
_CORNER_XYZ = np.array([[c & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)], dtype=float)


@_jit
def _vol(p0, p1, p2, p3):
    """|det(p1 − p0, p2 − p0, p3 − p0)| / 6 for points given as 3-tuples."""
    ax, ay, az = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    bx, by, bz = p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]
    cx, cy, cz = p3[0] - p0[0], p3[1] - p0[1], p3[2] - p0[2]
    det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    return abs(det) / 6.0


@_jit
def _area(p0, p1, p2):
    ax, ay, az = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    bx, by, bz = p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    return 0.5 * math.sqrt(cx * cx + cy * cy + cz * cz)


@_jit
def _pt(X, F, a, b):
    t = F[a] / (F[a] - F[b])
    return (
        X[a, 0] + t * (X[b, 0] - X[a, 0]),
        X[a, 1] + t * (X[b, 1] - X[a, 1]),
        X[a, 2] + t * (X[b, 2] - X[a, 2]),
    )


@_jit
def _v(X, a):
    return (X[a, 0], X[a, 1], X[a, 2])


@_jit
def _tet(X, F):
    """Free volume and wall area of one tetrahedron (vertices ``X`` (4, 3), values ``F``
    (4,), already ordered negative vertices first), in unit-cell measure."""
    k = 0
    for m in range(4):
        if F[m] < 0.0:
            k += 1
    if k == 0:
        return 0.0, 0.0
    full = _vol(_v(X, 0), _v(X, 1), _v(X, 2), _v(X, 3))
    if k == 4:
        return full, 0.0
    if k == 1:
        q1, q2, q3 = _pt(X, F, 0, 1), _pt(X, F, 0, 2), _pt(X, F, 0, 3)
        return _vol(_v(X, 0), q1, q2, q3), _area(q1, q2, q3)
    if k == 3:
        q0, q1, q2 = _pt(X, F, 3, 0), _pt(X, F, 3, 1), _pt(X, F, 3, 2)
        return full - _vol(_v(X, 3), q0, q1, q2), _area(q0, q1, q2)
    a, b = _v(X, 0), _v(X, 1)
    ac, ad = _pt(X, F, 0, 2), _pt(X, F, 0, 3)
    bc, bd = _pt(X, F, 1, 2), _pt(X, F, 1, 3)
    vol = _vol(a, b, bc, bd) + _vol(a, ac, bc, bd)
    vol += _vol(a, ac, bd, ad)
    return vol, _area(ac, bc, bd) + _area(ac, bd, ad)


@_jit
def _cell(phi, k, j, i, X, F, C8, kc, cxyz):
    """Free volume and wall area (unit-cell measure) of cell (k, j, i) of node values
    ``phi``; ``X``, ``F``, ``C8``: scratch (4, 3), (4,), (8,); ``kc`` the Kuhn tetrahedra
    as corner numbers ``dx + 2 dy + 4 dz``, ``cxyz`` the corners' offsets."""
    neg = 0
    for c in range(8):
        f = phi[k + (c >> 2), j + ((c >> 1) & 1), i + (c & 1)]
        C8[c] = f
        if f < 0.0:
            neg += 1
    if neg == 8:
        return 1.0, 0.0
    if neg == 0:
        return 0.0, 0.0
    vol = 0.0
    area = 0.0
    for t in range(6):
        inside = 0
        for c in range(4):
            if C8[kc[t, c]] < 0.0:
                inside += 1
        if inside == 0:
            continue  # nothing free, no wall (adds 0 to both)
        if inside == 4:
            vol += 1.0 / 6.0  # the whole tetrahedron (|det| = 1 of the unit Kuhn one)
            continue
        # the tetrahedron's vertices, negative ones first (a stable order)
        m = 0
        for want in range(2):
            for c in range(4):
                q = kc[t, c]
                f = C8[q]
                if (f < 0.0) == (want == 0):
                    X[m, 0], X[m, 1], X[m, 2] = cxyz[q, 0], cxyz[q, 1], cxyz[q, 2]
                    F[m] = f
                    m += 1
        v, a = _tet(X, F)
        vol += v
        area += a
    return vol, area


@_jit
def _triangle(f0, f1, f2):
    """Free fraction of a triangle with vertex values f0, f1, f2 (φ linear)."""
    n0, n1, n2 = f0 < 0.0, f1 < 0.0, f2 < 0.0
    k = int(n0) + int(n1) + int(n2)
    if k == 3:
        return 1.0
    if k == 0:
        return 0.0
    # negatives first, in order
    g = [0.0, 0.0, 0.0]
    m = 0
    for want in range(2):
        for f in (f0, f1, f2):
            if (f < 0.0) == (want == 0):
                g[m] = f
                m += 1
    if k == 1:
        return (g[0] / (g[0] - g[1])) * (g[0] / (g[0] - g[2]))
    return 1.0 - (g[2] / (g[2] - g[0])) * (g[2] / (g[2] - g[1]))


@_jit
def _aperture(c00, c10, c01, c11):
    inside = int(c00 < 0.0) + int(c10 < 0.0) + int(c01 < 0.0) + int(c11 < 0.0)
    if inside == 4:
        return 1.0
    if inside == 0:
        return 0.0
    return 0.5 * (_triangle(c00, c10, c11) + _triangle(c00, c11, c01))


@_jit
def _ball_phi(x, y, z, centres, radii):
    """The balls' level set at (x, y, z): ``max_k (radii[k] − |(x, y, z) − centres[k]|)``
    (for equal radii the same number as ``r − min_k d_k``: rounding is monotone)."""
    best = -math.inf
    for m in range(centres.shape[0]):
        dx, dy, dz = x - centres[m, 0], y - centres[m, 1], z - centres[m, 2]
        best = max(best, radii[m] - math.sqrt(dx * dx + dy * dy + dz * dz))
    return best


@_jit
def _capped_wall(a, pn, k, j, i, K, J, I, cap_z, cap_y, cap_x, fz, fy, fx):
    """The cell's wall area ``a`` (unit measure) plus what the caps took off its six faces
    (the stored apertures are the capped ones; in the order of cut_geometry_3d: z, y, x,
    each the lower face, then the upper)."""
    for d in range(2):
        if cap_z[K + d, J, I] < 1.0:
            ap = _aperture(pn[k + d, j, i], pn[k + d, j + 1, i], pn[k + d, j, i + 1],
                           pn[k + d, j + 1, i + 1])  # fmt: skip
            a += ap - min(ap, cap_z[K + d, J, I])
    for d in range(2):
        if cap_y[K, J + d, I] < 1.0:
            ap = _aperture(pn[k, j + d, i], pn[k + 1, j + d, i], pn[k, j + d, i + 1],
                           pn[k + 1, j + d, i + 1])  # fmt: skip
            a += ap - min(ap, cap_y[K, J + d, I])
    for d in range(2):
        if cap_x[K, J, I + d] < 1.0:
            ap = _aperture(pn[k, j, i + d], pn[k + 1, j, i + d], pn[k, j + 1, i + d],
                           pn[k + 1, j + 1, i + d])  # fmt: skip
            a += ap - min(ap, cap_x[K, J, I + d])
    return a


@_jit
def nb_assemble_block3(
    block, centres, radii, origin, h, C, q, g, pq, pg,
    phi_w, phic_w, wall_area, cap_z, cap_y, cap_x, capped,
    diag, fz, fy, fx, active, rhs, volume, area, phic,
):  # fmt: skip
    """Re-assemble the cells ``block = (k0, k1, j0, j1, i0, i1)`` of the system in place for
    the walls (node values ``phi_w``, centre values ``phic_w``, own wall area
    ``wall_area``) and the balls of radii ``radii`` at ``centres`` (those near the block):
    diagonal, the faces of the block's cells (faces on the grid's rim stay shut), activity,
    right-hand side, free volume, wall area and the centres' level set. Every aperture is
    bounded by the static caps ``cap_z``, ``cap_y``, ``cap_x`` (a ball never reopens a face
    that a thin wall shut), and what a cap takes off a face is wall of the cells on both
    sides (:func:`~evade.discretization.cutcell3d.cut_geometry_3d`). ``capped`` False says
    every cap is 1 (no face shut): the caps are then skipped, which changes no number."""
    k0, k1, j0, j1, i0, i1 = block[0], block[1], block[2], block[3], block[4], block[5]
    nz, ny, nx = diag.shape
    nk, nj, ni = k1 - k0 + 1, j1 - j0 + 1, i1 - i0 + 1
    pn = np.empty((nk, nj, ni))  # max(walls, balls) at the block's nodes
    bn = np.empty((nk, nj, ni))  # the balls alone
    balls = centres.shape[0] > 0
    for k in range(nk):
        z = origin[2] + h * (k0 + k)
        for j in range(nj):
            y = origin[1] + h * (j0 + j)
            for i in range(ni):
                w = phi_w[k0 + k, j0 + j, i0 + i]
                if balls:
                    b = _ball_phi(origin[0] + h * (i0 + i), y, z, centres, radii)
                    bn[k, j, i] = b
                    pn[k, j, i] = max(w, b)
                else:
                    bn[k, j, i] = -math.inf
                    pn[k, j, i] = w
    X = np.empty((4, 3))
    F = np.empty(4)
    C8 = np.empty(8)
    h2, h3 = h * h, h * h * h
    # faces of the block's cells (the rim of the grid is wall)
    for k in range(nk):
        for j in range(nj - 1):
            for i in range(ni - 1):
                K = k0 + k
                if K == 0 or K == nz:
                    fz[K, j0 + j, i0 + i] = 0.0
                    continue
                ap = _aperture(pn[k, j, i], pn[k, j + 1, i], pn[k, j, i + 1], pn[k, j + 1, i + 1])
                fz[K, j0 + j, i0 + i] = min(ap, cap_z[K, j0 + j, i0 + i]) if capped else ap
    for k in range(nk - 1):
        for j in range(nj):
            for i in range(ni - 1):
                J = j0 + j
                if J == 0 or J == ny:
                    fy[k0 + k, J, i0 + i] = 0.0
                    continue
                ap = _aperture(pn[k, j, i], pn[k + 1, j, i], pn[k, j, i + 1], pn[k + 1, j, i + 1])
                fy[k0 + k, J, i0 + i] = min(ap, cap_y[k0 + k, J, i0 + i]) if capped else ap
    for k in range(nk - 1):
        for j in range(nj - 1):
            for i in range(ni):
                I = i0 + i
                if I == 0 or I == nx:
                    fx[k0 + k, j0 + j, I] = 0.0
                    continue
                ap = _aperture(pn[k, j, i], pn[k + 1, j, i], pn[k, j + 1, i], pn[k + 1, j + 1, i])
                fx[k0 + k, j0 + j, I] = min(ap, cap_x[k0 + k, j0 + j, I]) if capped else ap
    for k in range(nk - 1):
        K = k0 + k
        zc = origin[2] + h * (K + 0.5)
        for j in range(nj - 1):
            J = j0 + j
            yc = origin[1] + h * (J + 0.5)
            for i in range(ni - 1):
                I = i0 + i
                pc = phic_w[K, J, I]
                if balls:
                    pc = max(pc, _ball_phi(origin[0] + h * (I + 0.5), yc, zc, centres, radii))
                phic[K, J, I] = pc
                v, a = _cell(pn, k, j, i, X, F, C8, _KUHN_CORNERS, _CORNER_XYZ)
                vol = v * h3
                wa = a
                if capped:
                    wa = _capped_wall(a, pn, k, j, i, K, J, I, cap_z, cap_y, cap_x, fz, fy, fx)
                A = wa * h2
                volume[K, J, I] = vol
                area[K, J, I] = A
                d = -pc
                fw, fb = 1.0, 0.0
                if balls:
                    # the balls' own wall: the combined wall's where the balls' level set is
                    # the combined one at all eight corners (no wall near), else its own
                    same = True
                    for dz in range(2):
                        for dy in range(2):
                            for dx in range(2):
                                if bn[k + dz, j + dy, i + dx] != pn[k + dz, j + dy, i + dx]:
                                    same = False
                    ab = a if same else _cell(bn, k, j, i, X, F, C8, _KUHN_CORNERS, _CORNER_XYZ)[1]
                    ab *= h2
                    total = wall_area[K, J, I] + ab
                    if total > 0.0:
                        fw, fb = wall_area[K, J, I] / total, ab / total
                wall = A * fw / (1.0 + q * max(d, -0.5 / q)) / h
                robin = q * wall
                source = C * vol / h + g * wall
                if fb > 0.0:
                    wall = A * fb / (1.0 + pq * max(d, -0.5 / pq)) / h
                    robin += pq * wall
                    source += pg * wall
                if vol > 0.0:
                    active[K, J, I] = 1
                    s = (fz[K, J, I] + fz[K + 1, J, I]) + (fy[K, J, I] + fy[K, J + 1, I])
                    diag[K, J, I] = (s + (fx[K, J, I] + fx[K, J, I + 1])) + robin
                    rhs[K, J, I] = source
                else:
                    active[K, J, I] = 0
                    diag[K, J, I] = 1.0
                    rhs[K, J, I] = 0.0
