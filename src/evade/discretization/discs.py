"""Moving discs (2-D) and balls (3-D) of one boundary kind, as level sets."""

from __future__ import annotations

import numpy as np

from ..core.errors import EvadeError

__all__ = ["Balls", "Discs", "min_distance"]


class Discs:
    """Moving discs of one boundary kind: centres (k, d) and a radius, common or one per disc.

    ``radius`` is a number (every disc that size, as before per-disc radii existed) or an
    array of k radii. :attr:`radius` is then the largest, :attr:`radii` always the k radii
    and :attr:`uniform` says whether they are one common value. ``dim`` is the dimension of
    the centres (2: discs, 3: balls).
    """

    def __init__(self, centres, radius, name: str, dim: int = 2):
        self.dim = int(dim)
        self.centres = np.asarray(centres, dtype=float).reshape(-1, self.dim)
        r = np.asarray(radius, dtype=float)
        self.uniform = r.ndim == 0
        if self.uniform:
            self.radius = float(r)
            self.radii = np.full(len(self.centres), self.radius)
        else:
            self.radii = r.reshape(-1).copy()
            if len(self.radii) != len(self.centres):
                raise EvadeError(f"{name}: {len(self.radii)} radii for {len(self.centres)} discs")
            self.radius = float(self.radii.max()) if len(self.radii) else 0.0
        self.name = name
        # distances as the fields have always computed them: hypot in 2-D, the norm of the
        # difference otherwise
        distances, phi_grid = _BY_DIM.get(self.dim, _BY_DIM[3])
        self._distances = distances.__get__(self)
        self._phi_grid = phi_grid.__get__(self)

    def _hypot(self, P: np.ndarray) -> np.ndarray:
        return np.hypot(
            P[:, None, 0] - self.centres[None, :, 0], P[:, None, 1] - self.centres[None, :, 1]
        )

    def _norm(self, P: np.ndarray) -> np.ndarray:
        return np.linalg.norm(P[:, None, :] - self.centres[None, :, :], axis=2)

    def phi(self, P: np.ndarray) -> np.ndarray:
        """Level set of the discs' outside: positive inside a disc, shape (n,)."""
        if len(self.centres) == 0:
            return np.full(len(P), -np.inf)
        d = self._distances(P)
        if self.uniform:
            return self.radius - d.min(axis=1)
        return (self.radii[None, :] - d).max(axis=1)

    def phi_grid(self, *axes: np.ndarray) -> np.ndarray:
        """The same level set on coordinate arrays ``X``, ``Y`` (, ``Z``) (any shape, the
        result's)."""
        return self._phi_grid(*axes)

    def _phi_grid_points(self, *axes: np.ndarray) -> np.ndarray:
        P = np.stack([np.ravel(a) for a in axes], axis=1)
        return self.phi(P).reshape(np.shape(axes[0]))

    def _phi_grid_plane(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        if self.uniform:
            return self.radius - min_distance(X, Y, self.centres)
        out = np.full(X.shape, -np.inf)
        for (cx, cy), r in zip(self.centres, self.radii, strict=True):
            out = np.maximum(out, r - np.hypot(X - cx, Y - cy))
        return out


# the distances and the grid level set per dimension (hypot and the per-disc loop in the
# plane, the norm of the difference otherwise)
_BY_DIM = {2: (Discs._hypot, Discs._phi_grid_plane), 3: (Discs._norm, Discs._phi_grid_points)}


class Balls(Discs):
    """Pursuer balls: centres (k, 3) and a common radius (3-D :class:`Discs`)."""

    def __init__(self, centres, radius: float):
        super().__init__(centres, float(radius), "pursuers", dim=3)


def min_distance(X: np.ndarray, Y: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """The distance from each point ``(X, Y)`` to the nearest of the planar ``centres``."""
    d = np.full(X.shape, np.inf)
    for cx, cy in centres:
        d = np.minimum(d, np.hypot(X - cx, Y - cy))
    return d
