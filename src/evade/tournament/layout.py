"""The output folder of a tournament: its file names, the columns of its CSV files, and how
a value is written as a CSV cell."""

from __future__ import annotations

import numpy as np

__all__ = [
    "EPISODES",
    "EPISODE_COLUMNS",
    "FORMAT",
    "KEY_COLUMNS",
    "MANIFEST",
    "PLOTS",
    "RESULT_COLUMNS",
    "SHAPE_COLUMNS",
    "SUMMARY",
    "SUMMARY_COLUMNS",
    "cell",
]

#: The fixed columns of episodes.csv; the swept parameters go between the two groups.
KEY_COLUMNS = ("scenario", "evader", "pursuers", "seed")
#: The team's shape over the episode (its ``Result.metrics()`` of the same names).
SHAPE_COLUMNS = ("mean_spread", "min_spread", "mean_gap", "gap_over_pi_fraction")
#: The shape columns go after ``steps``; ``seconds`` (the one cell that differs between
#: runs) stays last.
RESULT_COLUMNS = (
    "captured",
    "capture_time",
    "min_distance",
    "mean_distance",
    "steps",
    *SHAPE_COLUMNS,
    "seconds",
)
EPISODE_COLUMNS = (*KEY_COLUMNS, *RESULT_COLUMNS)
#: The columns of summary.csv after the group's key columns.
SUMMARY_COLUMNS = (
    "episodes",
    "captures",
    "capture_rate",
    "capture_rate_lo",
    "capture_rate_hi",
    "median_survival",
    "followup",
    "mean_dm",
    "min_dm",
    "mean_min_dm",
    "mean_spread",
    "mean_min_spread",
    "mean_gap",
    "mean_gap_over_pi_fraction",
)
MANIFEST = "tournament.json"
EPISODES = "episodes.csv"
SUMMARY = "summary.csv"
PLOTS = ("capture_rate.png", "survival.png")


def sweep_plot(param: str) -> str:
    """The file of the capture rate against the swept ``param``, e.g.
    ``sweep_pursuers.speed.png``."""
    return f"sweep_{param}.png"


FORMAT = "evade-tournament/1"


def cell(value) -> str:
    """A CSV cell: repr for floats (round-trips), true/false, empty for None."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return str(value)
