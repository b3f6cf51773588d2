"""Compiled ray casts for :class:`~evade.geometry.rays.RayCaster` (Numba, the ``fast`` extra).

The same closed forms as the NumPy path of :mod:`evade.geometry.rays`, one ray and one
primitive at a time, so that a few dozen readings cost microseconds. Each kernel lowers
``best`` (one value per ray) in place. Imported only when Numba is installed.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True)


@_jit
def room_box_exit(P, U, lo, hi, best):
    n, d = P.shape
    for r in range(n):
        t = np.inf
        for a in range(d):
            u = U[r, a]
            if u > 0.0:
                t = min(t, (hi[a] - P[r, a]) / u)
            elif u < 0.0:
                t = min(t, (lo[a] - P[r, a]) / u)
        best[r] = min(best[r], max(t, 0.0))


@_jit
def room_ball_exit(P, U, c, radius, best):
    n, d = P.shape
    for r in range(n):
        b = 0.0
        cc = -radius * radius
        for a in range(d):
            q = P[r, a] - c[a]
            b += q * U[r, a]
            cc += q * q
        disc = max(b * b - cc, 0.0)
        best[r] = min(best[r], max(-b + math.sqrt(disc), 0.0))


@_jit
def balls(P, U, C, R, best):
    """Entry into discs or balls (centres ``C`` (m, d), radii ``R`` (m,))."""
    n, d = P.shape
    for r in range(n):
        for k in range(C.shape[0]):
            b = 0.0
            cc = -R[k] * R[k]
            for a in range(d):
                q = P[r, a] - C[k, a]
                b += q * U[r, a]
                cc += q * q
            disc = b * b - cc
            if disc < 0.0:
                continue
            s = math.sqrt(disc)
            if -b + s > 0.0:
                best[r] = min(best[r], max(-b - s, 0.0))


@_jit
def boxes(P, U, LO, HI, best):
    """Entry into axis-aligned boxes (corners ``LO``, ``HI`` (m, d))."""
    n, d = P.shape
    for r in range(n):
        for k in range(LO.shape[0]):
            t0 = -np.inf
            t1 = np.inf
            for a in range(d):
                u = U[r, a]
                p = P[r, a]
                if u == 0.0:
                    if p < LO[k, a] or p > HI[k, a]:
                        t0 = np.inf
                        t1 = -np.inf
                    continue
                ta = (LO[k, a] - p) / u
                tb = (HI[k, a] - p) / u
                t0 = max(t0, min(ta, tb))
                t1 = min(t1, max(ta, tb))
            if t1 >= t0 and t1 > 0.0:
                best[r] = min(best[r], max(t0, 0.0))


@_jit
def edges(P, U, A, E, best):
    """First crossing of segments ``A + sE`` (m, 2), s ∈ [0, 1] (polygon edges)."""
    for r in range(P.shape[0]):
        px, py, ux, uy = P[r, 0], P[r, 1], U[r, 0], U[r, 1]
        for k in range(A.shape[0]):
            den = ux * E[k, 1] - uy * E[k, 0]
            if den == 0.0:
                continue
            wx, wy = A[k, 0] - px, A[k, 1] - py
            t = (wx * E[k, 1] - wy * E[k, 0]) / den
            s = (wx * uy - wy * ux) / den
            if s >= 0.0 and s <= 1.0 and t >= 0.0:
                best[r] = min(best[r], t)


@_jit
def cylinders(P, U, Q, best):
    """Entry into vertical capped cylinders, rows ``(cx, cy, radius, z0, z1)`` of ``Q``."""
    for r in range(P.shape[0]):
        for k in range(Q.shape[0]):
            rx, ry = P[r, 0] - Q[k, 0], P[r, 1] - Q[k, 1]
            ux, uy, uz = U[r, 0], U[r, 1], U[r, 2]
            a = ux * ux + uy * uy
            b = rx * ux + ry * uy
            c = rx * rx + ry * ry - Q[k, 2] * Q[k, 2]
            if a > 0.0:
                disc = b * b - a * c
                if disc < 0.0:
                    continue
                s = math.sqrt(disc)
                d0, d1 = (-b - s) / a, (-b + s) / a
            elif c <= 0.0:
                d0, d1 = -np.inf, np.inf
            else:
                continue
            pz = P[r, 2]
            if uz == 0.0:
                if pz < Q[k, 3] or pz > Q[k, 4]:
                    continue
                z0, z1 = -np.inf, np.inf
            else:
                za, zb = (Q[k, 3] - pz) / uz, (Q[k, 4] - pz) / uz
                z0, z1 = min(za, zb), max(za, zb)
            t0, t1 = max(d0, z0), min(d1, z1)
            if t1 >= t0 and t1 > 0.0:
                best[r] = min(best[r], max(t0, 0.0))


@_jit
def grid(P, U, free, x0, y0, h, best):
    """Walk each ray pixel by pixel (Amanatides–Woo) to the first pixel that is not free or
    off the map; the reading is where the ray enters it."""
    rows, cols = free.shape
    for r in range(P.shape[0]):
        u = (P[r, 0] - x0) / h
        v = (P[r, 1] - y0) / h
        du, dv = U[r, 0], U[r, 1]
        j = math.floor(u)
        i = math.floor(v)
        limit = best[r] / h
        sj = 1 if du > 0.0 else -1
        si = 1 if dv > 0.0 else -1
        if du != 0.0:
            tj = ((j + (1 if du > 0.0 else 0)) - u) / du
            dtj = abs(1.0 / du)
        else:
            tj = np.inf
            dtj = np.inf
        if dv != 0.0:
            ti = ((i + (1 if dv > 0.0 else 0)) - v) / dv
            dti = abs(1.0 / dv)
        else:
            ti = np.inf
            dti = np.inf
        t = 0.0
        while t < limit:
            if i < 0 or i >= rows or j < 0 or j >= cols or not free[i, j]:
                best[r] = min(best[r], max(t, 0.0) * h)
                break
            if tj < ti:
                t = tj
                tj += dtj
                j += sj
            else:
                t = ti
                ti += dti
                i += si


@_jit
def cast_all(O, D, room_kind, room_lo, room_hi, room_c, room_r, C, R, LO, HI, A, E, Q,
             has_grid, free, x0, y0, h, max_range):  # fmt: skip
    """Every reading from origins ``O`` (n, d) along ``D`` (k, d) in one call: the room
    (``room_kind`` 0 box or rectangle, 1 ball or disc, else none here), balls, boxes,
    polygon edges, cylinders and the grid; returns (n·k,) readings, origin-major."""
    n, d = O.shape
    k = D.shape[0]
    P = np.empty((n * k, d))
    U = np.empty((n * k, d))
    for i in range(n):
        for j in range(k):
            for a in range(d):
                P[i * k + j, a] = O[i, a]
                U[i * k + j, a] = D[j, a]
    best = np.full(n * k, max_range)
    if room_kind == 0:
        room_box_exit(P, U, room_lo, room_hi, best)
    elif room_kind == 1:
        room_ball_exit(P, U, room_c, room_r, best)
    if R.shape[0]:
        balls(P, U, C, R, best)
    if LO.shape[0]:
        boxes(P, U, LO, HI, best)
    if A.shape[0]:
        edges(P, U, A, E, best)
    if Q.shape[0]:
        cylinders(P, U, Q, best)
    if has_grid:
        grid(P, U, free, x0, y0, h, best)
    return best
