"""The figure helpers every picture uses: a new figure, an atomic save, titles, snapshots."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = ["close_figure", "new_figure", "run_title", "save_figure", "snapshot_indices"]


def new_figure(figsize, *, agg: bool = False):
    """A new Figure: a pyplot one in an interactive pyplot session, else a bare Agg one."""
    import matplotlib

    if not agg and "matplotlib.pyplot" in sys.modules and matplotlib.is_interactive():
        import matplotlib.pyplot as plt

        return plt.figure(figsize=figsize, layout="constrained")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path, dpi: int = 110) -> None:
    """Save ``fig`` to ``path`` (format from its suffix) atomically; nothing if it is None."""
    if path is None:
        return
    from ..core.files import atomic_path

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)


def close_figure(fig) -> None:
    """Release ``fig``: pyplot keeps the figures it made (an interactive session), the bare
    Agg ones :func:`new_figure` makes otherwise need nothing."""
    import matplotlib

    if "matplotlib.pyplot" in sys.modules and matplotlib.is_interactive():
        import matplotlib.pyplot as plt

        plt.close(fig)


def run_title(result) -> str:
    """The pictures' title: scenario, evader policy, pursuer count and policy."""
    s = result.scenario
    n = np.asarray(result.pursuers).shape[1]
    return f"{s.name}: {s.evader.policy} evader vs {n} {s.pursuers.policy}"


def snapshot_indices(n_states: int, snapshots: int) -> list[int]:
    """At most ``snapshots`` state indices, evenly spread from the first to the last."""
    snapshots = max(1, int(snapshots))
    idx = np.unique(np.round(np.linspace(0, n_states - 1, min(snapshots, n_states))).astype(int))
    return [int(k) for k in idx]
