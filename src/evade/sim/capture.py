"""Capture inside a step: the closest approach on the linear relative motion."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["closest_approach"]


def closest_approach(r0: np.ndarray, r1: np.ndarray, eps: float) -> tuple[float | None, float]:
    """Capture on the linear relative motion ``r(τ) = r0 + τ (r1 − r0)``, τ ∈ [0, 1].

    Returns the first τ with ``min_i |r_i(τ)| ≤ eps`` (None if none) and the smallest
    ``|r_i(τ)|`` over the step.
    """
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
    taus = []
    for i in np.flatnonzero(hit):
        ci = c[i] - eps**2
        if ci <= 0.0:
            taus.append(0.0)
            continue
        disc = max(b[i] ** 2 - a[i] * ci, 0.0)
        taus.append(float(np.clip((-b[i] - math.sqrt(disc)) / a[i], 0.0, 1.0)))
    return min(taus), float(closest.min())
