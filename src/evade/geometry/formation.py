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

How each is found (exact to rounding; the dimension picks the function, :data:`_GAPS`):

* in the plane, by sorting the bearings' angles: the largest difference of consecutive ones,
  the wrap-around included;
* in space, among finitely many candidate axes ``u``, each of which bounds the maximum from
  below and one of which attains it: at an optimum the nearest bearings are equally far from
  ``u`` and surround it, so ``u`` is a pole ``±(b − a)×(c − a)`` of the circle through three
  bearings (a vertex of their spherical Voronoi diagram), the far bisector ``−(a + b)`` of
  two, or the antipode ``−a`` of one; a perpendicular of each bearing covers bearings all on
  one line. The empty cap's rim lies in a plane with every bearing on one side, so only the
  faces of the bearings' convex hull need trying: up to :data:`_ALL_TRIPLES` pursuers every
  triple and pair is tried (one vectorised pass over time), above that the triangles and
  edges of the hull (SciPy's Qhull, ``QJ``) at each instant.
"""

from __future__ import annotations

from itertools import combinations
from typing import NamedTuple

import numpy as np

__all__ = ["TeamShape", "team_shape"]

#: up to this many pursuers the 3-D gap tries every triple of bearings (vectorised over
#: time); above it, the faces of their convex hull at each instant
_ALL_TRIPLES = 12
#: about this many (step, candidate, pursuer) cosines are held at once
_WORK = 1 << 18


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


def _space_candidates(B: np.ndarray) -> list[np.ndarray]:
    """Every candidate axis, (n, C, 3), of the widest empty cone of bearings ``B`` (n, L, 3):
    the poles ``±(b − a)×(c − a)`` of the circle through each triple, the far bisector
    ``−(a + b)/|a + b|`` of each pair, the antipode ``−a`` of each bearing and a
    perpendicular of each (the bearings all on one line)."""
    L = B.shape[1]
    i, j, k = _triples(L)
    pole = _unit(np.cross(B[:, j] - B[:, i], B[:, k] - B[:, i]))
    p, q = _pairs(L)
    far = -_unit(B[:, p] + B[:, q])
    # a perpendicular of b: b × the axis it is least along
    axis = np.eye(3)[np.argmin(np.abs(np.nan_to_num(B)), axis=-1)]
    perp = _unit(np.cross(B, axis))
    return [pole, -pole, far, -B, perp]


def _hull_candidates(B: np.ndarray) -> np.ndarray:
    """The candidate axes, (C, 3), of the widest empty cone of the distinct unit bearings
    ``B`` (m, 3): only the triangles, edges and vertices of their convex hull (its faces
    are the only sets of bearings an empty cap's rim can pass through alone); every triple
    and pair when Qhull cannot build the hull (fewer than four bearings, or all on a line)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        tri = ConvexHull(B, qhull_options="QJ").simplices
    except (QhullError, ValueError):
        return np.concatenate(_space_candidates(B[None]), axis=1)[0]
    a, b, c = B[tri[:, 0]], B[tri[:, 1]], B[tri[:, 2]]
    pole = _unit(np.cross(b - a, c - a))
    edges = np.unique(np.sort(tri[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    far = -_unit(B[edges[:, 0]] + B[edges[:, 1]])
    return np.concatenate([pole, -pole, far, -B])


def _cone(U: np.ndarray, B: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``2·arccos(min_u max_i u·b_i)`` over the candidate axes ``U`` (n, C, d) and the
    bearings ``B`` (n, L, d) where ``valid`` (n, L): the widest empty cone among the
    candidates. A candidate made from a left-out bearing (NaN) is skipped; with no bearing,
    every direction is free (``2π``)."""
    n, _, d = B.shape
    fixed = np.zeros((n, 1, d))
    fixed[:, 0, 0] = 1.0  # one direction that is always a candidate (no bearing at all)
    U = np.concatenate([U, fixed], axis=1)
    usable = np.isfinite(U).all(axis=-1)
    U = np.where(usable[..., None], U, 0.0)
    cos = np.einsum("ncd,nld->ncl", U, np.where(valid[..., None], B, 0.0))
    cos = np.where(valid[:, None, :], cos, -1.0)  # a left-out bearing constrains nothing
    nearest = cos.max(axis=-1)  # cosine of the angle to the nearest bearing, per candidate
    s = np.clip(np.where(usable, nearest, np.inf).min(axis=-1), -1.0, 1.0)
    return 2.0 * np.arccos(s)


def _space_gap(B: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The widest empty cone's apex angle, (n,), for bearings ``B`` (n, L, 3), unit where
    ``valid`` (n, L) and NaN elsewhere (left out)."""
    n, L, _ = B.shape
    if L <= _ALL_TRIPLES:
        candidates = 2 * len(_triples(L)[0]) + len(_pairs(L)[0]) + 2 * L
        step = max(1, _WORK // (candidates * L))
        parts = []
        for a in range(0, n, step):
            Bs, vs = B[a : a + step], valid[a : a + step]
            parts.append(_cone(np.concatenate(_space_candidates(Bs), axis=1), Bs, vs))
        return np.concatenate(parts) if parts else np.empty(0)
    out = np.full(n, 2 * np.pi)  # no bearing left: every direction is free
    for t in range(n):
        Bt = np.unique(B[t][valid[t]], axis=0)
        if len(Bt):
            out[t] = _cone(_hull_candidates(Bt)[None], Bt[None], np.ones((1, len(Bt)), bool))[0]
    return out


def _plane_gap(B: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The largest angle between consecutive bearings, (n,), for bearings ``B`` (n, L, 2)
    unit where ``valid`` (n, L): their angles sorted, the wrap-around difference included. A
    left-out bearing takes the angle of a kept one (a repeated angle changes no gap)."""
    theta = np.arctan2(B[..., 1], B[..., 0])
    first = np.argmax(valid, axis=1)  # a kept bearing of each row (row 0 when none is)
    theta = np.where(valid, theta, np.take_along_axis(theta, first[:, None], axis=1))
    theta = np.sort(theta, axis=1)
    wrap = theta[:, :1] + 2 * np.pi - theta[:, -1:]
    gap = np.concatenate([np.diff(theta, axis=1), wrap], axis=1).max(axis=1)
    return np.where(valid.any(axis=1), gap, 2 * np.pi)


#: the gap's computation, by the dimension of the workspace
_GAPS = {2: _plane_gap, 3: _space_gap}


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
    Exact to rounding (the module's docstring says how). In the plane ``O(L log L)`` per
    instant; in space ``O(L⁴)`` up to 12 pursuers (every triple of bearings, checked against
    every bearing, vectorised over time) and ``O(L²)`` above (the faces of the bearings'
    convex hull at each instant). For bearings that all lie in one plane through a 3-D
    evader the gap is ``max(G, π)``, ``G`` that plane's gap: the direction normal to the
    plane is always ``π/2`` from every bearing.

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
    if P.ndim < 2 or P.shape[-1] not in _GAPS:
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
    gap = _GAPS[d](B, valid)
    return TeamShape(spread.reshape(lead), gap.reshape(lead))
