"""Tournaments: every evader against every pursuer team, over scenarios and seeds, at scale.

An *episode* is (scenario, evader, pursuer team, seed[, swept values]). Its seed draws the
start positions (the scenario's ``[starts]`` section says how) and every random choice of the
policies; nothing else does, so an episode gives the same row wherever it runs::

    rows = evade.tournament(["ring-of-eight"], ["poisson", "flee"], "all", seeds=20,
                            out="out/t", workers=2)

Seeds
-----
Each episode's randomness comes from ``numpy.random.SeedSequence`` entropy hashed (SHA-256)
from its key: the start positions from ``("starts", base_seed, scenario, seed)`` — the same
starts for every evader, pursuer team and swept value of a scenario and seed (paired
comparisons) — and the simulation seed (``sim.seed``, the policies' random streams) from
``("sim", base_seed, scenario, evader, pursuers, seed, swept values)``.

Files in the output folder
--------------------------
``tournament.json``
    The settings (evaders, pursuers, scenarios each with a SHA-256 of its content, seeds,
    base seed, steps override, the episodes.csv columns). A re-run into the same folder must
    have the same settings; it then runs only the missing episodes (resume).
``episodes.csv``
    One row per episode, appended (flushed and fsynced) as each finishes, by the parent
    process only: ``scenario, evader, pursuers, seed, <swept parameters>, captured,
    capture_time, min_distance, mean_distance, steps, mean_spread, min_spread, mean_gap,
    gap_over_pi_fraction, seconds`` (the four before ``seconds``: the team's shape, as the
    run's ``metrics()`` gives it, docs/model.md §8). Floats are written with
    ``repr`` (they read back exactly); ``capture_time`` is empty when not captured; a swept
    parameter's column is empty for scenarios that do not sweep it. On resume a torn last
    line (a crash mid-write) is cut off, and an episode already in the file is never run or
    written again.
``summary.csv``, ``capture_rate.png``, ``survival.png``
    Written when every episode is done: per (scenario, evader, pursuers[, swept values]) the
    episodes, captures, capture rate with its Wilson 95 % interval, the Kaplan–Meier median
    survival time (uncaught episodes censored at their duration; empty if the survival never
    falls to 1/2 — ``followup`` is the longest episode), mean DM, smallest DM and mean of the
    episodes' smallest DM, and the means over the episodes of their team-shape columns
    (``mean_spread``, ``mean_min_spread``, ``mean_gap``, ``mean_gap_over_pi_fraction``).

Execution
---------
``workers=0``: in this process, one episode after another. ``workers=N`` (default: all
cores): a pool of N processes (``forkserver``; each warmed once so that the first field solve
does not count against an episode). ``dask="local"``: a Dask ``LocalCluster`` of N
single-threaded worker processes; ``dask="tcp://host:port"``: an existing Dask cluster (its
workers must have ``evade`` installed). Dask is an optional extra (``pip install
'evade[dask]'``). A worker that dies has its episodes re-run elsewhere (Dask reschedules
them); a duplicate result is dropped when written.
"""

from ..sim import sample_starts
from .episode import Episode, episode_scenario, run_episode
from .layout import (
    EPISODE_COLUMNS,
    EPISODES,
    KEY_COLUMNS,
    MANIFEST,
    PLOTS,
    RESULT_COLUMNS,
    SUMMARY,
    SUMMARY_COLUMNS,
    sweep_plot,
)
from .plan import plan_tournament
from .run import tournament
from .suite import Suite, builtin_suites, load_suite
from .summary import format_summary
from .table import Table, TournamentTable

__all__ = [
    "EPISODES",
    "EPISODE_COLUMNS",
    "KEY_COLUMNS",
    "MANIFEST",
    "PLOTS",
    "RESULT_COLUMNS",
    "SUMMARY",
    "SUMMARY_COLUMNS",
    "Episode",
    "Suite",
    "Table",
    "TournamentTable",
    "builtin_suites",
    "episode_scenario",
    "format_summary",
    "load_suite",
    "plan_tournament",
    "run_episode",
    "sample_starts",
    "sweep_plot",
    "tournament",
]
