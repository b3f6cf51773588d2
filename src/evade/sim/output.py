"""trajectory.csv: one row per recorded step of a :class:`~evade.Result`."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..core.files import write_text

__all__ = ["trajectory_columns", "write_trajectory_csv"]


def _fmt(x: float) -> str:
    x = float(x)
    return "nan" if x != x else format(x, ".10g")


def trajectory_columns(n_pursuers: int, dim: int = 2) -> list[str]:
    """Column names of ``trajectory.csv`` for ``n_pursuers`` pursuers in ``dim`` dimensions
    (a ``z`` column per agent in 3-D), the team's ``spread`` and ``gap`` last."""
    axes = "xyz"[:dim]
    cols = ["step", "t", *(f"evader_{a}" for a in axes)]
    for i in range(n_pursuers):
        cols += [f"p{i}_{a}" for a in axes]
    return [*cols, "dm", *(f"eq_{a}" for a in axes), "spread", "gap"]


def write_trajectory_csv(path, result) -> Path:
    """One row per recorded step: step, t, evader_x, evader_y, p0_x, p0_y, ..., dm, eq_x, eq_y,
    spread, gap (and the ``z`` of each agent in a 3-D world).

    ``eq_x``/``eq_y`` (the field's equilibrium) are ``nan`` when the evader uses no field;
    ``spread`` and ``gap`` are the team's shape (``result.spread``, ``result.gap``).
    """
    times = np.asarray(result.times, dtype=float)
    E = np.asarray(result.evader, dtype=float)
    d = E.shape[-1] if E.ndim > 1 else 2
    E = E.reshape(len(times), d)
    P = np.asarray(result.pursuers, dtype=float).reshape(len(times), -1, d)
    dm = np.asarray(result.dm, dtype=float)
    eq = result.equilibrium
    Q = np.full((len(times), d), np.nan) if eq is None else np.asarray(eq, dtype=float)
    spread = np.asarray(result.spread, dtype=float)
    gap = np.asarray(result.gap, dtype=float)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(trajectory_columns(P.shape[1], d))
    for k in range(len(times)):
        row = [str(k), _fmt(times[k]), *(_fmt(v) for v in E[k])]
        row += [_fmt(v) for v in P[k].ravel()]
        row += [_fmt(dm[k]), *(_fmt(v) for v in Q[k]), _fmt(spread[k]), _fmt(gap[k])]
        w.writerow(row)
    return write_text(path, buf.getvalue())
