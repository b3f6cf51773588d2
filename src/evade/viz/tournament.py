"""Tournament plots: capture-rate heat maps, Kaplan–Meier survival curves, and the capture
rate against a swept parameter (the strength study).

matplotlib is imported inside the functions; figures are drawn on a bare Agg canvas and saved
atomically. Both functions return the Figure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..core.numeric import wilson_interval
from .common import new_figure, save_figure

__all__ = ["plot_capture_rate", "plot_survival", "plot_sweep"]


def _variant_label(scenario: str, point: Sequence[tuple[str, object]]) -> str:
    if not point:
        return scenario
    return scenario + " (" + ", ".join(f"{p.split('.')[-1]}={v:g}" for p, v in point) + ")"


def _variants(summary: Sequence[Mapping], params: Sequence[str]) -> dict[tuple, str]:
    out: dict[tuple, str] = {}
    for r in summary:
        point = tuple((p, r[p]) for p in params if r.get(p) is not None)
        out.setdefault((r["scenario"], point), _variant_label(r["scenario"], point))
    return out


def plot_capture_rate(summary: Sequence[Mapping], params: Sequence[str], path=None):
    """Heat maps of the capture rate, evaders × pursuer teams: one per scenario (and swept
    value), and one pooled over all of them when there are several."""
    evaders = list(dict.fromkeys(r["evader"] for r in summary))
    teams = list(dict.fromkeys(r["pursuers"] for r in summary))
    variants = _variants(summary, params)
    panels: list[tuple[str, np.ndarray, np.ndarray]] = []
    pooled_k = np.zeros((len(evaders), len(teams)))
    pooled_n = np.zeros((len(evaders), len(teams)))
    for (scenario, point), label in variants.items():
        k = np.zeros((len(evaders), len(teams)))
        n = np.zeros((len(evaders), len(teams)))
        for r in summary:
            rp = tuple((p, r[p]) for p in params if r.get(p) is not None)
            if r["scenario"] != scenario or rp != point:
                continue
            i, j = evaders.index(r["evader"]), teams.index(r["pursuers"])
            k[i, j] += r["captures"]
            n[i, j] += r["episodes"]
        pooled_k += k
        pooled_n += n
        panels.append((label, k, n))
    if len(panels) > 1:
        panels.append(("all scenarios", pooled_k, pooled_n))
    ncols = min(4, len(panels))
    nrows = math.ceil(len(panels) / ncols)
    w = 1.1 + 0.9 * len(teams)
    h = 0.9 + 0.45 * len(evaders)
    fig = new_figure((ncols * w + 1.0, nrows * h + 0.6), agg=True)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    image = None
    for ax, (label, k, n) in zip(axes.flat, panels, strict=False):
        rate = np.divide(k, n, out=np.full_like(k, np.nan), where=n > 0)
        image = ax.imshow(rate, vmin=0.0, vmax=1.0, cmap="Reds", aspect="auto")
        for i in range(len(evaders)):
            for j in range(len(teams)):
                if n[i, j] > 0:
                    ax.text(
                        j,
                        i,
                        f"{rate[i, j]:.2f}\n{int(k[i, j])}/{int(n[i, j])}",
                        ha="center",
                        va="center",
                        fontsize=7,
                        color="white" if rate[i, j] > 0.6 else "black",
                    )
        ax.set_xticks(range(len(teams)), teams, rotation=25, ha="right", fontsize=8)
        ax.set_yticks(range(len(evaders)), evaders, fontsize=8)
        ax.set_title(label, fontsize=9)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_axis_off()
    if image is not None:
        fig.colorbar(image, ax=axes, label="capture rate", shrink=0.8)
    fig.suptitle("Capture rate (evader × pursuer team)", fontsize=11)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_survival(survival: Mapping[tuple, object], plan, path=None):
    """Kaplan–Meier survival curves S(t) = P(not caught by t), one per evader, in a grid of
    panels: rows are the scenarios (and swept values), columns the pursuer teams."""
    params = list(plan.params)
    evaders = list(plan.evaders)
    teams = list(plan.pursuers)
    rows: dict[tuple, str] = {}
    for key in survival:
        scenario, _, _, *cells = key
        point = tuple((p, c) for p, c in zip(params, cells, strict=True) if c != "")
        shown = tuple((p, float(c)) for p, c in point)
        rows.setdefault((scenario, point), _variant_label(scenario, shown))
    nrows, ncols = len(rows), len(teams)
    fig = new_figure((0.4 + 3.0 * ncols, 0.6 + 2.1 * nrows), agg=True)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharey=True)
    colors = [f"C{k % 10}" for k in range(len(evaders))]
    for r, ((scenario, point), label) in enumerate(rows.items()):
        cells = dict(point)
        tail = tuple(cells.get(p, "") for p in params)
        for c, team in enumerate(teams):
            ax = axes[r, c]
            horizon = 0.0
            for e, ev in enumerate(evaders):
                km = survival.get((scenario, ev, team, *tail))
                if km is None or km.n == 0:
                    continue
                t = np.concatenate([[0.0], km.times])
                s = np.concatenate([[1.0], km.survival])
                horizon = max(horizon, float(t[-1]))
                ax.step(t, s, where="post", color=colors[e], lw=1.4, label=f"{ev} ({km.n})")
            ax.set_ylim(-0.03, 1.03)
            ax.set_xlim(0.0, horizon if horizon > 0 else 1.0)
            ax.grid(alpha=0.3)
            ax.set_title(f"{label} vs {team}", fontsize=8)
            if r == nrows - 1:
                ax.set_xlabel("t", fontsize=8)
            if c == 0:
                ax.set_ylabel("S(t)", fontsize=8)
            ax.tick_params(labelsize=7)
    handles, labels = [], []
    for ax in axes.flat:
        for hnd, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            name = lab.split(" (")[0]
            if name not in labels:
                handles.append(hnd)
                labels.append(name)
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), fontsize=8)
    fig.suptitle("Kaplan–Meier survival (uncaught episodes censored)", fontsize=11)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_sweep(summary: Sequence[Mapping], param: str, path=None, *, title: str | None = None):
    """The capture rate against the swept parameter ``param``, with its 95 % Wilson interval:
    one panel per pursuer team, a line per evader, the episodes pooled over the scenarios
    (and over any other swept parameter) at each value.

    Rows without a value of ``param`` (scenarios that do not sweep it) are left out.

    Examples
    --------
    >>> rows = [dict(evader="flee", pursuers="voronoi", captures=k, episodes=10,
    ...              **{"pursuers.speed": v}) for k, v in ((2, 0.6), (5, 0.8), (9, 1.0))]
    >>> fig = plot_sweep(rows, "pursuers.speed")
    >>> len(fig.axes), fig.axes[0].get_title()
    (1, 'vs voronoi')
    """
    rows = [r for r in summary if r.get(param) not in (None, "")]
    evaders = list(dict.fromkeys(r["evader"] for r in rows))
    teams = list(dict.fromkeys(r["pursuers"] for r in rows))
    values = sorted({float(r[param]) for r in rows})
    ncols = min(3, max(1, len(teams)))
    nrows = max(1, math.ceil(len(teams) / ncols))
    fig = new_figure((0.6 + 3.4 * ncols, 0.9 + 2.6 * nrows), agg=True)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharey=True)
    for ax, team in zip(axes.flat, teams, strict=False):
        for e, ev in enumerate(evaders):
            k = np.zeros(len(values))
            n = np.zeros(len(values))
            for r in rows:
                if r["pursuers"] == team and r["evader"] == ev:
                    i = values.index(float(r[param]))
                    k[i] += float(r["captures"])
                    n[i] += float(r["episodes"])
            seen = n > 0
            if not seen.any():
                continue
            x = np.array(values)[seen]
            rate = k[seen] / n[seen]
            ci = np.array(
                [wilson_interval(int(a), int(b)) for a, b in zip(k[seen], n[seen], strict=True)]
            )
            color = f"C{e % 10}"
            ax.plot(x, rate, "o-", color=color, lw=1.4, ms=4, label=ev)
            ax.fill_between(x, ci[:, 0], ci[:, 1], color=color, alpha=0.15, lw=0)
        ax.set_title(f"vs {team}", fontsize=9)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xticks(values)
        ax.grid(alpha=0.3)
        ax.set_xlabel(param, fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(teams) :]:
        ax.set_axis_off()
    for ax in axes[:, 0]:
        ax.set_ylabel("capture rate (95 % CI)", fontsize=8)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), fontsize=8)
    fig.suptitle(title or f"Capture rate against {param}", fontsize=11)
    if path is not None:
        save_figure(fig, path)
    return fig
