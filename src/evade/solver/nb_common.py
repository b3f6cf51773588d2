"""Compiled kernels both dimensions share (Numba, cached on disk): the ``_jit`` and ``_fast``
decorators, the CG vector operations (:func:`nb_dot`, :func:`nb_cg_step`,
:func:`nb_direction`), the coarsest level's triangular solves and the box helpers of the
hierarchy update. Imported only when Numba is there.

The planar kernels are in :mod:`evade.solver.nb_plane`, the spatial ones in
:mod:`evade.solver.nb_space`; each has a NumPy twin in :mod:`evade.solver.reference` that
the tests compare it with.
"""

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)
# reductions and row loops that may be reordered (vectorised): the values differ from the
# NumPy twins' in the last bits only
_fast = nb.njit(cache=True, nogil=True, fastmath=True)


@_fast
def nb_dot(a, b):
    s = 0.0
    fa = a.ravel()
    fb = b.ravel()
    for k in range(fa.size):
        s += fa[k] * fb[k]
    return s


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
def _merge_boxes(B, n):
    """Greedy merge of the first ``n`` boxes of ``B`` in place (a row ``(lo, hi)`` per axis:
    ``(j0, j1, i0, i1)`` in 2-D, ``(k0, k1, j0, j1, i0, i1)`` in 3-D; each box that overlaps
    or touches an earlier merged box is folded into it; empty boxes dropped): the compiled
    twin of :func:`evade.solver.multigrid.merge_boxes`. Returns the new count."""
    w = B.shape[1]
    out = np.empty((max(n, 1), w), dtype=np.int64)
    c = 0
    for k in range(n):
        empty = False
        for a in range(0, w, 2):
            empty = empty or B[k, a] >= B[k, a + 1]
        if empty:
            continue
        done = False
        for m in range(c):
            touch = True
            for a in range(0, w, 2):
                touch = touch and out[m, a] <= B[k, a + 1] and B[k, a] <= out[m, a + 1]
            if touch:
                for a in range(0, w, 2):
                    out[m, a] = min(out[m, a], B[k, a])
                    out[m, a + 1] = max(out[m, a + 1], B[k, a + 1])
                done = True
                break
        if not done:
            for a in range(w):
                out[c, a] = B[k, a]
            c += 1
    for m in range(c):
        for a in range(w):
            B[m, a] = out[m, a]
    return c


@_jit
def _invert_boxes(d, inv, B, n):
    for k in range(n):
        for j in range(B[k, 0], B[k, 1]):
            for i in range(B[k, 2], B[k, 3]):
                inv[j, i] = 1.0 / d[j, i]
