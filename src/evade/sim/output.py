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


def trajectory_columns(n_pursuers: int) -> list[str]:
    """Column names of ``trajectory.csv`` for ``n_pursuers`` pursuers."""
    cols = ["step", "t", "evader_x", "evader_y"]
    for i in range(n_pursuers):
        cols += [f"p{i}_x", f"p{i}_y"]
    return [*cols, "dm", "eq_x", "eq_y"]


def write_trajectory_csv(path, result) -> Path:
    """One row per recorded step: step, t, evader_x, evader_y, p0_x, p0_y, ..., dm, eq_x, eq_y.

    ``eq_x``/``eq_y`` (the field's equilibrium) are ``nan`` when the evader uses no field.
    """
    times = np.asarray(result.times, dtype=float)
    E = np.asarray(result.evader, dtype=float).reshape(len(times), 2)
    P = np.asarray(result.pursuers, dtype=float).reshape(len(times), -1, 2)
    dm = np.asarray(result.dm, dtype=float)
    eq = result.equilibrium
    Q = np.full((len(times), 2), np.nan) if eq is None else np.asarray(eq, dtype=float)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(trajectory_columns(P.shape[1]))
    for k in range(len(times)):
        row = [str(k), _fmt(times[k]), _fmt(E[k, 0]), _fmt(E[k, 1])]
        row += [_fmt(v) for v in P[k].ravel()]
        row += [_fmt(dm[k]), _fmt(Q[k, 0]), _fmt(Q[k, 1])]
        w.writerow(row)
    return write_text(path, buf.getvalue())
