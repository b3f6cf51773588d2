"""Moves that never leave the free space: cut at the first wall, then slid along it."""

from __future__ import annotations

import math

import numpy as np

from ..geometry import World

__all__ = ["Mover"]

# moves stay this far (times the room size) inside the free space
_MARGIN = 1e-7
# bisection steps when a move is cut at a wall
_BISECT = 48


class Mover:
    """Moves that never leave the free space: cut at the first wall, slide along it."""

    def __init__(self, world: World):
        self.world = world
        self.spacing = 0.45 * float(world.feature_size)
        self.margin = _MARGIN * float(world.size)

    def phi(self, X: np.ndarray) -> np.ndarray:
        return self.world.signed_distance(X)

    def move(self, X: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Move every row of ``X`` by the row of ``D``; returns the new positions."""
        X = np.array(X, dtype=float)
        out = X + D
        lengths = np.linalg.norm(D, axis=1)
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
            x1, rest = self._advance(x1, target - x1)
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
