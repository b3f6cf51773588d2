"""The summary of a tournament: per group, capture rate, survival, distances and the
team's shape."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..core.tables import format_table
from .layout import KEY_COLUMNS, SHAPE_COLUMNS
from .plan import Plan
from .stats import kaplan_meier, wilson_interval
from .store import EpisodeLog

__all__ = ["format_summary", "summarize"]


def _parse_row(columns: Sequence[str], cells: Sequence[str], params: Sequence[str]) -> dict:
    row = dict(zip(columns, cells, strict=True))
    out: dict[str, Any] = {
        "scenario": row["scenario"],
        "evader": row["evader"],
        "pursuers": row["pursuers"],
        "seed": int(row["seed"]),
    }
    for p in params:
        v = row[p]
        out[p] = None if v == "" else (int(v) if v.lstrip("-").isdigit() else float(v))
    out["captured"] = row["captured"] == "true"
    out["capture_time"] = None if row["capture_time"] == "" else float(row["capture_time"])
    out["min_distance"] = float(row["min_distance"])
    out["mean_distance"] = float(row["mean_distance"])
    out["steps"] = int(row["steps"])
    out["seconds"] = float(row["seconds"])
    for c in SHAPE_COLUMNS:
        out[c] = float(row[c])
    return out


def _mean(rows: Sequence[dict], column: str) -> float | None:
    """The mean of one column over the rows (None for no rows)."""
    return float(np.mean([r[column] for r in rows])) if rows else None


def summarize(plan: Plan, log: EpisodeLog) -> tuple[list[dict], list[dict], dict]:
    """(episode rows parsed, summary rows, survival estimates by group key)."""
    groups: dict[tuple, dict] = {}
    episodes = []
    for ep in plan.episodes:
        cells = log.done.get(ep.key)
        gkey = (ep.name, ep.evader, ep.pursuers, *ep.key[len(KEY_COLUMNS) :])
        g = groups.setdefault(gkey, {"rows": [], "durations": [], "events": [], "point": ep.point})
        if cells is None:
            continue
        r = _parse_row(plan.columns, cells, plan.params)
        episodes.append(r)
        g["rows"].append(r)
        dt = float(ep.scenario.sim.dt)
        g["durations"].append(r["capture_time"] if r["captured"] else r["steps"] * dt)
        g["events"].append(r["captured"])
    summary, survival = [], {}
    for gkey, g in groups.items():
        rows = g["rows"]
        n = len(rows)
        k = sum(r["captured"] for r in rows)
        lo, hi = wilson_interval(k, n)
        km = kaplan_meier(g["durations"], g["events"])
        survival[gkey] = km
        out = dict(zip(plan.group_columns, gkey, strict=True))
        out.update({p: None for p in plan.params})
        out.update(dict(g["point"]))
        out.update(
            episodes=n,
            captures=k,
            capture_rate=k / n if n else None,
            capture_rate_lo=lo if n else None,
            capture_rate_hi=hi if n else None,
            median_survival=km.median,
            followup=max(g["durations"]) if n else None,
            mean_dm=float(np.mean([r["mean_distance"] for r in rows])) if n else None,
            min_dm=float(min(r["min_distance"] for r in rows)) if n else None,
            mean_min_dm=float(np.mean([r["min_distance"] for r in rows])) if n else None,
            # the team's shape: means over the episodes of their own summaries
            mean_spread=_mean(rows, "mean_spread"),
            mean_min_spread=_mean(rows, "min_spread"),
            mean_gap=_mean(rows, "mean_gap"),
            mean_gap_over_pi_fraction=_mean(rows, "gap_over_pi_fraction"),
        )
        summary.append(out)
    return episodes, summary, survival


def format_summary(summary: Sequence[dict], params: Sequence[str] = ()) -> str:
    """The printed table: capture rate with its interval, median survival, DM, and the
    team's mean spread and mean gap (radians)."""
    rows = []
    for r in summary:
        d = {"scenario": r["scenario"], "evader": r["evader"], "pursuers": r["pursuers"]}
        for p in params:
            d[p] = "" if r.get(p) is None else format(r[p], "g")
        d["n"] = str(r["episodes"])
        if r["episodes"]:
            d["capture rate [95% CI]"] = (
                f"{r['capture_rate']:.2f} [{r['capture_rate_lo']:.2f}, {r['capture_rate_hi']:.2f}]"
            )
            med = r["median_survival"]
            d["median survival"] = f"{med:.2f}" if med is not None else f"> {r['followup']:.4g}"
            d["mean DM"] = f"{r['mean_dm']:.3f}"
            d["min DM"] = f"{r['min_dm']:.3f}"
            d["mean min DM"] = f"{r['mean_min_dm']:.3f}"
            d["mean spread"] = f"{r['mean_spread']:.3f}"
            d["mean gap"] = f"{r['mean_gap']:.3f}"
        rows.append(d)
    cols = [
        "scenario",
        "evader",
        "pursuers",
        *params,
        "n",
        "capture rate [95% CI]",
        "median survival",
        "mean DM",
        "min DM",
        "mean min DM",
        "mean spread",
        "mean gap",
    ]
    return format_table(rows, cols)
