"""Compiled kernels of the spatial field that are not solver code (Numba, cached on disk):
the extension of V past the free cells, the warm start's repair of the changed blocks, and
trilinear samples of V and ∇V. Imported only when Numba is there.

Each has a NumPy twin in :mod:`evade.fields`, the path taken without Numba.
"""

import math

import numpy as np

from ..solver.nb_common import _jit
from .nb_plane import _lowest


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
