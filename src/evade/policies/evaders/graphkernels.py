"""Compiled kernels of the Poisson evader's cell graph (Numba, cached on disk).

Imported only when Numba is installed; each has a NumPy twin in :mod:`.cellgraph` that the
tests compare it with, result for result.
"""

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)

# (itself, then the 8 neighbours) in the order the NumPy twin takes them: ties go to the first
_DJ = np.array([0, -1, -1, -1, 0, 0, 1, 1, 1])
_DI = np.array([0, -1, 0, 1, -1, 1, -1, 0, 1])


@_jit
def nb_basins(Vf, ny, nx, up, roots):
    """Steepest 8-neighbour ascent (``up``) and the maximum each cell climbs to (``roots``)."""
    for j in range(ny):
        for i in range(nx):
            k = j * nx + i
            best = k
            bv = Vf[k]
            for m in range(1, 9):
                jj = min(max(j + _DJ[m], 0), ny - 1)
                ii = min(max(i + _DI[m], 0), nx - 1)
                q = jj * nx + ii
                if Vf[q] > bv:
                    best = q
                    bv = Vf[q]
            up[k] = best
    n = ny * nx
    for k in range(n):
        roots[k] = -1
    for k in range(n):
        r = k
        while roots[r] < 0 and up[r] != r:
            r = up[r]
        root = roots[r] if roots[r] >= 0 else r
        r = k
        while roots[r] < 0:
            roots[r] = root
            if up[r] == r:
                break
            r = up[r]
