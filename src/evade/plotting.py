"""Pictures of a run (the public home of :mod:`evade.viz`'s run plots).

Every function returns the :class:`matplotlib.figure.Figure`; see :mod:`evade.viz.plots`.
"""

from .viz.plots import animate, plot_dm, plot_field, plot_trajectories, plot_trajectory
from .viz.plots3d import animate_3d, plot_field_slices, plot_trajectory_3d
from .viz.shape import plot_team_shape

__all__ = [
    "animate",
    "animate_3d",
    "plot_dm",
    "plot_field",
    "plot_field_slices",
    "plot_team_shape",
    "plot_trajectories",
    "plot_trajectory",
    "plot_trajectory_3d",
]
