"""Pictures: trajectories, DM(t), the evasion field, animations and tournament plots.

matplotlib is imported inside each function, so importing this package stays light.
"""

from .common import close_figure, new_figure, save_figure
from .plots import animate, plot_dm, plot_field, plot_trajectories, plot_trajectory
from .shape import plot_team_shape
from .tournament import plot_capture_rate, plot_survival, plot_sweep

__all__ = [
    "animate",
    "close_figure",
    "new_figure",
    "plot_capture_rate",
    "plot_dm",
    "plot_field",
    "plot_survival",
    "plot_sweep",
    "plot_team_shape",
    "plot_trajectories",
    "plot_trajectory",
    "save_figure",
]
