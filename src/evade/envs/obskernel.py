"""Compiled observations for :class:`~evade.envs.core.Observer` (Numba, the ``fast`` extra):
the same values as its NumPy path, agent by agent. Imported only when Numba is installed."""

from __future__ import annotations

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)


@_jit
def observe(X, V, lo, hi, speeds, diag, vmax, out):
    """Fill ``out[b, i, : 2d + 4dL]`` (own position and velocity, the others) for positions
    and velocities ``X``, ``V`` (B, n, d); ``out`` is float64 (B, n, m)."""
    B, n, d = X.shape
    order = np.empty(n - 1, dtype=np.int64)
    key = np.empty(n - 1)
    for b in range(B):
        for i in range(n):
            for a in range(d):
                out[b, i, a] = 2.0 * (X[b, i, a] - lo[a]) / (hi[a] - lo[a]) - 1.0
                out[b, i, d + a] = V[b, i, a] / speeds[i]
            # the others: the evader first for a pursuer, the rest by distance (stable)
            m = 0
            for j in range(n):
                if j == i:
                    continue
                s = 0.0
                for a in range(d):
                    r = X[b, j, a] - X[b, i, a]
                    s += r * r
                if i > 0 and j == 0:
                    s = -1.0
                # insertion, keeping equal keys in index order
                p = m
                while p > 0 and key[p - 1] > s:
                    key[p] = key[p - 1]
                    order[p] = order[p - 1]
                    p -= 1
                key[p] = s
                order[p] = j
                m += 1
            c = 2 * d
            for q in range(n - 1):
                j = order[q]
                for a in range(d):
                    out[b, i, c + a] = (X[b, j, a] - X[b, i, a]) / diag
                    out[b, i, c + d + a] = (V[b, j, a] - V[b, i, a]) / (2.0 * vmax)
                c += 2 * d
