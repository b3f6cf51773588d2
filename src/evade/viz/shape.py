"""The pursuer team's shape over time: its spread and the widest gap it leaves the evader."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .common import new_figure, save_figure
from .common import run_title as _title

__all__ = ["plot_team_shape"]


def plot_team_shape(results, path=None, *, title: str | None = None):
    """Spread and gap against time for one Result or a dict ``{label: Result}``.

    The top panel is the team's spread (``result.spread``: the pursuers' mean distance to
    their centroid), the bottom one its gap (``result.gap``: the widest angular gap of their
    bearings around the evader, in radians; in 3-D the apex angle of the widest empty cone),
    with dashed lines at π (above it every pursuer is on one side of the evader) and 2π (one
    bunch, or one pursuer). One colour per result; a capture is marked ×.

    Examples
    --------
    >>> from evade import load_scenario, simulate
    >>> s = load_scenario("open-square").with_(
    ...     field=dict(cells=32), pursuers=dict(radius=0.5), sim=dict(steps=5)
    ... )
    >>> fig = plot_team_shape({"poisson": simulate(s)}, path="team_shape.png")
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['spread', 'gap [rad]']
    """
    if not isinstance(results, Mapping):
        results = {results.scenario.evader.policy: results}
    if not results:
        raise ValueError("plot_team_shape: no results to plot")
    items = list(results.items())
    fig = new_figure((7.0, 5.2))
    top, bottom = fig.subplots(2, 1, sharex=True)
    for k, (label, r) in enumerate(items):
        t = np.asarray(r.times, dtype=float)
        color = f"C{k % 10}"
        for ax, y in ((top, np.asarray(r.spread)), (bottom, np.asarray(r.gap))):
            ax.plot(t, y, color=color, lw=1.4, label=str(label))
            if r.captured and len(t):
                ax.plot(t[-1], y[-1], "x", color=color, ms=9, mew=2)
    for level, name in ((math.pi, "π: all on one side"), (2 * math.pi, "2π: one bunch")):
        bottom.axhline(level, ls="--", color="black", lw=0.9, alpha=0.6)
        bottom.text(0.0, level, f" {name}", fontsize=7, va="bottom", ha="left")
    bottom.set_ylim(0.0, 2 * math.pi * 1.08)
    bottom.set_yticks([0, math.pi / 2, math.pi, 3 * math.pi / 2, 2 * math.pi])
    bottom.set_yticklabels(["0", "π/2", "π", "3π/2", "2π"])
    top.set_ylim(bottom=0.0)
    top.set_ylabel("spread", fontsize=8)
    bottom.set_ylabel("gap [rad]", fontsize=8)
    bottom.set_xlabel("t", fontsize=8)
    for ax in (top, bottom):
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    top.legend(fontsize=7, loc="best")
    if title is None:
        first = items[0][1]
        title = _title(first) if len(items) == 1 else f"team shape: {first.scenario.name}"
    fig.suptitle(title, fontsize=9)
    save_figure(fig, path)
    return fig
