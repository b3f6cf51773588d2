"""The entry point: ``tournament()`` plans, runs (resuming), summarizes and writes."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

from ..core import validate
from ..core.errors import EvadeError
from ..core.tables import write_table
from ..scenarios import DEFAULT_SCENARIO
from .episode import label
from .executors import cpu_count, run_dask, run_pool, run_serial
from .layout import KEY_COLUMNS, PLOTS, RESULT_COLUMNS, SUMMARY, SUMMARY_COLUMNS, sweep_plot
from .plan import plan_tournament
from .progress import Progress
from .store import EpisodeLog
from .suite import load_suite
from .summary import summarize
from .table import Table, TournamentTable

__all__ = ["tournament"]


def tournament(
    scenarios=None,
    evaders=None,
    pursuers=None,
    seeds=None,
    *,
    suite=None,
    out=None,
    workers: int | None = None,
    dask: str | None = None,
    steps: int | None = None,
    base_seed: int | None = None,
    progress: bool = False,
    plots: bool = True,
    chunksize: int = 1,
) -> TournamentTable:
    """Run every (scenario, evader, pursuer team, seed[, swept values]) episode.

    Parameters
    ----------
    scenarios : list of names, files or Scenario objects, a comma-separated string, or "all"
        (the built-ins). Default: the suite's, else ``ring-of-eight``.
    evaders, pursuers : list of policy names, a comma-separated string or "all". Default:
        the suite's, else ``"all"``.
    seeds : int or list of int
        A count N (seeds 0 … N−1) or the seeds themselves. Default: the suite's, else 10.
    suite : str or path, optional
        A built-in suite (``"paper"``) or a suite TOML file; explicit arguments override it.
    out : path, optional
        Output folder (episodes.csv, summary.csv, plots, tournament.json). Re-running into it
        with the same settings resumes; other settings are refused. None: nothing written.
    workers : int, optional
        Processes (default: all cores); 0 runs in this process. With ``dask="local"``, the
        cluster's worker count.
    dask : "local" or a scheduler address, optional
        Run on a Dask ``LocalCluster`` or an existing cluster instead of a process pool.
    steps : int, optional
        Override ``sim.steps`` of every scenario.
    base_seed : int, default 0
        Mixed into every episode's seed material (a different base: new starts, new noise).
    progress : bool, default False
        Show a progress line (done/total, rate, ETA) on stderr.
    plots : bool, default True
        Write capture_rate.png and survival.png (with ``out``).
    chunksize : int, default 1
        Episodes per task sent to a pool worker.

    Returns
    -------
    TournamentTable
        The summary, one row per (scenario, evader, pursuers[, swept values]), columns
        ``scenario, evader, pursuers, <swept>, episodes, captures, capture_rate,
        capture_rate_lo, capture_rate_hi, median_survival, followup, mean_dm, min_dm,
        mean_min_dm, mean_spread, mean_min_spread, mean_gap, mean_gap_over_pi_fraction``;
        ``.episodes`` holds every episode's row.

    Examples
    --------
    >>> from evade import load_scenario, tournament
    >>> s = load_scenario("open-square").with_(field=dict(cells=32), pursuers=dict(radius=0.5))
    >>> table = tournament([s], evaders="poisson", pursuers="voronoi", seeds=2, steps=5,
    ...                    workers=0, out="results", plots=False)
    >>> len(table), table[0]["scenario"], table[0]["episodes"], len(table.episodes)
    (1, 'open-square', 2, 2)
    >>> table.out.name, (table.out / "summary.csv").is_file()
    ('results', True)
    """
    s = load_suite(suite) if suite is not None else None
    plan = plan_tournament(
        scenarios if scenarios is not None else (list(s.scenarios) if s else [DEFAULT_SCENARIO]),
        evaders if evaders is not None else (list(s.evaders) if s else "all"),
        pursuers if pursuers is not None else (list(s.pursuers) if s else "all"),
        seeds if seeds is not None else (s.seeds if s else 10),
        base_seed=base_seed if base_seed is not None else (s.base_seed if s else 0),
        steps=steps if steps is not None else (s.steps if s else None),
    )
    if workers is not None:
        workers = validate.integer(workers, "--workers", minimum=0)
    chunksize = validate.integer(chunksize, "chunksize", minimum=1)
    if dask is not None:
        if not isinstance(dask, str) or not dask:
            raise EvadeError(f"--dask: expected 'local' or a scheduler address, got {dask!r}")
        if importlib.util.find_spec("distributed") is None:
            raise EvadeError(
                "--dask: needs Dask distributed (the optional extra: pip install 'evade[dask]')"
            )
        executor, n = "dask", workers or cpu_count()
    elif workers == 0:
        executor, n = "serial", 1
    else:
        executor, n = "pool", workers or cpu_count()

    out_path = Path(out).absolute() if out is not None else None
    log = EpisodeLog(plan, out_path)
    bar = None
    try:
        todo = [ep for ep in plan.episodes if ep.key not in log.done]
        resumed = len(plan.episodes) - len(todo)
        bar = Progress(len(plan.episodes), resumed, progress)
        seconds = []

        def on_row(row):
            if log.add(row):
                seconds.append(float(row[-1]))
                bar.update()

        t0 = time.perf_counter()
        if todo:
            if executor == "serial":
                run_serial(todo, on_row, n)
            elif executor == "pool":
                n = min(n, len(todo))
                run_pool(todo, on_row, n, chunksize)
            else:
                run_dask(todo, on_row, n, dask)
        wall = time.perf_counter() - t0
        bar.close()
    finally:
        if bar is not None:
            bar.abort()  # an interrupted bar's line ended (nothing after close)
        log.close()

    missing = [ep for ep in plan.episodes if ep.key not in log.done]
    if missing:  # pragma: no cover - an executor returned without every result
        raise EvadeError(f"{len(missing)} episodes did not finish, e.g. {label(missing[0])}")
    episodes, summary, survival = summarize(plan, log)
    columns = [*plan.group_columns, *SUMMARY_COLUMNS]
    if out_path is not None:
        write_table(out_path / SUMMARY, summary, columns)
        if plots:
            from .. import viz as tp

            tp.plot_capture_rate(summary, plan.params, out_path / PLOTS[0])
            tp.plot_survival(survival, plan, out_path / PLOTS[1])
            for param in plan.params:  # the strength study's curves
                tp.plot_sweep(summary, param, out_path / sweep_plot(param))
    info = {
        "ran": len(seconds),
        "resumed": len(plan.episodes) - len(seconds),
        "executor": executor,
        "workers": n,
        "wall_s": wall,
        "episode_s": float(sum(seconds)),
    }
    ep_table = Table([*KEY_COLUMNS, *plan.params, *RESULT_COLUMNS], episodes)
    return TournamentTable(columns, summary, episodes=ep_table, out=out_path, info=info)
