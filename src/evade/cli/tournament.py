"""``evade tournament``: its options, and the command that runs and reports."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from ..tournament import (
    EPISODE_COLUMNS,
    EPISODES,
    MANIFEST,
    PLOTS,
    SUMMARY,
    format_summary,
    sweep_plot,
    tournament,
)
from .args import nonnegative_int, positive_int

__all__ = ["add_arguments", "run_cli"]


def add_arguments(p) -> None:
    """The options of ``evade tournament``."""
    p.add_argument("--suite", metavar="NAME_OR_FILE", help="a built-in suite (paper) or a file")
    p.add_argument(
        "--evaders", metavar="A,B,...|all", help="evader policies (default: the suite's, or all)"
    )
    p.add_argument(
        "--pursuers",
        metavar="A,B,...|all",
        help="pursuer teams (default: the suite's, or all)",
    )
    p.add_argument(
        "--scenarios",
        metavar="NAME_OR_FILE,...|all",
        help="scenarios (default: the suite's, or ring-of-eight)",
    )
    p.add_argument(
        "--seeds",
        type=positive_int,
        metavar="N",
        help="seeds 0..N-1 (default: the suite's, or 10)",
    )
    p.add_argument("--steps", type=positive_int, metavar="N", help="override sim.steps")
    p.add_argument(
        "--base-seed", type=nonnegative_int, metavar="N", help="mixed into every seed (default 0)"
    )
    p.add_argument(
        "--out",
        required=True,
        type=Path,
        metavar="DIR",
        help="output folder (resumed if it exists)",
    )
    p.add_argument(
        "--workers",
        type=nonnegative_int,
        metavar="N",
        help="worker processes (default: all cores; 0: in this process)",
    )
    p.add_argument(
        "--dask",
        metavar="local|ADDRESS",
        help="run on a Dask LocalCluster or the cluster at ADDRESS (tcp://host:port)",
    )
    p.add_argument(
        "--no-plots", action="store_true",
        help="skip capture_rate.png, survival.png and the sweep plots",
    )  # fmt: skip


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def run_cli(args) -> int:
    """``evade tournament``: run, print the summary table, say what was written.

    Ctrl-C (or SIGTERM) stops the run: every finished episode is already in episodes.csv,
    and running the same command again resumes.
    """
    import signal

    old = None
    with contextlib.suppress(ValueError):  # (not in the main thread)
        old = signal.signal(signal.SIGTERM, _sigterm)
    try:
        table = tournament(
            args.scenarios,
            args.evaders,
            args.pursuers,
            args.seeds,
            suite=args.suite,
            out=args.out,
            workers=args.workers,
            dask=args.dask,
            steps=args.steps,
            base_seed=args.base_seed,
            progress=True,
            plots=not args.no_plots,
        )
    except KeyboardInterrupt:
        print(
            f"evade: interrupted; every finished episode is in {args.out}/{EPISODES}; run the "
            "same command again to resume",
            file=sys.stderr,
        )
        return 130
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    params = [c for c in table.episodes.columns if c not in EPISODE_COLUMNS]
    print(format_summary(table, params), end="")
    info = table.info
    rate = info["ran"] / info["wall_s"] if info["wall_s"] > 0 else 0.0
    how = {"serial": "in this process", "pool": f"{info['workers']} worker processes"}.get(
        info["executor"], f"Dask ({args.dask})"
    )
    print(
        f"{len(table.episodes)} episodes: {info['ran']} run now ({how}, {info['wall_s']:.1f} s, "
        f"{rate:.2f}/s), {info['resumed']} already done"
    )
    sweeps = [sweep_plot(p) for p in params]
    files = [EPISODES, SUMMARY, *([] if args.no_plots else [*PLOTS, *sweeps]), MANIFEST]
    print(f"wrote {args.out}/: {' '.join(files)}")
    return 0
