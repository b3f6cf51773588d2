"""The shape of a pursuer team around an evader: its spread and the widest gap it leaves.

Two numbers per instant (docs/model.md §8, "Team shape"):

* **spread**: the mean distance of the pursuers to their centroid, ``mean_i |p_i − p̄|``;
* **gap**: the apex angle of the widest empty cone at the evader,
  ``2·max_{|u|=1} min_i ∠(u, b_i)`` over the unit bearings ``b_i = (p_i − x)/|p_i − x|``.

In the plane the gap is the largest angle between consecutive bearings around the evader
(``2π/k`` for ``k`` pursuers evenly round it, near ``2π`` when the team trails in one bunch);
in space it is the full apex angle of the widest cone from the evader that holds no bearing.
It exceeds ``π`` exactly when every pursuer lies in an open half-space through the evader
(the evader is outside the team's convex hull).

The maximum is found exactly among finitely many candidate directions ``u`` (every unit
vector bounds it from one side, and an optimal one is always among them): in the plane the
bisectors of the pairs of bearings (both senses), in space also the two poles of the circle
through each triple of bearings (the centres of the spherical Voronoi vertices). In both the
antipode of each bearing and a direction perpendicular to each are added (one bearing, or
bearings all on one line). The dimension picks the candidate table (:data:`_CANDIDATES`);
the rest is shared.
"""

from __future__ import annotations

from itertools import combinations
from typing import NamedTuple

import numpy as np

__all__ = ["TeamShape", "team_shape"]

#: time steps evaluated at once (bounds the (steps, candidates, pursuers) work array)
_CHUNK = 256


class TeamShape(NamedTuple):
    """What :func:`team_shape` returns: two arrays of the leading shape of its inputs."""

    #: mean distance of the pursuers to their centroid
    spread: np.ndarray
    #: apex angle, in radians in [0, 2π], of the widest empty cone of bearings at the evader
    gap: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` scaled to unit length; NaN where a row is zero (or NaN)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, v / n, np.nan)


def _pairs(L: int) -> tuple[np.ndarray, np.ndarray]:
    ij = np.array(list(combinations(range(L), 2)), dtype=np.intp).reshape(-1, 2)
    return ij[:, 0], ij[:, 1]


def _triples(L: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ijk = np.array(list(combinations(range(L), 3)), dtype=np.intp).reshape(-1, 3)
    return ijk[:, 0], ijk[:, 1], ijk[:, 2]


def _plane_candidates(B: np.ndarray) -> list[np.ndarray]:
    """Directions, (n, C, 2), among which the widest gap of bearings ``B`` (n, L, 2) has
    its bisector: a gap between bearings ``a`` and ``b`` is bisected by ``±(a + b)/|a + b|``,
    or by a perpendicular of ``a`` when ``b = −a``, or by ``−a`` when ``a`` is alone."""
    i, j = _pairs(B.shape[1])
    mid = _unit(B[:, i] + B[:, j])
    perp = np.stack([-B[..., 1], B[..., 0]], axis=-1)
    return [mid, -mid, -B, perp, -perp]


def _space_candidates(B: np.ndarray) -> list[np.ndarray]:
    """Directions, (n, C, 3), among which the widest empty cone of bearings ``B`` (n, L, 3)
    has its axis: a pole ``±(b − a)×(c − a)`` of the circle through three bearings (equally
    far from all three), the far bisector ``−(a + b)/|a + b|`` of two, the antipode ``−a``
    of one, and a perpendicular of each bearing (the bearings all on one line)."""
    L = B.shape[1]
    i, j, k = _triples(L)
    pole = _unit(np.cross(B[:, j] - B[:, i], B[:, k] - B[:, i]))
    p, q = _pairs(L)
    far = -_unit(B[:, p] + B[:, q])
    # a perpendicular of b: b × the axis it is least along
    axis = np.eye(3)[np.argmin(np.abs(B), axis=-1)]
    perp = _unit(np.cross(B, axis))
    return [pole, -pole, far, -B, perp]


#: the candidate axes of the widest empty cone, by the dimension of the workspace
_CANDIDATES = {2: _plane_candidates, 3: _space_candidates}


def _gap(B: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The widest empty cone's apex angle for bearings ``B`` (n, L, d), unit where
    ``valid`` (n, L) and NaN elsewhere (those bearings are left out)."""
    n, _, d = B.shape
    fixed = np.zeros((n, 1, d))
    fixed[:, 0, 0] = 1.0  # one direction that is always a candidate (no bearing at all)
    U = np.concatenate([*_CANDIDATES[d](B), fixed], axis=1)  # (n, C, d)
    usable = np.isfinite(U).all(axis=-1)  # not made from a left-out bearing (or 0/0)
    U = np.where(usable[..., None], U, 0.0)
    cos = np.einsum("ncd,nld->ncl", U, np.where(valid[..., None], B, 0.0))
    cos = np.where(valid[:, None, :], cos, -1.0)  # a left-out bearing constrains nothing
    nearest = cos.max(axis=-1)  # cosine of the angle to the nearest bearing, per candidate
    s = np.clip(np.where(usable, nearest, np.inf).min(axis=-1), -1.0, 1.0)
    return 2.0 * np.arccos(s)


def team_shape(evader, pursuers) -> TeamShape:
    """The team's spread and the widest angular gap it leaves around the evader.

    Parameters
    ----------
    evader : array_like (..., d)
        The evader's position, ``d`` = 2 or 3; any leading axes (e.g. time) are kept.
    pursuers : array_like (..., L, d)
        The pursuers' positions, with the same leading axes.

    Returns
    -------
    TeamShape
        ``spread`` (...,): ``mean_i |p_i − p̄|`` with ``p̄`` the pursuers' centroid (0 for
        one pursuer). ``gap`` (...,): ``2·max_{|u|=1} min_i ∠(u, b_i)`` in radians, with
        ``b_i`` the unit bearing from the evader to pursuer ``i``: in the plane the largest
        angle between consecutive bearings, in space the apex angle of the widest cone from
        the evader with no pursuer inside. ``2π`` for one pursuer; a pursuer exactly at the
        evader has no bearing and is left out of the gap (``2π`` if no bearing is left).

    Notes
    -----
    Exact (to rounding) among the candidate directions of the module's docstring:
    ``O(L³)`` of them per instant in 3-D, ``O(L²)`` in 2-D, each checked against the
    ``L`` bearings. For bearings that all lie in one plane through a 3-D evader the gap is
    ``max(G, π)``, ``G`` that plane's gap: the direction normal to the plane is always
    ``π/2`` from every bearing.

    Examples
    --------
    >>> import numpy as np
    >>> a = 2 * np.pi * np.arange(4) / 4
    >>> ring = np.stack([3 * np.cos(a), 3 * np.sin(a)], axis=-1)  # four evenly round, radius 3
    >>> s = team_shape([0.0, 0.0], ring)
    >>> round(float(s.spread), 9), round(float(s.gap), 9) == round(np.pi / 2, 9)
    (3.0, True)
    >>> octahedron = np.vstack([np.eye(3), -np.eye(3)])
    >>> bool(np.isclose(team_shape(np.zeros(3), octahedron).gap, 2 * np.arccos(1 / np.sqrt(3))))
    True
    """
    P = np.asarray(pursuers, dtype=float)
    x = np.asarray(evader, dtype=float)
    if P.ndim < 2 or P.shape[-1] not in _CANDIDATES:
        raise ValueError(f"team_shape: pursuers must be (..., L, 2) or (..., L, 3), got {P.shape}")
    lead, (L, d) = P.shape[:-2], P.shape[-2:]
    if x.shape != (*lead, d):
        raise ValueError(f"team_shape: evader must be {(*lead, d)}, got {x.shape}")
    if L == 0:
        raise ValueError("team_shape: no pursuers")
    P = P.reshape(-1, L, d)
    x = x.reshape(-1, d)
    spread = np.linalg.norm(P - P.mean(axis=1, keepdims=True), axis=-1).mean(axis=-1)
    R = P - x[:, None, :]
    valid = np.linalg.norm(R, axis=-1) > 0
    B = _unit(R)
    gap = np.concatenate(
        [_gap(B[a : a + _CHUNK], valid[a : a + _CHUNK]) for a in range(0, len(B), _CHUNK)]
        or [np.empty(0)]
    )
    return TeamShape(spread.reshape(lead), gap.reshape(lead))
