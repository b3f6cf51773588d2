"""Small vector helpers shared by the layers: unit vectors, the speed cap, a parabola's vertex."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TINY", "cap_speed", "parabola_offset", "unit", "wilson_interval"]

#: Lengths at or below this count as zero.
TINY = 1e-12


def unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` row-wise, zero where ``|v|`` vanishes."""
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > TINY)


def cap_speed(V, vmax: float) -> np.ndarray:
    """Rows of ``V`` scaled down to length ``vmax`` where they are longer; others unchanged.

    Examples
    --------
    >>> cap_speed(np.array([[3.0, 4.0], [0.3, 0.4]]), 1.0).round(3).tolist()
    [[0.6, 0.8], [0.3, 0.4]]
    """
    V = np.asarray(V, dtype=float)
    n = np.linalg.norm(V, axis=-1, keepdims=True)
    scale = np.divide(vmax, n, out=np.ones_like(n), where=n > vmax)
    return V * scale


def parabola_offset(lo: float, mid: float, hi: float) -> float:
    """Offset, in samples, of the vertex of the parabola through (−1, lo), (0, mid), (1, hi).

    Clipped to [−½, ½]; 0 unless the parabola opens downward and both neighbours are
    finite. Used to refine the maximum of a sampled field between grid points.

    Examples
    --------
    >>> parabola_offset(0.0, 1.0, 0.5)
    0.16666666666666666
    """
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return 0.0
    den = lo - 2.0 * mid + hi
    if not den < 0:
        return 0.0
    return float(np.clip(0.5 * (lo - hi) / den, -0.5, 0.5))


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (``z = 1.96``: 95 %).

    .. math:: \\frac{\\hat p + z^2/2n \\pm z\\sqrt{\\hat p(1-\\hat p)/n + z^2/4n^2}}{1 + z^2/n}

    Returns ``(lo, hi)`` in [0, 1]; ``(0.0, 1.0)`` when ``n == 0`` (nothing is known).

    >>> [round(v, 4) for v in wilson_interval(8, 10)]
    [0.4902, 0.9433]
    """
    k, n = int(k), int(n)
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"wilson_interval: need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)
