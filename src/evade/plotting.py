"""Pictures of a run (the public home of :mod:`evade.viz`'s run plots).

Every function returns the :class:`matplotlib.figure.Figure`; see :mod:`evade.viz.plots`.
"""

from .viz.plots import animate, plot_dm, plot_field, plot_trajectories, plot_trajectory

__all__ = ["animate", "plot_dm", "plot_field", "plot_trajectories", "plot_trajectory"]
