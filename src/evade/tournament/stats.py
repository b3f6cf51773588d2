"""Statistics of a tournament: capture rates with Wilson intervals, Kaplan–Meier survival.

An episode either ends in capture at ``capture_time`` (an *event*) or runs to its end uncaught
(*right-censored* at its duration). :func:`kaplan_meier` estimates the survival function
``S(t) = P(not caught by t)`` with SciPy (``scipy.stats.ecdf`` on ``CensoredData``);
:func:`kaplan_meier_reference` is a plain product-limit implementation that the tests hold
SciPy's against.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..core.numeric import wilson_interval

__all__ = [
    "Survival",
    "kaplan_meier",
    "kaplan_meier_reference",
    "median_survival",
    "wilson_interval",
]


@dataclass(frozen=True)
class Survival:
    """A Kaplan–Meier estimate: ``S(t) = survival[i]`` for ``times[i] <= t < times[i+1]``.

    ``times`` are the distinct times at which something happened (captures and censorings);
    ``S = 1`` before the first of them.
    """

    times: np.ndarray
    survival: np.ndarray
    n: int
    events: int

    def at(self, t) -> np.ndarray | float:
        """S(t) (right-continuous step function)."""
        t_arr = np.asarray(t, dtype=float)
        if len(self.times) == 0:
            out = np.ones_like(t_arr)
        else:
            idx = np.searchsorted(self.times, t_arr, side="right") - 1
            out = np.where(idx >= 0, self.survival[np.maximum(idx, 0)], 1.0)
        return float(out) if out.ndim == 0 else out

    @property
    def median(self) -> float | None:
        """The first time with ``S(t) <= 0.5``; None if S never falls that low."""
        return median_survival(self)


def _check(durations, observed) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(durations, dtype=float).reshape(-1)
    e = np.asarray(observed, dtype=bool).reshape(-1)
    if d.shape != e.shape:
        raise ValueError(
            f"kaplan_meier: {d.size} durations but {e.size} observed flags (need one each)"
        )
    if d.size and (not np.all(np.isfinite(d)) or np.any(d < 0)):
        raise ValueError("kaplan_meier: durations must be finite and >= 0")
    return d, e


def kaplan_meier(durations: Sequence[float], observed: Sequence[bool]) -> Survival:
    """Kaplan–Meier estimate with SciPy: ``observed[i]`` is True for a capture at
    ``durations[i]``, False for an episode censored there (ended uncaught).

    A censoring at the same time as a capture counts as still at risk at that time (the usual
    convention, SciPy's as well).
    """
    from scipy import stats

    d, e = _check(durations, observed)
    if d.size == 0:
        return Survival(np.zeros(0), np.zeros(0), 0, 0)
    data = stats.CensoredData(uncensored=d[e], right=d[~e])
    sf = stats.ecdf(data).sf
    return Survival(
        np.asarray(sf.quantiles, dtype=float),
        np.asarray(sf.probabilities, dtype=float),
        int(d.size),
        int(e.sum()),
    )


def kaplan_meier_reference(durations: Sequence[float], observed: Sequence[bool]) -> Survival:
    """The product-limit estimator written out: ``S(t) = Π_{t_i <= t} (1 − d_i / n_i)``,
    ``d_i`` captures at ``t_i`` and ``n_i`` episodes still running just before ``t_i``."""
    d, e = _check(durations, observed)
    times = np.unique(d)
    s = 1.0
    out = []
    for t in times:
        at_risk = int(np.sum(d >= t))
        deaths = int(np.sum((d == t) & e))
        if deaths:
            s *= 1.0 - deaths / at_risk
        out.append(s)
    return Survival(times, np.asarray(out, dtype=float), int(d.size), int(e.sum()))


def median_survival(survival: Survival) -> float | None:
    """Median survival time: the first time with ``S(t) <= 0.5``, or None if never."""
    hit = np.flatnonzero(survival.survival <= 0.5 + 1e-12)
    return float(survival.times[hit[0]]) if hit.size else None
