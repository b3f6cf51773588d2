"""The ``evade`` command line: run a scenario, compare evaders, list the built-ins.

::

    evade run [SCENARIO] [--evader NAME] [--pursuers NAME] [--seed N] [--steps N] --out DIR
    evade compare [SCENARIO] --evaders poisson,random-walk --out DIR
    evade scenarios
    evade tournament --evaders A,B --pursuers X,Y --scenarios S,T --seeds N --out DIR

SCENARIO is a TOML file or a built-in name (default: ``ring-of-eight``). Bad input of any
kind prints one line ``evade: error: <message>`` on stderr and exits with status 2, before
anything is written. Outputs are assembled in a hidden folder next to DIR and renamed into
place at the end, so an interrupted run leaves no half-written DIR; an existing DIR is
replaced only with ``--force``.

Exit status (:data:`EXIT_STATUS`): 0 done; 1 a field solve failed (one line ``evade: error:
field solve failed: <what> (<the scenario fields to change>)``, nothing written); 2 bad input
(nothing written); 130 interrupted (nothing written).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from ..core.errors import EvadeError, SolverError
from ..policies import parse_policy_names, policy_class, policy_names
from .args import nonnegative_int, positive_int

__all__ = ["EXIT_STATUS", "main"]

PROG = "evade"
#: The exit statuses of the ``evade`` command (also in ``evade --help``).
EXIT_STATUS = {
    0: "done",
    1: "a field solve failed (nothing written)",
    2: "bad input: a usage error or a refused scenario (nothing written)",
    130: "interrupted (nothing written)",
}
RUN_FILES = (
    "metrics.json",
    "trajectory.csv",
    "trajectory.png",
    "dm.png",
    "field.png",
    "animation.gif",
    "scenario.toml",
)
TABLE_COLUMNS = (
    "evader",
    "captured",
    "capture_time",
    "min_distance",
    "mean_distance",
    "final_distance",
    "steps",
    "mean_spread",
    "mean_gap",
    "gap_over_pi_fraction",
    "wall_s",
)


def _build_parser() -> argparse.ArgumentParser:
    from ..scenarios import DEFAULT_SCENARIO

    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Evasion of multiple pursuers with a Poisson potential field.",
        epilog="exit status: " + "; ".join(f"{k} {v}" for k, v in EXIT_STATUS.items()),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "scenario",
            nargs="?",
            default=DEFAULT_SCENARIO,
            metavar="SCENARIO",
            help=f"a scenario TOML file or a built-in name (default: {DEFAULT_SCENARIO})",
        )
        p.add_argument(
            "--pursuers",
            metavar="NAME",
            help=f"pursuer policy, overrides the file ({', '.join(policy_names('pursuer'))})",
        )
        p.add_argument("--seed", type=nonnegative_int, metavar="N", help="random seed")
        p.add_argument("--steps", type=positive_int, metavar="N", help="number of steps")
        p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
        p.add_argument("--force", action="store_true", help="replace DIR if it exists")
        p.add_argument(
            "--frames",
            type=positive_int,
            default=120,
            metavar="N",
            help="frames of animation.gif (default: 120)",
        )

    run = sub.add_parser(
        "run",
        help="simulate one scenario and write metrics, trajectory and plots",
        description="Simulate one scenario; write "
        + ", ".join(RUN_FILES)
        + " to DIR and print a summary.",
    )
    common(run)
    run.add_argument(
        "--evader",
        metavar="NAME",
        help=f"evader policy, overrides the file ({', '.join(policy_names('evader'))})",
    )
    run.set_defaults(func=_cmd_run)

    cmp_ = sub.add_parser(
        "compare",
        help="run one scenario with several evaders and tabulate the results",
        description="Run the same scenario (same seed, same pursuers) with each evader; write "
        "dm.png, trajectories.png, team_shape.png, summary.csv, summary.md and one sub-folder of "
        "run outputs per evader.",
    )
    common(cmp_)
    cmp_.add_argument(
        "--evaders",
        required=True,
        metavar="A,B,...",
        help="comma-separated evader policies, e.g. poisson,random-walk "
        f"({', '.join(policy_names('evader'))})",
    )
    cmp_.set_defaults(func=_cmd_compare)

    lst = sub.add_parser("scenarios", help="list the built-in scenarios")
    lst.set_defaults(func=_cmd_scenarios)

    from .. import bench as _bench

    bench = sub.add_parser(
        "bench",
        help="time the field solver against SciPy and PyAMG",
        description=_bench.__doc__.split("\n\n")[0],
    )
    _bench.add_arguments(bench)
    bench.set_defaults(func=lambda args: _bench.run(args))

    from . import tournament as _tournament

    tour = sub.add_parser(
        "tournament",
        help="evaders against pursuer teams over scenarios and seeds (resumable, parallel)",
        description="Run every (scenario, evader, pursuer team, seed) episode, locally or on "
        "a Dask cluster; write episodes.csv (appended as episodes finish; re-running resumes), "
        "summary.csv, capture_rate.png, survival.png and tournament.json to DIR. List options "
        "take comma-separated names or 'all'.",
    )
    _tournament.add_arguments(tour)
    tour.set_defaults(func=_tournament.run_cli)
    return parser


# ---------------------------------------------------------------------------------------------
# shared steps


def _prepare(args, evader: str | None):
    """Load the scenario and apply the flags; everything validated, nothing written."""
    from ..scenarios import load_scenario, validate_scenario, with_policies

    scenario = load_scenario(args.scenario)
    if args.pursuers is not None:
        policy_class("pursuer", args.pursuers, "--pursuers")
    scenario = with_policies(
        scenario, evader=evader, pursuers=args.pursuers, steps=args.steps, seed=args.seed
    )
    return validate_scenario(scenario)


def _check_out(out: Path, force: bool) -> None:
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise EvadeError(f"--out: {out} exists and is not a folder")
        if not force:
            raise EvadeError(f"--out: {out} already exists; pass --force to replace it")
    parent = out.absolute().parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise EvadeError(f"--out: cannot create {out} (no write access to {probe})")


@contextlib.contextmanager
def _staging(out: Path, force: bool):
    """A hidden folder next to ``out``; on success it replaces ``out`` in one rename."""
    from ..core.files import current_umask

    out = out.absolute()
    created = [p for p in out.parents if not p.exists()]  # removed again on a failure
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    except BaseException:
        _remove_empty(created)
        raise
    try:
        with contextlib.suppress(OSError):
            os.chmod(tmp, 0o777 & ~current_umask())  # mkdtemp makes 0700
        yield tmp
        old = None
        if out.exists():
            if not force:
                raise EvadeError(f"--out: {out} appeared during the run; pass --force")
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
            os.replace(out, old / "previous")
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(created)
        raise


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders a failed run created (innermost first), if still empty."""
    for p in folders:
        with contextlib.suppress(OSError):
            p.rmdir()


def _progress(label: str):
    if not sys.stderr.isatty():
        return None
    state = {"last": -1}

    def show(step: int, total: int) -> None:
        pct = (100 * step) // max(total, 1)
        if pct != state["last"]:
            state["last"] = pct
            print(f"\r  {label}: step {step}/{total} ({pct}%)", end="", file=sys.stderr)

    return show


def _preflight(scenario) -> None:
    """Build the policies (a zero-step run) so that a bad option fails before the long runs."""
    from ..sim import simulate

    simulate(scenario.with_(sim={"steps": 0}))


def _simulate(scenario, label: str):
    from ..sim import simulate

    t0 = time.perf_counter()
    progress = _progress(label)
    try:
        result = simulate(scenario, progress=progress)
    finally:
        if progress is not None:
            print("\r\033[K", end="", file=sys.stderr)
    return result, time.perf_counter() - t0


def _write_run(folder: Path, result, frames: int) -> list[str]:
    """The run outputs of one result into ``folder`` (which exists)."""
    from .. import plotting
    from ..core.files import write_metrics, write_text
    from ..scenarios import scenario_to_toml
    from ..sim import write_trajectory_csv

    write_metrics(folder / "metrics.json", result.metrics())
    write_trajectory_csv(folder / "trajectory.csv", result)
    write_text(folder / "scenario.toml", scenario_to_toml(result.scenario))
    pictures = [
        ("trajectory.png", lambda p: plotting.plot_trajectory(result, path=p)),
        ("dm.png", lambda p: plotting.plot_dm(result, path=p)),
    ]
    if result.scenario.world.dim == 3:
        # the field on three slices through the evader
        pictures.append(("field.png", lambda p: plotting.plot_field_slices(result, path=p)))
    else:
        pictures.append(("field.png", lambda p: plotting.plot_field(result, path=p)))
    # animate picks the 3-D animation (a turning view of the room) for a 3-D world; the planar
    # one at 100 dpi (540 × 570 pixels), the 3-D one at its default 72 (432 × 432)
    dpi = 72 if result.scenario.world.dim == 3 else 100
    pictures.append(
        ("animation.gif", lambda p: plotting.animate(result, p, frames=frames, dpi=dpi))
    )
    for name, draw in pictures:
        fig = draw(folder / name)
        _close(fig)
    written = [name for name, _ in pictures]
    return [f for f in RUN_FILES if f in written or not f.endswith((".png", ".gif"))]


def _close(fig) -> None:
    from ..viz import close_figure

    close_figure(fig)


def _fmt(x, spec: str = ".3f") -> str:
    return "-" if x is None else format(x, spec)


def _summary(result, wall: float) -> str:
    s = result.scenario
    m = result.metrics()
    head = (
        f"{s.name}: {s.evader.policy} evader vs {m.get('pursuer_count', '?')} "
        f"{s.pursuers.policy} pursuers, seed {s.sim.seed}, {m['steps']} steps of {s.sim.dt:g}"
    )
    if m["captured"]:
        fate = f"CAPTURED at t = {_fmt(m['capture_time'], '.2f')}"
    else:
        fate = f"not captured in t = {result.times[-1]:.2f}"
    dm = (
        f"DM min {_fmt(m['min_distance'])}, mean {_fmt(m['mean_distance'])}, "
        f"final {_fmt(m['final_distance'])}"
    )
    return f"{head}\n  {fate}; {dm}; wall time {wall:.1f} s"


# ---------------------------------------------------------------------------------------------
# commands


def _cmd_run(args) -> int:
    if args.evader is not None:
        policy_class("evader", args.evader, "--evader")
    scenario = _prepare(args, args.evader)
    _check_out(args.out, args.force)

    result, wall = _simulate(scenario, scenario.evader.policy)
    with _staging(args.out, args.force) as tmp:
        files = _write_run(tmp, result, args.frames)
    print(_summary(result, wall))
    print(f"  wrote {args.out}/: {' '.join(files)}")
    return 0


def _parse_evaders(text: str) -> list[str]:

    return parse_policy_names(text, "evader", "--evaders", allow_all=False)


def _cmd_compare(args) -> int:
    from .. import plotting
    from ..core.tables import format_table, write_table

    names = _parse_evaders(args.evaders)
    scenarios = {n: _prepare(args, n) for n in names}
    _check_out(args.out, args.force)
    for scenario in scenarios.values():
        _preflight(scenario)

    results, rows = {}, []
    for n, scenario in scenarios.items():
        result, wall = _simulate(scenario, n)
        results[n] = result
        m = result.metrics()
        rows.append(
            {**{k: m.get(k) for k in TABLE_COLUMNS}, "evader": n, "wall_s": round(wall, 3)}
        )
        print(_summary(result, wall))

    with _staging(args.out, args.force) as tmp:
        for n, result in results.items():
            (tmp / n).mkdir()
            _write_run(tmp / n, result, args.frames)
        _close(plotting.plot_dm(results, path=tmp / "dm.png", layout="side-by-side"))
        _close(plotting.plot_trajectories(results, path=tmp / "trajectories.png"))
        _close(plotting.plot_team_shape(results, path=tmp / "team_shape.png"))
        write_table(tmp / "summary.csv", rows, TABLE_COLUMNS)
        write_table(tmp / "summary.md", rows, TABLE_COLUMNS)
    first = next(iter(scenarios.values()))
    print()
    print(f"{first.name}, seed {first.sim.seed}:")
    print(format_table(rows, TABLE_COLUMNS), end="")
    print(
        f"wrote {args.out}/: dm.png trajectories.png team_shape.png summary.csv summary.md "
        + " ".join(f"{n}/" for n in names)
    )
    return 0


def _cmd_scenarios(args) -> int:
    from ..scenarios import DEFAULT_SCENARIO, builtin_scenarios

    items = builtin_scenarios()
    width = max(map(len, items), default=0)
    for name, desc in items.items():
        mark = "*" if name == DEFAULT_SCENARIO else " "
        print(f"{mark} {name.ljust(width)}  {desc}")
    print(
        f"(* the default; evaders: {', '.join(policy_names('evader'))}; "
        f"pursuers: {', '.join(policy_names('pursuer'))})"
    )
    return 0


# ---------------------------------------------------------------------------------------------


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _solver_hint(message: str) -> str:
    """The scenario fields to change for a failed field solve, from what failed."""
    if "did not reach" in message:
        return (
            "lower field.cells or raise field.q, or loosen evader.tol; the bounds are in "
            "docs/bounds.md"
        )
    return "check field.C, field.q, field.g and field.cells against docs/bounds.md"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``evade`` console script; returns the exit status."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return int(args.func(args) or 0)
    except EvadeError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except SolverError as exc:
        what = _one_line(exc)
        print(f"{PROG}: error: field solve failed: {what} ({_solver_hint(what)})", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; nothing written", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
