"""Compiled observations for :class:`~evade.policies.observation.Observer` (Numba, the
``fast`` extra): the same values as its NumPy path, agent by agent. Imported only when Numba
is installed."""

from __future__ import annotations

import numba as nb
import numpy as np

from ..geometry.raykernel import cast_all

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


@_jit
def observe_full(X, V, lo, hi, speeds, diag, vmax, D, code, rlo, rhi, rc, rr, C, R, LO, HI,
                 A, E, Q, has_grid, free, x0, y0, h, max_range, out):  # fmt: skip
    """:func:`observe` and the range readings (``raykernel.cast_all`` on every agent along
    ``D``, over ``diag``), clipped to [-1, 1] into the float32 ``out`` (B, n, m); entries
    past the readings (the field features) are left alone."""
    B, n, d = X.shape
    m0 = 2 * d * n
    tmp = np.empty((B, n, m0))
    observe(X, V, lo, hi, speeds, diag, vmax, tmp)
    O = np.empty((B * n, d))
    for b in range(B):
        for i in range(n):
            for a in range(d):
                O[b * n + i, a] = X[b, i, a]
    k = D.shape[0]
    best = cast_all(O, D, code, rlo, rhi, rc, rr, C, R, LO, HI, A, E, Q, has_grid, free, x0,
                    y0, h, max_range)  # fmt: skip
    for b in range(B):
        for i in range(n):
            for j in range(m0):
                out[b, i, j] = min(max(tmp[b, i, j], -1.0), 1.0)
            for r in range(k):
                out[b, i, m0 + r] = min(max(best[(b * n + i) * k + r] / diag, -1.0), 1.0)
