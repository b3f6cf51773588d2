"""Compiled pieces of a planar step (Numba, the ``fast`` extra): the speed cap and the
closest approach, with the very values of the NumPy code they replace (its sums of two
products, its square roots: tested to the bit). Imported only when Numba is installed."""

from __future__ import annotations

import math

import numba as nb

_jit = nb.njit(cache=True, nogil=True)


@_jit
def cap_speed2(V, vmax, out):
    """Rows of ``V`` (n, 2) longer than ``vmax[i, 0]`` scaled to it, into ``out``."""
    for i in range(V.shape[0]):
        n = math.sqrt(V[i, 0] * V[i, 0] + V[i, 1] * V[i, 1])
        f = vmax[i, 0] / n if n > vmax[i, 0] else 1.0
        out[i, 0] = V[i, 0] * f
        out[i, 1] = V[i, 1] * f


@_jit
def closest2(r0, r1, eps, abc, closest):
    """Per pursuer: ``a = |D|²``, ``b = r0·D``, ``c = |r0|²`` (into ``abc`` (L, 3)) and the
    smallest ``|r(τ)|`` over the step (into ``closest``); returns whether any is ``≤ eps``."""
    hit = False
    for i in range(r0.shape[0]):
        d0 = r1[i, 0] - r0[i, 0]
        d1 = r1[i, 1] - r0[i, 1]
        a = d0 * d0 + d1 * d1
        b = r0[i, 0] * d0 + r0[i, 1] * d1
        c = r0[i, 0] * r0[i, 0] + r0[i, 1] * r0[i, 1]
        t = -b / a if a > 0 else 0.0
        t = min(max(t, 0.0), 1.0)
        abc[i, 0] = a
        abc[i, 1] = b
        abc[i, 2] = c
        closest[i] = math.sqrt(max(c + 2 * b * t + a * t**2, 0.0))
        if closest[i] <= eps:
            hit = True
    return hit
