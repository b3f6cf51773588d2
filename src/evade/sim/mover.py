"""Moves that never leave the free space: cut at the first wall, then slid along it."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ..core.compiled import HAVE_NUMBA, kernels
from ..core.errors import EvadeError
from ..geometry import World

__all__ = ["Mover", "dot_form"]

# moves stay this far (times the room size) inside the free space
_MARGIN = 1e-7
# bisection steps when a move is cut at a wall
_BISECT = 48
# the fast path samples moves of up to this many spacings (longer ones take the array code)
_MAX_SAMPLES = 2.0**20
# no move is checked at more samples than this (a longer one is refused)
_MAX_CHECKED = 2.0**22


class Mover:
    """Moves that never leave the free space: cut at the first wall, slide along it.

    Parameters
    ----------
    world : World

    Notes
    -----
    For a planar :class:`~evade.World` of the built-in shapes (its ``signed_distance`` and
    ``normal`` not overridden, nor :meth:`phi`) the moves take a fast path that gives the
    very same positions as the plain array code, to the bit (zeros' signs included).

    With Numba (the ``fast`` extra) every move is one compiled call
    (:mod:`evade.sim.slidekernel`): the samples of all moves, then, for a move that comes
    near a wall, the push-in, the cut by bisection, the slides and the cap on their length,
    on the world's compiled signed distance and normal (:mod:`evade.geometry.sdfkernel`, the
    formulas of the shapes' NumPy code). The one operation whose rounding depends on the
    library, the dot product of two 2-vectors that ``np.linalg.norm`` and ``@`` hand to BLAS,
    is rounded as NumPy rounds it (a plain or a fused sum of the products, found once per
    process: :func:`dot_form`); where it is neither, and without Numba, a move cut at a
    wall is traced in Python instead, one point at a time, with the scalar
    ``World._phi1`` and ``World._normal1`` and NumPy's dot products, after one threshold
    test of all samples that looks only at obstacles near them (``World._exceeds``).

    The attribute ``compiled`` (False: the Python trace) and ``fast`` (False: the plain
    array code, the reference the tests compare both with) choose the path. 3-D worlds take
    the plain array code.
    """

    def __init__(self, world: World):
        self.world = world
        self.spacing = 0.45 * float(world.feature_size)
        self.margin = _MARGIN * float(world.size)
        cls = type(world)
        self.fast = bool(
            isinstance(world, World)
            and cls.signed_distance is World.signed_distance
            and cls.normal is World.normal
            and type(self).phi is Mover.phi
            and world.dim == 2
            and world._fast_ok
        )
        self._table = world._sdf_table if self.fast else None
        self.compiled = bool(HAVE_NUMBA and self._table is not None and dot_form() >= 0)

    def phi(self, X: np.ndarray) -> np.ndarray:
        return self.world.signed_distance(X)

    def move(self, X: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Move every row of ``X`` by the row of ``D``; returns the new positions.

        Raises
        ------
        EvadeError
            For a non-finite move, or one of more than ``2**22`` wall-check samples (far
            longer than the room: validated scenarios keep every step within it).
        """
        if self.fast:
            return self._move_fast(X, D)
        return self._move_reference(X, D)

    def _move_reference(self, X: np.ndarray, D: np.ndarray) -> np.ndarray:
        """The plain array code of :meth:`move` (what the fast path must reproduce)."""
        X = np.array(X, dtype=float)
        out = X + D
        lengths = np.linalg.norm(D, axis=1)
        longest = float(lengths.max()) if lengths.size else 0.0
        if not longest / self.spacing <= _MAX_CHECKED:  # also NaN and infinity
            raise EvadeError(
                f"sim.dt: a move of length {longest:.3g} in a room of size "
                f"{float(self.world.size):g} (a speed × sim.dt far longer than the room; "
                "see docs/bounds.md)"
            )
        m = np.maximum(1, np.ceil(lengths / self.spacing).astype(int))
        # fast path: one batched look at all samples of all moves
        mmax = int(m.max())
        t = np.arange(1, mmax + 1) / mmax  # common samples (at least as fine as each m)
        S = X[:, None, :] + t[None, :, None] * D[:, None, :]
        bad = (self.phi(S.reshape(-1, X.shape[1])).reshape(len(X), mmax) > -self.margin).any(
            axis=1
        )
        bad |= self.phi(X) > -self.margin
        for i in np.flatnonzero(bad):
            out[i] = self._move_one(X[i], D[i])
        return out

    def _move_one(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        x0 = x
        if self.phi(x)[0] > -self.margin:
            x = self._push_in(x)
        x1, rest = self._advance(x, d)
        for _ in range(3):  # slide along the wall (a few times, for corners)
            if np.linalg.norm(rest) <= self.margin:
                break
            left = np.linalg.norm(rest)  # what is left of the move
            n = self.world.normal(x1)[0]
            rn = float(rest @ n)
            if rn > 0.0:
                rest = rest - rn * n
            if np.linalg.norm(rest) <= self.margin:
                break
            target = x1 + rest
            over = float(self.phi(target)[0]) + 2.0 * self.margin
            if 0.0 < over <= np.linalg.norm(rest):
                # a concave wall (a round room): bring the target back to the wall's level
                target = self._push_in(target)
            step = target - x1
            size = np.linalg.norm(step)
            if size > left:
                # never farther than the move has left (a target pushed off a corner can
                # land far along another wall)
                step = step * (left / size)
            x1, rest = self._advance(x1, step)
        return self._within_reach(x0, x1, d)

    def _within_reach(self, x0: np.ndarray, x1: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``x1``, or where the push-ins off the walls took it farther from ``x0`` than the
        move's length, the point that far along the way from ``x0`` to it (if that is as
        far from the walls as a move ends; a push adds a few margins at most)."""
        s = x1 - x0
        size, length = float(np.linalg.norm(s)), float(np.linalg.norm(d))
        if size > length:
            q = x0 + s * (length / size)
            if self.phi(q)[0] <= -self.margin:
                return q
        return x1

    def _advance(self, x: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Move from ``x`` by ``d`` up to the first wall; returns (end, displacement left)."""
        length = float(np.linalg.norm(d))
        if length <= 0.0:
            return x, np.zeros_like(x)
        m = max(1, math.ceil(length / self.spacing))
        t = np.arange(1, m + 1) / m
        bad = self.phi(x[None, :] + t[:, None] * d[None, :]) > -self.margin
        if not np.any(bad):
            return x + d, np.zeros_like(x)
        j = int(np.argmax(bad))
        lo = 0.0 if j == 0 else float(t[j - 1])
        hi = float(t[j])
        for _ in range(_BISECT):
            if (hi - lo) * length <= 0.05 * self.margin:
                break
            mid = 0.5 * (lo + hi)
            if self.phi(x + mid * d)[0] > -self.margin:
                hi = mid
            else:
                lo = mid
        end = x + lo * d
        if self.phi(end)[0] > -2.0 * self.margin:
            end = self._push_in(end)
        return end, (1.0 - lo) * d

    def _push_in(self, p: np.ndarray) -> np.ndarray:
        """Nudge ``p`` along the inward normal to ``φ = −2·margin`` (if that helps)."""
        p = np.array(p, dtype=float)
        for _ in range(3):
            f = float(self.phi(p)[0])
            if f <= -2.0 * self.margin:
                break
            q = p - (f + 2.5 * self.margin) * self.world.normal(p)[0]
            if float(self.phi(q)[0]) >= f:
                break
            p = q
        return p

    # -- the fast path (the same positions, to the bit) ------------------------------------

    def _move_fast(self, X, D) -> np.ndarray:
        X = np.array(X, dtype=float)
        D = np.asarray(D, dtype=float)
        if X.ndim != 2 or X.shape[1] != 2 or D.shape != X.shape:
            return self._move_reference(X, D)
        if self.compiled:
            out = np.empty_like(X)
            move = kernels("evade.sim.slidekernel").move
            D = np.ascontiguousarray(D)
            args = (self.spacing, self.margin, self._table, _FORM[0])
            if move(X, D, out, *args):
                return out
        out = X + D
        n = len(X)
        # the longest move, by np.linalg.norm's formula (the root of the largest sum of
        # squares is the largest root); raises on no rows, as before
        lmax = math.sqrt(np.add.reduce(D * D, axis=1).max())
        if not lmax / self.spacing < _MAX_SAMPLES:  # also NaN and infinity
            return self._move_reference(X, D)
        # max over rows of max(1, ceil(length / spacing)): ceil and the division are monotone
        mmax = max(1, math.ceil(lmax / self.spacing))
        if mmax == 1:
            S = out  # X + (1/1)·D is X + D
        else:
            t = np.arange(1, mmax + 1) / mmax
            S = (X[:, None, :] + t[None, :, None] * D[:, None, :]).reshape(-1, 2)
        allS = np.concatenate((S, X))
        if self.world.surely_free(allS, -self.margin):
            return out  # no sample near a wall: every move is X + D, as below
        hit = self.world._exceeds(allS, -self.margin)
        k = n * mmax
        bad = hit[k:] | (hit[:k] if mmax == 1 else hit[:k].reshape(n, mmax).any(axis=1))
        if bad.any():
            for i in np.flatnonzero(bad):
                out[i] = self._move_one_fast(X[i], D[i])
        return out

    def _move_one_fast(self, x: np.ndarray, d: np.ndarray) -> tuple[float, float]:
        """:meth:`_move_one` on floats: the same end point, to the bit."""
        world, margin = self.world, self.margin
        px, py = float(x[0]), float(x[1])
        x0, y0 = px, py
        if world._phi1(px, py) > -margin:
            px, py = self._push_in_fast(px, py)
        px, py, rest = self._advance_fast(px, py, d)
        for _ in range(3):  # slide along the wall (a few times, for corners)
            if rest is None or _norm(rest) <= margin:
                break
            left = _norm(rest)  # what is left of the move
            n = np.array(world._normal1(px, py))
            rn = float(rest @ n)
            if rn > 0.0:
                rest = rest - rn * n
            size = _norm(rest)
            if size <= margin:
                break
            r0, r1 = float(rest[0]), float(rest[1])
            tx, ty = px + r0, py + r1
            over = world._phi1(tx, ty) + 2.0 * margin
            if 0.0 < over <= size:
                # a concave wall (a round room): bring the target back to the wall's level
                tx, ty = self._push_in_fast(tx, ty)
            step = np.array([tx - px, ty - py])
            length = _norm(step)
            if length > left:
                step = step * (left / length)  # never farther than the move has left
            px, py, rest = self._advance_fast(px, py, step)
        # as _within_reach: never farther from the start than the move's length
        s = np.array([px - x0, py - y0])
        size, length = _norm(s), _norm(d)
        if size > length:
            q = s * (length / size)
            qx, qy = x0 + float(q[0]), y0 + float(q[1])
            if world._phi1(qx, qy) <= -margin:
                return qx, qy
        return px, py

    def _advance_fast(self, px: float, py: float, d: np.ndarray):
        """:meth:`_advance` on floats: (end x, end y, displacement left or None for zero)."""
        phi, margin = self.world._phi1, self.margin
        length = _norm(d)
        if length <= 0.0:
            return px, py, None
        dx, dy = float(d[0]), float(d[1])
        m = max(1, math.ceil(length / self.spacing))
        # the samples j/m (j = 1..m), as np.arange(1, m + 1) / m gives them
        j = next(
            (j for j in range(1, m + 1) if phi(px + j / m * dx, py + j / m * dy) > -margin), 0
        )
        if j == 0:
            return px + dx, py + dy, None
        lo = 0.0 if j == 1 else (j - 1) / m
        hi = j / m
        for _ in range(_BISECT):
            if (hi - lo) * length <= 0.05 * margin:
                break
            mid = 0.5 * (lo + hi)
            if phi(px + mid * dx, py + mid * dy) > -margin:
                hi = mid
            else:
                lo = mid
        ex, ey = px + lo * dx, py + lo * dy
        if phi(ex, ey) > -2.0 * margin:
            ex, ey = self._push_in_fast(ex, ey)
        return ex, ey, (1.0 - lo) * d

    def _push_in_fast(self, px: float, py: float) -> tuple[float, float]:
        """:meth:`_push_in` on floats."""
        world, margin = self.world, self.margin
        for _ in range(3):
            f = world._phi1(px, py)
            if f <= -2.0 * margin:
                break
            nx, ny = world._normal1(px, py)
            s = f + 2.5 * margin
            qx, qy = px - s * nx, py - s * ny
            if world._phi1(qx, qy) >= f:
                break
            px, py = qx, qy
        return px, py


def _norm(v: np.ndarray) -> float:
    """``float(np.linalg.norm(v))`` of a 1-D float array, by NumPy's own formula: the square
    root of ``v.dot(v)`` (the dot product may be fused, so it is not ``v0² + v1²``)."""
    v = v.ravel(order="K")
    return math.sqrt(v.dot(v))


# 2-vector pairs whose dot product rounds three ways (the products summed, the second fused
# into the sum, the first): NumPy's answer says which its BLAS does; and vectors whose norm
# tells the plain sum from a fused one
_DOT_PROBES = (
    ((-0.23342252376577002, -0.255790031399391), (0.9620005318430944, -1.1814468079562157)),
    ((1.1888306785373703, -1.014468137602427), (0.6666833259020761, 0.7952990996016167)),
    ((-0.339531008698164, -0.350530218612727), (-0.3294499574610804, 0.28390511348310316)),
)
_NORM_PROBES = ((0.7487457707345911, 1.6347830429585775),)
# the form found, once per process (None: not yet probed)
_FORM: list = [None]


def _dot_candidates(a, b) -> tuple[float, float, float]:
    """``a·b`` of two 2-vectors rounded as ``a0·b0 + a1·b1``, with the second product fused
    into the sum (``fma(a1, b1, a0·b0)``), and with the first: exact sums, rounded once."""
    p0, p1 = a[0] * b[0], a[1] * b[1]
    return (
        p0 + p1,
        float(Fraction(p0) + Fraction(a[1]) * Fraction(b[1])),
        float(Fraction(p1) + Fraction(a[0]) * Fraction(b[0])),
    )


def dot_form() -> int:
    """How NumPy rounds the dot product of two 2-vectors (``a @ b``, ``a.dot(b)`` and
    ``np.linalg.norm``, which BLAS computes): 0 the plain sum of the products, 1 the second
    product fused into the sum, 2 the first; −1 none of these (the compiled mover is then
    not used). Found once per process, on probe vectors that tell the forms apart."""
    if _FORM[0] is None:
        forms = {0, 1, 2}
        for a, b in _DOT_PROBES:
            u, v = np.array(a), np.array(b)
            c = _dot_candidates(a, b)
            got = (float(u @ v), float(u.dot(v)), float(np.dot(u, v)))
            forms &= {f for f in range(3) if all(g == c[f] for g in got)}
        for a in _NORM_PROBES:
            c = _dot_candidates(a, a)
            got = float(np.linalg.norm(np.array(a)))
            forms &= {f for f in range(3) if math.sqrt(c[f]) == got}
        _FORM[0] = forms.pop() if len(forms) == 1 else -1
    return _FORM[0]
