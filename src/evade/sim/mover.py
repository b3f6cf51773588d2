"""Moves that never leave the free space: cut at the first wall, then slid along it."""

from __future__ import annotations

import math

import numpy as np

from ..core.errors import EvadeError
from ..geometry import World

__all__ = ["Mover"]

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
    For a :class:`~evade.World` of the built-in shapes (its ``signed_distance`` and
    ``normal`` not overridden, nor :meth:`phi`) the moves take a fast path that gives the
    very same positions, to the bit: one threshold test of all samples that looks only at obstacles
    near them (``World._exceeds``), and a move cut at a wall traced on floats, one point
    at a time, with the scalar ``World._phi1`` and ``World._normal1``. The vector
    operations whose rounding depends on the library (the 2-vector dot products and norms)
    are still done by NumPy on arrays. Setting the attribute ``fast`` to False keeps the
    plain array code (the reference the tests compare the fast path with).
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
        out = X + D
        if X.ndim != 2 or X.shape[1] != 2 or D.shape != X.shape:
            return self._move_reference(X, D)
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
