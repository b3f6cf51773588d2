"""Capture inside a step: the closest approach on the linear relative motion."""

from __future__ import annotations

import math

import numpy as np

from ..core.compiled import HAVE_NUMBA, kernels

__all__ = ["closest_approach", "closest_approach_batch"]


def closest_approach(r0: np.ndarray, r1: np.ndarray, eps: float) -> tuple[float | None, float]:
    """Capture on the linear relative motion ``r(τ) = r0 + τ (r1 − r0)``, τ ∈ [0, 1].

    Returns the first τ with ``min_i |r_i(τ)| ≤ eps`` (None if none) and the smallest
    ``|r_i(τ)|`` over the step. In the plane, with Numba, the sums are compiled
    (:func:`.stepkernel.closest2`, the same values).
    """
    if HAVE_NUMBA and r0.ndim == 2 and r0.shape[1] == 2:
        closest2 = kernels("evade.sim.stepkernel").closest2
        r0 = np.ascontiguousarray(r0, dtype=float)
        r1 = np.ascontiguousarray(r1, dtype=float)
        abc = np.empty((len(r0), 3))
        closest = np.empty(len(r0))
        if not closest2(r0, r1, float(eps), abc, closest):
            return None, float(closest.min())
        a, b, c = abc[:, 0], abc[:, 1], abc[:, 2]
        return _first_tau(a, b, c, closest <= eps, eps), float(closest.min())
    D = r1 - r0
    a = np.einsum("ij,ij->i", D, D)
    b = np.einsum("ij,ij->i", r0, D)
    c = np.einsum("ij,ij->i", r0, r0)
    # (the methods .clip, .any and .min are what np.clip, np.any and np.min call)
    ts = np.divide(-b, a, out=np.zeros_like(a), where=a > 0).clip(0.0, 1.0)
    closest = np.sqrt(np.maximum(c + 2 * b * ts + a * ts**2, 0.0))
    hit = closest <= eps
    if not hit.any():
        return None, float(closest.min())
    return _first_tau(a, b, c, hit, eps), float(closest.min())


def _first_tau(a, b, c, hit, eps: float) -> float:
    """The first τ at which one of the ``hit`` pursuers is within ``eps``."""
    taus = []
    for i in np.flatnonzero(hit):
        ci = c[i] - eps**2
        if ci <= 0.0:
            taus.append(0.0)
            continue
        disc = max(b[i] ** 2 - a[i] * ci, 0.0)
        taus.append(float(np.clip((-b[i] - math.sqrt(disc)) / a[i], 0.0, 1.0)))
    return min(taus)


def closest_approach_batch(
    R0: np.ndarray, R1: np.ndarray, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`closest_approach` for a batch of episodes, ``R0``, ``R1`` of shape (B, L, d).

    Returns the first τ of each episode (NaN where none) and its smallest distance, (B,)
    each: the values :func:`closest_approach` gives episode by episode.
    """
    D = R1 - R0
    a = np.einsum("bij,bij->bi", D, D)
    b = np.einsum("bij,bij->bi", R0, D)
    c = np.einsum("bij,bij->bi", R0, R0)
    ts = np.divide(-b, a, out=np.zeros_like(a), where=a > 0).clip(0.0, 1.0)
    closest = np.sqrt(np.maximum(c + 2 * b * ts + a * ts**2, 0.0))
    hit = closest <= eps
    tau = np.full(len(R0), np.nan)
    for e in np.flatnonzero(hit.any(axis=1)):
        tau[e] = _first_tau(a[e], b[e], c[e], hit[e], eps)
    return tau, closest.min(axis=1)
