"""The mover's planar moves compiled (Numba, the ``fast`` extra): every agent's move, cut at
the first wall and slid along it, in one call. Imported only when Numba is installed.

The same steps as :meth:`evade.sim.mover.Mover._move_reference` and its helpers, with the
world's compiled signed distance and normal (:mod:`evade.geometry.sdfkernel`), so that the
end points are the reference's to the bit. The one operation whose rounding depends on the
library is the dot product of two 2-vectors (``np.linalg.norm`` of a vector, ``a @ b``), which
NumPy hands to BLAS: ``form`` says how it rounds (the mover finds it out once, see
:func:`evade.sim.mover.dot_form`): 0 as ``a0·b0 + a1·b1``, 1 with the second product fused
into the sum, 2 with the first.
"""

from __future__ import annotations

import math

import numba as nb
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from ..geometry.sdfkernel import normal, phi

_jit = nb.njit(cache=True, nogil=True)

# the common samples of all moves go up to this many (a longer move takes the Python path)
_MAX_SAMPLES = 2.0**20
# bisection steps when a move is cut at a wall
_BISECT = 48


@intrinsic
def _fma(typingctx, a, b, c):
    """``a·b + c`` rounded once (LLVM's ``llvm.fma``: the instruction, or the C library's)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        f64 = ir.DoubleType()
        fnty = ir.FunctionType(f64, [f64, f64, f64])
        fn = builder.module.declare_intrinsic("llvm.fma", [f64], fnty)
        return builder.call(fn, args)

    return sig, codegen


@_jit
def fma(a, b, c):
    """``a·b + c`` with one rounding."""
    return _fma(a, b, c)


@_jit
def _dot(a0, a1, b0, b1, form):
    """The dot product of two 2-vectors, rounded as NumPy's (see the module notes)."""
    if form == 1:
        return _fma(a1, b1, a0 * b0)
    if form == 2:
        return _fma(a0, b0, a1 * b1)
    return a0 * b0 + a1 * b1


@_jit
def _push_in(px, py, margin, W):
    """``Mover._push_in``: nudge along the inward normal to ``φ = −2·margin`` (if that helps)."""
    for _ in range(3):
        f = phi(px, py, W)
        if f <= -2.0 * margin:
            break
        nx, ny = normal(px, py, W)
        s = f + 2.5 * margin
        qx = px - s * nx
        qy = py - s * ny
        if phi(qx, qy, W) >= f:
            break
        px, py = qx, qy
    return px, py


@_jit
def _advance(px, py, dx, dy, spacing, margin, W, form):
    """``Mover._advance``: (end x, end y, displacement left x, y) of a move up to the first
    wall."""
    length = math.sqrt(_dot(dx, dy, dx, dy, form))
    if length <= 0.0:
        return px, py, 0.0, 0.0
    m = max(1, math.ceil(length / spacing))
    j = 0
    for k in range(1, m + 1):
        t = k / m
        if phi(px + t * dx, py + t * dy, W) > -margin:
            j = k
            break
    if j == 0:
        return px + dx, py + dy, 0.0, 0.0
    lo = 0.0 if j == 1 else (j - 1) / m
    hi = j / m
    for _ in range(_BISECT):
        if (hi - lo) * length <= 0.05 * margin:
            break
        mid = 0.5 * (lo + hi)
        if phi(px + mid * dx, py + mid * dy, W) > -margin:
            hi = mid
        else:
            lo = mid
    ex = px + lo * dx
    ey = py + lo * dy
    if phi(ex, ey, W) > -2.0 * margin:
        ex, ey = _push_in(ex, ey, margin, W)
    return ex, ey, (1.0 - lo) * dx, (1.0 - lo) * dy


@_jit
def move_one(px, py, dx, dy, spacing, margin, W, form):
    """``Mover._move_one``: the end point of the move ``(dx, dy)`` from ``(px, py)``."""
    x0, y0 = px, py
    if phi(px, py, W) > -margin:
        px, py = _push_in(px, py, margin, W)
    px, py, rx, ry = _advance(px, py, dx, dy, spacing, margin, W, form)
    for _ in range(3):  # slide along the wall (a few times, for corners)
        left = math.sqrt(_dot(rx, ry, rx, ry, form))  # what is left of the move
        if left <= margin:
            break
        nx, ny = normal(px, py, W)
        rn = _dot(rx, ry, nx, ny, form)
        if rn > 0.0:
            rx = rx - rn * nx
            ry = ry - rn * ny
        size = math.sqrt(_dot(rx, ry, rx, ry, form))
        if size <= margin:
            break
        tx = px + rx
        ty = py + ry
        over = phi(tx, ty, W) + 2.0 * margin
        if 0.0 < over <= size:
            # a concave wall (a round room): bring the target back to the wall's level
            tx, ty = _push_in(tx, ty, margin, W)
        sx = tx - px
        sy = ty - py
        length = math.sqrt(_dot(sx, sy, sx, sy, form))
        if length > left:
            # never farther than the move has left
            f = left / length
            sx = sx * f
            sy = sy * f
        px, py, rx, ry = _advance(px, py, sx, sy, spacing, margin, W, form)
    # ``Mover._within_reach``: never farther from the start than the move's length
    sx = px - x0
    sy = py - y0
    size = math.sqrt(_dot(sx, sy, sx, sy, form))
    length = math.sqrt(_dot(dx, dy, dx, dy, form))
    if size > length:
        f = length / size
        qx = x0 + sx * f
        qy = y0 + sy * f
        if phi(qx, qy, W) <= -margin:
            return qx, qy
    return px, py


@_jit
def move(X, D, out, spacing, margin, W, form):
    """``Mover.move`` of the rows of ``X`` (n, 2) by ``D``, into ``out``; returns False
    (``out`` unset) where the Python path must answer: no rows, a coordinate that is not
    finite, or a move of ``2**20`` sample spacings or more."""
    n = X.shape[0]
    if n == 0:
        return False
    top = 0.0
    for i in range(n):
        for a in range(2):
            if not (math.isfinite(X[i, a]) and math.isfinite(D[i, a])):
                return False
        # the longest move as np.linalg.norm(D, axis=1) gives it (a sum of two squares)
        top = max(top, D[i, 0] * D[i, 0] + D[i, 1] * D[i, 1])
    lmax = math.sqrt(top)
    if not lmax / spacing < _MAX_SAMPLES:
        return False
    # the samples j/mmax common to all moves (at least as fine as each move's own)
    mmax = max(1, math.ceil(lmax / spacing))
    for i in range(n):
        px, py, dx, dy = X[i, 0], X[i, 1], D[i, 0], D[i, 1]
        bad = phi(px, py, W) > -margin
        j = 1
        while not bad and j <= mmax:
            t = j / mmax
            bad = phi(px + t * dx, py + t * dy, W) > -margin
            j += 1
        if bad:
            out[i, 0], out[i, 1] = move_one(px, py, dx, dy, spacing, margin, W, form)
        else:
            out[i, 0] = px + dx
            out[i, 1] = py + dy
    return True
